"""Q networks built from ensemble layers: a torso, then a head.

Every module here holds N independent members (one per agent in distributed mode,
N = 1 for a shared centralised network) and maps inputs with a leading member axis:

    view      (N, *, C, h, w)  uint8 0/1 or float
    features  (N, *, F)        float32
    global    (N, *, Cg, H, W) uint8 0/1 or float (optional; only if built with ``global_shape``)

where ``*`` is any number of batch dimensions (B, or B x T for recurrent learners).
A torso returns (N, *, torso.output_size); a head maps that to (N, *, A).

Torsos (:func:`build_torso`)
    ``"mlp"``  flattened view ++ features -> Linear+ReLU for each size in ``hidden``
               (default (256, 256)).
    ``"conv"`` MAgent's DeepQNetwork torso: view -> Conv3x3(32)+ReLU -> Conv3x3(32)+ReLU
               (valid padding) -> flatten -> Linear(conv_dense=256)+ReLU, features ->
               Linear(feature_dense=256)+ReLU, the two concatenated (512).
    With ``global_shape`` a global-state branch (flattened map -> Linear(global_dense)+ReLU)
    is concatenated to either torso's output (centralised learner with the global map).

Heads
    :class:`DuelingHead` Q = V + A - mean_a A (paper eq. 10, default) or - max_a A (eq. 8).
    :class:`QHead` plain linear Q.

Other learners reuse the split: DRQN puts a recurrent core between ``torso`` and a head
of size ``torso.output_size``; A2C puts policy and value heads on the torso.
"""

from __future__ import annotations

from typing import Sequence

import torch
from torch import nn

from .config import TORSOS
from .precision import input_dtype
from .ensemble import EnsembleConv2d, EnsembleLinear

__all__ = ["Torso", "MLPTorso", "ConvTorso", "DuelingHead", "QHead", "QNetwork", "build_torso", "TORSOS", "DUELING_AGGS"]

DUELING_AGGS = ("mean", "max")


def _flatten_batch(x: torch.Tensor, n: int, tail: int) -> tuple[torch.Tensor, tuple[int, ...]]:
    """(N, *, tail dims) -> (N, M, tail dims) and the batch shape ``*``."""
    if x.dim() < 1 + tail or x.shape[0] != n:
        raise ValueError(f"expected a leading member axis of size {n} and {tail} trailing dims, got {tuple(x.shape)}")
    batch = tuple(x.shape[1 : x.dim() - tail])
    return x.reshape(n, -1, *x.shape[x.dim() - tail :]), batch


