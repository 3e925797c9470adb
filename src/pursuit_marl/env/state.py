"""The world's state as one value, and what the host may know about it.

:class:`WorldState` is everything that changes in E worlds: the rules (rules.py) take one
and return the next, and nothing else about the worlds changes between steps. Its arrays
are of the world's own kind (NumPy arrays or torch tensors, arrays.py); ``PursuitEnv``
holds the current one. :func:`positioned` builds one from positions given in (row, col),
checked against the rule book (bodies inside the grid, off obstacles, not overlapping):
``PursuitEnv.set_state`` is that and nothing more.

:class:`StepHints` is what the host knows without reading device data (every prey in the
game, the step counters). The rules give the same results without it; with it they skip
work that cannot matter (a mask where every prey is alive, a respawn where nobody was
captured). It is an optimisation of the shell (core.py), not part of the state.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
import torch

from ..checks import is_int
from ..errors import ConfigError
from ..rng import SEED_LIMIT, check_seed
from .sightings import forget, sight


class WorldState(NamedTuple):
    """The state of E worlds (N predators, M prey); arrays of the world's kind.

    Cells are flat indices into the padded grid (geometry.PaddedGrid; a predator's is its
    top-left body cell). ``walls`` and ``view_source`` follow from ``obstacles`` (the padded
    grids the kernels read, ``Rules.static_grids``); they are kept so that a step need not
    rebuild them, and every function that changes ``obstacles`` rebuilds them.
    """

    seeds: Any  # (E,) int64: world e's seed
    episode: Any  # (E,) int64: episodes begun since reset, from 0
    world_key: Any  # (E,) the random streams' key of the world's current episode (rng.world_key)
    step_count: Any  # (E,) int64: steps taken in the current episode
    obstacles: Any  # (E, H, W) bool
    cell: Any  # (E, N + M) int64: every body's flat padded cell, predators first
    prey_alive: Any  # (E, M) bool: the prey is in the game
    predator_last_action: Any  # (E, N) int64, -1: none yet this episode (features)
    prey_last_action: Any  # (E, M) int64, -1: none yet, or out of the game
    predator_last_reward: Any  # (E, N) float32 (features)
    prey_last_reward: Any  # (E, M) float32
    walls: Any  # (E, L) bool, or (E, 2L) with 2x2 anchors appended: derived from obstacles
    view_source: Any  # (E, 2L) uint8 [static | zeros]: derived from obstacles
    sighting_cell: Any  # (E, M) int64: the flat cell where the predator team last saw each prey, -1: not this
    # episode (kept only with obs_team_sightings, else always -1: sightings.py)
    sighting_age: Any  # (E, M) int64: steps since that sighting (0: seen now)
    cell_seen_at: Any  # (E, H*W) int64: the step at which the team last saw each cell r*W + c, -1: not this
    # episode (kept only with obs_team_coverage, else always -1)


@dataclass
class StepHints:
    """What the host knows about the worlds without reading device data (see the module docstring).

    ``all_alive``: every prey is in the game. ``steps``: the worlds' step counters as a host
    array, or None where the host does not know them; ``most`` and ``uniform`` their largest
    value and whether all are equal. ``sync_free``: never read device data on the host (then
    respawns and resets are computed for every world and taken where they happen).
    """

    all_alive: bool = False
    steps: np.ndarray | None = None
    most: int = 0
    uniform: bool = False
    sync_free: bool = True

    def set_steps(self, steps: np.ndarray | None) -> None:
        self.steps = steps
        if steps is not None:
            self.most, self.uniform = int(steps.max()), bool((steps == steps[0]).all())

    def advance(self) -> None:
        """One step played in every world."""
        if self.steps is not None:
            self.steps, self.most = self.steps + 1, self.most + 1


def positioned(rules, state: WorldState, *, obstacles=None, predator_pos=None, prey_pos=None, prey_alive=None,
               step_count=None) -> WorldState:
    """``state`` with the parts given replaced (each batched over the E worlds: ``obstacles`` (E, H, W) bool,
    ``predator_pos`` (E, N, 2) and ``prey_pos`` (E, M, 2) int (row, col), ``prey_alive`` (E, M) bool,
    ``step_count`` (E,) int in 0..max_steps-1); the feature memory, seeds and episodes are kept. The result
    must be a legal state, else a ValueError names the world and the agent (and nothing is built)."""
    cfg, xp, N, M = rules.config, rules.xp, rules.N, rules.M
    E, H, W = rules.num_envs, cfg.height, cfg.width
    def value(given, name, shape, kind):
        if given is None:
            return readable(rules, state, name).cpu().numpy()
        a = given.detach().cpu().numpy() if isinstance(given, torch.Tensor) else np.asarray(given)
        if a.shape != shape:
            raise ValueError(f"set_state {name} must have shape {shape}, got {a.shape}")
        if kind == "bool" and a.dtype != np.bool_ or kind == "int" and a.dtype.kind not in "iu":
            raise ValueError(f"set_state {name} must be {'a bool' if kind == 'bool' else 'an integer'} array, "
                             f"got dtype {a.dtype}")
        return a.astype(np.bool_ if kind == "bool" else np.int64)

    obst = value(obstacles, "obstacles", (E, H, W), "bool")
    pred = value(predator_pos, "predator_pos", (E, N, 2), "int")
    prey = value(prey_pos, "prey_pos", (E, M, 2), "int")
    alive = value(prey_alive, "prey_alive", (E, M), "bool")
    steps = value(step_count, "step_count", (E,), "int")
    if ((steps < 0) | (steps >= cfg.max_steps)).any():
        raise ValueError(f"set_state step_count must lie in 0..{cfg.max_steps - 1}, got {steps.tolist()}")
    _check_bodies(cfg, obst, pred, prey, alive)
    cells = np.concatenate([pred, np.where(alive[..., None], prey, 0)], 1)
    grid = rules.grid
    obstacles_ = xp.asarray(obst)
    walls, view_source = rules.static_grids(obstacles_)
    state = state._replace(obstacles=obstacles_, prey_alive=xp.asarray(alive), step_count=xp.asarray(steps),
                           cell=xp.asarray((cells[..., 0] + grid.pad) * grid.width + cells[..., 1] + grid.pad),
                           walls=walls, view_source=view_source)
    # a state that is set starts the team's memory afresh: what its predators see now (sightings.py)
    if not (cfg.obs_team_sightings or cfg.obs_team_coverage):
        return state
    return sight(rules, forget(rules, state, xp.full((E,), True, xp.bool_)), elapsed=0)


_READERS = {
    "obstacles": lambda rules, state: rules.xp.copy(state.obstacles),
    "predator_pos": lambda rules, state: rules.rows_cols[state.cell[:, :rules.N]],
    "prey_pos": lambda rules, state: rules.rows_cols[state.cell[:, rules.N:]],
    "prey_alive": lambda rules, state: rules.xp.copy(state.prey_alive),
    "step_count": lambda rules, state: rules.xp.copy(state.step_count),
    "episode_index": lambda rules, state: rules.xp.copy(state.episode),
}


def readable(rules, state: WorldState, name: str) -> torch.Tensor:
    """One part of the state in the rule book's terms, as a new torch tensor (changing it changes nothing):
    ``obstacles`` (E, H, W) bool, ``predator_pos`` (E, N, 2) and ``prey_pos`` (E, M, 2) int64 (row, col;
    unspecified for prey out of the game), ``prey_alive`` (E, M), ``step_count`` (E,), ``episode_index`` (E,)."""
    return rules.xp.torch(_READERS[name](rules, state))


def seeds_per_world(seed, num_envs: int) -> np.ndarray:
    """(E,) int64 seeds of the worlds from ``reset``'s seed argument: an int s (s + e) or E ints; each must be
    in 0..SEED_LIMIT - 1. (A run group's seeds of its worlds in an episode are training.run.world_seeds.)"""
    E = num_envs
    if isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
        return check_seed(seed, "reset seed", E) + np.arange(E)
    try:
        values = seed.tolist() if isinstance(seed, torch.Tensor) else list(seed)
    except TypeError:  # neither an integer nor a sequence (a float, a bool)
        values = None
    if values is None or len(values) != E or not all(is_int(v) and 0 <= v < SEED_LIMIT for v in values):
        raise ConfigError(f"reset seed={seed!r} is invalid: give an integer in 0..2**32 - {E}, or {E} integers "
                          "in 0..2**32 - 1 (one per world).")
    return np.array(values, dtype=np.int64)


def _check_bodies(cfg, obstacles, predators, prey, alive) -> None:
    """Raise ValueError unless every body is inside the grid, off obstacles and alone on its cells."""
    H, W, s = cfg.height, cfg.width, cfg.predator_size
    for e in range(obstacles.shape[0]):
        owner: dict[tuple[int, int], str] = {}
        bodies = [(f"predator {i}", [(r + dr, c + dc) for dr in range(s) for dc in range(s)])
                  for i, (r, c) in enumerate(predators[e].tolist())]
        bodies += [(f"prey {j}", [tuple(p)]) for j, p in enumerate(prey[e].tolist()) if alive[e, j]]
        for who, cells in bodies:
            for r, c in cells:
                if not (0 <= r < H and 0 <= c < W):
                    raise ValueError(f"set_state: world {e}: {who} covers ({r}, {c}), outside the {H}x{W} grid")
                if obstacles[e, r, c]:
                    raise ValueError(f"set_state: world {e}: {who} covers ({r}, {c}), an obstacle")
                if (r, c) in owner:
                    raise ValueError(f"set_state: world {e}: {who} and {owner[(r, c)]} both cover ({r}, {c})")
                owner[(r, c)] = who
