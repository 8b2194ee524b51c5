"""Small rclpy helpers shared by the node adapters: running a node, calling a service and waiting
for its answer, and a model that ``~/load`` swaps in place."""
from __future__ import annotations

import contextlib
import ctypes
import os
import signal
import threading
import time

import rclpy
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor

from phyre_msgs.srv import Load

LAUNCHER_PID = "PHYRE_ROS_LAUNCHER_PID"  # set by `phyre-ros launch` for the nodes it starts
PR_SET_PDEATHSIG = 1  # linux/prctl.h


def end_with_launcher() -> None:
    """A node that ``phyre-ros launch`` started dies when the launcher does, however that ends
    (kill -9 included): an orphaned graph would go on writing into the run's directory while the
    run is started again. SIGKILL, not a clean exit: the evaluation's log is safe on disk task by
    task, and a clean exit would wait for the running evaluation."""
    launcher = os.environ.get(LAUNCHER_PID)
    if not launcher:
        return
    ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGKILL)
    if os.getppid() != int(launcher):  # the launcher died before the line above
        os.kill(os.getpid(), signal.SIGKILL)


def run_node(node_class, args=None, threads: int = 4) -> None:
    """init → construct → spin (multi-threaded) → clean shutdown on Ctrl-C / SIGTERM."""
    end_with_launcher()
    rclpy.init(args=args)
    node = node_class()
    executor = MultiThreadedExecutor(num_threads=threads)
    executor.add_node(node)
    try:
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()


def wait_for(future, timeout: float | None = None):
    """Block a worker thread until ``future`` is done (another executor thread completes it)."""
    done = threading.Event()
    future.add_done_callback(lambda _: done.set())
    if not done.wait(timeout):
        raise TimeoutError("no response in time")
    return future.result()


def call(client, request, timeout: float = 60.0, patience: float = 10.0):
    """Call an idempotent service and wait for its response.

    A request sent right after discovery can be lost while the service's reply path is still being
    matched (a known DDS race), so a call that stays unanswered for ``patience`` seconds is sent
    again, until ``timeout`` seconds have passed. Only use it for services whose repeated call
    gives the same answer (all phyre services do).
    """
    deadline = time.monotonic() + timeout
    while True:
        remaining = deadline - time.monotonic()
        if remaining <= 0 or not client.wait_for_service(timeout_sec=remaining):
            raise TimeoutError(f"service {client.srv_name} did not answer in {timeout:.0f} s")
        try:
            return wait_for(client.call_async(request), min(patience, remaining))
        except TimeoutError:
            patience *= 2  # a slow batch, perhaps: give the next try longer


class SwappableBackend:
    """A node's model (a forward model or a classifier) and the ``~/load`` service
    (``phyre_msgs/srv/Load``) that swaps it in place. ``use()`` holds a lock for one batch, so a
    swap never lands in the middle of one."""

    def __init__(self, node, make, spec, label: str):
        """``make(spec)`` builds a backend from a ``NAME[:CHECKPOINT]``; ``label`` names its role
        in the log."""
        self._node, self._make, self._label = node, make, label
        self._lock = threading.Lock()
        self.backend = make(spec)
        node.create_service(Load, "~/load", self._on_load,
                            callback_group=MutuallyExclusiveCallbackGroup())

    @contextlib.contextmanager
    def use(self):
        with self._lock:
            yield self.backend

    def _on_load(self, request, response):
        try:
            backend = self._make(request.spec)
        except (ValueError, OSError) as err:
            response.success, response.message = False, str(err)
            return response
        with self._lock:
            self.backend = backend
        response.success, response.name, response.version = True, backend.name, backend.version
        self._node.get_logger().info(f"loaded {self._label} {backend.name} ({backend.version})")
        return response