class Torso(nn.Module):
    """Base of the torsos: local inputs (view, features), plus the optional global branch.

    Subclasses implement ``_local(view_NMChw, feat_NMF) -> (N, M, D)`` and set ``local_size``.
    ``output_size`` is the width of ``forward``'s output.
    """

    def __init__(self, n: int, view_shape: Sequence[int], feature_size: int,
                 global_shape: Sequence[int] | None, global_dense: int) -> None:
        super().__init__()
        if len(view_shape) != 3:
            raise ValueError(f"view_shape must be (C, h, w), got {tuple(view_shape)}")
        self.n = n
        self.view_shape = tuple(int(v) for v in view_shape)
        self.feature_size = int(feature_size)
        self.global_shape = None if global_shape is None else tuple(int(v) for v in global_shape)
        self.local_size = 0  # set by subclasses
        self.global_branch: EnsembleLinear | None = None
        self._global_dense = global_dense

    def _build_global(self, generator: torch.Generator | None, device: torch.device | str | None) -> None:
        # Called by subclasses after their own layers, so registration order is local, then global.
        if self.global_shape is not None:
            if len(self.global_shape) != 3:
                raise ValueError(f"global_shape must be (Cg, H, W), got {self.global_shape}")
            g = self.global_shape[0] * self.global_shape[1] * self.global_shape[2]
            self.global_branch = EnsembleLinear(self.n, g, self._global_dense, generator=generator, device=device)

    @property
    def output_size(self) -> int:
        return self.local_size + (self._global_dense if self.global_branch is not None else 0)

    def _local(self, view: torch.Tensor, feat: torch.Tensor) -> torch.Tensor:  # pragma: no cover - abstract
        raise NotImplementedError

    def forward(self, view: torch.Tensor, features: torch.Tensor, global_map: torch.Tensor | None = None,
                global_index: torch.Tensor | None = None) -> torch.Tensor:
        """(N, *, output_size) of view (N, *, C, h, w), features (N, *, F) and, with a global branch,
        global_map (N, *, Cg, H, W); or, with ``global_index`` (N, *) given, global_map (N, U, Cg, H, W)
        holds U states and each row takes the one its index names (rows of one world share one state:
        the branch then runs once per state, not once per row)."""
        view3, batch = _flatten_batch(view, self.n, 3)
        feat3, fbatch = _flatten_batch(features, self.n, 1)
        if tuple(view3.shape[2:]) != self.view_shape or feat3.shape[-1] != self.feature_size or fbatch != batch:
            raise ValueError(
                f"expected view (N, *, {self.view_shape}) and features (N, *, {self.feature_size}) with the same *, "
                f"got {tuple(view.shape)} and {tuple(features.shape)}"
            )
        dtype = input_dtype(view.device, self._param_dtype())
        h = self._local(view3.to(dtype), feat3.to(dtype))
        if self.global_branch is not None:
            if global_map is None:
                raise ValueError("this torso was built with a global-state branch: pass global_map")
            g3, gbatch = _flatten_batch(global_map, self.n, 3)
            if tuple(g3.shape[2:]) != self.global_shape or (global_index is None and gbatch != batch):
                raise ValueError(f"expected global_map (N, *, {self.global_shape}), got {tuple(global_map.shape)}")
            hg = torch.relu_(self.global_branch(g3.to(dtype).reshape(self.n, g3.shape[1], -1)))
            if global_index is not None:
                index = global_index.reshape(self.n, -1)
                if index.shape[1] != h.shape[1]:
                    raise ValueError(f"global_index must be (N, *) of the view's *, got {tuple(global_index.shape)}")
                # whole rows by index_select (several times faster on CPU than gather)
                units = hg.shape[1]
                rows = (index + units * torch.arange(self.n, device=index.device).unsqueeze(1)).reshape(-1)
                hg = hg.reshape(-1, hg.shape[-1]).index_select(0, rows).reshape(self.n, -1, hg.shape[-1])
            h = torch.cat([h, hg], dim=-1)
        elif global_map is not None:
            raise ValueError("this torso has no global-state branch (build it with global_shape) but global_map was given")
        return h.reshape(self.n, *batch, h.shape[-1])

    def _param_dtype(self) -> torch.dtype:
        return next(self.parameters()).dtype


class MLPTorso(Torso):
    """Flattened view ++ features -> [Linear + ReLU] per entry of ``hidden``.

    Args:
        n: members. view_shape: (C, h, w). feature_size: F.
        hidden: layer widths, each >= 1 (default (256, 256)); empty means the torso is the
            concatenated input itself.
        global_shape, global_dense: optional global-state branch (see module doc).
        generator, device: initialisation RNG and device.
    """

    def __init__(self, n: int, view_shape: Sequence[int], feature_size: int, hidden: Sequence[int] = (256, 256),
                 global_shape: Sequence[int] | None = None, global_dense: int = 256,
                 generator: torch.Generator | None = None, device: torch.device | str | None = None) -> None:
        super().__init__(n, view_shape, feature_size, global_shape, global_dense)
        c, h, w = self.view_shape
        width = c * h * w + self.feature_size
        layers = []
        for size in hidden:
            layers.append(EnsembleLinear(n, width, int(size), generator=generator, device=device))
            width = int(size)
        self.layers = nn.ModuleList(layers)
        self.local_size = width
        self._build_global(generator, device)

    def _local(self, view: torch.Tensor, feat: torch.Tensor) -> torch.Tensor:
        x = torch.cat([view.reshape(self.n, view.shape[1], -1), feat], dim=-1)
        for layer in self.layers:
            x = torch.relu_(layer(x))
        return x


