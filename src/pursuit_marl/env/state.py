"""Reading and setting the batched world's state from outside (a part of PursuitEnv).

The readable state is returned as new torch tensors (changing them changes
nothing in the world); ``set_state`` is the one way in, and it checks what it is
given against the rule book (bodies inside the grid, off obstacles, not
overlapping) before anything changes.
"""

from __future__ import annotations

import numpy as np
import torch

from ..checks import is_int
from ..errors import ConfigError
from ..rng import SEED_LIMIT, check_seed


class StateEditor:
    """The state's readable attributes and ``set_state`` (mixed into :class:`PursuitEnv`)."""

    @property
    def obstacles(self) -> torch.Tensor:
        """(E, H, W) bool obstacle cells."""
        return self._xp.torch(self._xp.copy(self._obstacles))

    @property
    def predator_pos(self) -> torch.Tensor:
        """(E, N, 2) int64 (row, col) of each predator's top-left body cell."""
        return self._xp.torch(self._rows_cols[self._cell[:, : self.N]])

    @property
    def prey_pos(self) -> torch.Tensor:
        """(E, M, 2) int64 (row, col) of each prey (unspecified for prey not in the game)."""
        return self._xp.torch(self._rows_cols[self._cell[:, self.N :]])

    @property
    def prey_alive(self) -> torch.Tensor:
        """(E, M) bool: the prey is in the game."""
        return self._xp.torch(self._xp.copy(self._prey_alive))

    @property
    def step_count(self) -> torch.Tensor:
        """(E,) int64 steps taken in each world's current episode."""
        return self._xp.torch(self._xp.copy(self._step_count))

    @property
    def episode_index(self) -> torch.Tensor:
        """(E,) int64 episodes each world has begun since reset, counting from 0."""
        return self._xp.torch(self._xp.copy(self._episode))

    def set_state(self, *, obstacles=None, predator_pos=None, prey_pos=None, prey_alive=None, step_count=None) -> None:
        """Set parts of the state of every world (for tests, scenarios and adapters).

        Each argument is optional and batched like the attribute of the same name:
        ``obstacles`` (E, H, W) bool, ``predator_pos`` (E, N, 2) and ``prey_pos`` (E, M, 2)
        int (row, col; a predator's top-left cell), ``prey_alive`` (E, M) bool, ``step_count``
        (E,) int in 0..max_steps-1. The result must be a legal state (every body inside the
        grid, none on an obstacle, no two overlapping); otherwise a ValueError names the
        world and the agent, and nothing changes. The feature memory (last actions and
        rewards) and the random streams' episode and step are kept as they are.
        """
        if self._needs_reset:
            raise RuntimeError("PursuitEnv.set_state was called before reset(); call env.reset() first.")
        cfg, E, N, M = self.config, self.num_envs, self.N, self.M
        H, W = cfg.height, cfg.width

        def value(given, current, shape, kind, name):
            if given is None:
                return current.cpu().numpy()
            a = given.detach().cpu().numpy() if isinstance(given, torch.Tensor) else np.asarray(given)
            if a.shape != shape:
                raise ValueError(f"set_state {name} must have shape {shape}, got {a.shape}")
            if kind == "bool" and a.dtype != np.bool_ or kind == "int" and a.dtype.kind not in "iu":
                raise ValueError(f"set_state {name} must be {'a bool' if kind == 'bool' else 'an integer'} array, "
                                 f"got dtype {a.dtype}")
            return a.astype(np.bool_ if kind == "bool" else np.int64)

        obst = value(obstacles, self.obstacles, (E, H, W), "bool", "obstacles")
        pred = value(predator_pos, self.predator_pos, (E, N, 2), "int", "predator_pos")
        prey = value(prey_pos, self.prey_pos, (E, M, 2), "int", "prey_pos")
        alive = value(prey_alive, self.prey_alive, (E, M), "bool", "prey_alive")
        steps = value(step_count, self.step_count, (E,), "int", "step_count")
        if ((steps < 0) | (steps >= cfg.max_steps)).any():
            raise ValueError(f"set_state step_count must lie in 0..{cfg.max_steps - 1}, got {steps.tolist()}")
        _check_bodies(cfg, obst, pred, prey, alive)

        xp = self._xp
        self._obstacles = xp.asarray(obst)
        cells = np.concatenate([pred, np.where(alive[..., None], prey, 0)], 1)
        self._cell = xp.asarray((cells[..., 0] + self._grid.pad) * self._grid.width + cells[..., 1] + self._grid.pad)
        self._prey_alive = xp.asarray(alive)
        self._all_alive = bool(alive.all()) and cfg.respawn_prey
        self._step_count = xp.asarray(steps)
        self._set_host_steps(steps.copy())
        self._draws.forget()
        self._refresh_static()

    def _world_seeds(self, seed):
        """(E,) int64 seeds of the worlds from an int s (s + e) or E ints; each must be in 0..SEED_LIMIT - 1."""
        E = self.num_envs
        if isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
            return self._xp.asarray(check_seed(seed, "reset seed", E) + np.arange(E))
        try:
            values = seed.tolist() if isinstance(seed, torch.Tensor) else list(seed)
        except TypeError:  # neither an integer nor a sequence (a float, a bool)
            values = None
        if values is None or len(values) != E or not all(is_int(v) and 0 <= v < SEED_LIMIT for v in values):
            raise ConfigError(f"reset seed={seed!r} is invalid: give an integer in 0..2**32 - {E}, or {E} integers "
                              "in 0..2**32 - 1 (one per world).")
        return self._xp.asarray(np.array(values, dtype=np.int64))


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
