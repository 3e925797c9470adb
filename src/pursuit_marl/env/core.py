"""The batched pursuit world: E copies of the rule book stepped together.

The state is explicit (as in JaxMARL's environments): per world the obstacle grid,
every body's cell, which prey are in the game, the step and episode counters, the
world's seed, and each agent's last action and reward (for the features). ``step``
reads in the rule book's order (docs/environment.md): attacks, rewards, captures,
moves, then the counter and the observations, and ends with the auto-reset of
finished worlds. The contract (shapes, dtypes, auto-reset, random draws) is
docs/env-api.md.

Bodies are kept as flat indices into a padded grid (geometry.PaddedGrid), so the
kernels (kernels.py) resolve attacks, moves and views with additions and table
lookups. The arrays are NumPy arrays for few worlds on the CPU and torch tensors
otherwise (arrays.py); the outputs are torch tensors either way. On NumPy arrays
the moves and the observations run as compiled loops where numba is installed
(compiled.py): the same results in fewer calls. Random draws
are hashes of counters (draws.py, rng.py).
"""

from __future__ import annotations

import math
from typing import NamedTuple, Sequence

import numpy as np
import torch

from ..checks import is_int
from ..devices import check_device
from ..errors import ConfigError
from ..rng import check_seed, hash_uniform, step_key, world_key
from . import draws, geometry
from .actions import checked_actions
from .arrays import arrays_for, host_array
from .config import MAX_HITS_K, NUM_PREDATOR_ACTIONS, NUM_PREY_ACTIONS, PursuitConfig
from .kernels import (JointViewTables, KernelChoice, KernelTables, ViewTables, attack_hits, check_kernels,
                      choose_kernels, compiled_observer, move_kernel, views, views_joint)
from .state import StateEditor


class Observations(NamedTuple):
    """Each team's views (uint8 0/1, channels first) and feature vectors (float32)."""

    predator_view: torch.Tensor  # (E, N, C, h, w)
    predator_features: torch.Tensor  # (E, N, F)
    prey_view: torch.Tensor  # (E, M, C, hp, wp)
    prey_features: torch.Tensor  # (E, M, Fp)


class Draws(NamedTuple):
    """The random draws of one step, exposed so the reference world can replay them."""

    priority: torch.Tensor  # (E, N+M) int64 permutation, larger = higher priority
    respawn_pos: torch.Tensor  # (E, M, 2) int64, -1 where the prey was not respawned


class StepInfo(NamedTuple):
    hits_by_k: torch.Tensor  # (E, 8) int64: prey hit by exactly k predators, k = 1..8
    captures: torch.Tensor  # (E,) int64
    final_obs: Observations  # observation at the end of the step, before any auto-reset
    draws: Draws
    captured: torch.Tensor  # (E, M) bool: prey captured this step
    final_state: torch.Tensor | None = None  # (E, 3, H, W) state() before any auto-reset, if env.record_final_state


class StepResult(NamedTuple):
    obs: Observations  # after auto-reset
    predator_rewards: torch.Tensor  # (E, N) float32
    prey_rewards: torch.Tensor  # (E, M) float32
    terminated: torch.Tensor  # (E,) bool
    truncated: torch.Tensor  # (E,) bool
    info: StepInfo


