"""Small rclpy helpers shared by the node adapters: running a node, waiting on a future."""
from __future__ import annotations

import threading

import rclpy
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor


def run_node(node_class, args=None, threads: int = 4) -> None:
    """init → construct → spin (multi-threaded) → clean shutdown on Ctrl-C / SIGTERM."""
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
