"""A seeded fuzz of a running graph: over a thousand generated requests to every service and the
evaluate action, most of them malformed. Each must get an answer, either a success whose content
fits the request or a one-line reason, and no node may die (the launcher restarts none)."""
import os

import numpy as np
import pytest

from phyre_bench.cache import build_cache
from phyre_bench.taskset import load_tasks
from phyre_msgs.action import Evaluate
from phyre_msgs.msg import Frames, ObjectStates
from phyre_msgs.srv import Load, Rollout, Score, Simulate
from phyre_ros.graph import DEFAULT_CONFIG, Graph
from phyre_ros.launch import load_graph_config
from ros_glue import convert
from ros_glue.services import call, open_client

pytestmark = pytest.mark.slow  # real node processes

SEED = 20261215
HUGE = 2 ** 32 - 1
REQUESTS = {"sim/simulate": 300, "sim/play": 40, "fwd/rollout": 260, "fwd/load": 70,
            "classifier/score": 260, "classifier/load": 70}
GOALS = 40


@pytest.fixture(scope="module")
def graph(tmp_path_factory):
    from domain_coordinator import domain_id
    out = tmp_path_factory.mktemp("fuzz")
    ids = sorted(load_tasks())[:3]
    cache_path = out / "cache.npz"
    build_cache(ids, 10, workers=1, work_dir=out / "work", progress=False).save(cache_path)
    specs = load_graph_config(DEFAULT_CONFIG, {"search": {"cache": str(cache_path)}})
    with domain_id() as domain, Graph(out, specs, domain) as g:
        g.task_ids, g.out = ids, out
        yield g


