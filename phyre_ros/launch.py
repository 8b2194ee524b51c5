"""A Python launcher for the node graph (launch/launch_ros are not on PyPI).

Each node is its own process (``python -m <module> --ros-args -r __node:=<name> -p k:=v``) with a log
file; the graph gets its own ROS_DOMAIN_ID and, unless asked for more (``NETWORKS``), stays on this
host: localhost-only discovery, and Fast DDS transports on loopback and shared memory only. The
launcher waits until every node's services are up, restarts a node that crashes, and shuts
everything down (SIGINT, then SIGTERM, then SIGKILL) when the run ends or on Ctrl-C.
"""
from __future__ import annotations

import contextlib
import fcntl
import os
import re
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from phyre_bench.processes import process_stats, tree_cpu_seconds
from ros_glue import latent_blocks
from ros_glue.services import LAUNCHER_PID, compute_environment

DDS_PROFILES = "FASTRTPS_DEFAULT_PROFILES_FILE"
CONFIGS = Path(__file__).resolve().parent.parent / "configs"
FASTDDS_PROFILE = CONFIGS / "fastdds.xml"
# How far a graph reaches: "local" (the default) keeps it on this host; "subnet" lets nodes and
# clients on other hosts of the subnet, or those named in ROS_STATIC_PEERS, join it.
NETWORKS = {"local": ("LOCALHOST", FASTDDS_PROFILE),
            "subnet": ("SUBNET", CONFIGS / "fastdds_subnet.xml")}
USER_PROFILE = os.environ.get(DDS_PROFILES)  # the user's own Fast DDS profile, used instead


def ros_environment(domain_id: int, network: str = "local", base: dict | None = None) -> dict:
    """``base`` (default: this process's environment) with the ROS settings of a graph in
    ``domain_id``: its discovery range and Fast DDS transports for ``network`` (a profile file the
    user names in FASTRTPS_DEFAULT_PROFILES_FILE is kept)."""
    if network not in NETWORKS:
        raise ValueError(f"network must be one of {', '.join(NETWORKS)}, not {network!r}")
    discovery, profile = NETWORKS[network]
    env = dict(os.environ if base is None else base, ROS_DOMAIN_ID=str(domain_id),
               ROS_AUTOMATIC_DISCOVERY_RANGE=discovery)
    env[DDS_PROFILES] = USER_PROFILE or str(profile)
    env.pop("ROS_LOCALHOST_ONLY", None)  # the old setting would override the range
    return env

MODULES = {"sim": "phyre_sim_node.node", "fwd": "fwd_model_node.node",
           "classifier": "classifier_node.node", "search": "search_node.node"}
READY_SERVICES = {"sim": ["simulate"], "fwd": ["rollout", "load"], "classifier": ["score"],
                  "search": []}
MAX_RESTARTS = 3


@dataclass
class NodeSpec:
    name: str  # the ROS node name, e.g. "fwd_b"
    kind: str  # sim | fwd | classifier | search
    params: dict = field(default_factory=dict)
    # Compute threads of the process (and of each simulation worker). One: on this project's
    # 2-core machine kind, the nodes work at the same time on consecutive batches, and a second
    # OpenMP thread per process only makes them spin against each other (bench/rank_speed.py).
    threads: int = 1

    def environment(self, base: dict) -> dict:
        """The node's environment: ``base``, its thread count, and glibc's heap settings from the
        process's start (``ros_glue.services.keep_freed_memory`` says why)."""
        return {**base, **compute_environment(self.threads)}

    def command(self) -> list[str]:
        cmd = [sys.executable, "-m", MODULES[self.kind], "--ros-args", "-r", f"__node:={self.name}"]
        for key, value in self.params.items():
            cmd += ["-p", f"{key}:={_param_text(value)}"]
        return cmd