class ConvTorso(Torso):
    """MAgent's torso: two 3x3 convolutions on the view, dense layers on view and features.

    Args:
        n, view_shape, feature_size: as :class:`MLPTorso`.
        channels: filters of each 3x3 valid convolution (default (32, 32)); the view must
            stay at least 1x1 after them.
        conv_dense: width of the dense layer on the flattened convolution output (256).
        feature_dense: width of the dense layer on the features (256).
        global_shape, global_dense, generator, device: as :class:`MLPTorso`.

    Output: [relu(dense(conv(view))), relu(dense(features))], width conv_dense + feature_dense.
    """

    def __init__(self, n: int, view_shape: Sequence[int], feature_size: int, channels: Sequence[int] = (32, 32),
                 conv_dense: int = 256, feature_dense: int = 256,
                 global_shape: Sequence[int] | None = None, global_dense: int = 256,
                 generator: torch.Generator | None = None, device: torch.device | str | None = None) -> None:
        super().__init__(n, view_shape, feature_size, global_shape, global_dense)
        c, h, w = self.view_shape
        convs = []
        for out in channels:
            conv = EnsembleConv2d(n, c, int(out), 3, generator=generator, device=device)
            h, w = conv.output_hw(h, w)
            if h < 1 or w < 1:
                raise ValueError(f"view {self.view_shape} is too small for {len(channels)} 3x3 convolutions")
            convs.append(conv)
            c = int(out)
        self.convs = nn.ModuleList(convs)
        self.view_dense = EnsembleLinear(n, c * h * w, conv_dense, generator=generator, device=device)
        self.feature_dense = EnsembleLinear(n, self.feature_size, feature_dense, generator=generator, device=device)
        self.local_size = conv_dense + feature_dense
        self._build_global(generator, device)

    def _local(self, view: torch.Tensor, feat: torch.Tensor) -> torch.Tensor:
        m = view.shape[1]
        x = view.transpose(0, 1).contiguous()  # (M, N, C, h, w): the grouped convolution's layout
        for conv in self.convs:
            x = torch.relu_(conv.forward_batch_major(x))
        x = x.reshape(m, self.n, -1).transpose(0, 1)  # (N, M, D)
        hv = torch.relu_(self.view_dense(x))
        hf = torch.relu_(self.feature_dense(feat))
        return torch.cat([hv, hf], dim=-1)


def build_torso(kind: str, n: int, view_shape: Sequence[int], feature_size: int, *,
                hidden: Sequence[int] = (256, 256), conv_channels: Sequence[int] = (32, 32),
                conv_dense: int = 256, feature_dense: int = 256,
                global_shape: Sequence[int] | None = None, global_dense: int = 256,
                generator: torch.Generator | None = None, device: torch.device | str | None = None) -> Torso:
    """A torso by name: ``"mlp"`` (uses ``hidden``) or ``"conv"`` (uses ``conv_*``, ``feature_dense``)."""
    if kind == "mlp":
        return MLPTorso(n, view_shape, feature_size, hidden, global_shape, global_dense, generator, device)
    if kind == "conv":
        return ConvTorso(n, view_shape, feature_size, conv_channels, conv_dense, feature_dense,
                         global_shape, global_dense, generator, device)
    raise ValueError(f"torso={kind!r} is invalid: allowed is one of {TORSOS}")


