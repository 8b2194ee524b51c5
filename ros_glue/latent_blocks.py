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

Each process keeps its mappings of the blocks it wrote or read (``_Mappings``): the forward model
writes its next batch over a released block's pages, and the classifier reads them, through the
same mappings as the batch before, so neither maps and faults in 21 MB afresh every batch. As
in-process, where the classifier and the log share the forward model's one array, whoever reads a
block must not write into it. A batch is a block's first bytes: a block is as large as the largest
batch written into it.
"""
from __future__ import annotations

import collections
import errno
import itertools
import mmap
import os
import re
import secrets
import stat
import threading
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


class _Mappings:
    """The blocks this process has mapped, by file, kept for its next batches: a block the search
    released comes back to the forward model under a new name, but it is the same file. Reading a
    fresh mapping of 21 MB took 2.2 to 5.5 ms where the same mapping read again took 0.8 to 2.0,
    and writing the file 2.5 to 5.4 ms where copying into its mapping took 0.6 to 1.7 (ad hoc, the
    best of 15 in each of three runs on this machine). A block that is gone
    (an evaluation's end removes them) is unmapped at this process's next request, so its pages
    are not held past that; at most ``LIMIT`` mappings are kept, the least recently used go."""

    LIMIT = 8

    def __init__(self):
        self._kept: collections.OrderedDict = collections.OrderedDict()  # (dev, ino) → (fd, mmap)
        self._lock = threading.Lock()  # a node serves two batches at once

    def array(self, fd: int, size: int) -> np.ndarray:
        """The ``size`` bytes of open block ``fd`` as a flat, writable float32 array, shared with
        every other mapping of the file."""
        info = os.fstat(fd)
        key = (info.st_dev, info.st_ino)
        with self._lock:
            kept = self._kept.pop(key, None)
            # Resized, or a removed file whose inode number a new block got: its mapping goes
            # once no array uses it.
            if kept is not None and (len(kept[1]) != size or os.fstat(kept[0]).st_nlink == 0):
                os.close(kept[0])
                kept = None
            if kept is None:
                kept = (os.dup(fd), mmap.mmap(fd, size))
            self._kept[key] = kept
            while len(self._kept) > self.LIMIT:
                os.close(self._kept.popitem(last=False)[1][0])
        return np.frombuffer(kept[1], np.float32, count=size // 4)  # a whole number of floats

    def forget_removed(self) -> None:
        """Unmap the blocks that are gone (no name links to them any more)."""
        with self._lock:
            for key, (fd, _) in list(self._kept.items()):
                if os.fstat(fd).st_nlink == 0:
                    os.close(fd)
                    del self._kept[key]


_mappings = _Mappings()
forget_removed = _mappings.forget_removed  # every request calls it (convert), with a block or not


def write_block(prefix: str, latents: np.ndarray) -> str | None:
    """Write ``latents`` into a block under the prefix of a search on this host, one this process
    wrote before and the search has released if there is one (``release_block``), a new one
    otherwise; → its name, or None where the latents must go in the message (no such search here,
    or no room). Writing over a released block's pages costs less than half of making new ones,
    which the forward model would pay every batch."""
    if not PREFIX_PATTERN.fullmatch(prefix) or not (SHM / (prefix + PROBE)).exists():
        return None
    forget_removed()  # before a new block takes room: /dev/shm may hold only a few
    name = f"{prefix}{os.getpid()}_{next(_numbers)}"
    data = np.ascontiguousarray(latents, dtype=np.float32).reshape(-1)
    flags = os.O_RDWR | os.O_CREAT | os.O_EXCL
    for released in SHM.glob(f"{prefix}{FREE}{os.getpid()}_*"):
        try:
            os.rename(released, SHM / name)  # atomic: another thread of this node may want it
        except FileNotFoundError:
            continue
        flags = os.O_RDWR
        break
    try:
        fd = os.open(SHM / name, flags | os.O_NOFOLLOW, 0o600)
    except OSError:
        return None
    try:
        size = os.fstat(fd).st_size
        if size < data.nbytes:  # new, or a reused block too small for this batch
            # A block grows but never shrinks: a task's last, smaller batch leaves it as large as
            # the full batches, so the next one writes over pages this process has mapped, not
            # over 5,100 new ones (21 MB). Resizing to each batch cost the forward model 219,000
            # page faults in a 12-task Dec[Joint] evaluation, where this leaves 104,000 (ad hoc).
            os.ftruncate(fd, data.nbytes)
            # Pages taken now: a full /dev/shm says ENOSPC here, where a mapping's first write
            # to a page it has no room for would kill the node (SIGBUS).
            os.posix_fallocate(fd, 0, data.nbytes)
            size = data.nbytes
        if data.nbytes:
            _mappings.array(fd, size)[:data.size] = data
    except OSError as err:
        (SHM / name).unlink(missing_ok=True)
        if err.errno in (errno.ENOSPC, errno.ENOMEM, errno.EFBIG):
            return None  # /dev/shm is full (a container's is 64 MB): the message carries them
        raise
    finally:
        os.close(fd)
    return name


def read_block(name: str, shape) -> np.ndarray:
    """The float32 latents of block ``name`` with ``shape``, mapped, not read: what is never
    looked at (the search records latents only on request) is never copied. BlockError with the
    reason where the name is not a block's, the block is not here or its size is not the
    shape's."""
    path = _check_name(name)
    shape = tuple(int(n) for n in shape)
    expected = 4 * int(np.prod(shape, dtype=np.int64))
    try:
        fd = os.open(path, os.O_RDWR | os.O_NOFOLLOW | os.O_NONBLOCK)
    except FileNotFoundError:
        raise BlockError(f"{NOT_HERE}: {name}") from None
    except OSError as err:  # ELOOP: a link planted under a block's name, say
        raise BlockError(f"latents block {name} is not a plain file ({err.strerror})") from None
    try:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode):
            raise BlockError(f"latents block {name} is not a plain file")
        if info.st_size < expected:
            raise BlockError(f"latents block {name} holds {info.st_size} bytes, fewer than the "
                             f"{expected} of shape {shape}")
        if not expected:
            return np.zeros(shape, np.float32)
        # The batch is the block's first bytes (a block is as large as its largest batch).
        return _mappings.array(fd, info.st_size)[:expected // 4].reshape(shape)
    finally:
        os.close(fd)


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
            forget_removed()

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
