"""phyre-ros: the command line, the launcher and the numpy <-> phyre_msgs conversion (one place)."""
