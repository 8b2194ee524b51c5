"""``phyre-ros swap`` as library calls: find a running graph (from OUT/graph.json or a ROS domain
id) and change the model of its forward-model or classifier node through the node's ``~/load``,
which also sets the node's parameters to what now serves."""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

from phyre_bench.processes import running
from phyre_models import ModelSpec
from phyre_msgs.srv import Load
from ros_glue.services import call, open_client

from .graph import GRAPH_FILE, client_node, write_json_atomically

MAX_DOMAIN_ID = 232  # the largest ROS_DOMAIN_ID that DDS maps to ports on every platform
DEFAULT_NODES = {"fwd": "fwd", "classifier": "classifier"}  # configs/graph.yaml's names


@dataclass(frozen=True)
class SwapTarget:
    """A running graph: its domain, the node each role's swap goes to (role: "fwd" or
    "classifier") and, when it came from one, its graph.json."""

    domain_id: int
    nodes: dict = field(default_factory=lambda: dict(DEFAULT_NODES))
    graph_file: Path | None = None
    network: str = "local"  # how the graph is reached (launch.NETWORKS)


@dataclass(frozen=True)
class Served:
    node: str
    name: str
    version: str


def find_target(out_or_domain: str) -> SwapTarget:
    """A domain id (the default node names), or a launch's OUT directory: its graph.json gives
    the domain and the nodes its search node calls."""
    if out_or_domain.isdigit():
        domain = int(out_or_domain)
        if domain > MAX_DOMAIN_ID:
            raise ValueError(f"ROS domain ids run from 0 to {MAX_DOMAIN_ID}, not {domain}")
        return SwapTarget(domain)
    path = Path(out_or_domain) / GRAPH_FILE
    if not path.is_file():
        raise FileNotFoundError(f"no {path}: give the OUT of a running `phyre-ros launch` or its "
                                f"ROS domain id")
    description = json.loads(path.read_text())
    pid = description["launcher_pid"]
    if not running(pid):
        raise RuntimeError(f"the graph of {out_or_domain} has ended (its launcher, pid {pid}, is "
                           f"gone)")
    search = next((n for n in description["nodes"] if n["kind"] == "search"), {})
    nodes = {role: search.get("forward_model" if role == "fwd" else "classifier", default)
             for role, default in DEFAULT_NODES.items()}
    return SwapTarget(description["domain_id"], nodes, path,
                      description.get("network", "local"))


def swap_models(target: SwapTarget, changes: dict[str, ModelSpec], wait: float = 5.0,
                timeout: float = 120.0) -> dict[str, Served]:
    """Load each role's new model (``changes``: role → spec) in its node, one after the other.
    A node not found within ``wait`` s, a refused load or no answer in ``timeout`` s stops with
    the reason; loads done before it stay. A relative checkpoint path is taken from this
    process's working directory, as the user typed it."""
    served = {}
    with client_node(target.domain_id, "phyre_ros_swap", target.network) as node:
        for role, spec in changes.items():
            name = target.nodes[role]
            if spec.checkpoint:
                spec = ModelSpec(spec.name, str(Path(spec.checkpoint).resolve()))
            client = open_client(node, Load, f"/{name}/load")
            if not client.wait_for_service(timeout_sec=wait):
                raise TimeoutError(f"no node /{name} in ROS domain {target.domain_id} within "
                                   f"{wait:g} s: is the graph running?")
            response = call(client, Load.Request(spec=str(spec)), timeout)
            if not response.success:
                raise ValueError(f"/{name} refused {spec} and serves its old model: "
                                 f"{response.message}")
            served[role] = Served(name, response.name, response.version)
            if target.graph_file:
                _record(target.graph_file, name, spec)
    return served


def _record(path: Path, node: str, spec: ModelSpec) -> None:
    """Keep graph.json's model of ``node`` current, unless the run ended and removed it."""
    try:
        description = json.loads(path.read_text())
    except FileNotFoundError:
        return
    for entry in description["nodes"]:
        if entry["name"] == node:
            entry["model"] = str(spec)
    write_json_atomically(description, path)
