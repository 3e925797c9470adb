"""Compiled kernels for NumPy arrays: the moves and the observations of a step as loops (numba).

One world stepped on the CPU is a hundred-odd tiny NumPy calls, each of which costs
more than the handful of cells it touches. These kernels do the work of
:func:`kernels.moves_pairwise` (same signature) and of rules.observe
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


def moves_compiled(xp, tables, cell, step, want, priority, present, walls, substeps):
    """:func:`kernels.moves_pairwise`, compiled (same arguments and result)."""
    new = np.array(cell, np.int64)  # a new array: the caller keeps the old cells
    if present is None:
        present = tables.everyone_present
    overlap = tables.no_overlap if tables.overlap is None else tables.overlap
    base = tables.no_overlap_base if tables.overlap_base is None else tables.overlap_base
    _moves(new, step, want, priority, present, walls.reshape(-1), tables.wall_row, overlap, base, substeps)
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
             with_reward, position, predator_view, predator_features, prey_view, prey_features):
    """Every agent's window and features, world by world, into predator_view, predator_features, prey_view,
    prey_features (see CompiledObserver)."""
    E, A = cell.shape
    N = predator_view.shape[1]
    J = body_agent.shape[0]
    body_source = np.empty(J, np.int64)
    for e in range(E):
        for j in range(J):  # every body cell as channel base + flat cell; prey out of the game: the sink
            a = body_agent[j]
            body_source[j] = sink if a >= N and not alive[e, a - N] else cell[e, a] + body_source_offset[j]
        start = world[e, 0]
        for i in range(N):
            _window(predator_view[e, i], source, start, cell[e, i], p_gather, p_constant[e, i], p_slot, body_source)
            _features(predator_features[e, i], i, p_index, p_one_hot, p_action[e, i], with_reward, p_reward[e, i],
                      position, cell[e, i])
        for j in range(A - N):
            _features(prey_features[e, j], j, q_index, q_one_hot, q_action[e, j], with_reward, q_reward[e, j],
                      position, cell[e, N + j])
            if alive[e, j]:
                _window(prey_view[e, j], source, start, cell[e, N + j], q_gather, q_constant[e, j], q_slot, body_source)
            else:  # a prey out of the game sees nothing and has all-zero features (features x 0, as the
                prey_view[e, j] = 0  # NumPy kernels compute them: a negative last reward gives -0.0)
                for k in range(prey_features.shape[2]):
                    prey_features[e, j, k] *= 0


class CompiledObserver:
    """Both teams' observations of rules.observe in one compiled call.

    Built once per world (the tables and shapes of a step's observations are fixed);
    ``observe(cell, prey_alive, source, last_action, last_reward)`` returns the Observations fields as
    the NumPy kernels do. tables: the world's KernelTables; views: the two teams' ViewTables;
    agent_index (n, n) and one_hot: per team ("predator", "prey"); position: flat cell ->
    (row, col) features. The team's sightings (obs_team_sightings) are appended by rules.observe.
    """

    def __init__(self, cfg, num_envs, tables, views, agent_index, one_hot, position):
        E, N, M = num_envs, cfg.num_predators, cfg.num_prey
        none = np.zeros((0, 0), np.float32)  # a feature part switched off
        predator_views, prey_views = views
        self._shapes = [((E, n, 4 * w * w), (E, n, 4, w, w), (E, n, cfg.feature_size(team) - cfg.sighting_feature_size(team)))
                        for n, w, team in ((N, predator_views.window, "predator"), (M, prey_views.window, "prey"))]
        self._tables = (tables.body_agent, tables.body_source_offset, 5 * tables.grid.size,
                        predator_views.gather, predator_views.constant, predator_views.slot,
                        prey_views.gather, prey_views.constant, prey_views.slot)
        self._index = [agent_index[team] if cfg.obs_agent_index else none for team in ("predator", "prey")]
        self._one_hot = [one_hot[team] if cfg.obs_last_action else none for team in ("predator", "prey")]
        self._with_reward = bool(cfg.obs_last_reward)
        self._position = position if cfg.obs_position else none
        self._world = predator_views.world

    def observe(self, cell, prey_alive, source, last_action, last_reward):
        # per team: the views' flat shape (E, n, 4 w w), their shape (E, n, 4, w, w), the features' shape
        predator_flat, predator_view_shape, predator_features_shape = self._shapes[0]
        prey_flat, prey_view_shape, prey_features_shape = self._shapes[1]
        predator_view = np.empty(predator_flat, np.uint8)
        predator_features = np.empty(predator_features_shape, np.float32)
        prey_view, prey_features = np.empty(prey_flat, np.uint8), np.empty(prey_features_shape, np.float32)
        _observe(cell, prey_alive, source.reshape(-1), self._world, *self._tables,
                 self._index[0], self._one_hot[0], last_action["predator"], last_reward["predator"],
                 self._index[1], self._one_hot[1], last_action["prey"], last_reward["prey"],
                 self._with_reward, self._position, predator_view, predator_features, prey_view, prey_features)
        return (predator_view.reshape(predator_view_shape), predator_features, prey_view.reshape(prey_view_shape),
                prey_features)
