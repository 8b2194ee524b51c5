"""Small rclpy helpers shared by the node adapters: running a node, calling a service and waiting
for its answer, and a model that its parameters or ``~/load`` swap in place."""
from __future__ import annotations

import collections
import contextlib
import ctypes
import functools
import os
import sys
import threading
import time
import traceback

import rclpy
from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rcl_interfaces.srv import SetParameters
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.parameter_service import ParameterService
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from phyre_bench.processes import die_with_parent
from phyre_msgs.srv import Load

LAUNCHER_PID = "PHYRE_ROS_LAUNCHER_PID"  # set by `phyre-ros launch` for the nodes it starts
# Where a model node may load checkpoints from (its `checkpoint_roots` parameter): the shipped ones
# and the run directories, relative to the node's working directory.
CHECKPOINT_ROOTS = os.pathsep.join(("checkpoints", "runs"))
MAX_CHECKPOINT_BYTES = 2 ** 31  # shipped checkpoints are a few MB; nothing sane is near this


def confined_checkpoint(path: str, roots: str) -> None:
    """ValueError unless ``path`` (a checkpoint file or a run directory) lies under one of the
    ``roots`` (``os.pathsep``-separated), symlinks resolved. The roots are checked before the
    path is looked at, so a refusal says nothing of files elsewhere."""
    if not path:
        return
    real = os.path.realpath(path)
    allowed = [os.path.realpath(root) for root in roots.split(os.pathsep) if root]
    if not any(real == root or real.startswith(root + os.sep) for root in allowed):
        raise ValueError(f"checkpoint {path!r} is outside this node's checkpoint_roots "
                         f"({os.pathsep.join(allowed) or 'none'})")
    if os.path.exists(real):
        if not (os.path.isfile(real) or os.path.isdir(real)):
            raise ValueError(f"checkpoint {path!r} is not a file")
        if os.path.isfile(real) and os.path.getsize(real) > MAX_CHECKPOINT_BYTES:
            raise ValueError(f"checkpoint {path!r} is larger than any phyre-ros checkpoint")
def end_with_launcher() -> None:
    """A node that ``phyre-ros launch`` started dies when the launcher does, however that ends
    (kill -9 included): an orphaned graph would go on writing into the run's directory while the
    run is started again. SIGKILL, not a clean exit: the evaluation's log is safe on disk task by
    task, and a clean exit would wait for the running evaluation."""
    launcher = os.environ.get(LAUNCHER_PID)
    if not launcher:
        return
    die_with_parent(int(launcher))


# glibc's mallopt parameters; see keep_freed_memory.
_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD, _M_ARENA_MAX = -1, -3, -8
KEPT_ALLOCATION_BYTES = 256 << 20  # the largest block served from the heap: any batch's arrays
# keep_freed_memory's settings as the environment variables glibc reads when a process starts.
MALLOC_ENVIRONMENT = {"MALLOC_ARENA_MAX": "1",
                      "MALLOC_MMAP_THRESHOLD_": str(KEPT_ALLOCATION_BYTES),
                      "MALLOC_TRIM_THRESHOLD_": str(2 * KEPT_ALLOCATION_BYTES)}


def compute_environment(threads: int) -> dict[str, str]:
    """What a process that computes starts with: ``threads`` OpenMP (and MKL) threads in every
    thread of it, and ``MALLOC_ENVIRONMENT``. Only the environment reaches every thread:
    ``torch.set_num_threads`` holds for the thread that calls it, while a thread started later
    (a node's executor thread, a search stage's) runs its operators on OpenMP's default, one thread
    per core."""
    return {**MALLOC_ENVIRONMENT, "OMP_NUM_THREADS": str(threads), "MKL_NUM_THREADS": str(threads)}


def keep_freed_memory() -> bool:
    """Serve a node's large arrays from memory it freed before, not fresh pages. glibc gives
    blocks over 32 MB their own mapping and returns it on free, so every batch of 50 oracle
    rollouts (40 MB of frames) meets fresh pages, and their page faults cost this machine's VM
    more than the work on them (decompressing such a batch: 39 ms fresh, 5 ms in reused memory).
    Every thread allocates from the one main heap: a node's callbacks run in its executor's
    threads, and glibc's heaps for other threads grow only to 64 MB, so larger blocks there are
    mapped afresh whatever the threshold (a Conv3D-Pixel batch's one-hot input, 150 MB, took 192
    ms in a thread and 51 ms in the main one). A thread that allocated before this call keeps its
    own heap, and later threads may share it: the launcher therefore also starts its nodes with
    ``MALLOC_ENVIRONMENT``, which glibc reads before any thread exists.
    → whether the C library took the settings (False off glibc, where nothing changes)."""
    try:
        libc = ctypes.CDLL(None)
        mallopt = libc.mallopt
    except (OSError, AttributeError):
        return False
    return bool(mallopt(_M_MMAP_THRESHOLD, KEPT_ALLOCATION_BYTES)
                and mallopt(_M_TRIM_THRESHOLD, 2 * KEPT_ALLOCATION_BYTES)
                and mallopt(_M_ARENA_MAX, 1))


