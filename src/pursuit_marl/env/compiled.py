"""Compiled kernels for NumPy arrays: the moves and the observations of a step as loops (numba).

One world stepped on the CPU is a hundred-odd tiny NumPy calls, each of which costs
more than the handful of cells it touches. These kernels do the work of
:func:`kernels.moves_pairwise` (same signature) and of PursuitEnv._observe_arrays
(kernels.views for both teams, and the features) in one compiled call each, looping
over the worlds, agents and window cells, with the same results: the parity and
golden tests force them. They are the default for NumPy arrays when numba is
installed (``pip install 'pursuit-marl[fast]'``; kernels.compiled_available); without
it the world runs the NumPy kernels, which give the same bits. This module is
imported only when they are chosen, so that importing the package does not import
numba.

The loops read in the rule book's words: a claim succeeds when its target cells are
free of walls, of every other body in the game, and of every claim of higher
priority, whether that claim succeeds or not.
"""

from __future__ import annotations

import numba
import numpy as np


def _compiled(fn):
    """fn compiled on first use (kept in numba's on-disk cache, so a later process loads it)."""
    return numba.njit(cache=True, nogil=True)(fn)


@_compiled
def _overlaps(overlap, overlap_base, other, row, target, claimer):
    """A body or claim at flat cell ``other`` (row of ``overlap_base``: body j, or claim A + j)
    covers a cell of the claim of ``claimer`` at ``target``; ``overlap`` empty: 1x1 bodies."""
    if overlap.shape[0] == 0:
        return other == target
    return overlap[other - target + overlap_base[row, claimer]]


@_compiled
def _moves(cell, step, want, priority, present, walls, wall_row, overlap, overlap_base, substeps):
    """kernels.moves_pairwise's sub-steps, world by world, updating cell (E, A) in place."""
    E, A = cell.shape
    target = np.empty(A, np.int64)
    moving = np.empty(A, np.bool_)
    ok = np.zeros(A, np.bool_)
    for e in range(E):
        for sub in range(substeps):
            for i in range(A):  # the claims of this sub-step: every agent still moving
                moving[i] = present[e, i] and want[e, i] > sub and (sub == 0 or ok[i])
                target[i] = cell[e, i] + step[e, i]
            for i in range(A):
                free = moving[i] and not walls[target[i] + wall_row[e, i]]
                for j in range(A):  # every other body in the game, where it stands now
                    if not free:
                        break
                    if j != i and present[e, j] and _overlaps(overlap, overlap_base, cell[e, j], j, target[i], i):
                        free = False
                for j in range(A):  # every claim of higher priority, whether or not it succeeds
                    if not free:
                        break
                    if (moving[j] and priority[e, j] > priority[e, i]
                            and _overlaps(overlap, overlap_base, target[j], A + j, target[i], i)):
                        free = False
                ok[i] = free
            for i in range(A):
                if ok[i]:
                    cell[e, i] = target[i]


def moves_compiled(xp, t, cell, step, want, priority, present, walls, substeps):
    """:func:`kernels.moves_pairwise`, compiled (same arguments and result)."""
    new = np.array(cell, np.int64)  # a new array: the caller keeps the old cells
    if present is None:
        present = t.everyone_present
    overlap = t.no_overlap if t.overlap is None else t.overlap
    base = t.no_overlap_base if t.overlap_base is None else t.overlap_base
    _moves(new, step, want, priority, present, walls.reshape(-1), t.wall_row, overlap, base, substeps)
    return new


@_compiled
def _window(out, source, start, c, gather, constant, slot, body_source):
    """One observer's window at flat cell c (see kernels.ViewTables): channel 0 the static grid
    where visible (else 0), channels 1-3 their constants, then every body cell into the slot that
    sees it."""
    ww = gather.shape[0]
    for k in range(ww):
        out[k] = source[start + c + gather[k]]
    for k in range(constant.shape[0]):  # (loops: quicker than slice assignments in numba)
        out[ww + k] = constant[k]
    for j in range(body_source.shape[0]):
        out[slot[body_source[j] - c]] = 1


