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

On a CPU without bfloat16 units (no AMX, no AVX512-BF16: most laptops, many AMD servers)
oneDNN emulates autocast's bfloat16 products about 9x slower than float32 ones (measured:
docs/benchmarks.md, "bfloat16 on a CPU without bfloat16 units"), which would make the quick
budget's runs 9x dearer there. On such a CPU ``forward_precision`` emulates the same arithmetic itself:
:class:`Bfloat16Products` rounds a product's operands to bfloat16, multiplies them in float32
(a product of two bfloat16 values is exact in float32, and the sum is accumulated in float32,
as the bfloat16 kernels do) and rounds the result to bfloat16. Autograd replays the casts, so
the gradients are rounded where autocast's are. Only the summation order can differ from the
hardware kernels, as it differs between any two kernels.
"""

from __future__ import annotations

import contextlib
import functools

import torch
import torch.nn.functional as F
from torch.overrides import TorchFunctionMode

__all__ = ["PRECISIONS", "Bfloat16Products", "bfloat16_arithmetic", "cpu_has_native_bfloat16", "forward_precision",
           "input_dtype", "precision_record"]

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


@functools.lru_cache(maxsize=None)
def _cpu_bfloat16_units() -> bool | None:
    return cpu_has_native_bfloat16()


def bfloat16_arithmetic(device: torch.device) -> str:
    """How ``precision="bfloat16"`` multiplies on ``device``: 'autocast' (torch's kernels: GPUs, and CPUs
    with bfloat16 units or unknown flags) or 'emulated' (:class:`Bfloat16Products`, on CPUs known to
    lack them). Runs record it (summary.json's ``machine``), since it sets what a run costs."""
    return "emulated" if device.type == "cpu" and _cpu_bfloat16_units() is False else "autocast"


def precision_record(device: torch.device, precision: str) -> dict:
    """What a run of ``precision`` on ``device`` adds to its machine record (summary.json's ``machine``):
    ``{"bfloat16": bfloat16_arithmetic(device)}`` for a bfloat16 run, nothing for a float32 one. Two runs'
    costs compare only when these agree: a bfloat16 run costs about twice as much on a CPU without bfloat16
    units (emulated, at float32's speed) as on one with them."""
    return {"bfloat16": bfloat16_arithmetic(device)} if precision == "bfloat16" else {}


# The products autocast runs in bfloat16 on the CPU (torch's autocast_mode.cpp, lower_precision_fp)
# that the learners' networks call; anything else runs as it would under autocast (on the dtypes it
# is given), which is why every other op sees the same dtypes in both.
_PRODUCTS = frozenset({torch.mm, torch.bmm, torch.addmm, torch.baddbmm, torch.addbmm, torch.matmul, F.linear,
                       F.conv1d, F.conv2d, F.conv3d, torch.Tensor.mm, torch.Tensor.bmm, torch.Tensor.matmul,
                       torch.Tensor.__matmul__, torch.Tensor.addmm, torch.Tensor.baddbmm})
_ROUNDED = (torch.float32, torch.bfloat16, torch.float16)


def _rounded(x):
    """A floating tensor's values rounded to bfloat16, held in float32 (others as they are)."""
    if isinstance(x, torch.Tensor) and x.dtype in _ROUNDED:
        return x.to(torch.bfloat16).to(torch.float32)
    if isinstance(x, (list, tuple)):
        return type(x)(_rounded(v) for v in x)
    return x


class Bfloat16Products(TorchFunctionMode):
    """Autocast's bfloat16 arithmetic for matrix products and convolutions, computed with float32 kernels.

    Each product in ``_PRODUCTS`` gets its floating operands rounded to bfloat16 and returns its
    float32 result rounded to bfloat16, which is what a bfloat16 kernel with float32 accumulation
    computes. In backward, autograd's casts round the incoming gradient and the operands' gradients
    to bfloat16 as well, as autocast's bfloat16 backward kernels do.
    """

    def __torch_function__(self, func, types, args=(), kwargs=None):
        kwargs = kwargs or {}
        if func not in _PRODUCTS:
            return func(*args, **kwargs)
        out = func(*_rounded(args), **{k: _rounded(v) for k, v in kwargs.items()})
        return out.to(torch.bfloat16) if isinstance(out, torch.Tensor) and out.dtype == torch.float32 else out


def forward_precision(precision: str, device: torch.device) -> contextlib.AbstractContextManager:
    """The context to run a learner's network forward passes in."""
    if precision == "float32":
        return contextlib.nullcontext()
    if precision == "bfloat16":
        if bfloat16_arithmetic(device) == "emulated":
            return Bfloat16Products()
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
