"""A batch's latents between the nodes of one host as a block in shared memory (/dev/shm), not in
the messages.

Dec[Joint]'s latents are 21 MB a batch of 100 (100 × 13 × 64 × 8 × 8 float32). In the messages they
are copied about a dozen times on their way from the forward model through the search to the
classifier (into and out of rclpy's C structs, into and out of Fast DDS's buffers), which cost the
graph a sixth of its throughput on 2 cores. As a block they are written once and read once.

Only a search that lives on the forward model's host can own a block, so the search proves it: it
keeps a probe file under its own prefix for as long as it runs and names the prefix in its Rollout
requests. A forward model that finds the probe writes the batch's latents into a block under that
prefix (one the search released, or a new one) and names it in its answer; elsewhere (another
host, no /dev/shm, a full one) it sends them in the message as before. The search passes the name
on to the classifier, and releases the block once the batch is scored and recorded, for the
forward model to write its next batch over; every file left under its prefix at the end of an
evaluation, and every file of a search that no longer runs, is removed. A classifier that cannot
find a block (it runs on another host) says so, and the search sends that batch's latents in the
message instead.
"""
from __future__ import annotations

import errno
import itertools
import os
import re
import secrets
import stat
from pathlib import Path

import numpy as np

from phyre_bench.processes import running

SHM = Path("/dev/shm")
_PREFIX = "phyre_ros_latents_"
PREFIX_PATTERN = re.compile(rf"{_PREFIX}(\d+)_[0-9a-f]{{8}}_")
BLOCK_PATTERN = re.compile(rf"{PREFIX_PATTERN.pattern}\d+_\d+")
PROBE = "probe"
FREE = "free"  # a released block's name: PREFIX + FREE + the writer's pid + _ + a number
NOT_HERE = "latents block not on this host"  # a classifier's answer where it finds no block
_numbers = itertools.count()


class BlockError(ValueError):
    """A block name or shape a request should not carry, or a block that is not here."""


def _check_name(name: str) -> Path:
    if not BLOCK_PATTERN.fullmatch(name):
        raise BlockError(f"{name!r} is not a latents block name")
    return SHM / name


def write_block(prefix: str, latents: np.ndarray) -> str | None:
    """Write ``latents`` into a block under the prefix of a search on this host, one this process
    wrote before and the search has released if there is one (``release_block``), a new one
    otherwise; → its name, or None where the latents must go in the message (no such search here,
    or no room). Writing over a released block's pages costs less than half of making new ones
    (21 MB: 3.2 to 4.4 against 8.9 to 9.2 ms), which the forward model would pay every batch."""
    if not PREFIX_PATTERN.fullmatch(prefix) or not (SHM / (prefix + PROBE)).exists():
        return None
    name = f"{prefix}{os.getpid()}_{next(_numbers)}"
    data = memoryview(np.ascontiguousarray(latents, dtype=np.float32)).cast("B")
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL
    for released in SHM.glob(f"{prefix}{FREE}{os.getpid()}_*"):
        try:
            os.rename(released, SHM / name)  # atomic: another thread of this node may want it
        except FileNotFoundError:
            continue
        flags = os.O_WRONLY
        break
    try:
        fd = os.open(SHM / name, flags, 0o600)
    except OSError:
        return None
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.truncate(len(data))  # a reused block may have been larger
    except OSError as err:
        (SHM / name).unlink(missing_ok=True)
        if err.errno in (errno.ENOSPC, errno.ENOMEM, errno.EFBIG):
            return None  # /dev/shm is full (a container's is 64 MB): the message carries them
        raise
    return name


def read_block(name: str, shape) -> np.ndarray:
    """The float32 latents of block ``name`` with ``shape``; BlockError with the reason where the
    name is not a block's, the block is not here or its size is not the shape's."""
    path = _check_name(name)
    shape = tuple(int(n) for n in shape)
    expected = 4 * int(np.prod(shape, dtype=np.int64))
    try:
        info = path.lstat()
    except FileNotFoundError:
        raise BlockError(f"{NOT_HERE}: {name}") from None
    if not stat.S_ISREG(info.st_mode):  # a link planted under a block's name, say
        raise BlockError(f"latents block {name} is not a plain file")
    size = info.st_size
    if size != expected:
        raise BlockError(f"latents block {name} holds {size} bytes, not the {expected} of shape "
                         f"{shape}")
    if not expected:
        return np.zeros(shape, np.float32)
    # Mapped, not read: what is never looked at (the search records latents only on request) is
    # never copied; copy-on-write, so torch takes it as a writable array. A mapping outlives the
    # block's removal.
    return np.memmap(path, np.float32, "c", shape=shape)


def release_block(name: str) -> None:
    """Hand a block back to the forward model that wrote it, for its next batch: the search
    calls this once nothing reads the block any more (its batch is scored and recorded). A
    mapping of the block would see the next batch's values."""
    if name:
        path = _check_name(name)
        cut = PREFIX_PATTERN.match(name).end()
        try:
            os.rename(path, SHM / f"{name[:cut]}{FREE}{name[cut:]}")
        except FileNotFoundError:
            pass


class SearchBlocks:
    """The blocks of one search process: its prefix, the probe that shows it runs on this host,
    and their removal. Makes no file where /dev/shm is missing (``prefix`` is then "")."""

    def __init__(self):
        self.prefix = ""
        if not SHM.is_dir():
            return
        remove_orphans()
        prefix = f"{_PREFIX}{os.getpid()}_{secrets.token_hex(4)}_"
        try:
            (SHM / (prefix + PROBE)).touch(mode=0o600, exist_ok=False)
        except OSError:
            return
        self.prefix = prefix

    def remove_all(self) -> None:
        """Every block under this search's prefix (an evaluation's end: none is in use)."""
        if self.prefix:
            for path in SHM.glob(self.prefix + "*"):
                if path.name != self.prefix + PROBE:
                    path.unlink(missing_ok=True)

    def close(self) -> None:
        if self.prefix:
            self.remove_all()
            (SHM / (self.prefix + PROBE)).unlink(missing_ok=True)
            self.prefix = ""


def remove_orphans() -> list[str]:
    """Remove the blocks and probes of searches that no longer run (killed ones); → their names."""
    removed = []
    for path in SHM.glob(_PREFIX + "*"):
        match = PREFIX_PATTERN.match(path.name)
        if match and not running(int(match.group(1))):
            path.unlink(missing_ok=True)
            removed.append(path.name)
    return removed