@_compiled
def _features(out, agent, agent_index, one_hot, last_action, with_reward, last_reward, position, cell):
    """One agent's features: [one-hot index | one-hot last action | last reward | position], the
    parts switched off passed as empty tables (the reward: with_reward False)."""
    f = 0
    for k in range(agent_index.shape[1]):
        out[f] = agent_index[agent, k]
        f += 1
    row = last_action if last_action >= 0 else one_hot.shape[0] - 1  # the last row (all zeros): no action yet
    for k in range(one_hot.shape[1]):
        out[f] = one_hot[row, k]
        f += 1
    if with_reward:
        out[f] = last_reward
        f += 1
    for k in range(position.shape[1]):
        out[f] = position[cell, k]
        f += 1


@_compiled
def _observe(cell, alive, source, world, body_agent, body_source_offset, sink,
             p_gather, p_constant, p_slot, q_gather, q_constant, q_slot,
             p_index, p_one_hot, p_action, p_reward, q_index, q_one_hot, q_action, q_reward,
             with_reward, position, pv, pf, qv, qf):
    """Every agent's window and features, world by world, into pv, pf, qv, qf (see CompiledObserver)."""
    E, A = cell.shape
    N = pv.shape[1]
    J = body_agent.shape[0]
    body_source = np.empty(J, np.int64)
    for e in range(E):
        for j in range(J):  # every body cell as channel base + flat cell; prey out of the game: the sink
            a = body_agent[j]
            body_source[j] = sink if a >= N and not alive[e, a - N] else cell[e, a] + body_source_offset[j]
        start = world[e, 0]
        for i in range(N):
            _window(pv[e, i], source, start, cell[e, i], p_gather, p_constant[e, i], p_slot, body_source)
            _features(pf[e, i], i, p_index, p_one_hot, p_action[e, i], with_reward, p_reward[e, i], position, cell[e, i])
        for j in range(A - N):
            _features(qf[e, j], j, q_index, q_one_hot, q_action[e, j], with_reward, q_reward[e, j], position,
                      cell[e, N + j])
            if alive[e, j]:
                _window(qv[e, j], source, start, cell[e, N + j], q_gather, q_constant[e, j], q_slot, body_source)
            else:  # a prey out of the game sees nothing and has all-zero features (features x 0, as the
                qv[e, j] = 0  # NumPy kernels compute them: a negative last reward gives -0.0)
                for k in range(qf.shape[2]):
                    qf[e, j, k] *= 0


class CompiledObserver:
    """Both teams' observations of PursuitEnv._observe_arrays in one compiled call.

    Built once per world (the tables and shapes of a step's observations are fixed);
    ``observe(cell, prey_alive, source, last_action, last_reward)`` returns (pv, pf, qv, qf) as
    the NumPy kernels do. tables: the world's KernelTables; views: the two teams' ViewTables;
    agent_index (n, n) and one_hot: per team ("predator", "prey"); position: flat cell ->
    (row, col) features.
    """

    def __init__(self, cfg, num_envs, tables, views, agent_index, one_hot, position):
        E, N, M = num_envs, cfg.num_predators, cfg.num_prey
        none = np.zeros((0, 0), np.float32)  # a feature part switched off
        p, q = views
        self._shapes = [((E, n, 4 * t.window * t.window), (E, n, 4, t.window, t.window), (E, n, cfg.feature_size(team)))
                        for n, t, team in ((N, p, "predator"), (M, q, "prey"))]
        self._tables = (tables.body_agent, tables.body_source_offset, 5 * tables.grid.size,
                        p.gather, p.constant, p.slot, q.gather, q.constant, q.slot)
        self._index = [agent_index[team] if cfg.obs_agent_index else none for team in ("predator", "prey")]
        self._one_hot = [one_hot[team] if cfg.obs_last_action else none for team in ("predator", "prey")]
        self._with_reward = bool(cfg.obs_last_reward)
        self._position = position if cfg.obs_position else none
        self._world = p.world

    def observe(self, cell, prey_alive, source, last_action, last_reward):
        (pw, pv_shape, pf_shape), (qw, qv_shape, qf_shape) = self._shapes
        pv, pf = np.empty(pw, np.uint8), np.empty(pf_shape, np.float32)
        qv, qf = np.empty(qw, np.uint8), np.empty(qf_shape, np.float32)
        _observe(cell, prey_alive, source.reshape(-1), self._world, *self._tables,
                 self._index[0], self._one_hot[0], last_action["predator"], last_reward["predator"],
                 self._index[1], self._one_hot[1], last_action["prey"], last_reward["prey"],
                 self._with_reward, self._position, pv, pf, qv, qf)
        return pv.reshape(pv_shape), pf, qv.reshape(qv_shape), qf