def run_node(node_class, args=None, threads: int = 4) -> None:
    """init → construct → spin (multi-threaded) → clean shutdown on Ctrl-C / SIGTERM."""
    end_with_launcher()
    keep_freed_memory()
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
    # Callbacks still running or queued (a long simulate batch, say) would hold the interpreter
    # at exit until they are done, for answers nobody waits for any more: a signal ends the node
    # now. What must survive is on disk already (an evaluation flushes its log task by task).
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(0)


def answered(node, handler):
    """``handler`` as a service callback that never ends its node: an exception it did not turn
    into an answer itself becomes one (``success`` false and a one-line reason; the traceback goes
    to the node's log). An exception escaping a callback would end rclpy's spin, and the node."""
    @functools.wraps(handler)
    def answer(request, response):
        try:
            return handler(request, response)
        except Exception as err:  # whatever a request provokes
            node.get_logger().error(f"{handler.__name__} failed:\n{traceback.format_exc()}")
            response.success = False
            response.message = f"the node could not handle this request: {type(err).__name__}: " \
                f"{str(err).splitlines()[0] if str(err) else ''}".rstrip(": ")
            return response
    return answer


# The queues of a service's requests (at its server) and of its responses (at each client). rclpy's
# default keeps the last 10. A server's responses reach every client of the service, each of which
# keeps its own: with more than 10 clients at once, a client's answer could be pushed out of its
# queue by others' before it was read (3 of 400 calls from 16 clients went unanswered,
# bench/service_load.py), and a busy server could drop the oldest of more than 10 waiting
# requests. Messages are taken as they come, so the depth costs nothing until it is needed.
SERVICE_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)


def serve(node, srv_type, name: str, handler, callback_group=None):
    """A service of ``node`` whose ``handler`` never ends the node (``answered``), with the
    request queue of SERVICE_QOS."""
    return node.create_service(srv_type, name, answered(node, handler), qos_profile=SERVICE_QOS,
                               callback_group=callback_group)


def open_client(node, srv_type, name: str, callback_group=None):
    """A client of service ``name`` with the response queue of SERVICE_QOS."""
    return node.create_client(srv_type, name, qos_profile=SERVICE_QOS,
                              callback_group=callback_group)


def wait_for(future, timeout: float | None = None):
    """Block a worker thread until ``future`` is done (another executor thread completes it)."""
    return _first_done([future], timeout)


def _first_done(futures, timeout: float | None):
    """The result of whichever of ``futures`` is done first; TimeoutError after ``timeout`` s."""
    done = threading.Event()
    for future in futures:
        future.add_done_callback(lambda _: done.set())
    if not done.wait(timeout):
        raise TimeoutError("no response in time")
    return next(future for future in futures if future.done()).result()


def call(client, request, timeout: float = 60.0, patience: float = 10.0, timing=None,
         on_sent=None):
    """Call an idempotent service and wait for its response.

    A request can be lost: sent right after discovery, while the service's reply path is still
    being matched (a known DDS race), or to a node that died and was restarted. So a call that
    stays unanswered for ``patience`` seconds is sent again (then after twice as long, and so on),
    until ``timeout`` seconds have passed; the first answer to any of the copies is taken, so a
    request that was only slow is not answered later than it would have been. Only use it for
    services whose repeated call gives the same answer (all phyre services do). ``timing``, a
    ``ServiceTiming``, learns from the answers how long this service takes, and sets the patience
    from that instead. ``on_sent()`` is called once the first copy is sent.
    """
    deadline = time.monotonic() + timeout
    if timing is not None:
        patience = timing.patience()
    sent_copies = []
    while True:
        remaining = deadline - time.monotonic()
        if remaining <= 0 or not client.wait_for_service(timeout_sec=remaining):
            raise TimeoutError(f"service {client.srv_name} did not answer in {timeout:.0f} s")
        sent = time.monotonic()
        sent_copies.append(client.call_async(request))
        if on_sent is not None and len(sent_copies) == 1:
            on_sent()
        try:
            response = _first_done(sent_copies, min(patience, remaining))
        except TimeoutError:
            patience *= 2  # a slow batch, perhaps: give the next try longer
            continue
        if timing is not None:
            timing.answered(time.monotonic() - sent)
        return response


class ServiceTiming:
    """How long one service's answers take, for ``call``'s patience: ``PATIENCE_FACTOR`` times the
    slowest of its last ``WINDOW`` answers, within [MIN_PATIENCE_S, MAX_PATIENCE_S]. A request lost
    with a node that died is then sent again to its restarted successor in a few seconds, not
    after a fixed 10 s; a busy service is not flooded with copies of requests it still works
    on."""

    WINDOW = 20
    PATIENCE_FACTOR = 4.0
    MIN_PATIENCE_S = 1.0
    MAX_PATIENCE_S = 10.0  # also the patience before the first answer (a model's first batch)

    def __init__(self):
        self._answers: collections.deque = collections.deque(maxlen=self.WINDOW)
        self._lock = threading.Lock()

    def answered(self, seconds: float) -> None:
        with self._lock:
            self._answers.append(seconds)

    def patience(self) -> float:
        with self._lock:
            if not self._answers:
                return self.MAX_PATIENCE_S
            slowest = max(self._answers)
        return min(max(self.PATIENCE_FACTOR * slowest, self.MIN_PATIENCE_S), self.MAX_PATIENCE_S)


