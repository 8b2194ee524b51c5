"""Forward models behind one interface (``rollout(batch) -> predictions``): the simulator oracle, the
no-motion baseline, and (next) the paper's learned models. A plain library; ``node.py`` adapts it to ROS.
"""
from . import learned, oracle, static  # noqa: F401  (register the backends)
from .base import MODELS, ForwardModel, RolloutBatch, RolloutResult, make_model

__all__ = ["MODELS", "ForwardModel", "RolloutBatch", "RolloutResult", "make_model"]
