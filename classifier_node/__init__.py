"""Classifiers behind one interface (score(batch) -> probabilities). A plain library; the ROS adapter
is node.py. Filled in by the node-graph and learned-model work."""
