"""Ensemble layers: N independent networks evaluated as one batched computation.

Every parameter carries a leading agent axis N, and member ``i`` of a layer is an
ordinary layer in its own right: it sees only slice ``i`` of the input and owns only
slice ``i`` of every parameter. Because the members never mix, a sum of per-member
losses gives each member exactly the gradient it would get alone, and any
element-wise optimizer (Adam, SGD) over the stacked parameters is N separate
optimizers (``tests/test_ensemble_independence.py`` checks both against N ordinary
``torch.nn`` networks).

Shapes: ``x_NBI`` is (N agents, B rows, I inputs); images are (N, B, C, H, W).

Layers
    :class:`EnsembleLinear` (N, in, out) weights, applied with ``torch.baddbmm``.
    :class:`EnsembleConv2d` (N, out, in, k, k) weights, applied as one grouped
    convolution (``groups=N``); see the class for why not unfold + bmm.

Both initialise each member exactly as ``torch.nn.Linear`` / ``torch.nn.Conv2d``
do (Kaiming-uniform weights with a = sqrt(5), uniform(+-1/sqrt(fan_in)) bias),
member after member, from the generator given; with a generator seeded s, member 0
equals the torch layer built right after ``torch.manual_seed(s)``.

Weight copies to and from ordinary modules: :func:`copy_member_to_torch`,
:func:`copy_member_from_torch`, :func:`member_to_torch`, and for whole networks
:func:`copy_network_member_to_torch` / :func:`copy_network_member_from_torch`, which
pair the ensemble layers of a network with the ``nn.Linear`` / ``nn.Conv2d`` layers of
an ordinary network in registration order.
"""

from __future__ import annotations

import math
from typing import Iterator

import torch
import torch.nn.functional as F
from torch import nn

from ..checks import is_int

__all__ = [
    "EnsembleLinear",
    "EnsembleConv2d",
    "EnsembleLayer",
    "ensemble_layers",
    "copy_member_to_torch",
    "copy_member_from_torch",
    "member_to_torch",
    "copy_network_member_to_torch",
    "copy_network_member_from_torch",
    "per_member_grad_norm",
    "clip_grad_norm_per_member_",
]


def _check_positive(name: str, value: int) -> None:
    if not is_int(value) or value < 1:
        raise ValueError(f"{name}={value!r} is invalid: it must be an integer >= 1")


class EnsembleLinear(nn.Module):
    """N independent affine maps ``y_i = x_i @ W_i + b_i``.

    Args:
        n: number of members (agents), >= 1.
        in_features, out_features: sizes of each member's input and output, >= 1.
        bias: whether each member has a bias.
        generator: random source for the initialisation (None: torch's global RNG).

    Parameters: ``weight`` (N, in, out) (note: transposed with respect to
    ``nn.Linear.weight``, so that ``baddbmm`` needs no transpose), ``bias`` (N, out).

    Input (N, ..., in) with any number of middle dimensions; output (N, ..., out).
    """

    def __init__(
        self,
        n: int,
        in_features: int,
        out_features: int,
        bias: bool = True,
        generator: torch.Generator | None = None,
        device: torch.device | str | None = None,
        dtype: torch.dtype | None = None,
    ) -> None:
        super().__init__()
        for name, v in (("n", n), ("in_features", in_features), ("out_features", out_features)):
            _check_positive(name, v)
        self.n, self.in_features, self.out_features = n, in_features, out_features
        kw = {"device": device, "dtype": dtype}
        self.weight = nn.Parameter(torch.empty(n, in_features, out_features, **kw))
        self.bias = nn.Parameter(torch.empty(n, out_features, **kw)) if bias else None
        self.reset_parameters(generator)

    @torch.no_grad()
    def reset_parameters(self, generator: torch.Generator | None = None) -> None:
        """Member by member, exactly ``nn.Linear.reset_parameters`` (weight, then bias)."""
        bound = 1.0 / math.sqrt(self.in_features)
        for i in range(self.n):
            # Drawn into nn.Linear's contiguous (out, in) layout, so values land where torch puts them.
            w = torch.empty(self.out_features, self.in_features, device=self.weight.device, dtype=self.weight.dtype)
            nn.init.kaiming_uniform_(w, a=math.sqrt(5), generator=generator)
            self.weight[i].copy_(w.T)
            if self.bias is not None:
                nn.init.uniform_(self.bias[i], -bound, bound, generator=generator)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        n, i = self.n, self.in_features
        if x.dim() < 3 or x.shape[0] != n or x.shape[-1] != i:
            raise ValueError(f"EnsembleLinear expects input (N={n}, ..., {i}), got {tuple(x.shape)}")
        x3 = x.reshape(n, -1, i)
        if self.out_features == 1:
            # One output column (a value head): a product and a row sum. A one-column batched matrix
            # product takes a kernel whose rounding depends on how many members are batched, and a
            # run of a run group must compute exactly what it computes alone.
            y = (x3 * self.weight.transpose(1, 2)).sum(dim=-1, keepdim=True)
            if self.bias is not None:
                y = y + self.bias.unsqueeze(1)
        elif self.bias is None:
            y = torch.bmm(x3, self.weight)
        else:
            y = torch.baddbmm(self.bias.unsqueeze(1), x3, self.weight)
        if x.dim() == 3:
            # Not even a no-op reshape: callers apply ReLU in place, and an in-place op on a
            # view costs autograd a CopySlices (a clone of the gradient) per layer in backward,
            # about a fifth of a default DQN update.
            return y
        return y.reshape(*x.shape[:-1], self.out_features)

    def extra_repr(self) -> str:
        return f"n={self.n}, in_features={self.in_features}, out_features={self.out_features}, bias={self.bias is not None}"


