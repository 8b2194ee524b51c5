"""Forward models behind one interface (rollout(batch) -> predictions): the simulator oracle and the
paper's learned models. A plain library; the ROS adapter is node.py. Filled in by the node-graph and
learned-model work."""
