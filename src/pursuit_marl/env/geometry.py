"""Offset tables of the rule book: body cells, attack cells, view windows and masks.

Everything here is a small constant tensor built once per config; the batched
core indexes into these instead of branching on body size or direction.
"""

from __future__ import annotations

import torch

from .config import DIRECTIONS

DIRECTIONS_T = torch.tensor(((0, 0),) + DIRECTIONS, dtype=torch.int64)  # (9, 2): index = move action


def body_offsets(size: int) -> torch.Tensor:
    """(size*size, 2) offsets of a body's cells from its top-left cell."""
    return torch.tensor([(i, j) for i in range(size) for j in range(size)], dtype=torch.int64)


def attack_offsets(size: int) -> torch.Tensor:
    """(8, 2, 2): for each attack direction, the (up to) two cells it hits, from the top-left cell.

    For a 1x1 body each direction hits one neighbouring cell (stored twice). For a 2x2
    body the sides N/E/S/W cover two cells and each diagonal one corner cell (twice).
    """
    out = []
    for dr, dc in DIRECTIONS:
        rows = [-1] if dr < 0 else [size] if dr > 0 else list(range(size))
        cols = [-1] if dc < 0 else [size] if dc > 0 else list(range(size))
        cells = [(r, c) for r in rows for c in cols]
        out.append(cells + cells[:1] * (2 - len(cells)))
    return torch.tensor(out, dtype=torch.int64)


def view_mask(radius: int, size: int) -> torch.Tensor:
    """(w, w) bool visibility mask of a body of the given size, w = 2*radius + size.

    A cell is visible when the Euclidean distance from the body's centre to the
    cell's centre is at most the radius.
    """
    w = 2 * radius + size
    centre = radius + (size - 1) / 2.0
    idx = torch.arange(w, dtype=torch.float64) - centre
    dist2 = idx[:, None] ** 2 + idx[None, :] ** 2
    return dist2 <= radius * radius + 1e-9
