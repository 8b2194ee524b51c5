"""A third-party forward model for the phyre-ros graph (constant velocity); see README.md."""
