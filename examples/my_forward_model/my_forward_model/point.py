"""Point a running search node at a forward-model node, without the ros2 CLI:

    python -m my_forward_model.point [--domain N] [--search search] [NODE]   (NODE: my_fwd)

does what `ros2 param set /search context_encoding raw` and then `ros2 param set /search
forward_model NODE` do, in one SetParameters request (context_encoding first: the search node sets
a request's parameters in order, and the next batch must not reach NODE zstd-encoded). The domain is
ROS_DOMAIN_ID unless --domain gives it. Exits 2 with the reason when the search node is not found or
refuses a value. Only rclpy (and rcl_interfaces, which rclpy brings) is used.
"""
from __future__ import annotations

import argparse
import os
import sys

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient


def point(search: str, forward_model: str, domain: int | None = None, timeout: float = 10.0) -> None:
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain)
    node = rclpy.create_node("my_forward_model_point", context=context)
    try:
        client = AsyncParameterClient(node, search)
        if not client.wait_for_services(timeout_sec=timeout):
            raise RuntimeError(f"no node /{search} in ROS domain {context.get_domain_id()}")
        future = client.set_parameters([
            Parameter("context_encoding", Parameter.Type.STRING, "raw"),
            Parameter("forward_model", Parameter.Type.STRING, forward_model)])
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        executor.spin_until_future_complete(future, timeout_sec=timeout)
        executor.shutdown()
        if not future.done():
            raise RuntimeError(f"/{search} did not answer in {timeout:.0f} s")
        for name, result in zip(("context_encoding", "forward_model"), future.result().results):
            if not result.successful:
                raise RuntimeError(f"/{search} refused {name}: {result.reason}")
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=context)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("node", nargs="?", default="my_fwd", help="the forward-model node")
    parser.add_argument("--search", default="search", help="the search node (default: search)")
    parser.add_argument("--domain", type=int, default=None,
                        help="ROS domain id (default: ROS_DOMAIN_ID)")
    args = parser.parse_args(argv)
    try:
        point(args.search, args.node, args.domain)
    except RuntimeError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    domain = args.domain if args.domain is not None else os.environ.get("ROS_DOMAIN_ID", "0")
    print(f"/{args.search} (ROS domain {domain}) now sends its rollouts to /{args.node}, "
          f"context frames raw")
    return 0


if __name__ == "__main__":
    sys.exit(main())
