"""Matrix-multiply precision of the learners' updates.

``"float32"`` (default) computes everything in float32. ``"bfloat16"`` is mixed precision:
an update's forward passes run under ``torch.autocast(dtype=torch.bfloat16)``, so matrix products
and convolutions take bfloat16 inputs (on CPUs with AMX or AVX512-BF16, and on recent
GPUs, about 4x the float32 rate), while weights, gradients, Adam state, losses and TD
targets stay float32 (the learners cast network outputs back to float32 before using them).
Backward runs outside the autocast region, as torch recommends; autograd replays the
forward's casts, so gradients reach the float32 weights.

Acting stays float32: its batches are small (one row per world and agent), so autocast's
casts of every weight on every call cost more than the bfloat16 products save (measured:
an E=16 action selection takes about twice as long under autocast).
"""

from __future__ import annotations

import contextlib

import torch

__all__ = ["PRECISIONS", "cpu_has_native_bfloat16", "forward_precision", "input_dtype"]

PRECISIONS = ("float32", "bfloat16")


def cpu_has_native_bfloat16(cpuinfo: str = "/proc/cpuinfo") -> bool | None:
    """Whether this CPU multiplies bfloat16 in hardware (AMX or AVX512-BF16); None if unknown.

    Without those units oneDNN emulates bfloat16 and a bfloat16 update is slower than
    float32, so the trainer warns. Only Linux's /proc/cpuinfo is read; elsewhere it is unknown.
    """
    try:
        with open(cpuinfo) as f:
            for line in f:
                if line.startswith("flags"):
                    flags = set(line.split(":", 1)[1].split())
                    return bool(flags & {"amx_bf16", "avx512_bf16"})
    except OSError:
        return None
    return None


def forward_precision(precision: str, device: torch.device) -> contextlib.AbstractContextManager:
    """The context to run a learner's network forward passes in."""
    if precision == "float32":
        return contextlib.nullcontext()
    if precision == "bfloat16":
        return torch.autocast(device_type=device.type, dtype=torch.bfloat16)
    raise ValueError(f"precision={precision!r} is invalid: allowed is one of {PRECISIONS}")


def input_dtype(device: torch.device, param_dtype: torch.dtype) -> torch.dtype:
    """The dtype to convert network inputs to: autocast's (inside a bfloat16 region) or the weights'.

    Converting the uint8 views straight to bfloat16 skips a float32 copy that autocast would
    only cast again before the first matrix product (the values are the same either way).
    """
    try:
        enabled = torch.is_autocast_enabled(device.type)
    except TypeError:  # torch < 2.4: no device-type argument
        enabled = torch.is_autocast_cpu_enabled() if device.type == "cpu" else torch.is_autocast_enabled()
    if not enabled:
        return param_dtype
    try:
        return torch.get_autocast_dtype(device.type)
    except AttributeError:  # torch < 2.4
        return torch.get_autocast_cpu_dtype() if device.type == "cpu" else torch.get_autocast_gpu_dtype()