class Fuzzer:
    """Random requests, valid or broken in one or more fields, from one seeded generator."""

    def __init__(self, seed: int, task_ids, scratch):
        self.rng = np.random.default_rng(seed)
        self.task_ids, self.scratch = list(task_ids), scratch

    def pick(self, *options):
        return options[int(self.rng.integers(len(options)))]

    def sometimes(self, p=0.3) -> bool:
        return bool(self.rng.random() < p)

    def task_id(self) -> str:
        if self.sometimes(0.75):
            return self.pick(*self.task_ids)
        return self.pick("", "99999:000", "00000:999", "00000", "x" * 5000, "00000:000\x01",
                         "../../etc/passwd", "ÿ:é")

    def actions(self) -> list[float]:
        k = int(self.rng.integers(1, 6))
        good = self.rng.random((k, 3)).astype(np.float32)
        if self.sometimes(0.6):
            return good.ravel().tolist()
        bad = self.pick("empty", "ragged", "nan", "inf", "negative", "above", "many")
        if bad == "empty":
            return []
        if bad == "ragged":
            return good.ravel().tolist()[:-1]
        if bad == "many":
            return np.full(3 * 1200, 0.5, np.float32).tolist()
        value = {"nan": np.nan, "inf": np.inf, "negative": -0.5, "above": 1.5}[bad]
        good[int(self.rng.integers(k)), int(self.rng.integers(3))] = value
        return good.ravel().tolist()

    def frames(self, count: int, side: int = 256) -> Frames:
        if self.sometimes(0.6):
            return convert.frames_to_msg(
                self.rng.integers(0, 7, (max(count, 1), side, side), dtype=np.uint8)[:count]
                if count else np.zeros((0, side, side), np.uint8), self.pick("zstd", "raw"))
        bad = self.pick("sizes", "encoding", "garbage", "colour", "bomb", "short", "overflow")
        if bad == "sizes":
            h, w = self.pick((0, 0), (1, 1), (3, 7), (64, 64), (255, 256), (512, 512))
            frames = np.zeros((max(count, 1), h, w), np.uint8)
            return convert.frames_to_msg(frames, "raw")
        if bad == "encoding":
            msg = convert.frames_to_msg(np.zeros((max(count, 1), side, side), np.uint8))
            msg.encoding = self.pick("gzip", "ZSTD", "png", "\x00")
            return msg
        if bad == "garbage":
            return Frames(count=max(count, 1), height=side, width=side, encoding="zstd",
                          data=self.rng.bytes(int(self.rng.integers(0, 2000))))
        if bad == "colour":
            frames = np.full((max(count, 1), side, side), 255, np.uint8)
            return convert.frames_to_msg(frames)
        if bad == "bomb":  # a few kB of zstd that claim hundreds of MB
            white = convert.frames_to_msg(np.zeros((int(self.pick(1, 4000)), side, side), np.uint8))
            white.count = int(self.pick(white.count, 4000))
            return white
        if bad == "short":
            return Frames(count=max(count, 1), height=side, width=side, encoding="raw",
                          data=bytes(side * side - 1))
        return Frames(count=HUGE, height=HUGE, width=HUGE, encoding="zstd", data=bytes(8))

    def states(self, k: int, tau: int) -> list:
        if self.sometimes(0.6):
            return []
        n = int(self.rng.integers(1, 4))
        entries = [convert.states_to_msg(self.rng.random((tau, n, 14)).astype(np.float32))
                   for _ in range(k)]
        if self.sometimes(0.5):
            entries = entries[:-1] if entries else entries
        elif self.sometimes(0.5) and entries:
            entries[0] = ObjectStates(count=tau, objects=n + 3, data=[0.0] * 14)
        return entries

    def simulate(self) -> Simulate.Request:
        return Simulate.Request(
            task_id=self.task_id(), actions=self.actions(),
            frames=int(self.pick(0, 1, 3, 17, 18, 1000, HUGE)),
            need_features=self.sometimes(0.5), frames_only=self.sometimes(0.5),
            resolution=int(self.pick(0, 256, 64, 128, 1, 3, 100, 512, HUGE)))

    def rollout(self) -> Rollout.Request:
        actions = self.actions()
        k = max(len(actions) // 3, 1)
        tau = int(self.pick(1, 3))
        return Rollout.Request(
            task_id=self.task_id(), actions=actions,
            context=self.frames(k * tau if self.sometimes(0.8) else k * tau + 1),
            tau_prime=int(self.pick(0, 1, 3, 10, 21, HUGE)),
            only_frames_for=self.sometimes(0.3),
            frames_for=[int(v) for v in self.rng.integers(0, k + 3, int(self.rng.integers(0, 4)))],
            states=self.states(k, tau))

    def score(self) -> Score.Request:
        k = int(self.pick(0, 1, 2, 3, 1001, HUGE))
        frames_each = int(self.pick(1, 2, 4))
        frames = self.frames(min(k, 4) * frames_each)
        latents = self.rng.random(int(self.pick(0, 0, 4, 6))).astype(np.float32).tolist()
        return Score.Request(
            rollouts=k, frames=frames, latents=latents,
            latent_shape=[int(v) for v in self.pick([], [], [1, 4], [2, 3], [HUGE, HUGE])],
            actions=self.actions() if self.sometimes(0.3) else [],
            prefixes=[int(v) for v in self.pick([], [], [1], [1, 2], [0], [5], [HUGE])])

    def load(self, role: str) -> Load.Request:
        names = ("oracle", "static", "in") if role == "fwd" else ("touch", "dqn", "conv3d_pixel")
        junk = self.pick("", ":", "/etc/passwd", "dec:/etc/passwd", "dec:/etc/shadow",
                         "dec:/dev/zero", "dec:/dev/null", "dec:checkpoints/../../../etc/hosts",
                         "dec:" + str(self.scratch / "empty.pt"),
                         "dec:" + str(self.scratch / "corrupt.pt"),
                         "nope", "x" * 4000, "oracle:extra", "\x00", "touch:checkpoints")
        return Load.Request(spec=self.pick(*names) if self.sometimes(0.3) else junk)

    def goal(self, out: str) -> Evaluate.Goal:
        tasks = [self.task_id() for _ in range(int(self.pick(1, 1, 2)))]
        return Evaluate.Goal(
            setup=self.pick("ball_within_template", "ball_cross_template", "", "nope"),
            fold=int(self.pick(0, 1, 9, 10, HUGE)), tasks=tasks,
            k=int(self.pick(1, 3, 0, 11, HUGE)), tau=int(self.pick(1, 3, 0, 17, HUGE)),
            tau_prime=int(self.pick(0, 2, 20, HUGE)),
            tau_primes=[int(v) for v in self.pick([], [], [0, 2], list(range(300)), [HUGE])],
            actions=self.pick("cache", "", "uniform:3", "refine:1", "uniform:", "bogus"),
            out_dir=self.pick(out, out, "relative/dir", "", out + "\x01", "/proc/phyre_fuzz"))


def _one_line_reason(res) -> bool:
    return bool(res.message) and "\n" not in res.message and "Traceback" not in res.message


def _scene_frames(msg: Frames, side: int | None = 256) -> bool:
    """Whether ``msg`` decodes to frames in colour codes 0-6 of the scene at ``side`` px (None:
    any side that divides 256: what a model of any size reads)."""
    try:
        frames = convert.frames_from_msg(msg)
    except ValueError:
        return False
    h, w = frames.shape[1:]
    return h == w and (h == side if side else h and 256 % h == 0) and \
        (not frames.size or frames.max() < 7)


def _actions_ok(values) -> bool:
    a = np.asarray(values, np.float32)
    return 0 < a.size <= 3 * 1000 and a.size % 3 == 0 and bool(np.all((a >= 0) & (a <= 1)))


def _fits(name: str, req, res, task_ids) -> bool:
    """Whether a successful answer is right to succeed, and its content matches its request."""
    if name.startswith("sim/"):
        actions = req.actions[:3] if name == "sim/play" else req.actions  # play plays the first
        valid = req.task_id in task_ids and _actions_ok(actions) and req.frames <= 17 and \
            req.resolution in (0, 1, 2, 4, 8, 16, 32, 64, 128, 256)
        return valid and len(res.statuses) == (1 if name == "sim/play" else len(req.actions) // 3)
    if name == "fwd/rollout":
        rows = len(req.frames_for) if req.only_frames_for else len(req.actions) // 3
        # Only the oracle reads the task and needs 256-px frames; "static" takes any.
        oracle = res.model == "oracle"
        return (req.task_id in task_ids or not oracle) and _actions_ok(req.actions) and \
            _scene_frames(req.context, 256 if oracle else None) and req.tau_prime <= 20 and \
            res.predicted.count == rows * req.tau_prime
    if name == "classifier/score":
        return 0 < req.rollouts <= 1000 and _scene_frames(req.frames) and \
            len(res.scores) == req.rollouts * max(len(req.prefixes), 1)
    return req.spec.split(":")[0] in ("oracle", "static", "in", "touch", "dqn",
                                      "conv3d_pixel") and res.name  # names what serves now


def test_a_thousand_fuzzed_requests_kill_no_node(graph, tmp_path):
    from ros_glue.services import wait_for
    (tmp_path / "empty.pt").write_bytes(b"")
    (tmp_path / "corrupt.pt").write_bytes(os.urandom(4096))
    fuzz = Fuzzer(SEED, graph.task_ids, tmp_path)
    types = {"simulate": Simulate, "play": Simulate, "rollout": Rollout, "score": Score,
             "load": Load}
    make = {"sim/simulate": fuzz.simulate, "sim/play": fuzz.simulate, "fwd/rollout": fuzz.rollout,
            "fwd/load": lambda: fuzz.load("fwd"), "classifier/score": fuzz.score,
            "classifier/load": lambda: fuzz.load("classifier")}
    plan = [name for name, n in REQUESTS.items() for _ in range(n)]
    fuzz.rng.shuffle(plan)
    clients = {name: open_client(graph.node, types[name.split("/")[1]], f"/{name}")
               for name in REQUESTS}
    answered = {"ok": 0, "refused": 0}
    for name in plan:
        req = make[name]()
        res = call(clients[name], req, timeout=60)
        if res.success:
            assert _fits(name, req, res, graph.task_ids), (name, req)
            answered["ok"] += 1
        else:
            assert _one_line_reason(res), (name, req, res.message)
            answered["refused"] += 1
    # The action: every goal ends with a result, and a refused one leaves no directory behind.
    for i in range(GOALS):
        out = tmp_path / f"goal_{i}"
        goal = fuzz.goal(str(out))
        handle = graph.send_goal(goal)
        result = wait_for(handle.get_result_async(), 120).result
        if result.success:
            assert (out / "report.json").exists()
        else:
            assert _one_line_reason(result), (goal, result.message)
            assert not out.exists(), goal  # refused before anything was made
        answered["ok" if result.success else "refused"] += 1
    assert sum(answered.values()) == sum(REQUESTS.values()) + GOALS >= 1000
    assert answered["ok"] >= 50 and answered["refused"] >= 500  # both kinds were exercised
    assert graph.launcher.restarts == {}  # no node died
    assert all(proc.poll() is None for proc in graph.launcher.procs.values())
    assert not os.path.exists("relative/dir") and not os.path.exists("/proc/phyre_fuzz")
