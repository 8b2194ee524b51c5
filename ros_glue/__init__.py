"""The ROS glue below every node: numpy ↔ phyre_msgs conversion (``convert.py``, the only place it
happens), request builders, and rclpy helpers (``services.py``). No node imports another node; they
all import this."""
