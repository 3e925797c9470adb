"""What the predator team has seen (beyond the paper): its sightings of the prey and of the grid.

The paper's predators see only their own circle. Two options, off in every paper preset, let them share
what they see, as a team that talks would (the project's recipe uses both):

- ``PursuitConfig.obs_team_sightings``: each predator's features also say, for every prey, whether the
  team has seen it this episode, where it was when last seen (the offset from the predator's body centre)
  and how long ago (:func:`sighting_features`).
- ``PursuitConfig.obs_team_coverage``: each predator's features also hold a coarse map of how long ago
  the team last saw each part of the grid: the grid cut into COVERAGE_BLOCKS x COVERAGE_BLOCKS blocks,
  each block's mean over its cells of min(steps since seen, COVERAGE_HORIZON) / COVERAGE_HORIZON (a cell
  not seen this episode counts as COVERAGE_HORIZON); 0 where the team sees everything now, 1 where nobody
  has looked for a long time (:func:`coverage_features`). Blocks are in the grid's own frame: a predator
  knows where it is from its position features.

The memory is part of the world's state (``WorldState.sighting_cell``, ``sighting_age``,
``cell_seen_at``): :func:`sight` folds one state's sightings into it (after every step, at the start of
every episode, and when a state is set). A predator sees a cell when the Euclidean distance from its body
centre to the cell's centre is at most ``predator_view_radius``, as for the view (geometry.view_mask);
obstacles hide nothing. Distances are compared in integers (twice the coordinates) and block means are
exact sums of integers, so NumPy and torch agree bit for bit.
"""

from __future__ import annotations

import numpy as np

from . import geometry
from .config import COVERAGE_BLOCKS, COVERAGE_HORIZON, SIGHTING_FEATURES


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
    """``state`` with what the team sees in it folded into its memory. Prey: one seen now is remembered at its
    cell, age 0; the others keep their last sighting, ``elapsed`` steps older (1 after a step, 0 when a state is
    laid out or set); a prey out of the game is forgotten. Cells (obs_team_coverage): every cell some predator
    sees now is marked seen at this step."""
    xp, N, cfg = rules.xp, rules.N, rules.config
    if cfg.obs_team_coverage:
        state = state._replace(cell_seen_at=_cells_seen(rules, state))
    if not cfg.obs_team_sightings:
        return state
    seen = seen_by_team(rules, state)
    cell = xp.where(seen, state.cell[:, N:], state.sighting_cell)
    cell = xp.where(state.prey_alive, cell, -1)
    age = xp.where(seen, 0, state.sighting_age + elapsed)
    return state._replace(sighting_cell=cell, sighting_age=xp.where(cell >= 0, age, 0))


def _cells_seen(rules, state):
    """(E, H*W) ``cell_seen_at`` with the cells some predator sees now set to the step counter."""
    xp, E, HW = rules.xp, rules.num_envs, rules.config.height * rules.config.width
    visible = state.cell[:, :rules.N, None] + _circle_offsets(rules)  # (E, N, K) padded cells in view
    index = xp.take(rules.cell_index, visible).reshape(E, -1)  # grid cells r*W + c, HW for the padding
    marked = xp.cat([xp.copy(state.cell_seen_at), xp.zeros((E, 1), xp.int64)], 1)
    marked[xp.arange(E)[:, None], index] = xp.broadcast_to(state.step_count[:, None], index.shape)
    return marked[:, :HW]


def _circle_offsets(rules):
    """(K,) flat offsets, from a predator's top-left body cell, of the cells inside its view circle (cached)."""
    if getattr(rules, "_circle", None) is None:
        cfg, grid = rules.config, rules.grid
        radius, size = cfg.predator_view_radius, cfg.predator_size
        mask = geometry.view_mask(radius, size).numpy()
        rel = [grid.offset(a - radius, b - radius) for a, b in zip(*np.nonzero(mask))]
        rules._circle = rules.xp.asarray(np.array(rel, dtype=np.int64))
    return rules._circle


def forget(rules, state, mask):
    """``state`` with no memory in the worlds of ``mask`` (E,) bool (a new episode)."""
    xp, m = rules.xp, mask[:, None]
    return state._replace(sighting_cell=xp.where(m, -1, state.sighting_cell),
                          sighting_age=xp.where(m, 0, state.sighting_age),
                          cell_seen_at=xp.where(m, -1, state.cell_seen_at))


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


def coverage_blocks(height: int, width: int) -> np.ndarray:
    """(H*W,) int64: the coverage block of each cell r*W + c (rows and columns cut as evenly as integers allow)."""
    rows = np.arange(height) * COVERAGE_BLOCKS // height
    cols = np.arange(width) * COVERAGE_BLOCKS // width
    return (rows[:, None] * COVERAGE_BLOCKS + cols[None, :]).reshape(-1)


def coverage_features(rules, state):
    """(E, N, COVERAGE_BLOCKS**2) float32: the team's coverage map (see the module docstring), the same for
    every predator of a world."""
    xp, E, N = rules.xp, rules.num_envs, rules.N
    if getattr(rules, "_blocks", None) is None:  # (H*W, B*B) 0/1 float64 and each block's cell count
        blocks = coverage_blocks(rules.config.height, rules.config.width)
        member = (blocks[:, None] == np.arange(COVERAGE_BLOCKS ** 2)[None, :]).astype(np.float64)
        rules._blocks = (xp.asarray(member), xp.asarray(member.sum(0) * COVERAGE_HORIZON))
    member, denominator = rules._blocks
    seen = state.cell_seen_at
    stale = xp.where(seen >= 0, state.step_count[:, None] - seen, COVERAGE_HORIZON)
    stale = xp.where(stale > COVERAGE_HORIZON, COVERAGE_HORIZON, stale)
    means = xp.astype((xp.astype(stale, xp.float64) @ member) / denominator, xp.float32)  # sums of integers: exact
    return xp.broadcast_to(means[:, None, :], (E, N, COVERAGE_BLOCKS ** 2))
