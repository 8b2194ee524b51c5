"""The ``phyre`` task set's templates: tier B rebuilt from the facts of PHYRE's task scripts (issue
14; docs/template_fidelity.md lists every difference from the ``spec`` set), one module each, with
PHYRE's parameter names, grids and skip rules, under PHYRE's conventions (``creator.CONVENTIONS``).
Importing registers them in ``TEMPLATE_SETS["phyre"]``."""
import importlib
import pkgutil

from phyre_bench.creator import TEMPLATE_SETS

for _module in sorted(m.name for m in pkgutil.iter_modules(__path__) if m.name.startswith("t")):
    importlib.import_module(f"{__name__}.{_module}")

TEMPLATES = TEMPLATE_SETS["phyre"]
__all__ = ["TEMPLATES"]