class EnsembleConv2d(nn.Module):
    """N independent 2-d convolutions (square kernel, same stride/padding for all).

    Args:
        n: number of members, >= 1.
        in_channels, out_channels: per member, >= 1.
        kernel_size, stride, padding: as ``nn.Conv2d`` (ints).
        bias, generator, device, dtype: as :class:`EnsembleLinear`.

    Parameters: ``weight`` (N, out, in, k, k) (each member in ``nn.Conv2d``'s layout),
    ``bias`` (N, out).

    ``forward`` takes (N, B, C, H, W) and returns (N, B, O, H', W').
    ``forward_batch_major`` takes and returns the (B, N, C, H, W) layout, which is the
    grouped convolution's native layout: a stack of convolutions should convert once
    at each end (:class:`~pursuit_marl.learners.networks.ConvTorso` does).

    Implementation: one ``F.conv2d`` with ``groups=N`` over (B, N*C, H, W). On the
    2-core CPU (torch 2.13) it was measured against ``F.unfold`` + ``bmm`` and against
    a channels-last im2col of 9 shifted slices + ``bmm``, for MAgent's torso (7x7x4
    views, two 3x3x32 layers, N=8, B=512, forward + backward): with 2 threads, best of
    25, grouped ~48 ms, shifted slices ~97 ms, unfold ~270 ms; with 1 thread grouped
    ~96 ms, unfold ~320 ms (unfold's col2im backward and the permutes dominate).
    ``impl="unfold"`` keeps the alternative for other devices.
    """

    def __init__(
        self,
        n: int,
        in_channels: int,
        out_channels: int,
        kernel_size: int,
        stride: int = 1,
        padding: int = 0,
        bias: bool = True,
        generator: torch.Generator | None = None,
        device: torch.device | str | None = None,
        dtype: torch.dtype | None = None,
        impl: str = "grouped",
    ) -> None:
        super().__init__()
        for name, v in (("n", n), ("in_channels", in_channels), ("out_channels", out_channels), ("kernel_size", kernel_size), ("stride", stride)):
            _check_positive(name, v)
        if not isinstance(padding, int) or padding < 0:
            raise ValueError(f"padding={padding!r} is invalid: it must be an integer >= 0")
        if impl not in ("grouped", "unfold"):
            raise ValueError(f"impl={impl!r} is invalid: allowed is 'grouped' or 'unfold'")
        self.n, self.in_channels, self.out_channels = n, in_channels, out_channels
        self.kernel_size, self.stride, self.padding, self.impl = kernel_size, stride, padding, impl
        kw = {"device": device, "dtype": dtype}
        self.weight = nn.Parameter(torch.empty(n, out_channels, in_channels, kernel_size, kernel_size, **kw))
        self.bias = nn.Parameter(torch.empty(n, out_channels, **kw)) if bias else None
        self.reset_parameters(generator)

    @torch.no_grad()
    def reset_parameters(self, generator: torch.Generator | None = None) -> None:
        """Member by member, exactly ``nn.Conv2d.reset_parameters`` (weight, then bias)."""
        fan_in = self.in_channels * self.kernel_size * self.kernel_size
        bound = 1.0 / math.sqrt(fan_in)
        for i in range(self.n):
            nn.init.kaiming_uniform_(self.weight[i], a=math.sqrt(5), generator=generator)
            if self.bias is not None:
                nn.init.uniform_(self.bias[i], -bound, bound, generator=generator)

    def output_hw(self, h: int, w: int) -> tuple[int, int]:
        """Spatial output size for an h x w input."""
        k, s, p = self.kernel_size, self.stride, self.padding
        return (h + 2 * p - k) // s + 1, (w + 2 * p - k) // s + 1

    def forward_batch_major(self, x_BNCHW: torch.Tensor) -> torch.Tensor:
        """(B, N, C, H, W) -> (B, N, O, H', W') with one grouped convolution."""
        b, n, c, h, w = x_BNCHW.shape
        if n != self.n or c != self.in_channels:
            raise ValueError(
                f"EnsembleConv2d expects (B, N={self.n}, C={self.in_channels}, H, W), got {tuple(x_BNCHW.shape)}"
            )
        weight = self.weight.reshape(n * self.out_channels, c, self.kernel_size, self.kernel_size)
        bias = None if self.bias is None else self.bias.reshape(-1)
        y = F.conv2d(x_BNCHW.reshape(b, n * c, h, w), weight, bias, self.stride, self.padding, groups=n)
        return y.reshape(b, n, self.out_channels, *y.shape[-2:])

    def _forward_unfold(self, x_NBCHW: torch.Tensor) -> torch.Tensor:
        n, b, c, h, w = x_NBCHW.shape
        k = self.kernel_size
        ho, wo = self.output_hw(h, w)
        cols = F.unfold(x_NBCHW.reshape(n * b, c, h, w), k, padding=self.padding, stride=self.stride)
        cols = cols.reshape(n, b, c * k * k, ho * wo).permute(0, 1, 3, 2).reshape(n, b * ho * wo, c * k * k)
        wt = self.weight.reshape(n, self.out_channels, c * k * k).transpose(1, 2)
        y = torch.bmm(cols, wt) if self.bias is None else torch.baddbmm(self.bias.unsqueeze(1), cols, wt)
        return y.reshape(n, b, ho, wo, self.out_channels).permute(0, 1, 4, 2, 3)

    def forward(self, x_NBCHW: torch.Tensor) -> torch.Tensor:
        if x_NBCHW.dim() != 5 or x_NBCHW.shape[0] != self.n:
            raise ValueError(f"EnsembleConv2d expects (N={self.n}, B, C, H, W), got {tuple(x_NBCHW.shape)}")
        if self.impl == "unfold":
            return self._forward_unfold(x_NBCHW)
        return self.forward_batch_major(x_NBCHW.transpose(0, 1)).transpose(0, 1)

    def extra_repr(self) -> str:
        return (
            f"n={self.n}, {self.in_channels}, {self.out_channels}, kernel_size={self.kernel_size}, "
            f"stride={self.stride}, padding={self.padding}, bias={self.bias is not None}, impl={self.impl!r}"
        )


