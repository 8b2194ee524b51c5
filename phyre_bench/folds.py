"""Train/dev/test folds with PHYRE's md5 stable shuffle, so fold membership matches PHYRE's (spec §5).

Seeds 0–9. within_template: every template's tasks are split 80/20 (train+dev / test); cross_template:
the templates are split 20/5. In both, train+dev is split again into train/dev (1600/400 tasks).
"""
from __future__ import annotations

import hashlib
from dataclasses import dataclass

SETUPS = ("ball_within_template", "ball_cross_template")
NUM_FOLDS = 10
TRAIN_SHARE = 0.8


def stable_shuffle(items, salt: str) -> list:
    """Order items by md5(str(item) + salt), as PHYRE's util.stable_shuffle does."""
    return sorted(items, key=lambda item: hashlib.md5((str(item) + salt).encode()).hexdigest())


@dataclass(frozen=True)
class Fold:
    setup: str
    seed: int
    train: tuple[str, ...]
    dev: tuple[str, ...]
    test: tuple[str, ...]

    @property
    def train_dev(self) -> tuple[str, ...]:
        return self.train + self.dev


def _split(items: list, share: float) -> tuple[list, list]:
    cut = round(share * len(items))
    return items[:cut], items[cut:]


def get_fold(setup: str, seed: int, task_ids) -> Fold:
    """The (train, dev, test) task ids of ``setup`` fold ``seed`` over the given tier-B task ids."""
    if setup not in SETUPS:
        raise ValueError(f"unknown setup {setup!r}; choose one of {', '.join(SETUPS)}")
    if not 0 <= seed < NUM_FOLDS:
        raise ValueError(f"fold seed must be in 0..{NUM_FOLDS - 1}, got {seed}")
    by_template: dict[str, list[str]] = {}
    for task_id in sorted(task_ids):
        by_template.setdefault(task_id.split(":")[0], []).append(task_id)
    if setup == "ball_within_template":
        train_dev, test = [], []
        for template_id in sorted(by_template):
            first, last = _split(stable_shuffle(by_template[template_id],
                                                f"ball_online_ind_tasks{seed}"), TRAIN_SHARE)
            train_dev += first
            test += last
        train, dev = _split_int(stable_shuffle(train_dev, f"make_dev{seed}"))
    else:
        templates = stable_shuffle(sorted(by_template), f"ball_cross_template_half_{seed}")
        train_dev_t, test_t = _split(templates, TRAIN_SHARE)
        train_t, dev_t = _split(stable_shuffle(train_dev_t, f"dev_ball_cross_template_half_{seed}"),
                                TRAIN_SHARE)
        pick = lambda ts: [tid for t in sorted(ts) for tid in by_template[t]]  # noqa: E731
        train, dev, test = pick(train_t), pick(dev_t), pick(test_t)
    return Fold(setup, seed, tuple(train), tuple(dev), tuple(sorted(test)))


def _split_int(items: list) -> tuple[list, list]:
    # PHYRE's dev split of tasks uses int(), not round(): 1600 / 400 of 2000.
    cut = int(TRAIN_SHARE * len(items))
    return items[:cut], items[cut:]


def parse_folds(spec: str) -> list[int]:
    """'0-9' → [0..9]; '0,3,5' → [0, 3, 5]."""
    seeds: list[int] = []
    for part in spec.split(","):
        part = part.strip()
        if "-" in part:
            lo, hi = part.split("-")
            seeds += range(int(lo), int(hi) + 1)
        elif part:
            seeds.append(int(part))
    for s in seeds:
        if not 0 <= s < NUM_FOLDS:
            raise ValueError(f"fold {s} is outside 0..{NUM_FOLDS - 1}")
    return seeds
