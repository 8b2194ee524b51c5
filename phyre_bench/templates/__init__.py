"""The 25 tier-B templates 00000–00024 (spec §4.2), one module each; importing registers them."""
import importlib
import pkgutil

from phyre_bench.creator import TEMPLATES

for _module in sorted(m.name for m in pkgutil.iter_modules(__path__) if m.name.startswith("t")):
    importlib.import_module(f"{__name__}.{_module}")

__all__ = ["TEMPLATES"]
