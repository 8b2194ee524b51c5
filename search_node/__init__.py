"""The search: rank each task's K actions by forward prediction (``search.py``, written against a
``Pipeline``), the in-process pipeline (``pipeline.py``), the MCAP recorder (``recording.py``). A
plain library: no rclpy here; ``node.py`` runs the search over the graph's services."""
