"""Team sightings: what the predator team knows of where the prey are (beyond the paper).

With ``PursuitConfig.obs_team_sightings`` the predators share what they see, as a team that
talks would: each predator's feature vector also says, for every prey, whether the team has
seen it this episode, where it was when last seen (the offset from the predator's body
centre) and how long ago. The paper's predators see only their own circle; this option is
the project's own (the recipe's observation), off in every paper preset.

The memory is part of the world's state (``WorldState.sighting_cell``, ``sighting_age``):
:func:`sight` folds one state's sightings into it (after every step, at the start of every
episode, and when a state is set), :func:`sighting_features` reads it. A prey is seen when
some predator sees its cell: the Euclidean distance from the predator's body centre to the
cell's centre is at most ``predator_view_radius``, as for the view (geometry.view_mask).
Distances are compared in integers (twice the coordinates), so NumPy and torch agree bit for bit.
"""

from __future__ import annotations

#: Features per prey: known (0/1), row and column offset (scaled by height-1, width-1), age (scaled by max_steps).
SIGHTING_FEATURES = 4


def _doubled_offsets(rules, predator_cells, prey_cells):
    """(E, N, M, 2) int64: twice the (row, col) offset from each predator's body centre to each prey cell's centre."""
    size = rules.config.predator_size
    predators = rules.rows_cols[predator_cells]  # (E, N, 2) top-left body cells
    prey = rules.rows_cols[prey_cells]  # (E, M, 2)
    return 2 * prey[:, None, :, :] - 2 * predators[:, :, None, :] - (size - 1)


def seen_by_team(rules, state):
    """(E, M) bool: the prey in the game that some predator sees in ``state``."""
    N, radius = rules.N, rules.config.predator_view_radius
    offsets = _doubled_offsets(rules, state.cell[:, :N], state.cell[:, N:])
    within = (offsets * offsets).sum(3) <= 4 * radius * radius  # (E, N, M)
    return within.any(1) & state.prey_alive


def sight(rules, state, elapsed: int):
    """``state`` with its sightings folded in: a prey seen now is remembered at its cell, age 0; the others keep
    their last sighting, ``elapsed`` steps older (1 after a step, 0 when a state is laid out or set); a prey out
    of the game is forgotten."""
    xp, N = rules.xp, rules.N
    seen = seen_by_team(rules, state)
    cell = xp.where(seen, state.cell[:, N:], state.sighting_cell)
    cell = xp.where(state.prey_alive, cell, -1)
    age = xp.where(seen, 0, state.sighting_age + elapsed)
    return state._replace(sighting_cell=cell, sighting_age=xp.where(cell >= 0, age, 0))


def forget(rules, state, mask):
    """``state`` with no sightings in the worlds of ``mask`` (E,) bool (a new episode)."""
    xp, m = rules.xp, mask[:, None]
    return state._replace(sighting_cell=xp.where(m, -1, state.sighting_cell),
                          sighting_age=xp.where(m, 0, state.sighting_age))


def sighting_features(rules, state):
    """(E, N, 4M) float32: per predator, its team's sightings of the prey, nearest first (unknown ones last, in
    prey order): [known, row offset / (height-1), column offset / (width-1), age / max_steps] each; an unknown
    prey is [0, 0, 0, 1]."""
    xp, cfg, N, M, E = rules.xp, rules.config, rules.N, rules.M, rules.num_envs
    known = state.sighting_cell >= 0  # (E, M)
    cells = xp.where(known, state.sighting_cell, rules.grid.first)
    doubled = _doubled_offsets(rules, state.cell[:, :N], cells)  # (E, N, M, 2)
    # nearest first; ties by prey index (the keys are distinct integers, so every sort gives one order)
    unknown_key = 4 * (cfg.height + cfg.width) ** 2 + 1
    dist2 = xp.where(known[:, None, :], (doubled * doubled).sum(3), unknown_key)
    order = xp.argsort(dist2 * M + xp.arange(M), 2)  # (E, N, M)
    scale = xp.asarray([[2.0 * (cfg.height - 1), 2.0 * (cfg.width - 1)]], xp.float32)
    offsets = xp.astype(doubled, xp.float32) / scale  # (E, N, M, 2)
    age = xp.astype(xp.where(known, state.sighting_age, cfg.max_steps), xp.float32) / float(cfg.max_steps)
    known_f = xp.astype(known, xp.float32)
    per_prey = xp.cat([xp.broadcast_to(known_f[:, None, :, None], (E, N, M, 1)),
                       offsets * known_f[:, None, :, None],
                       xp.broadcast_to(age[:, None, :, None], (E, N, M, 1))], 3)  # (E, N, M, 4)
    index = xp.broadcast_to(order[:, :, :, None], (E, N, M, SIGHTING_FEATURES))
    return xp.take_along(per_prey, index, 2).reshape(E, N, M * SIGHTING_FEATURES)
