"""The few array operations the world needs, for NumPy and for torch.

The world's rules are written once (rules.py, kernels.py, draws.py) against an
:class:`Arrays` object: a small namespace of the operations whose spelling
differs between NumPy and torch. Everything else (arithmetic, comparisons,
indexing, ``sum``/``any`` over an axis, ``reshape``) is written with operators
and methods that mean the same in both.

Why two array libraries: one world stepped on the CPU is a few hundred tiny
array operations per step, and a NumPy call costs a fraction of a torch call
(about 0.3 us against 1-2 us here), so small batches on the CPU run on NumPy
arrays; many worlds, and every GPU, run on torch tensors. Both give the same
bits: integer arithmetic is exact, the float32 operations are the same
correctly rounded elementwise operations in the same order, and the only
float sums are of small integers. The golden and parity tests run both.
"""

from __future__ import annotations

import numpy as np
import torch


class Arrays:
    """Array operations of one library on one device (see the module docstring)."""

    name: str
    int64: object
    float32: object
    float64: object
    bool_: object
    uint8: object


class NumpyArrays(Arrays):
    """NumPy arrays on the host."""

    name = "numpy"
    int64, float32, float64, bool_, uint8 = np.int64, np.float32, np.float64, np.bool_, np.uint8
    index = np.int64  # indices into large gathers (NumPy converts any other type first)
    device = torch.device("cpu")
    where = staticmethod(np.where)
    floor = staticmethod(np.floor)
    clip = staticmethod(np.clip)

    def asarray(self, x, dtype=None):
        if isinstance(x, torch.Tensor):
            x = x.detach().cpu().numpy()
        return np.asarray(x, dtype=dtype)

    def zeros(self, shape, dtype):
        return np.zeros(shape, dtype=dtype)

    def full(self, shape, value, dtype):
        out = np.empty(shape, dtype=dtype)  # np.full is a Python function: 3x the cost of these two C calls
        out.fill(value)
        return out

    def arange(self, n):
        return np.arange(n, dtype=np.int64)

    def any_host(self, x) -> bool:
        """Host bool: some element of x is true (count_nonzero skips the Python wrapper of .any())."""
        return np.count_nonzero(x) > 0

    # bound to NumPy's own functions where the signatures agree: one Python call less each
    cat = staticmethod(np.concatenate)  # (parts, axis)
    stack = staticmethod(np.stack)  # (parts, axis)
    copy = staticmethod(np.ndarray.copy)

    def astype(self, x, dtype):
        return x.astype(dtype, copy=False)

    def broadcast_to(self, x, shape):
        return np.broadcast_to(x, shape)

    def amax(self, x, axis):
        return x.max(axis)

    def cumsum(self, x, axis):
        return np.cumsum(x, axis)

    def take_along(self, x, idx, axis):
        return np.take_along_axis(x, idx, axis)

    def argsort_desc(self, x, axis):
        return np.flip(np.argsort(x, axis=axis, kind="stable"), axis)

    def argsort(self, x, axis):
        return np.argsort(x, axis=axis)

    def top_indices(self, x, k):
        """Indices of the k largest entries along axis 1, largest first."""
        part = np.argpartition(-x, k - 1, axis=1)[:, :k]
        order = np.argsort(-np.take_along_axis(x, part, 1), axis=1, kind="stable")
        return np.take_along_axis(part, order, 1)

    def take(self, table, idx):
        """table.flat[idx], in idx's shape."""
        return (table if table.ndim == 1 else table.reshape(-1))[idx]

    def rows(self, table, idx):
        """table[idx] for a 2-D table: rows, in idx's shape + (columns,); -1 is the last row."""
        return table[idx]

    def inverse_permutation(self, order):
        """For permutations ``order`` along the last axis: out[..., order[..., i]] = i."""
        out = np.empty_like(order)
        np.put_along_axis(out, order, np.arange(order.shape[-1]), -1)
        return out

    def set_at(self, flat, idx, value) -> None:
        flat[idx.reshape(-1)] = value

    torch = staticmethod(torch.from_numpy)  # a tensor sharing the array's memory

    def out_of_range(self, actions, counts) -> bool:
        """Host bool: some action is < 0 or >= its count (negative ints are huge as unsigned)."""
        return np.count_nonzero(actions.view(np.uint64) >= counts.view(np.uint64)) > 0  # quicker than .any()