class DuelingHead(nn.Module):
    """Q(s, a) = V(s) + A(s, a) - agg_a' A(s, a'), agg = mean (paper eq. 10) or max (eq. 8).

    Layers: ``value`` Linear(in, 1), then ``advantage`` Linear(in, A), per member.
    """

    def __init__(self, n: int, in_features: int, num_actions: int, agg: str = "mean",
                 generator: torch.Generator | None = None, device: torch.device | str | None = None) -> None:
        super().__init__()
        if agg not in DUELING_AGGS:
            raise ValueError(f"dueling_agg={agg!r} is invalid: allowed is one of {DUELING_AGGS}")
        self.agg = agg
        self.value = EnsembleLinear(n, in_features, 1, generator=generator, device=device)
        self.advantage = EnsembleLinear(n, in_features, num_actions, generator=generator, device=device)

    def forward(self, h: torch.Tensor) -> torch.Tensor:
        # One batched matmul for V and A together (the two layers stay separate parameters):
        # it saves a k=1 matmul and a gradient sum in backward, ~10% of a default update.
        n, d = self.value.n, self.value.in_features
        weight = torch.cat([self.value.weight, self.advantage.weight], dim=-1)
        bias = torch.cat([self.value.bias, self.advantage.bias], dim=-1)
        out = torch.baddbmm(bias.unsqueeze(1), h.reshape(n, -1, d), weight).reshape(*h.shape[:-1], weight.shape[-1])
        v, a = out[..., :1], out[..., 1:]
        base = a.mean(dim=-1, keepdim=True) if self.agg == "mean" else a.amax(dim=-1, keepdim=True)
        return v + a - base


class QHead(nn.Module):
    """Plain Q head: ``q`` Linear(in, A) per member."""

    def __init__(self, n: int, in_features: int, num_actions: int,
                 generator: torch.Generator | None = None, device: torch.device | str | None = None) -> None:
        super().__init__()
        self.q = EnsembleLinear(n, in_features, num_actions, generator=generator, device=device)

    def forward(self, h: torch.Tensor) -> torch.Tensor:
        return self.q(h)


class QNetwork(nn.Module):
    """N independent Q networks: ``torso`` then ``head``.

    Args:
        n: members (agents in distributed mode; 1 for a shared network), >= 1.
        view_shape: (C, h, w) of one agent's view. feature_size: F. num_actions: A.
        torso: ``"mlp"`` or ``"conv"``; hidden / conv_channels / conv_dense / feature_dense:
            see :func:`build_torso`.
        dueling: duelling head (True) or plain Q head (False); dueling_agg ``"mean"``/``"max"``.
        global_shape: (Cg, H, W) to add the global-state branch (None: none); global_dense its width.
        generator: initialisation RNG (seed it for reproducible networks). device: where to build.

    ``forward(view, features, global_map=None)`` -> q (N, *, A); ``torso_size`` is the
    torso's output width.
    """

    def __init__(self, n: int, view_shape: Sequence[int], feature_size: int, num_actions: int, *,
                 torso: str = "mlp", hidden: Sequence[int] = (256, 256), conv_channels: Sequence[int] = (32, 32),
                 conv_dense: int = 256, feature_dense: int = 256, dueling: bool = True, dueling_agg: str = "mean",
                 global_shape: Sequence[int] | None = None, global_dense: int = 256,
                 generator: torch.Generator | None = None, device: torch.device | str | None = None) -> None:
        super().__init__()
        self.n, self.num_actions = n, num_actions
        self.torso = build_torso(torso, n, view_shape, feature_size, hidden=hidden, conv_channels=conv_channels,
                                 conv_dense=conv_dense, feature_dense=feature_dense, global_shape=global_shape,
                                 global_dense=global_dense, generator=generator, device=device)
        self.torso_size = self.torso.output_size
        if dueling:
            self.head: nn.Module = DuelingHead(n, self.torso_size, num_actions, dueling_agg, generator, device)
        else:
            self.head = QHead(n, self.torso_size, num_actions, generator, device)

    def forward(self, view: torch.Tensor, features: torch.Tensor, global_map: torch.Tensor | None = None) -> torch.Tensor:
        return self.head(self.torso(view, features, global_map))
