"""The simulator node: ``node.py`` serves the benchmark's simulator (``phyre_bench``) on
``~/simulate`` and publishes played rollouts for viewers."""
