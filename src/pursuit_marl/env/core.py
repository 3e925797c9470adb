"""The batched pursuit world: a shell around the rule book's pure functions (rules.py).

``PursuitEnv`` holds the worlds' state (a :class:`~pursuit_marl.env.state.WorldState`) and, for
each ``step``: checks the actions, takes the step's random draws, plays the rules
(``rules.step_rules``), observes, and resets the worlds that finished (auto-reset, written
once here). What the host knows about the worlds without reading device data
(``StepHints``: every prey in the game, the step counters) lets the rules skip work; they
give the same results without it. The contract (shapes, dtypes, auto-reset, random draws)
is docs/env-api.md.

The arrays are NumPy arrays for few worlds on the CPU and torch tensors otherwise
(arrays.py); the outputs are torch tensors either way. On NumPy arrays the moves and the
observations run as compiled loops where numba is installed (compiled.py): the same results
in fewer calls. Random draws are hashes of counters (draws.py, rng.py).
"""

from __future__ import annotations

import math
from typing import NamedTuple, Sequence

import numpy as np
import torch

from ..checks import is_int
from ..devices import check_device
from ..errors import ConfigError
from ..deprecations import module_getattr, renamed_attribute, warn_renamed
from ..rng import check_seed, hash_uniform
from . import draws
from .actions import checked_actions
from .arrays import host_array
from .config import PursuitConfig
from .kernels import KernelChoice, check_kernels, choose_kernels
from .rules import Observations, Rules, StepDraws, global_map, observe, start_episodes, step_rules
from .state import StepHints, WorldState, positioned, readable, seeds_per_world

__all__ = ["ReplayDraws", "Observations", "PursuitEnv", "StepInfo", "StepResult"]


class ReplayDraws(NamedTuple):
    """The random draws of one step as the world used them (``StepInfo.draws``), so that the reference world
    (reference.py) can replay the step: who moved first, and where captured prey reappeared."""

    priority: torch.Tensor  # (E, N+M) int64 permutation, larger = higher priority
    respawn_pos: torch.Tensor  # (E, M, 2) int64, -1 where the prey was not respawned


#: This module's old names (old -> (new, object)), served with a warning here and by pursuit_marl.env
RENAMED = {"Draws": ("ReplayDraws", ReplayDraws)}
__getattr__ = module_getattr(__name__, RENAMED)


class StepInfo(NamedTuple):
    hits_by_k: torch.Tensor  # (E, 8) int64: prey hit by exactly k predators, k = 1..8
    captures: torch.Tensor  # (E,) int64
    final_obs: Observations  # observation at the end of the step, before any auto-reset
    draws: ReplayDraws
    captured: torch.Tensor  # (E, M) bool: prey captured this step
    prey_hits: torch.Tensor  # (E, M) int64: the predators whose attack hit each prey this step (its k)
    strike_room: torch.Tensor  # (E, M) int64: the most predators that could strike each prey where it stood
    final_global_map: torch.Tensor | None = None  # (E, 3, H, W) global_map() before any auto-reset, if record_final_map
    final_state = renamed_attribute("StepInfo", "final_state", "final_global_map")


class StepResult(NamedTuple):
    obs: Observations  # after auto-reset
    predator_rewards: torch.Tensor  # (E, N) float32
    prey_rewards: torch.Tensor  # (E, M) float32
    terminated: torch.Tensor  # (E,) bool
    truncated: torch.Tensor  # (E,) bool
    info: StepInfo


