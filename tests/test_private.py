"""A graph is private by default: from a second host (a network namespace with its own interface
and its own /dev/shm), a client can neither discover nor call a graph started with the default
settings, even on the graph's domain and willing to use the network; it can once the graph is
started in the multi-host mode (``--network subnet``)."""
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from phyre_ros.graph import private_domain
from phyre_ros.launch import ros_environment

from .netns import hosts

pytestmark = pytest.mark.slow  # real node processes

REPO = Path(__file__).resolve().parent.parent
PROBE_S = 15.0  # how long the client on the other host tries


def _probe(host, domain: int, network: str) -> dict:
    env = ros_environment(domain, network)
    out = subprocess.run(host.command([sys.executable, "-m", "tests.netns_probe", str(domain),
                                       network, str(PROBE_S)]),
                         env=env, cwd=REPO, capture_output=True, text=True, timeout=PROBE_S + 60)
    assert out.returncode == 0, out.stderr[-2000:]
    return json.loads(out.stdout.strip().splitlines()[-1])


@pytest.mark.parametrize("network, reachable", [("local", False), ("subnet", True)])
def test_another_host_reaches_the_graph_only_in_the_multi_host_mode(network, reachable):
    with private_domain() as domain, hosts(2) as (graph_host, other_host):
        env = dict(ros_environment(domain, network), PYTHONUNBUFFERED="1")
        sim = subprocess.Popen(graph_host.command([sys.executable, "-m", "phyre_sim_node.node"]),
                               env=env, cwd=REPO, stdout=subprocess.DEVNULL,
                               stderr=subprocess.DEVNULL, start_new_session=True)
        try:
            # On its own host the graph answers; from the other, only in the multi-host mode.
            assert _probe(graph_host, domain, network) == {"discovered": True, "answered": True}
            # The other host joins as willingly as it can: the multi-host settings.
            assert _probe(other_host, domain, "subnet") == {"discovered": reachable,
                                                           "answered": reachable}
        finally:
            os.killpg(sim.pid, 9)
            sim.wait(30)