class PursuitEnv(StateEditor):
    """E pursuit worlds stepped together.

    Args:
        config: the rule book's settings (a validated :class:`PursuitConfig`).
        num_envs: E, the number of worlds, >= 1.
        device: torch device of all outputs: "cpu" or "cuda[:i]".
        seed: world e uses seed ``seed + e`` (each below 2**32, :data:`pursuit_marl.rng.SEED_LIMIT`);
            ``reset(seed=...)`` re-seeds.
        kernels: which implementation steps the worlds (:class:`kernels.KernelChoice`);
            None picks the quickest for the size and device. Every choice gives the same results.

    ``step(predator_actions_EN, prey_actions_EM)`` takes integer actions (predators
    0..16, prey 0..8) and returns a :class:`StepResult`. A world whose step ends
    terminated or truncated is reset inside that same call: ``result.obs`` is the new
    episode's first observation and ``result.info.final_obs`` the finished episode's
    last one (identical to ``obs`` for worlds that did not finish). Rewards, flags and
    info always describe the step just played.
    """

    def __init__(self, config: PursuitConfig, num_envs: int = 1, device: str | torch.device = "cpu", seed: int = 0,
                 *, kernels: KernelChoice | None = None):
        if not isinstance(config, PursuitConfig):
            raise ConfigError(f"PursuitEnv needs a PursuitConfig, got {type(config).__name__}")
        if not is_int(num_envs) or num_envs < 1:
            raise ConfigError(f"PursuitEnv num_envs={num_envs!r} is invalid: it must be an integer >= 1.")
        seed = check_seed(seed, "PursuitEnv seed", num_envs)
        self.device = check_device(device, "PursuitEnv device")
        self.config = cfg = config
        self.num_envs = E = num_envs
        self.kernels = kernels = kernels or choose_kernels(cfg, E, self.device.type)
        check_kernels(kernels, cfg, self.device)
        #: set True to get ``info.final_state`` (the global state before auto-reset) from every step
        self.record_final_state = False
        self.seed = seed
        self.N, self.M = N, M = cfg.num_predators, cfg.num_prey
        self._xp = xp = arrays_for(kernels.arrays, self.device)
        self._grid = grid = geometry.PaddedGrid(cfg.height, cfg.width, max(cfg.predator_view_radius, cfg.prey_view_radius) + 1)
        self._tables = KernelTables(cfg, grid, xp, E)
        self._predator_views = ViewTables(grid, cfg.predator_view_radius, cfg.predator_size, 1, xp, E, N)
        self._prey_views = ViewTables(grid, cfg.prey_view_radius, 1, 2, xp, E, M)
        self._joint_views = JointViewTables([self._predator_views, self._prey_views], xp, E) if kernels.views == "joint" else None
        self._move = move_kernel(kernels.moves)
        self._streams = draws.Streams(xp)
        HW = cfg.height * cfg.width
        for stream, n in ((draws.PRIORITY, N + M), (draws.RESPAWN, HW), (draws.CELLS, HW), (draws.PREDATORS_2X2, N * HW)):
            self._streams.prepare(stream, n)
        self._draws = draws.StepDraws(xp, self._streams, N, M, cfg.prey_speed, cfg.max_steps, E)
        rows_cols = grid.rows_cols()
        self._rows_cols = xp.asarray(rows_cols.numpy())  # flat cell -> (row, col)
        position = rows_cols.to(torch.float32) / torch.tensor([float(cfg.height - 1), float(cfg.width - 1)])
        self._position_feature = xp.asarray(position.numpy())  # flat cell -> (row/(H-1), col/(W-1)), float32
        index = torch.where(grid.inside(), rows_cols[:, 0] * cfg.width + rows_cols[:, 1], HW)
        self._cell_index = xp.asarray(index.numpy())  # flat cell -> r*W + c (padding: HW)
        self._flat_of_cell = xp.asarray(grid.of_cells().numpy())
        self._outside = xp.asarray((~grid.inside()).numpy())
        self._one_hot = {team: xp.asarray(torch.cat([torch.eye(n), torch.zeros(1, n)]).numpy())  # row -1: none yet
                         for team, n in (("predator", NUM_PREDATOR_ACTIONS), ("prey", NUM_PREY_ACTIONS))}
        self._agent_index = {team: xp.asarray(np.broadcast_to(np.eye(n, dtype=np.float32), (E, n, n)).copy())
                             for team, n in (("predator", N), ("prey", M))}
        self._observer = None if kernels.views != "compiled" else compiled_observer(
            cfg, E, self._tables, (self._predator_views, self._prey_views),
            {team: index[0] for team, index in self._agent_index.items()}, self._one_hot, self._position_feature)
        self._k_range = xp.asarray(np.arange(1, MAX_HITS_K + 1))
        self._no_respawn = xp.full((E, M, 2), -1, xp.int64)  # respawn_pos of a step without respawns
        t = np.arange(cfg.max_steps + 1, dtype=np.float64)  # sub-steps of a step by its counter (host)
        self._substeps_at = np.maximum(1, np.floor((t + 1) * cfg.prey_speed) - np.floor(t * cfg.prey_speed)).astype(np.int64)
        # the state (filled by reset)
        self._seeds = xp.asarray(seed + np.arange(E))
        self._episode = xp.zeros(E, xp.int64)
        self._step_count = xp.zeros(E, xp.int64)
        self._set_host_steps(np.zeros(E, np.int64))
        self._world_key = world_key(self._seeds, self._episode)
        self._obstacles = xp.zeros((E, cfg.height, cfg.width), xp.bool_)
        self._cell = xp.full((E, N + M), grid.first, xp.int64)
        self._prey_alive = xp.full((E, M), True, xp.bool_)
        self._all_alive = True  # known on the host: every prey is in the game (then some work is skipped)
        self._last_action = {"predator": xp.full((E, N), -1, xp.int64), "prey": xp.full((E, M), -1, xp.int64)}
        self._last_reward = {"predator": xp.zeros((E, N), xp.float32), "prey": xp.zeros((E, M), xp.float32)}
        self._refresh_static()
        self._needs_reset = True

    # ------------------------------------------------------------------ public API
    def reset(self, seed: int | Sequence[int] | torch.Tensor | None = None) -> Observations:
        """Reset every world. ``seed`` an int s: world e is seeded ``s + e``; a sequence or tensor of E
        ints: world e is seeded ``seed[e]`` (how a run group plays each of its runs' worlds as that
        run alone would); None: the seeds of the last reset (at first, the constructor's seed + e)."""
        if seed is not None:
            self._seeds = self._world_seeds(seed)
            self.seed = int(self._seeds[0])
        xp = self._xp
        self._episode = xp.full((self.num_envs,), -1, xp.int64)  # the new episodes are number 0
        self._start_episodes(xp.full((self.num_envs,), True, xp.bool_), np.arange(self.num_envs))
        self._draws.forget()
        self._needs_reset = False
        return self.observe()

    def step(self, predator_actions, prey_actions) -> StepResult:
        """Play one step in every world (see the class docstring for auto-reset)."""
        return self.step_arrays(predator_actions, prey_actions, as_tensors=True)

    def step_arrays(self, predator_actions, prey_actions, *, as_tensors: bool = False) -> StepResult:
        """:meth:`step` with every output in the world's own arrays (NumPy arrays when
        ``kernels.arrays == "numpy"``, else torch tensors): for adapters that want NumPy.
        ``as_tensors``: torch tensors (sharing the arrays' memory) instead, as :meth:`step` returns."""
        if self._needs_reset:
            raise RuntimeError("PursuitEnv.step was called before reset(); call env.reset() first.")
        xp, tables, cfg, N = self._xp, self._tables, self.config, self.N
        actions = checked_actions(predator_actions, prey_actions, (self.num_envs, N, self.M), self.kernels, self.device,
                                  tables.action_count, xp)  # (E, A)
        predator_actions, prey_actions = actions[:, :N], actions[:, N:]
        alive = self._prey_alive
        key, priority, wanted = self._draws.values(self._world_key, self._step_count, self._host_steps)

        # 1. Attacks, on the positions at the start of the step: k = distinct predators hitting each prey
        all_in = self._all_alive  # known on the host: every prey is in the game (less to mask)
        hit = attack_hits(xp, tables, self._cell[:, :N], self._cell[:, N:], predator_actions,
                          None if all_in else alive)  # (E, N, M)
        k = hit.sum(1)  # (E, M)
        # 2. Rewards, from the attack counts
        captured = k >= cfg.capture_threshold if all_in else alive & (k >= cfg.capture_threshold)
        predator_rewards = self._predator_rewards(predator_actions, hit, k, captured)
        prey_rewards = self._prey_rewards(k, captured)
        hits_by_k = (k[:, :, None] == self._k_range).sum(1)
        # 3. Captures: the captured prey leave the board before anyone moves
        self._prey_alive = alive & ~captured
        any_captured = True if self.kernels.sync_free else xp.any_host(captured)
        # 4. Moves, in one-cell sub-steps
        act = actions + tables.action_base
        everyone = all_in and not any_captured  # every prey still in the game for the moves
        present = None if everyone else xp.cat([xp.full((self.num_envs, N), True, xp.bool_), self._prey_alive], 1)
        self._cell = self._move(xp, tables, self._cell, xp.take(tables.move_step, act),
                                xp.take(tables.is_move, act) * wanted, priority, present, self._walls, self._substeps())
        respawn_pos = self._respawn(key, captured) if cfg.respawn_prey and any_captured else xp.copy(self._no_respawn)

        # 5. The counter advances; observations; worlds that finished start a new episode
        self._step_count = self._step_count + 1
        self._draws.advance()
        if self._host_steps is not None:
            self._host_steps, self._host_most = self._host_steps + 1, self._host_most + 1
        self._last_action = {"predator": predator_actions,
                             "prey": prey_actions if self._all_alive else xp.where(alive, prey_actions, -1)}
        self._last_reward = {"predator": predator_rewards, "prey": prey_rewards}
        truncated = self._step_count >= cfg.max_steps
        if cfg.respawn_prey:  # the game never ends early
            terminated = xp.full((self.num_envs,), False, xp.bool_)
        else:
            terminated = ~self._prey_alive.any(1)
            truncated = truncated & ~terminated
            self._all_alive = False
        final_obs = obs = self._observe_arrays()
        final_state = self._state_array() if self.record_final_state else None
        done, rows = self._finished(terminated | truncated)
        if rows is None or len(rows):
            self._start_episodes(done, rows)
            fresh = self._observe_arrays()
            obs = Observations(*(xp.where(done.reshape(-1, *[1] * (a.ndim - 1)), a, b) for a, b in zip(fresh, final_obs)))
        out = self._xp.torch if as_tensors else _same  # the outputs are made once, in the type asked for
        some_reset = final_obs is not obs
        obs = Observations(*map(out, obs))
        final_obs = Observations(*map(out, final_obs)) if some_reset else obs
        info = StepInfo(out(hits_by_k), out(captured.sum(1)), final_obs, Draws(out(priority), out(respawn_pos)),
                        out(captured), None if final_state is None else out(final_state))
        return StepResult(obs, out(predator_rewards), out(prey_rewards), out(terminated), out(truncated), info)

    def observe(self) -> Observations:
        """Both teams' observations of the current state."""
        return Observations(*map(self._xp.torch, self._observe_arrays()))

    def _observe_arrays(self) -> Observations:
        xp, N, E, L = self._xp, self.N, self.num_envs, self._grid.size
        if self._observer is not None:  # the same, in one compiled call (compiled.py)
            return Observations(*self._observer.observe(self._cell, self._prey_alive, self._view_source,
                                                        self._last_action, self._last_reward))
        predators, prey = self._cell[:, :N], self._cell[:, N:]
        alive = self._prey_alive
        # every body cell as channel base + flat cell (kernels.ViewTables); prey out of the game go nowhere
        tables = self._tables
        body_source = self._cell[:, tables.body_agent] + tables.body_source_offset  # (E, J)
        if not self._all_alive:
            body_source[:, -self.M :] = xp.where(alive, body_source[:, -self.M :], 5 * L)
        predator_window, prey_window = self._predator_views.window, self._prey_views.window
        if self._joint_views is None:
            predator_view = views(xp, self._predator_views, self._view_source, predators, body_source)
            prey_view = views(xp, self._prey_views, self._view_source, prey, body_source)
        else:
            flat = views_joint(xp, self._joint_views, self._view_source, self._cell, body_source)
            predator_view, prey_view = flat[: self._joint_views.split], flat[self._joint_views.split :]
        predator_view = predator_view.reshape(E, N, 4, predator_window, predator_window)
        prey_view = prey_view.reshape(E, self.M, -1)
        predator_features = self._features("predator", predators)
        prey_features = self._features("prey", prey)
        if not self._all_alive:  # prey out of the game see nothing and have all-zero features
            prey_view = prey_view * alive[:, :, None]
            prey_features = prey_features * alive[:, :, None]
        prey_view = prey_view.reshape(E, self.M, 4, prey_window, prey_window)
        return Observations(predator_view, predator_features, prey_view, prey_features)

    def state(self) -> torch.Tensor:
        """Global state (E, 3, H, W) uint8: channels obstacle, predator body cells, prey."""
        return self._xp.torch(self._state_array())

    def _state_array(self):
        xp, E, cfg = self._xp, self.num_envs, self.config
        HW = cfg.height * cfg.width
        st = xp.zeros((E, 3, HW + 1), xp.uint8)  # + a sink cell for prey out of the game
        st[:, 0, :HW] = xp.astype(self._obstacles.reshape(E, HW), xp.uint8)
        world = xp.arange(E)[:, None]
        st[world, 1, xp.take(self._cell_index, (self._cell[:, : self.N, None] + self._tables.body_cells).reshape(E, -1))] = 1
        st[world, 2, xp.where(self._prey_alive, xp.take(self._cell_index, self._cell[:, self.N:]), HW)] = 1
        return xp.copy(st[:, :, :HW]).reshape(E, 3, cfg.height, cfg.width)

    def uniform(self, stream: int, shape_tail: tuple[int, ...]) -> torch.Tensor:
        """Deterministic uniforms in [0, 1) of shape (E, *shape_tail) for this step and stream."""
        return hash_uniform(self._xp.torch(self.uniform_keys(stream, math.prod(shape_tail)))).view(
            self.num_envs, *shape_tail)

    def uniform_keys(self, stream: int, n: int):
        """(E, n) the 32-bit keys behind :meth:`uniform` (in the world's own arrays)."""
        key = self._draws.values(self._world_key, self._step_count, self._host_steps)[0]  # this step's key
        return self._streams.keys(key, draws.USER_STREAMS + int(stream), n)

    # ------------------------------------------------------------------ rewards (rule book, "Rewards")
    def _predator_rewards(self, actions, hit, k, captured):
        """(E, N) float32 reward of each predator."""
        xp, cfg = self._xp, self.config
        if cfg.reward_mode == "graded":
            # +k for each prey it hits, where k predators hit that prey this step
            reward = xp.astype((hit * k[:, None, :]).sum(2), xp.float32)
        else:
            # capture_reward for each capture it takes part in; move_penalty for choosing a move
            reward = xp.astype((hit & captured[:, None, :]).sum(2), xp.float32) * cfg.capture_reward
            reward = reward + xp.astype(xp.take(self._tables.predator_is_move, actions), xp.float32) * cfg.move_penalty
        if cfg.attack_miss_penalty != 0.0:  # both modes: an attack that hits no prey
            reward = reward + xp.astype((actions >= 9) & ~hit.any(2), xp.float32) * cfg.attack_miss_penalty
        return reward

    def _prey_rewards(self, k, captured):
        """(E, M) float32: -k when hit by k predators, plus prey_capture_penalty when captured."""
        xp = self._xp
        return -xp.astype(k, xp.float32) + xp.astype(captured, xp.float32) * self.config.prey_capture_penalty

    # ------------------------------------------------------------------ parts of a step
    def _substeps(self) -> int:
        """Movement sub-steps this step: the most cells any prey may cover (1 for predators)."""
        if self._host_steps is None:
            return max(1, math.ceil(self.config.prey_speed))
        if self._host_uniform:
            return int(self._substeps_at[self._host_most])
        return int(self._substeps_at[self._host_steps].max())

    def _set_host_steps(self, steps) -> None:
        """The worlds' step counters as known on the host (a NumPy array), or None where unknown."""
        self._host_steps = steps
        if steps is not None:
            self._host_most, self._host_uniform = int(steps.max()), bool((steps == steps[0]).all())

    def _respawn(self, key, captured):
        """Put each captured prey on a distinct uniformly random free cell (end of the step); returns
        (E, M, 2) the cells, -1 for the prey not respawned."""
        xp, E, N, cfg = self._xp, self.num_envs, self.N, self.config
        HW = cfg.height * cfg.width
        rows = xp.arange(E) if self.kernels.sync_free else xp.asarray(np.nonzero(host_array(captured.any(1)))[0])
        cell, alive = self._cell[rows], self._prey_alive[rows]
        occupied = xp.cat([self._obstacles[rows].reshape(-1, HW), xp.zeros((len(rows), 1), xp.bool_)], 1)
        world = xp.arange(len(rows))[:, None]
        occupied[world, xp.take(self._cell_index, (cell[:, :N, None] + self._tables.body_cells).reshape(len(rows), -1))] = True
        occupied[world, xp.where(alive, xp.take(self._cell_index, cell[:, N:]), HW)] = True
        new = draws.respawn_cells(xp, self._streams, key[rows], occupied[:, :HW], captured[rows])
        caught = captured[rows]
        cell[:, N:] = xp.where(caught, xp.take(self._flat_of_cell, new), cell[:, N:])
        self._cell = xp.copy(self._cell)
        self._cell[rows] = cell
        self._prey_alive = self._prey_alive | captured
        pos = xp.full((E, self.M, 2), -1, xp.int64)
        pos[rows] = xp.where(caught[:, :, None], xp.stack([new // cfg.width, new % cfg.width], 2), -1)
        return pos

    def _finished(self, done):
        """(done, rows): the worlds that start a new episode, as a mask and, where the host knows
        them, as host indices (rows None: every world's new layout is drawn and taken where done
        holds, which reads nothing on the host)."""
        max_steps = self.config.max_steps
        if self._host_steps is not None and self.config.respawn_prey:  # only truncations: the counters say
            if self._host_most < max_steps:
                return done, ()
            if not self.kernels.sync_free:
                return done, np.nonzero(self._host_steps >= max_steps)[0]
            self._set_host_steps(np.where(self._host_steps >= max_steps, 0, self._host_steps))
            self._draws.forget()
            return done, None
        if self.kernels.sync_free:  # terminations are known on the device only
            self._set_host_steps(None)
            return done, None
        return done, np.nonzero(host_array(done))[0]

    def _features(self, team: str, cells):
        """(E, n, F) float32: [one-hot index in team | one-hot last action | last reward | position]."""
        cfg, xp = self.config, self._xp
        parts = [self._agent_index[team]] if cfg.obs_agent_index else []
        if cfg.obs_last_action:
            parts.append(xp.rows(self._one_hot[team], self._last_action[team]))
        if cfg.obs_last_reward:
            parts.append(self._last_reward[team][:, :, None])
        if cfg.obs_position:
            parts.append(xp.rows(self._position_feature, cells))
        return xp.cat(parts, 2) if parts else xp.zeros((self.num_envs, cells.shape[1], 0), xp.float32)

    # ------------------------------------------------------------------ episodes
    def _start_episodes(self, mask, rows) -> None:
        """New episodes in the worlds of ``mask`` (E,) bool: the next episode index, a new layout,
        counters and feature memory cleared. ``rows``: those worlds as host indices, or None (then
        the layout is drawn for every world and taken where mask holds: no host read)."""
        xp, cfg, E, N = self._xp, self.config, self.num_envs, self.N
        self._episode = self._episode + mask
        self._world_key = xp.where(mask, world_key(self._seeds, self._episode), self._world_key)
        self._step_count = xp.where(mask, 0, self._step_count)
        idx = xp.arange(E) if rows is None else xp.asarray(rows, xp.int64)
        obstacles, predators, prey = draws.placement(xp, self._streams, step_key(self._world_key[idx], 0), cfg, len(idx))
        cells = xp.take(self._flat_of_cell, xp.cat([predators, prey], 1))
        if rows is None:
            self._obstacles = xp.where(mask[:, None, None], obstacles.reshape(E, cfg.height, cfg.width), self._obstacles)
            self._cell = xp.where(mask[:, None], cells, self._cell)
        else:
            self._obstacles, self._cell = xp.copy(self._obstacles), xp.copy(self._cell)
            self._obstacles[idx] = obstacles.reshape(-1, cfg.height, cfg.width)
            self._cell[idx] = cells
            if self._host_steps is not None:
                steps = self._host_steps.copy()
                steps[rows] = 0
                self._set_host_steps(steps)
            self._draws.redraw_rows(rows, self._world_key, self._step_count)
        self._prey_alive = self._prey_alive | mask[:, None]
        if rows is not None and len(rows) == E:  # every world starts afresh: all that the host knows holds
            self._all_alive = True
            self._set_host_steps(np.zeros(E, np.int64))
            self._draws.forget()
        self._forget_last_actions(mask)
        self._refresh_static()

    def _forget_last_actions(self, mask) -> None:
        """Clear the feature memory (last action: none yet, last reward 0) of the worlds in mask."""
        xp, m = self._xp, mask[:, None]
        self._last_action = {team: xp.where(m, -1, a) for team, a in self._last_action.items()}
        self._last_reward = {team: xp.where(m, 0.0, r) for team, r in self._last_reward.items()}

    def _refresh_static(self) -> None:
        """The per-world padded grids of what does not move: the view source [static | zeros]
        (E, 2L) uint8 and the walls of moves (E, L) bool ((E, 2L) with 2x2 anchors appended)."""
        xp, E, g = self._xp, self.num_envs, self._grid
        obstacle = xp.zeros((E, g.size), xp.bool_)
        obstacle[:, self._flat_of_cell] = self._obstacles.reshape(E, -1)
        wall = obstacle | self._outside
        if self.config.predator_size == 2:  # a 2x2 anchor is walled when any of its four cells is
            w2 = xp.copy(wall)
            w2[:, :-1] |= wall[:, 1:]
            w2[:, : -g.width] |= wall[:, g.width :]
            w2[:, : -g.width - 1] |= wall[:, g.width + 1 :]
            wall = xp.cat([wall, w2], 1)
        self._walls = wall
        self._view_source = xp.cat([xp.astype(obstacle | self._outside, xp.uint8), xp.zeros((E, g.size), xp.uint8)], 1)


def _same(x):
    return x
