"""Every model of the paper behind two interfaces (``interfaces.py``: forward models and
classifiers), and the one registry that finds them by name (``registry.py``). A plain library: the
node packages serve these models, the CLI trains them. Models that need no weights are here;
the learned ones, which need torch, are in ``learned/``."""
from .interfaces import ModelSpec, RolloutBatch, RolloutResult
from .registry import make_classifier, make_forward_model

__all__ = ["ModelSpec", "RolloutBatch", "RolloutResult", "make_classifier", "make_forward_model"]