class SpecParameterService(ParameterService):
    """The node's parameter services, with one change: ``set_parameters`` sets the parameters of a
    request that are named in ``together`` at once (one parameter callback for all of them), the
    others one by one as rclpy does. rclpy's own ``set_parameters`` sets every parameter alone, so a
    request with a new ``model`` and its ``checkpoint`` would first try the new model with the old
    checkpoint, fail, and never load the pair that was asked for."""

    def __init__(self, node, together):
        self._together = frozenset(together)
        super().__init__(node)

    def _set_parameters_callback(self, request, response):
        joint = [Parameter.from_parameter_msg(p) for p in request.parameters
                 if p.name in self._together]
        joint_result = self._get_node().set_parameters_atomically(joint) if joint else None
        rest = SetParameters.Request(parameters=[p for p in request.parameters
                                                 if p.name not in self._together])
        separate = iter(super()._set_parameters_callback(rest, SetParameters.Response()).results)
        response.results = [joint_result if p.name in self._together else next(separate)
                            for p in request.parameters]
        return response


BATCHES_AT_ONCE = 2  # batches a model node serves at the same time (SwappableBackend)


class SwappableBackend:
    """A node's model (a forward model or a classifier), the two parameters that name it
    (``name_parameter``, e.g. ``model``, and ``checkpoint``), and the ``~/load`` service
    (``phyre_msgs/srv/Load``). Setting either parameter, or calling ``~/load``, builds the backend
    they name and swaps it in place; a backend that fails to build is refused with its reason, and
    the old one keeps serving, so the parameters always name what serves.

    ``use()`` gives one batch the backend that serves as it starts, which serves the whole batch:
    a swap applies to the batches that start after it. Up to ``BATCHES_AT_ONCE`` batches use the
    backend at once (the node serves its compute service from a ``ReentrantCallbackGroup``): the
    search keeps two calls of each stage in flight, and when this node is the graph's bottleneck
    the second one runs on the core that the other nodes leave idle, as the search's second
    stage thread does in-process (``bench/rank_speed.py``).

    The node declares both parameters and is created with ``start_parameter_services=False``: this
    starts its parameter services (``SpecParameterService``), which set the two together."""

    def __init__(self, node, make, spec_type, name_parameter: str, label: str):
        """``make(spec)`` builds a backend from a ``spec_type`` (``phyre_models.ModelSpec``, passed
        in because this layer sits below the models); ``label`` names its role in the log."""
        if any(s.srv_name.endswith("/set_parameters") for s in node.services):
            raise ValueError("create the node with start_parameter_services=False: "
                             "SwappableBackend starts them")
        self._node, self._spec_type, self._label = node, spec_type, label
        self._parameters = (name_parameter, "checkpoint")
        self._batches = threading.BoundedSemaphore(BATCHES_AT_ONCE)
        # Read-only: a client that could widen the roots could load any file of the host.
        node.declare_parameter("checkpoint_roots", CHECKPOINT_ROOTS,
                               ParameterDescriptor(read_only=True))

        def make_confined(spec):
            confined_checkpoint(spec.checkpoint, node.get_parameter("checkpoint_roots").value)
            return make(spec)
        self._make = make_confined
        self.backend = make_confined(spec_type(*(node.get_parameter(n).value
                                                 for n in self._parameters)))
        node.add_on_set_parameters_callback(self._on_set_parameters)
        SpecParameterService(node, self._parameters)
        # The node's default callback group, which its parameter services share: a load and a
        # parameter set never run at the same time, so what serves and the parameters stay one.
        serve(node, Load, "~/load", self._on_load)

    @contextlib.contextmanager
    def use(self):
        with self._batches:
            yield self.backend

    def _on_set_parameters(self, parameters) -> SetParametersResult:
        new = {p.name: p.value for p in parameters if p.name in self._parameters}
        if not new:
            return SetParametersResult(successful=True)
        spec = self._spec_type(*(new.get(n, self._node.get_parameter(n).value)
                                 for n in self._parameters))
        try:
            backend = self._make(spec)
        except Exception as err:  # any failed load is refused: the old model goes on serving
            return SetParametersResult(successful=False, reason=str(err) or type(err).__name__)
        self.backend = backend  # batches under way keep the one they started with
        self._node.get_logger().info(f"loaded {self._label} {backend.name} ({backend.version})")
        return SetParametersResult(successful=True)

    def _on_load(self, request, response):
        try:
            spec = self._spec_type.parse(request.spec)
        except ValueError as err:
            response.success, response.message = False, str(err)
            return response
        values = (spec.name, spec.checkpoint)
        result = self._node.set_parameters_atomically(
            [Parameter(n, Parameter.Type.STRING, v) for n, v in zip(self._parameters, values)])
        if not result.successful:
            response.success, response.message = False, result.reason
            return response
        response.success = True
        response.name, response.version = self.backend.name, self.backend.version
        return response
