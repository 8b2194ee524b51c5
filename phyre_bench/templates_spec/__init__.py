"""The ``spec`` task set's templates: the 25 tier-B templates 00000–00024 written from spec §4.2's
descriptions, one module each; importing registers them in ``TEMPLATE_SETS["spec"]``."""
import importlib
import pkgutil

from phyre_bench.creator import TEMPLATE_SETS

for _module in sorted(m.name for m in pkgutil.iter_modules(__path__) if m.name.startswith("t")):
    importlib.import_module(f"{__name__}.{_module}")

TEMPLATES = TEMPLATE_SETS["spec"]
__all__ = ["TEMPLATES"]
