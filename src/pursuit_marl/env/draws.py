"""Everything random in the world, as hashes of (world seed, episode, step, stream, slot).

See pursuit_marl/rng.py for the hash. The draws of a step that depend only on
(world, episode, step) - the step key, the priority permutation and the cells a
moving prey covers - are looked up from :class:`StepDrawCache`, which computes them
for up to ``CHUNK`` steps at a time when the host knows every world's step
counter (then a world that resets only needs its own rows recomputed), and one
step at a time otherwise.
"""

from __future__ import annotations

import numpy as np

from ..rng import keys_from, slot_table, step_key
from .arrays import Arrays

# streams of the counter-based generator; the streams of env.uniform start at USER_STREAMS
CELLS, PREDATORS_2X2, PRIORITY, RESPAWN, USER_STREAMS = 1, 2, 3, 4, 1000
CHUNK = 64  # most steps of draws computed at a time


class Streams:
    """Keys of the streams: ``keys(step_key, stream, n)`` is (E, n) 32-bit keys (slot tables cached)."""

    def __init__(self, xp: Arrays):
        self.xp = xp
        self._tables: dict[tuple[int, int], object] = {}

    def keys(self, step_key_E, stream: int, n: int):
        table = self._tables.get((stream, n))
        if table is None:
            table = self.prepare(stream, n)
        return keys_from(step_key_E, table)

    def prepare(self, stream: int, n: int):
        """Make (and keep) the slot table of a stream: done for the world's own streams when it is
        built, so that no step moves a table to the device."""
        table = self._tables[(stream, n)] = self.xp.asarray(slot_table(stream, n).numpy(), self.xp.int64)
        return table


def step_values(xp: Arrays, streams: Streams, world_key, t, num_predators: int, num_prey: int, prey_speed: float):
    """Draws of worlds with keys world_key (n,) at steps t (L, n): step keys (L, n), priorities
    (L, n, A) (a uniformly random permutation; larger = higher), cells each agent moving this step
    wants to cover (L, n, A): 1 for predators, floor((t+1) v) - floor(t v) for prey."""
    L, n = t.shape
    A = num_predators + num_prey
    sk = step_key(world_key, t)
    keys = streams.keys(sk.reshape(-1), PRIORITY, A).reshape(L, n, A)
    priority = xp.inverse_permutation(xp.argsort(keys, -1))  # the rank of each agent's key
    tf = xp.astype(t, xp.float64)
    prey_cells = xp.astype(xp.floor((tf + 1) * prey_speed) - xp.floor(tf * prey_speed), xp.int64)
    cells = xp.cat([xp.full((L, n, num_predators), 1, xp.int64),
                    xp.broadcast_to(prey_cells[:, :, None], (L, n, num_prey))], 2)
    return sk, priority, cells


class StepDrawCache:
    """The step key, priority and wanted cells of each world's current step (see the module docstring)."""

    def __init__(self, xp: Arrays, streams: Streams, num_predators: int, num_prey: int, prey_speed: float,
                 max_steps: int, num_envs: int):
        self.xp, self.streams = xp, streams
        self.N, self.M, self.v = num_predators, num_prey, prey_speed
        A = num_predators + num_prey
        self.chunk = max(1, min(CHUNK, max_steps, max(4, (1 << 16) // (num_envs * A))))
        self.row = self.chunk  # row of the current step in the tables; chunk = to be recomputed
        self.key = self.priority = self.cells = None

    def values(self, world_key, step_count, host_steps):
        """(step key (E,), priority (E, A), cells (E, A)) of the current step of every world.
        host_steps: the worlds' step counters as a host array, or None where the host does not know them."""
        xp = self.xp
        if host_steps is None:  # one step at a time
            sk, prio, cells = step_values(xp, self.streams, world_key, step_count[None, :], self.N, self.M, self.v)
            return sk[0], prio[0], cells[0]
        if self.row >= self.chunk:
            t = step_count[None, :] + xp.arange(self.chunk)[:, None]
            self.key, self.priority, self.cells = step_values(xp, self.streams, world_key, t, self.N, self.M, self.v)
            self.row = 0
        r = self.row
        return self.key[r], self.priority[r], self.cells[r]

    def advance(self) -> None:
        self.row += 1

    def forget(self) -> None:
        """Recompute everything at the next step (the counters or keys changed)."""
        self.row = self.chunk

    def redraw_rows(self, worlds, world_key, step_count) -> None:
        """After the worlds at host indices ``worlds`` were reset: recompute their rows from the next on."""
        r, xp = self.row, self.xp
        if r >= self.chunk:
            return
        idx = xp.asarray(np.asarray(worlds), xp.int64)
        t = step_count[idx][None, :] + xp.arange(self.chunk - r)[:, None]
        sk, prio, cells = step_values(xp, self.streams, world_key[idx], t, self.N, self.M, self.v)
        self.key[r:, idx] = sk
        self.priority[r:, idx] = prio
        self.cells[r:, idx] = cells


def placement(xp: Arrays, streams: Streams, step_key_E, cfg, num_envs: int):
    """A new layout for worlds with step keys step_key_E (E,): obstacles (E, H*W) bool and the
    (E, N), (E, M) cells r*W + c of predators' top-left cells and prey.

    Obstacles, 1x1 predators and prey take the free cells in a uniformly random order; 2x2
    predators are placed first, one after another, each uniformly over the anchors whose four
    cells are free.
    """
    E, H, W, N, M = num_envs, cfg.height, cfg.width, cfg.num_predators, cfg.num_prey
    HW = H * W
    occupied = xp.zeros((E, HW), xp.bool_)
    predators = None
    if cfg.predator_size == 2:
        keys = streams.keys(step_key_E, PREDATORS_2X2, N * HW).reshape(E, N, HW)
        r, c = xp.arange(HW) // W, xp.arange(HW) % W
        in_grid = (r <= H - 2) & (c <= W - 2)
        corners = (0, 1, W, W + 1)
        placed = []
        for i in range(N):
            ok = xp.copy(xp.broadcast_to(in_grid, (E, HW)))
            for shift in corners:
                ok[:, : HW - shift] &= ~occupied[:, shift:]
            anchor = xp.where(ok, keys[:, i], -1).argmax(1)
            placed.append(anchor)
            rows = xp.arange(E)
            for shift in corners:
                occupied[rows, anchor + shift] = True
        predators = xp.stack(placed, 1)
    keys = xp.where(occupied, -1, streams.keys(step_key_E, CELLS, HW))
    order = xp.argsort_desc(keys, 1)  # a uniformly random order of the free cells
    n_obs = cfg.num_obstacles
    obstacles = xp.zeros((E, HW), xp.bool_)
    obstacles[xp.arange(E)[:, None], order[:, :n_obs]] = True
    n_pred = 0
    if predators is None:
        predators, n_pred = order[:, n_obs : n_obs + N], N
    prey = order[:, n_obs + n_pred : n_obs + n_pred + M]
    return obstacles, predators, prey


def respawn_cells(xp: Arrays, streams: Streams, step_key_E, occupied, captured):
    """Cells r*W + c (E, M) for the captured prey (E, M) bool: distinct, uniformly random among the
    cells not occupied (E, H*W) bool, in prey order (other entries: unspecified)."""
    keys = xp.where(occupied, -1, streams.keys(step_key_E, RESPAWN, occupied.shape[1]))
    best = xp.top_indices(keys, captured.shape[1])  # (E, M) distinct free cells, best first
    rank = xp.cumsum(xp.astype(captured, xp.int64), 1) - 1
    return xp.take_along(best, xp.where(rank < 0, 0, rank), 1)

