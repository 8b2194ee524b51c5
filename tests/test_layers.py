"""Imports point down only: every import between this project's top-level packages, function-local
ones included, goes from a higher layer to a lower one. Node packages never import each other."""
import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
# The allowed direction, written once: a package may import its own modules and those of the
# layers below its own, never those of its layer or above.
LAYERS = (
    ("phyre_bench",),  # the benchmark: tasks, simulator, folds, metrics, revision stamps
    ("phyre_learning", "ros_glue"),  # training infrastructure; ROS conversion and helpers
    ("phyre_models",),  # every model and the one registry
    ("phyre_sim_node", "fwd_model_node", "classifier_node", "search_node"),  # the nodes
    ("phyre_ros",),  # the CLI, the launcher, the study
)
LAYER = {package: level for level, packages in enumerate(LAYERS) for package in packages}


def imported_packages(path: Path, source: str):
    """(line, top-level package) of every import in a module of this project."""
    module = path.relative_to(ROOT).with_suffix("").parts
    package = module[:-1]  # the package a relative import starts from
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield node.lineno, alias.name.split(".")[0]
        elif isinstance(node, ast.ImportFrom):
            if node.level:  # relative: resolved against the module's own package
                base = package[:len(package) - node.level + 1] if node.level > 1 else package
                yield node.lineno, (base + tuple((node.module or "").split(".")))[0]
            else:
                yield node.lineno, node.module.split(".")[0]


def violations(path: Path, source: str) -> list[str]:
    own = path.relative_to(ROOT).parts[0]
    return [f"{path.relative_to(ROOT)}:{line} imports {target} (layer {LAYER[target]}), "
            f"but {own} is in layer {LAYER[own]}"
            for line, target in imported_packages(path, source)
            if target in LAYER and target != own and LAYER[target] >= LAYER[own]]


def test_every_import_between_packages_points_down():
    found = []
    for package in LAYER:
        for path in sorted((ROOT / package).rglob("*.py")):
            found += violations(path, path.read_text())
    assert not found, "imports that go up or sideways:\n" + "\n".join(found)


def test_the_check_catches_upward_and_sideways_imports():
    path = ROOT / "fwd_model_node" / "example.py"
    assert violations(path, "from classifier_node import node\n")  # sideways: node to node
    assert violations(path, "def f():\n    from phyre_ros.cli import main\n")  # up, inside a function
    assert violations(ROOT / "phyre_bench" / "x.py", "import phyre_learning.training\n")
    assert not violations(path, "from phyre_models import registry\nfrom .node import main\n")
