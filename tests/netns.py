"""Several "hosts" on one machine, for tests of a graph over a network: each host is a Linux
network namespace with one interface on a private /24 that exists only inside them, joined
through a bridge in a hub namespace (``../shared/reference/ros2-from-pypi.md``). Processes run in a
host by ``Host.command``; each host has a /dev/shm of its own too, so hosts share no Fast DDS
shared-memory segments, only the network. Everything made is deleted when the block ends."""
from __future__ import annotations

import contextlib
import os
import shutil
import subprocess
import tempfile
from dataclasses import dataclass

import pytest

SUBNET = "10.231.{}.{}"  # 10.231.0.0/16 is private; only these namespaces hold its addresses


@dataclass(frozen=True)
class Host:
    namespace: str
    address: str
    shm: str  # a directory that is this host's /dev/shm

    def command(self, argv: list[str]) -> list[str]:
        """``argv`` run in this host, on its /dev/shm (ip netns exec gives the process a mount
        namespace of its own, so the bind mount stays inside it)."""
        script = f'mount --bind {self.shm} /dev/shm && exec "$@"'
        return ["ip", "netns", "exec", self.namespace, "sh", "-c", script, "host"] + argv


def _ip(*args: str) -> None:
    subprocess.run(["ip", *args], check=True, capture_output=True, text=True, timeout=30)


def unavailable() -> str | None:
    """Why network namespaces cannot be made here (None: they can)."""
    if os.geteuid() != 0:
        return "network namespaces need root"
    if shutil.which("ip") is None:
        return "no `ip` command (iproute2)"
    probe = f"phyre_probe_{os.getpid()}"
    try:
        _ip("netns", "add", probe)
    except subprocess.CalledProcessError as err:
        return f"`ip netns add` failed: {err.stderr.strip()}"
    _ip("netns", "del", probe)
    return None


@contextlib.contextmanager
def hosts(count: int):
    """``count`` Hosts on one subnet; skips the test (saying why) where namespaces cannot be
    made."""
    reason = unavailable()
    if reason:
        pytest.skip(reason)
    tag = f"{os.getpid() % 100000}"
    hub = f"phyre_{tag}_hub"
    made: list[str] = []
    subnet = os.getpid() % 250 + 1
    shm_root = tempfile.mkdtemp(prefix=f"phyre_{tag}_shm_")
    try:
        _ip("netns", "add", hub)
        made.append(hub)
        _ip("-n", hub, "link", "add", "br0", "type", "bridge")
        _ip("-n", hub, "link", "set", "br0", "up")
        found = []
        for i in range(count):
            name = f"phyre_{tag}_{i}"
            _ip("netns", "add", name)
            made.append(name)
            outside, inside = f"ph{tag}h{i}", f"ph{tag}e{i}"  # at most 15 characters each
            _ip("link", "add", outside, "type", "veth", "peer", "name", inside)
            _ip("link", "set", outside, "netns", hub)
            _ip("link", "set", inside, "netns", name)
            _ip("-n", hub, "link", "set", outside, "master", "br0")
            _ip("-n", hub, "link", "set", outside, "up")
            address = SUBNET.format(subnet, i + 1)
            _ip("-n", name, "addr", "add", f"{address}/24", "dev", inside)
            _ip("-n", name, "link", "set", "lo", "up")
            _ip("-n", name, "link", "set", inside, "up")
            # Fast DDS discovers over multicast: without a route its participants never meet.
            _ip("-n", name, "route", "add", "224.0.0.0/4", "dev", inside)
            shm = os.path.join(shm_root, name)
            os.mkdir(shm)
            found.append(Host(name, address, shm))
        yield found
    finally:
        for name in reversed(made):  # a namespace takes its veth ends with it
            subprocess.run(["ip", "netns", "del", name], capture_output=True, timeout=30)
        shutil.rmtree(shm_root, ignore_errors=True)
