"""The classifier node: ``node.py`` serves any classifier of the registry (``phyre_models``) on
``~/score`` and swaps it on ``~/load``."""