def _param_text(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        # Quote strings that YAML would read as another type ("1", "true", "").
        return value if value and yaml.safe_load(value) == value else f"'{value}'"
    return str(value)


def load_graph_config(path: Path | str, overrides: dict[str, dict] | None = None) -> list[NodeSpec]:
    """YAML ``{node_name: {kind: ..., params: {...}}}`` plus per-node parameter overrides."""
    try:
        data = yaml.safe_load(Path(path).read_text()) or {}
    except (yaml.YAMLError, UnicodeDecodeError) as err:
        raise ValueError(f"{path} is not a graph config: {str(err).splitlines()[0]}") from None
    if not isinstance(data, dict) or not all(isinstance(e, dict) for e in data.values()):
        raise ValueError(f"{path} is not a graph config: it must map node names to "
                         f"{{kind: ..., params: {{...}}}}")
    specs = []
    for name, entry in data.items():
        params = dict(entry.get("params") or {})
        params.update((overrides or {}).get(name, {}))
        if entry.get("kind") not in MODULES:
            raise ValueError(f"node {name!r}: kind must be one of {', '.join(MODULES)}")
        specs.append(NodeSpec(name, entry["kind"], params, int(entry.get("threads", 1))))
    return specs


SHM_DIR = Path("/dev/shm")
SHM_SEGMENT = re.compile(r"fastrtps_[0-9a-f]{16}")
SHM_GRACE_S = 60.0  # younger segments may belong to a participant that is still starting


def remove_stale_shm_segments(directory: Path = SHM_DIR) -> int:
    """Delete the Fast DDS shared-memory segments no live process holds; → how many.

    Each participant maps a segment (128 MB in our profiles) and holds an exclusive lock on its
    ``_el`` file while it lives. A process that ends without destroying its participant (kill -9,
    or a node that exits while a callback still runs) leaves both behind, and nothing of Fast
    DDS's removes them: over a day of killed runs they filled /dev/shm, that is memory, until the
    kernel killed processes. A free lock means the owner is gone."""
    removed = 0
    now = time.time()
    for lock_path in directory.glob("fastrtps_*_el"):
        segment = lock_path.with_name(lock_path.name[:-3])
        if not SHM_SEGMENT.fullmatch(segment.name):
            continue
        with contextlib.suppress(OSError):
            if now - lock_path.stat().st_mtime < SHM_GRACE_S:
                continue
            with lock_path.open("rb") as lock:
                try:
                    fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
                except BlockingIOError:
                    continue  # a live participant's
                segment.unlink(missing_ok=True)
                lock_path.unlink()
                removed += 1
    return removed


class Launcher:
    def __init__(self, log_dir: Path | str, domain_id: int, network: str = "local"):
        self.log_dir = Path(log_dir)
        self.log_dir.mkdir(parents=True, exist_ok=True)
        remove_stale_shm_segments()  # what killed graphs left behind
        self.env = ros_environment(domain_id, network)
        self.env.update(PYTHONUNBUFFERED="1", **{LAUNCHER_PID: str(os.getpid())})  # the nodes
        # end with this process
        self.procs: dict[str, subprocess.Popen] = {}
        self.specs: dict[str, NodeSpec] = {}
        self.restarts: dict[str, int] = {}
        self._stopping = threading.Event()
        self._lock = threading.Lock()
        self._monitor = threading.Thread(target=self._watch, daemon=True)
        self._monitor.start()

    def cpu_seconds(self) -> dict[str, float]:
        """CPU time (user + system) each running node has used since it started, with its worker
        processes (the simulator's pool), from /proc: where a graph's time goes. A node restarted
        mid-run counts from its restart."""
        stats = process_stats()
        with self._lock:
            return {name: tree_cpu_seconds(proc.pid, stats) for name, proc in self.procs.items()
                    if proc.pid in stats}

    def start(self, spec: NodeSpec) -> None:
        with self._lock:
            self.specs[spec.name] = spec
            log = (self.log_dir / f"{spec.name}.log").open("a")
            self.procs[spec.name] = subprocess.Popen(spec.command(), env=spec.environment(self.env),
                                                     stdout=log,
                                                     stderr=subprocess.STDOUT,
                                                     start_new_session=True)

    def _watch(self) -> None:
        while not self._stopping.wait(0.5):
            with self._lock:
                crashed = [n for n, p in self.procs.items() if p.poll() is not None]
            for name in crashed:
                if self._stopping.is_set():
                    return
                count = self.restarts.get(name, 0)
                code = self.procs[name].returncode
                with (self.log_dir / f"{name}.log").open("a") as log:
                    log.write(f"\n[launcher] {name} exited with {code}; "
                              f"{'restarting' if count < MAX_RESTARTS else 'giving up'}\n")
                if count < MAX_RESTARTS:
                    # The new process first: whoever sees the count change finds it running.
                    self.start(self.specs[name])
                    self.restarts[name] = count + 1
                else:
                    with self._lock:
                        self.procs.pop(name)

    def stop(self, name: str, timeout: float = 10.0) -> None:
        with self._lock:
            proc = self.procs.pop(name, None)
        if proc is not None:
            _signal(proc, signal.SIGINT)
            _escalate(proc, timeout)

    def shutdown(self, timeout: float = 10.0) -> None:
        self._stopping.set()
        with self._lock:
            procs, self.procs = list(self.procs.values()), {}
        for proc in procs:  # all at once, then wait for each
            _signal(proc, signal.SIGINT)
        for proc in procs:
            _escalate(proc, timeout)
        remove_stale_shm_segments()
        latent_blocks.remove_orphans()  # those of a search that was killed


def _signal(proc: subprocess.Popen, sig) -> None:
    with contextlib.suppress(ProcessLookupError):
        os.killpg(proc.pid, sig)  # the node and any worker processes it started


def _escalate(proc: subprocess.Popen, timeout: float) -> None:
    """After SIGINT: SIGTERM, then SIGKILL, each after ``timeout`` s without exit."""
    for sig in (signal.SIGTERM, signal.SIGKILL):
        try:
            proc.wait(timeout)
            return
        except subprocess.TimeoutExpired:
            _signal(proc, sig)
    proc.wait(timeout)


def ready_services(spec: NodeSpec) -> list[str]:
    return [f"/{spec.name}/{s}" for s in READY_SERVICES[spec.kind]]


class NodeFailed(RuntimeError):
    """A node of the graph ended before it was ready; the message is its own reason."""


def failure_reason(log: Path) -> str:
    """The last exception line (``SomeError: why``) a node wrote to its log, or its last line."""
    lines = [line for line in log.read_text(errors="replace").splitlines()
             if line.strip() and not line.startswith("[launcher]")] if log.exists() else []
    errors = [line for line in lines if re.match(r"^[A-Za-z_.]*(Error|Exception)\b.*:", line)]
    return (errors or lines or ["(its log is empty)"])[-1].strip()


def wait_until_ready(node, launcher: Launcher, specs, timeout: float = 120.0) -> None:
    """Block until every node's services (and the search action) are discoverable. A node that
    ends meanwhile (a bad model name, a checkpoint that does not load) stops the wait at once,
    with the reason from its log: restarting it would only fail again."""
    deadline = time.monotonic() + timeout
    wanted = {s for spec in specs for s in ready_services(spec)}
    restarts = {spec.name: launcher.restarts.get(spec.name, 0) for spec in specs}
    while True:
        for spec in specs:
            proc = launcher.procs.get(spec.name)
            if launcher.restarts.get(spec.name, 0) != restarts[spec.name] or proc is None or \
                    proc.poll() is not None:
                raise NodeFailed(f"the {spec.name} node failed to start: "
                                 f"{failure_reason(launcher.log_dir / f'{spec.name}.log')} "
                                 f"(log: {launcher.log_dir / f'{spec.name}.log'})")
        have = {name for name, _ in node.get_service_names_and_types()}
        missing = wanted - have
        searches = [s for s in specs if s.kind == "search"]
        if not missing and all(f"/{s.name}/evaluate/_action/send_goal" in have for s in searches):
            return
        dead = [n for n, p in launcher.procs.items() if p.poll() is not None]
        if time.monotonic() > deadline:
            raise TimeoutError(f"nodes not ready after {timeout:.0f} s: missing {sorted(missing)}; "
                               f"see the logs in {launcher.log_dir}" +
                               (f" (exited: {dead})" if dead else ""))
        time.sleep(0.2)