class PursuitEnv:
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
        #: set True to get ``info.final_global_map`` (the global map before auto-reset) from every step
        self.record_final_map = False
        self.seed = seed
        self.N, self.M = cfg.num_predators, cfg.num_prey
        self.rules = rules = Rules(cfg, E, kernels, self.device)
        self._xp = rules.xp
        self._draws = draws.StepDrawCache(rules.xp, rules.streams, self.N, self.M, cfg.prey_speed, cfg.max_steps, E)
        self._hints = StepHints(all_alive=True, sync_free=kernels.sync_free)
        self._hints.set_steps(np.zeros(E, np.int64))
        self._state = rules.empty_state(rules.xp.asarray(seed + np.arange(E)))
        self._needs_reset = True

    # ------------------------------------------------------------------ public API
    @property
    def world_state(self) -> WorldState:
        """The current state, every field as a new torch tensor (changing it changes nothing in the world)."""
        xp = self._xp
        return WorldState(*(xp.torch(xp.copy(x)) for x in self._state))

    def reset(self, seed: int | Sequence[int] | torch.Tensor | None = None) -> Observations:
        """Reset every world. ``seed`` an int s: world e is seeded ``s + e``; a sequence or tensor of E
        ints: world e is seeded ``seed[e]`` (how a run group plays each of its runs' worlds as that
        run alone would); None: the seeds of the last reset (at first, the constructor's seed + e)."""
        xp = self._xp
        if seed is not None:
            seeds = seeds_per_world(seed, self.num_envs)
            self._state = self._state._replace(seeds=xp.asarray(seeds))
            self.seed = int(seeds[0])
        self._state = self._state._replace(episode=xp.full((self.num_envs,), -1, xp.int64))  # new ones are number 0
        self._start_episodes(xp.full((self.num_envs,), True, xp.bool_), np.arange(self.num_envs))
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
        xp, rules, hints = self._xp, self.rules, self._hints
        actions = checked_actions(predator_actions, prey_actions, (self.num_envs, self.N, self.M), self.kernels,
                                  self.device, rules.tables.action_count, xp)  # (E, A)
        step_draws = StepDraws(*self._draws.values(self._state.world_key, self._state.step_count, hints.steps))
        self._state, out = step_rules(rules, self._state, actions, step_draws, hints)
        self._draws.advance()
        hints.advance()
        if not self.config.respawn_prey:  # a game can end early: prey leave for good
            hints.all_alive = False
        final_obs = obs = observe(rules, self._state, hints)
        final_map = global_map(rules, self._state) if self.record_final_map else None
        # auto-reset: the worlds that finished start their next episode now
        done, rows = self._finished(out.terminated | out.truncated)
        if rows is None or len(rows):
            self._start_episodes(done, rows)
            fresh = observe(rules, self._state, hints)
            obs = Observations(*(xp.where(done.reshape(-1, *[1] * (a.ndim - 1)), a, b) for a, b in zip(fresh, final_obs)))
        as_out = self._xp.torch if as_tensors else _same  # the outputs are made once, in the type asked for
        some_reset = final_obs is not obs
        obs = Observations(*map(as_out, obs))
        final_obs = Observations(*map(as_out, final_obs)) if some_reset else obs
        info = StepInfo(as_out(out.hits_by_k), as_out(out.captured.sum(1)), final_obs,
                        ReplayDraws(as_out(step_draws.priority), as_out(out.respawn_pos)), as_out(out.captured),
                        as_out(out.prey_hits), as_out(out.strike_room), None if final_map is None else as_out(final_map))
        return StepResult(obs, as_out(out.predator_rewards), as_out(out.prey_rewards), as_out(out.terminated),
                          as_out(out.truncated), info)

    def observe(self) -> Observations:
        """Both teams' observations of the current state."""
        return Observations(*map(self._xp.torch, self.observe_arrays()))

    def observe_arrays(self) -> Observations:
        """:meth:`observe` in the world's own arrays (as :meth:`step_arrays` gives them)."""
        return observe(self.rules, self._state, self._hints)

    def global_map(self) -> torch.Tensor:
        """The global map (the global-state observation), (E, 3, H, W) uint8: channels obstacle, predator body
        cells, prey. (The world's state itself is :attr:`world_state`.)"""
        return self._xp.torch(global_map(self.rules, self._state))

    def state(self) -> torch.Tensor:
        """The earlier name of :meth:`global_map` (deprecated)."""
        warn_renamed("PursuitEnv.state()", "PursuitEnv.global_map()")
        return self.global_map()

    record_final_state = renamed_attribute("PursuitEnv", "record_final_state", "record_final_map")

    def uniform(self, stream: int, shape_tail: tuple[int, ...]) -> torch.Tensor:
        """Deterministic uniforms in [0, 1) of shape (E, *shape_tail) for this step and stream."""
        return hash_uniform(self._xp.torch(self.uniform_keys(stream, math.prod(shape_tail)))).view(
            self.num_envs, *shape_tail)

    def uniform_keys(self, stream: int, n: int):
        """(E, n) the 32-bit keys behind :meth:`uniform` (in the world's own arrays)."""
        key = self._draws.values(self._state.world_key, self._state.step_count, self._hints.steps)[0]  # this step's
        return self.rules.streams.keys(key, draws.USER_STREAMS + int(stream), n)

    # ------------------------------------------------------------------ the state in the rule book's terms
    @property
    def obstacles(self) -> torch.Tensor:
        """(E, H, W) bool obstacle cells."""
        return readable(self.rules, self._state, "obstacles")

    @property
    def predator_pos(self) -> torch.Tensor:
        """(E, N, 2) int64 (row, col) of each predator's top-left body cell."""
        return readable(self.rules, self._state, "predator_pos")

    @property
    def prey_pos(self) -> torch.Tensor:
        """(E, M, 2) int64 (row, col) of each prey (unspecified for prey not in the game)."""
        return readable(self.rules, self._state, "prey_pos")

    @property
    def prey_alive(self) -> torch.Tensor:
        """(E, M) bool: the prey is in the game."""
        return readable(self.rules, self._state, "prey_alive")

    @property
    def step_count(self) -> torch.Tensor:
        """(E,) int64 steps taken in each world's current episode."""
        return readable(self.rules, self._state, "step_count")

    @property
    def episode_index(self) -> torch.Tensor:
        """(E,) int64 episodes each world has begun since reset, counting from 0."""
        return readable(self.rules, self._state, "episode_index")

    def set_state(self, *, obstacles=None, predator_pos=None, prey_pos=None, prey_alive=None, step_count=None) -> None:
        """Set parts of the state of every world (for tests, scenarios and adapters).

        Each argument is optional and batched like the attribute of the same name:
        ``obstacles`` (E, H, W) bool, ``predator_pos`` (E, N, 2) and ``prey_pos`` (E, M, 2)
        int (row, col; a predator's top-left cell), ``prey_alive`` (E, M) bool, ``step_count``
        (E,) int in 0..max_steps-1. The result must be a legal state (every body inside the
        grid, none on an obstacle, no two overlapping); otherwise a ValueError names the
        world and the agent, and nothing changes. The feature memory (last actions and
        rewards) and the random streams' episode and step are kept as they are; the team's
        sightings (``obs_team_sightings``) start afresh from what the predators see now.
        """
        if self._needs_reset:
            raise RuntimeError("PursuitEnv.set_state was called before reset(); call env.reset() first.")
        self._state = positioned(self.rules, self._state, obstacles=obstacles, predator_pos=predator_pos,
                                 prey_pos=prey_pos, prey_alive=prey_alive, step_count=step_count)
        self._hints.all_alive = bool(host_array(self._state.prey_alive).all()) and self.config.respawn_prey
        self._hints.set_steps(host_array(self._state.step_count).copy())
        self._draws.forget()

    # ------------------------------------------------------------------ auto-reset and what the host knows
    def _start_episodes(self, mask, rows) -> None:
        """New episodes in the worlds of ``mask`` (rules.start_episodes), and what the host then knows."""
        self._state = start_episodes(self.rules, self._state, mask, rows)
        E, hints = self.num_envs, self._hints
        if rows is not None:
            if hints.steps is not None:
                steps = hints.steps.copy()
                steps[rows] = 0
                hints.set_steps(steps)
            self._draws.redraw_rows(rows, self._state.world_key, self._state.step_count)
            if len(rows) == E:  # every world starts afresh: all that the host knows holds
                hints.all_alive = True
                hints.set_steps(np.zeros(E, np.int64))
                self._draws.forget()

    def _finished(self, done):
        """(done, rows): the worlds that start a new episode, as a mask and, where the host knows
        them, as host indices (rows None: every world's new layout is drawn and taken where done
        holds, which reads nothing on the host)."""
        max_steps, hints = self.config.max_steps, self._hints
        if hints.steps is not None and self.config.respawn_prey:  # only truncations: the counters say
            if hints.most < max_steps:
                return done, ()
            if not self.kernels.sync_free:
                return done, np.nonzero(hints.steps >= max_steps)[0]
            hints.set_steps(np.where(hints.steps >= max_steps, 0, hints.steps))
            self._draws.forget()
            return done, None
        if self.kernels.sync_free:  # terminations are known on the device only
            hints.set_steps(None)
            return done, None
        return done, np.nonzero(host_array(done))[0]


def _same(x):
    return x
