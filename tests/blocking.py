"""Python source that, run first in a process, makes the simulator and the task set unimportable:
a forward-model server other than the oracle must work from what its requests carry."""

BLOCKER = """
import sys

BLOCKED = ("phyre_sim_node", "phyre_bench.world", "phyre_bench.taskset")


class Blocker:
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] == "phyre_sim_node" or name in BLOCKED:
            raise ImportError(f"{name} is blocked: a forward model must serve without it")


sys.meta_path.insert(0, Blocker())
"""
