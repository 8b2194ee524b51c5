"""The one registry of models. Each entry declares what a model is (a forward model, a classifier, or
a joint model that is both), how it trains (its learner, for learned models) and the backend names
it serves; the CLI's help, the study, training and the node backends all read it.

A model file registers its entry when it is imported (``add_learner`` / ``add_backend``, one line
each); nothing lists the files. The registry imports the modules of this package itself: first
``phyre_models/*.py``, the backends that need no weights (so a node serving the simulator never
loads torch), and ``phyre_models/learned/`` only when a name is not found there. A checkpoint records
the module of its model, so a model defined anywhere on the Python path (a plugin, a test's toy model)
is found wherever its checkpoint is loaded.
"""
from __future__ import annotations

import importlib
import pkgutil
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from phyre_bench.constants import SCENE_SIZE

from .interfaces import AT_DATA_RESOLUTION, FOLLOWS_INPUT, ModelSpec, needs_predicted_frames

KINDS = ("forward", "classifier", "joint")
# Searched in this order; the first needs no torch.
PACKAGES = (__package__, f"{__package__}.learned")


@dataclass(frozen=True)
class ModelEntry:
    name: str  # what `phyre-ros train`, checkpoints and backends call it
    kind: str  # forward (serves rollouts), classifier (serves scores) or joint (both)
    summary: str  # one line for the CLI's help
    module: str  # where the entry is defined, recorded in checkpoints
    learner: type | None = None  # learned models: trains, validates and serves (learner.py)
    build: Callable[[], object] | None = None  # models without weights: the backend itself
    classifier_name: str | None = None  # a joint model's classifier half is served under this name

    def served_as(self, role: str) -> str | None:
        """The backend name this entry serves as a ``forward`` model or a ``classifier``."""
        if role == "forward":
            return self.name if self.kind in ("forward", "joint") else None
        if self.kind == "joint":
            return self.classifier_name
        return self.name if self.kind == "classifier" else None


_ENTRIES: dict[str, ModelEntry] = {}
_searched: list[str] = []


def _add(entry: ModelEntry) -> ModelEntry:
    if entry.kind not in KINDS:
        raise ValueError(f"{entry.name}: kind must be one of {', '.join(KINDS)}, not {entry.kind!r}")
    if (entry.kind == "joint") != bool(entry.classifier_name):
        raise ValueError(f"{entry.name}: a joint model, and only a joint model, names the "
                         f"classifier it serves")
    known = _ENTRIES.get(entry.name)
    if known is not None and known.module != entry.module:
        raise ValueError(f"model {entry.name!r} is registered twice: {known.module} and "
                         f"{entry.module}")
    _ENTRIES[entry.name] = entry
    return entry


def add_learner(learner: type, summary: str, classifier_name: str | None = None) -> ModelEntry:
    """Register a learned model: its learner class carries ``name``, ``kind`` and ``PRESETS``."""
    return _add(ModelEntry(learner.name, learner.kind, summary, learner.__module__, learner=learner,
                           classifier_name=classifier_name))


def add_backend(name: str, kind: str, build: Callable[[], object], summary: str) -> ModelEntry:
    """Register a model that needs no weights (the simulator, a hand-written classifier)."""
    return _add(ModelEntry(name, kind, summary, build.__module__, build=build))


def _search(found: Callable[[], bool] = lambda: False) -> None:
    """Import this package's model modules, package by package, until ``found()``."""
    for package in PACKAGES:
        if found():
            return
        if package in _searched:
            continue
        module = importlib.import_module(package)
        for info in sorted(pkgutil.iter_modules(module.__path__), key=lambda m: m.name):
            if not info.ispkg:
                importlib.import_module(f"{package}.{info.name}")
        _searched.append(package)


def entries() -> dict[str, ModelEntry]:
    """Every registered model, by name."""
    _search()
    return dict(sorted(_ENTRIES.items()))


def names(role: str) -> list[str]:
    """The backend names served as ``forward`` models or as ``classifier``s, or (``train``) the
    names of the models that can be trained."""
    if role == "train":
        return [n for n, e in entries().items() if e.learner is not None]
    return sorted(filter(None, (e.served_as(role) for e in entries().values())))


def _serving(name: str, role: str) -> ModelEntry | None:
    def match():
        return next((e for e in _ENTRIES.values() if e.served_as(role) == name), None)
    _search(lambda: match() is not None)
    return match()


def learner_class(name: str) -> type:
    _search(lambda: name in _ENTRIES)
    entry = _ENTRIES.get(name)
    if entry is None or entry.learner is None:
        raise ValueError(f"unknown model {name!r}; trainable: {', '.join(names('train'))}")
    return entry.learner


def load_learner(path: Path | str, device: str = "cpu"):
    """A trained learner, in eval mode on ``device``, from a checkpoint file or run directory."""
    from phyre_learning.checkpoints import load_checkpoint
    from phyre_learning.devices import resolve_device
    from phyre_learning.training import TrainConfig

    payload = load_checkpoint(path)
    if payload.get("module") and payload["model"] not in _ENTRIES:
        importlib.import_module(payload["module"])  # a model defined outside this package
    config = TrainConfig(**payload["config"])
    learner = learner_class(config.model)(config.model_args, config.data_config())
    learner.modules().load_state_dict(payload["state_dict"])
    learner.modules().to(resolve_device(device)).eval()
    learner.checkpoint = payload
    return learner