EnsembleLayer = (EnsembleLinear, EnsembleConv2d)


# ---------------------------------------------------------------------- copies to/from torch.nn
def _torch_counterpart(layer: nn.Module) -> type:
    if isinstance(layer, EnsembleLinear):
        return nn.Linear
    if isinstance(layer, EnsembleConv2d):
        return nn.Conv2d
    raise TypeError(f"not an ensemble layer: {type(layer).__name__}")


def _member_weight(layer: nn.Module, i: int) -> torch.Tensor:
    """Member i's weight in the torch layer's layout (a view)."""
    return layer.weight[i].T if isinstance(layer, EnsembleLinear) else layer.weight[i]


def _check_pair(layer: nn.Module, i: int, module: nn.Module) -> None:
    kind = _torch_counterpart(layer)
    if not isinstance(module, kind):
        raise TypeError(f"{type(layer).__name__} pairs with nn.{kind.__name__}, got {type(module).__name__}")
    if not 0 <= i < layer.n:
        raise IndexError(f"member {i} out of range 0..{layer.n - 1}")
    if tuple(module.weight.shape) != tuple(_member_weight(layer, i).shape):
        raise ValueError(
            f"shape mismatch: member weight {tuple(_member_weight(layer, i).shape)} vs module weight {tuple(module.weight.shape)}"
        )
    if (layer.bias is None) != (module.bias is None):
        raise ValueError("one of the pair has a bias and the other does not")
    if isinstance(layer, EnsembleConv2d):
        same = (module.stride == (layer.stride,) * 2 and module.padding == (layer.padding,) * 2
                and module.groups == 1 and module.dilation == (1, 1))
        if not same:
            raise ValueError("nn.Conv2d must have the same stride and padding, groups=1 and dilation=1")


