"""The benchmark as a plain library, as PHYRE's own: the PHYRE-B tasks re-created on pymunk
(``creator.py``, ``templates/``, ``world.py``, ``actions.py``, ``render.py``), the task set and the
action cache, the folds (``folds.py``), the metrics (AUCCESS, success@k, FPA), the baseline agents and
their evaluation, and the git revision stamped on every result. No rclpy, no torch."""