class LearnedBackend:
    """A trained learner served under one of its entry's names (``conv3d_latent`` is the
    classifier half of a ``dec_joint`` checkpoint)."""

    def __init__(self, name: str, learner):
        self.name, self.learner = name, learner
        self.version = f"{learner.version}-step{learner.checkpoint['step']}"
        self.reads, self.gives_latents = learner.reads, learner.gives_latents
        self.reads_states = getattr(learner, "reads_states", False)
        size = getattr(learner, "frame_size", AT_DATA_RESOLUTION)
        self.frame_size = learner.data.resolution if size == AT_DATA_RESOLUTION else size

    def rollout(self, batch):
        return self.learner.rollout(batch)

    def score(self, frames, latents=None, actions=None):
        return self.learner.score(frames, latents, actions)

    def score_prefixes(self, frames, latents, actions, lengths):
        return self.learner.score_prefixes(frames, latents, actions, lengths)


def make_backend(spec: ModelSpec | str, role: str):
    """The ``forward`` model or ``classifier`` that ``spec`` names, loaded from its checkpoint if
    it is a learned one."""
    spec = ModelSpec.parse(spec) if isinstance(spec, str) else spec
    entry = _serving(spec.name, role)
    learner = None
    if entry is None and spec.checkpoint:  # a model from outside: its checkpoint names its module
        learner = load_learner(spec.checkpoint)
        entry = _serving(spec.name, role)
    if entry is None:
        label = "forward model" if role == "forward" else "classifier"
        raise ValueError(f"unknown {label} {spec.name!r}; known: {', '.join(names(role))}")
    if entry.learner is None:
        if spec.checkpoint:
            raise ValueError(f"{spec.name} takes no checkpoint")
        return entry.build()
    if not spec.checkpoint:
        raise ValueError(f"{spec.name} needs a checkpoint: {spec.name}:PATH (a file or run "
                         f"directory written by `phyre-ros train`)")
    learner = learner or load_learner(spec.checkpoint)
    if learner.name != entry.name:
        raise ValueError(f"{spec.checkpoint} holds a {learner.name} model; {spec.name} reads "
                         f"{entry.name} checkpoints")
    return LearnedBackend(spec.name, learner)


def _attribute(entry: ModelEntry, name: str, default):
    return getattr(entry.learner or entry.build, name, default)


def classifier_reads(spec: ModelSpec) -> str:
    """What the classifier ``spec`` names scores (``interfaces.READS``); "frames" if unknown."""
    entry = _serving(spec.name, "classifier")
    return _attribute(entry, "reads", "frames") if entry else "frames"


def gives_latents(forward_model: str) -> bool:
    """Whether the forward model of this name hands latents on with its rollouts."""
    entry = _serving(forward_model, "forward")
    return bool(entry) and _attribute(entry, "gives_latents", False)


def reads_states(forward_model: str) -> bool:
    """Whether the forward model of this name rolls out from the context's object states
    (``RolloutBatch.states``), which the simulator must then send with the context frames."""
    entry = _serving(forward_model, "forward")
    return bool(entry) and _attribute(entry, "reads_states", False)


def frame_size(spec: ModelSpec, role: str) -> int | None:
    """The frame side in px the ``role`` model ``spec`` works at (``interfaces.FOLLOWS_INPUT``:
    any); 256 for a model this registry does not know."""
    entry = _serving(spec.name, role)
    if entry is None:
        return SCENE_SIZE
    size = _attribute(entry, "frame_size", SCENE_SIZE)
    if size != AT_DATA_RESOLUTION:
        return size
    if not spec.checkpoint:
        return SCENE_SIZE  # make_backend refuses it anyway
    from phyre_learning.checkpoints import load_checkpoint
    from phyre_learning.training import TrainConfig
    return TrainConfig(**load_checkpoint(spec.checkpoint)["config"]).data_config().resolution


def context_resolution(fwd: ModelSpec, classifier: ModelSpec) -> int:
    """The size to draw context frames at: the largest that either model works at (each reads
    frames of a multiple of its size exactly; smaller ones would lose pixels it reads), 256 if
    neither has one."""
    sizes = [s for s in (frame_size(fwd, "forward"), frame_size(classifier, "classifier"))
             if s is not FOLLOWS_INPUT]
    return max(sizes, default=SCENE_SIZE)


def scores_predicted_frames(fwd: ModelSpec, classifier: ModelSpec) -> bool:
    """Whether ``classifier`` scores the predicted frames of ``fwd`` rollouts (else only the FPA
    samples' frames need to be made). A model this registry does not know: yes, to be safe."""
    return needs_predicted_frames(classifier_reads(classifier), gives_latents(fwd.name))


def make_forward_model(spec: ModelSpec | str):
    return make_backend(spec, "forward")


def make_classifier(spec: ModelSpec | str):
    return make_backend(spec, "classifier")
