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


class PaddedGrid:
    """The flat index of a cell in the grid padded by ``pad`` cells on every side.

    Every body is kept as the flat index of its top-left cell in this padded grid
    (``(row + pad) * width + col + pad``): a move is one addition, an attack or view
    cell is an offset, and, with ``pad`` at least the largest view radius + 1,
    every claim, attack cell and view window of a body in the grid stays inside
    the padded grid, so no index needs clamping.
    """

    def __init__(self, height: int, width: int, pad: int):
        self.height, self.width_inner, self.pad = height, width, pad
        self.width = width + 2 * pad  # row length of the padded grid
        self.size = (height + 2 * pad) * self.width  # cells of the padded grid
        self.first = pad * self.width + pad  # flat index of cell (0, 0)

    def offset(self, dr: int, dc: int) -> int:
        """Flat offset of a relative move (dr, dc)."""
        return dr * self.width + dc

    def rows_cols(self) -> torch.Tensor:
        """(size, 2) int64: (row, col) of every flat index (negative or >= H, W in the padding)."""
        f = torch.arange(self.size, dtype=torch.int64)
        return torch.stack([f // self.width - self.pad, f % self.width - self.pad], -1)

    def inside(self) -> torch.Tensor:
        """(size,) bool: the flat index is a cell of the grid (not padding)."""
        rc = self.rows_cols()
        return (rc[:, 0] >= 0) & (rc[:, 0] < self.height) & (rc[:, 1] >= 0) & (rc[:, 1] < self.width_inner)

    def of_cells(self) -> torch.Tensor:
        """(H*W,) int64: flat index of each cell r*W + c of the unpadded grid."""
        u = torch.arange(self.height * self.width_inner, dtype=torch.int64)
        return (u // self.width_inner + self.pad) * self.width + u % self.width_inner + self.pad


def striking_anchors(size: int) -> list[tuple[int, int]]:
    """The top-left cells, as offsets from a 1x1 prey, of the bodies of side ``size`` that can strike it: those
    with the prey on their ring of attack cells (8 for 1x1 bodies, 12 for 2x2)."""
    ring = sorted({(r, c) for cells in attack_offsets(size).tolist() for r, c in cells})
    return [(-r, -c) for r, c in ring]


def capture_capacity_table(size: int) -> torch.Tensor:
    """(2**A,) int64, A = len(striking_anchors(size)): for each set of free striking anchors (bit a set when anchor
    a is inside the grid and clear of obstacles), the most bodies that fit on them at once without overlapping:
    how many predators can strike a prey standing there (the walls-count capture rule, capture_counts_walls)."""
    anchors = striking_anchors(size)
    A = len(anchors)
    clash = [[a != b and abs(anchors[a][0] - anchors[b][0]) < size and abs(anchors[a][1] - anchors[b][1]) < size
              for b in range(A)] for a in range(A)]
    fits = [True] * (1 << A)  # subsets whose bodies overlap nowhere, built up from smaller ones
    most = [0] * (1 << A)
    for subset in range(1, 1 << A):
        low = (subset & -subset).bit_length() - 1
        rest = subset & (subset - 1)
        fits[subset] = fits[rest] and not any(clash[low][b] for b in range(A) if rest >> b & 1)
    for subset in range(1, 1 << A):  # the largest fitting subset of each free set, by dynamic programming
        best = bin(subset).count("1") if fits[subset] else 0
        for a in range(A):
            if subset >> a & 1:
                best = max(best, most[subset & ~(1 << a)])
        most[subset] = best
    return torch.tensor(most, dtype=torch.int64)
