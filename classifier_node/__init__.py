"""Classifiers behind one interface (``score(frames) -> probabilities``): the hand-written pixel
``touch`` classifier now, the paper's learned classifiers next. A plain library; ``node.py`` adapts it
to ROS."""
from . import learned, touch  # noqa: F401  (register the backends)
from .base import CLASSIFIERS, Classifier, make_classifier, score_prefixes

__all__ = ["CLASSIFIERS", "Classifier", "make_classifier", "score_prefixes"]
