"""The forward-model node: ``node.py`` serves any forward model of the registry
(``phyre_models``) on ``~/rollout`` and swaps it on ``~/load``."""
