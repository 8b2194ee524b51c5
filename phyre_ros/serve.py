"""``phyre-ros serve``: node replicas for a graph whose search runs elsewhere (another process, or
another host of the same ROS domain with ``--network subnet``).

Each replica has a name no other replica has (its kind, host and process: ``sim_lab3_4711``), so
several hosts, or several serves on one host, can join one domain side by side. The replicas run
under a ``Launcher`` (logs, restarts) until the serve is interrupted.
"""
from __future__ import annotations

import os
import re
import signal
import socket
import subprocess
import sys
import threading
from dataclasses import dataclass
from pathlib import Path

from phyre_models import ModelSpec
from search_node.replicas import ROLE_OF_KIND, replica_name

from .graph import client_node, graph_overrides
from .launch import Launcher, NodeSpec, ready_services, wait_until_ready

SERVABLE = tuple(ROLE_OF_KIND)


@dataclass(frozen=True)
class ServeConfig:
    domain: int
    kinds: tuple = SERVABLE
    fwd: ModelSpec | None = None  # None: the node's default (the oracle)
    classifier: ModelSpec | None = None  # None: touch
    network: str = "local"
    log_dir: Path = Path("runs/serve/logs")
    tag: str = ""  # what makes the names unique; "" → this host and process
    fwd_delay: float = 0.0  # s the forward model waits per batch (fwd node's batch_delay_s)


def replica_tag() -> str:
    """host_pid, as a ROS name allows it (letters, digits, underscores)."""
    host = re.sub(r"[^A-Za-z0-9_]", "_", socket.gethostname()) or "host"
    return f"{host}_{os.getpid()}"


def replica_specs(config: ServeConfig) -> list[NodeSpec]:
    unknown = sorted(set(config.kinds) - set(SERVABLE))
    if unknown or not config.kinds:
        raise ValueError(f"--nodes takes some of {', '.join(SERVABLE)}, not "
                         f"{','.join(unknown) or 'nothing'}")
    tag = config.tag or replica_tag()
    overrides = graph_overrides(config.fwd, config.classifier)
    if config.fwd_delay:
        overrides.setdefault("fwd", {})["batch_delay_s"] = float(config.fwd_delay)
    return [NodeSpec(replica_name(kind, tag), kind, dict(overrides.get(kind, {})))
            for kind in dict.fromkeys(config.kinds)]


def serve(config: ServeConfig, on_ready=None, stop: threading.Event | None = None) -> None:
    """Start the replicas, call ``on_ready(specs)`` once every one answers discovery, and keep
    them up until ``stop`` is set (or KeyboardInterrupt); then shut them down."""
    specs = replica_specs(config)
    launcher = Launcher(config.log_dir, config.domain, config.network)
    try:
        for spec in specs:
            launcher.start(spec)
        with client_node(config.domain, f"serve_{config.tag or replica_tag()}",
                         config.network) as node:
            wait_until_ready(node, launcher, specs)
        if on_ready:
            on_ready(specs)
        (stop or threading.Event()).wait()
    finally:
        launcher.shutdown()


def ready_line(spec: NodeSpec, domain: int) -> str:
    return f"{spec.name} ({spec.kind}) serves {', '.join(ready_services(spec))} in ROS domain {domain}"


class ServeProcess:
    """`phyre-ros serve ARGS` as a child process (``prefix`` runs it elsewhere, e.g. in another
    network namespace), its output read as it comes: for benches and tests that need replicas."""

    READY = "serving until Ctrl-C"

    def __init__(self, domain: int, args: list[str], logs: Path, prefix: list[str] = (),
                 cwd: Path | None = None):
        argv = [sys.executable, "-m", "phyre_ros.cli", "serve", "--domain", str(domain),
                "--logs", str(logs), *args]
        self.proc = subprocess.Popen([*prefix, *argv], cwd=cwd, stdout=subprocess.PIPE,
                                     stderr=subprocess.STDOUT, text=True)
        self.lines: list[str] = []
        self._ready = threading.Event()
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        for line in self.proc.stdout:
            self.lines.append(line)
            if self.READY in line:
                self._ready.set()
        self._ready.set()  # it ended: nothing more will come

    def wait_ready(self, timeout: float = 120.0) -> None:
        if not self._ready.wait(timeout) or self.proc.poll() is not None:
            raise RuntimeError("a serve did not get ready:\n" + "".join(self.lines[-20:]))

    @property
    def names(self) -> set[str]:
        """Its replicas' node names, as it announced them."""
        return {line.split()[0] for line in self.lines if " serves " in line}

    def stop(self, timeout: float = 60.0) -> None:
        """Ctrl-C, as a person ends a serve: its replicas shut down with it."""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(timeout)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(timeout)
