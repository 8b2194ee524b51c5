"""Search and evaluation: folds, metrics (AUCCESS, success@k), baseline agents, the evaluation loop.

A plain library: no rclpy here; ``node.py`` (the ROS adapter) comes with the node graph.
"""