@torch.no_grad()
def copy_member_to_torch(layer: nn.Module, i: int, module: nn.Module) -> None:
    """Copy member ``i`` of an ensemble layer into an ``nn.Linear`` / ``nn.Conv2d`` (in place)."""
    _check_pair(layer, i, module)
    module.weight.copy_(_member_weight(layer, i))
    if layer.bias is not None:
        module.bias.copy_(layer.bias[i])


@torch.no_grad()
def copy_member_from_torch(layer: nn.Module, i: int, module: nn.Module) -> None:
    """Overwrite member ``i`` of an ensemble layer with an ``nn.Linear`` / ``nn.Conv2d``'s weights."""
    _check_pair(layer, i, module)
    _member_weight(layer, i).copy_(module.weight)
    if layer.bias is not None:
        layer.bias[i].copy_(module.bias)


def member_to_torch(layer: nn.Module, i: int) -> nn.Module:
    """A new ``nn.Linear`` / ``nn.Conv2d`` equal to member ``i`` of an ensemble layer."""
    w = layer.weight
    kw = {"bias": layer.bias is not None, "device": w.device, "dtype": w.dtype}
    if isinstance(layer, EnsembleLinear):
        module: nn.Module = nn.Linear(layer.in_features, layer.out_features, **kw)
    elif isinstance(layer, EnsembleConv2d):
        module = nn.Conv2d(layer.in_channels, layer.out_channels, layer.kernel_size, layer.stride, layer.padding, **kw)
    else:
        raise TypeError(f"not an ensemble layer: {type(layer).__name__}")
    copy_member_to_torch(layer, i, module)
    return module


def ensemble_layers(module: nn.Module) -> list[nn.Module]:
    """The ensemble layers of a network, in registration order (``module.modules()``)."""
    return [m for m in module.modules() if isinstance(m, EnsembleLayer)]


def _torch_layers(module: nn.Module) -> list[nn.Module]:
    return [m for m in module.modules() if isinstance(m, (nn.Linear, nn.Conv2d))]


def _pairs(ens: nn.Module, torch_net: nn.Module) -> Iterator[tuple[nn.Module, nn.Module]]:
    a, b = ensemble_layers(ens), _torch_layers(torch_net)
    if len(a) != len(b):
        raise ValueError(f"the ensemble network has {len(a)} layers, the torch network {len(b)} Linear/Conv2d layers")
    return zip(a, b)


def copy_network_member_to_torch(ens: nn.Module, i: int, torch_net: nn.Module) -> None:
    """Copy member ``i`` of every ensemble layer of ``ens`` into the matching layer of ``torch_net``.

    Layers are paired in registration order; types and shapes are checked.
    """
    for layer, module in _pairs(ens, torch_net):
        copy_member_to_torch(layer, i, module)


def copy_network_member_from_torch(ens: nn.Module, i: int, torch_net: nn.Module) -> None:
    """Overwrite member ``i`` of every ensemble layer of ``ens`` from ``torch_net`` (paired as above)."""
    for layer, module in _pairs(ens, torch_net):
        copy_member_from_torch(layer, i, module)


# ---------------------------------------------------------------------- per-member gradient clipping
def per_member_grad_norm(params: list[torch.Tensor], n: int) -> torch.Tensor:
    """(N,) L2 norm of each member's gradient over all ``params`` (each with leading axis N).

    A parameter whose leading axis is a multiple k * N counts as N consecutive blocks of k: "member"
    i is then a group, e.g. a run's agents' networks and its one mixer together.
    """
    sq = None
    for p in params:
        if p.grad is None:
            continue
        if p.shape[0] % n:
            raise ValueError(f"parameter of shape {tuple(p.shape)} has no leading member axis of size {n}")
        s = torch.linalg.vector_norm(p.grad.reshape(n, -1), dim=1).square()
        sq = s if sq is None else sq + s
    if sq is None:
        return torch.zeros(n)
    return sq.sqrt()


@torch.no_grad()
def clip_grad_norm_per_member_(params: list[torch.Tensor], n: int, max_norm: float) -> torch.Tensor:
    """Clip each member's gradient to ``max_norm`` separately, in place.

    Member i is scaled exactly as ``torch.nn.utils.clip_grad_norm_(member_i_params,
    max_norm)`` scales a separate network: by ``min(1, max_norm / (norm_i + 1e-6))``.
    Returns the (N,) norms before clipping.
    """
    norms = per_member_grad_norm(params, n)
    coef = torch.clamp(max_norm / (norms + 1e-6), max=1.0)
    for p in params:
        if p.grad is not None:
            per_row = coef if p.shape[0] == n else coef.repeat_interleave(p.shape[0] // n)
            p.grad.mul_(per_row.reshape(p.shape[0], *([1] * (p.dim() - 1))))
    return norms
