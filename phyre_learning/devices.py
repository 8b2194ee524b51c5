"""Where a learned model's tensors live: the CPU by default, a GPU when one is asked for.

Training moves the modules and every batch to one device; serving hands numpy arrays in and out.
Models create their own tensors on the device of their inputs (``device=x.device``), so the same
code runs on either; random draws that must be reproducible across devices stay on the CPU's
generator and are moved.
"""
from __future__ import annotations

import time

import numpy as np
import torch


def resolve_device(name: str = "auto") -> torch.device:
    """"auto" (a GPU if torch sees one, else the CPU), "cpu", "cuda" or "cuda:N"."""
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    try:
        device = torch.device(name)
    except RuntimeError as error:
        raise ValueError(f"unknown device {name!r}: use auto, cpu, cuda or cuda:N") from error
    if device.type == "cuda" and not torch.cuda.is_available():
        raise ValueError(f"device {name!r} asked for, but torch sees no GPU on this machine "
                         f"(torch {torch.__version__}); use --device cpu or auto")
    if device.type not in ("cpu", "cuda"):
        raise ValueError(f"unsupported device {name!r}: use auto, cpu, cuda or cuda:N")
    return device


def module_device(module: torch.nn.Module) -> torch.device:
    return next(module.parameters()).device


def to_device(batch: dict, device: torch.device) -> dict:
    """A batch's tensors moved to ``device``; other entries (floats, flags) as they are."""
    return {k: v.to(device, non_blocking=True) if torch.is_tensor(v) else v
            for k, v in batch.items()}


def model_input(module: torch.nn.Module, array, dtype: torch.dtype | None = None) -> torch.Tensor:
    """A numpy array (or tensor) → a tensor on the device of ``module``."""
    tensor = torch.as_tensor(np.ascontiguousarray(array) if isinstance(array, np.ndarray) else array,
                             dtype=dtype)
    return tensor.to(module_device(module))


def to_numpy(tensor: torch.Tensor) -> np.ndarray:
    return tensor.detach().cpu().numpy()


def matmul_gflops(size: int = 2048, repeats: int = 5, threads: int | None = None) -> float:
    """This machine's speed as a reference for timings made beside it: the best of ``repeats``
    float32 size² matmuls on the CPU, in GFLOP/s (2·n³ per product), on ``threads`` torch
    threads (None: as set)."""
    before = torch.get_num_threads()
    if threads is not None:
        torch.set_num_threads(threads)
    try:
        a, b = torch.randn(size, size), torch.randn(size, size)
        a @ b  # warm-up
        best = float("inf")
        for _ in range(repeats):
            start = time.perf_counter()
            a @ b
            best = min(best, time.perf_counter() - start)
    finally:
        torch.set_num_threads(before)
    return 2 * size ** 3 / best / 1e9