class TorchArrays(Arrays):
    """torch tensors on one device."""

    name = "torch"
    int64, float32, float64, bool_, uint8 = torch.int64, torch.float32, torch.float64, torch.bool, torch.uint8
    index = torch.int32  # indices into large gathers: half the memory traffic of int64
    where = staticmethod(torch.where)
    floor = staticmethod(torch.floor)

    def __init__(self, device: torch.device):
        self.device = device

    def asarray(self, x, dtype=None):
        if isinstance(x, np.ndarray):
            x = torch.from_numpy(np.ascontiguousarray(x))
        return torch.as_tensor(x, dtype=dtype, device=self.device)

    def zeros(self, shape, dtype):
        return torch.zeros(shape, dtype=dtype, device=self.device)

    def full(self, shape, value, dtype):
        return torch.full(shape, value, dtype=dtype, device=self.device)

    def arange(self, n):
        return torch.arange(n, dtype=torch.int64, device=self.device)

    def any_host(self, x) -> bool:
        """Host bool (a read of the device): some element of x is true."""
        return bool(x.any())

    def cat(self, parts, axis):
        return torch.cat(parts, axis)

    def stack(self, parts, axis):
        return torch.stack(parts, axis)

    def astype(self, x, dtype):
        return x.to(dtype)

    def copy(self, x):
        return x.clone()

    def broadcast_to(self, x, shape):
        return x.expand(shape)

    def amax(self, x, axis):
        return x.amax(axis)

    def cumsum(self, x, axis):
        return x.cumsum(axis)

    def take_along(self, x, idx, axis):
        return x.gather(axis, idx)

    def argsort_desc(self, x, axis):
        return x.argsort(axis, descending=True)

    def argsort(self, x, axis):
        return x.argsort(axis)

    def top_indices(self, x, k):
        return x.topk(k, dim=1).indices

    def clip(self, x, lo, hi):
        return torch.clamp(x, lo, hi)

    def take(self, table, idx):
        if idx.numel() <= 4096:  # torch.take is quicker for few indices, index_select for many
            return torch.take(table, idx.long())  # take needs int64 indices
        return table.reshape(-1).index_select(0, idx.reshape(-1)).view(idx.shape)

    def rows(self, table, idx):
        if idx.numel() <= 4096:
            return table[idx]
        # index_select takes no negative index: -1 (the last row, as table[idx] reads it) wraps round
        return table.index_select(0, idx.reshape(-1) % table.shape[0]).view(*idx.shape, table.shape[1])

    def inverse_permutation(self, order):
        out = torch.empty_like(order)
        return out.scatter_(-1, order, torch.arange(order.shape[-1], device=order.device).expand_as(order))

    def set_at(self, flat, idx, value) -> None:
        flat.index_fill_(0, idx.reshape(-1), value)

    def max_at(self, flat, idx, values) -> None:
        flat.scatter_reduce_(0, idx.reshape(-1), values.reshape(-1), "amax")

    def torch(self, x) -> torch.Tensor:
        return x

    def out_of_range(self, actions, counts) -> bool:
        """Host bool (a read of the device): some action is < 0 or >= its count."""
        return not torch.equal(torch.div(actions, counts, rounding_mode="floor"), torch.zeros_like(actions))


def host_array(x) -> np.ndarray:
    """x as a NumPy array on the host (a CPU tensor's without a copy)."""
    if isinstance(x, torch.Tensor):
        return x.numpy() if x.is_cpu else x.cpu().numpy()
    return np.asarray(x)


def arrays_for(name: str, device: torch.device) -> Arrays:
    """The :class:`Arrays` named ``name`` ("numpy" or "torch") on ``device``."""
    if name == "numpy":
        return NumpyArrays()
    return TorchArrays(device)
