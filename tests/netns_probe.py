"""Run in a host of ``tests/netns.py``: can a client there reach a simulator node of ROS domain
DOMAIN, joining with the settings of NETWORK (``launch.NETWORKS``)? Prints one JSON line:
``{"discovered": …, "answered": …}`` after at most TIMEOUT seconds.

  python -m tests.netns_probe DOMAIN NETWORK TIMEOUT"""
import json
import sys
import time


def main(domain: int, network: str, timeout: float) -> dict:
    from phyre_msgs.srv import Simulate
    from phyre_ros.graph import client_node
    from ros_glue.services import open_client, wait_for
    deadline = time.monotonic() + timeout
    outcome = {"discovered": False, "answered": False}
    with client_node(domain, "netns_probe", network) as node:
        client = open_client(node, Simulate, "/sim/simulate")
        outcome["discovered"] = client.wait_for_service(timeout_sec=timeout)
        request = Simulate.Request(task_id="00000:000", actions=[0.5, 0.5, 0.1])
        while outcome["discovered"] and not outcome["answered"] and \
                time.monotonic() < deadline:
            try:  # discovery may come before the reply path: ask again, within the deadline
                outcome["answered"] = wait_for(client.call_async(request), 2.0).success
            except TimeoutError:
                continue
    return outcome


if __name__ == "__main__":
    print(json.dumps(main(int(sys.argv[1]), sys.argv[2], float(sys.argv[3]))), flush=True)
