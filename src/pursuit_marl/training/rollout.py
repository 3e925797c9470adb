"""The rollout loop: every game that is played - training, evaluation, rendering - is played here.

:func:`play_games` resets every world on its own seed and plays the paper's fixed-length
games: ``max_steps`` steps in which each team acts (learners epsilon-greedy, scripted
teams from the world's generator), the world steps, and the learning teams store the step
and make the updates the schedule asks for *during* the game:

- on-policy learners (A2C) update whenever their rollout of ``n_steps`` is full;
- replay learners with ``learn_every = k > 0`` update every k steps (after ``learning_starts``).

:func:`updates_after_game` is the paper's Algorithm 1 schedule for replay learners: after
each game, ``updates_per_episode`` batches (the paper: 1000).

Totals are per world and count each world's first game (a world whose game ends early
auto-resets and goes on, so that learners keep collecting; its later games are not counted).
"""

from __future__ import annotations

from typing import Callable, NamedTuple, Sequence

import torch

from ..env import PursuitEnv
from .config import TrainConfig
from .teams import LearningTeam, Team


class GameTotals(NamedTuple):
    """Per-world totals of each world's first game (W worlds, N predators), on the CPU."""

    returns: torch.Tensor  # (W, N) float64: each predator's return
    prey_returns: torch.Tensor  # (W,) float64: the prey team's return
    captures: torch.Tensor  # (W,) int64
    hits: torch.Tensor  # (W, 8) int64: prey hit by exactly k predators, k = 1..8
    steps: torch.Tensor  # (W,) int64: the game's length


class Snapshot(NamedTuple):
    """The drawable state of the worlds (what :func:`~pursuit_marl.env.render.render_frame` reads)."""

    config: object
    obstacles: torch.Tensor
    predator_pos: torch.Tensor
    prey_pos: torch.Tensor
    prey_alive: torch.Tensor


#: ``on_step(before, predator_actions, prey_actions, res, t, returns, captures)``, called after step t with
#: the state the step started from (a :class:`Snapshot`: where its attacks were resolved), its actions,
#: its StepResult and the totals including it ((W, N) returns, (W,) captures): rendering draws frames.
StepHook = Callable[[Snapshot, torch.Tensor, torch.Tensor, object, int, torch.Tensor, torch.Tensor], None]


def play_games(env: PursuitEnv, predators: Team, prey: Team, seeds: Sequence[int] | torch.Tensor,
               epsilon: float = 0.0, config: TrainConfig | None = None, stop_when_done: bool = False,
               on_step: StepHook | None = None) -> GameTotals:
    """Play one game in every world (world w seeded ``seeds[w]``); see the module docstring.

    ``epsilon``: the learners' exploration (frozen teams play greedily). ``config``: the run's
    schedule for updates during the game (None: no updates during the game). ``stop_when_done``:
    stop once every world's first game is over (evaluation, rendering) instead of playing all
    ``max_steps`` steps. ``on_step`` is called after each step (see :data:`StepHook`).
    """
    obs = env.reset(seed=seeds)
    teams = (predators, prey)
    for team in teams:
        team.start_episode()
    learners = [team for team in teams if isinstance(team, LearningTeam) and team.learning]
    needs_map = any(team.needs_global_map for team in teams)  # to act on it, or to learn from it
    learners_need_map = any(team.needs_global_map for team in learners)  # the next and final maps, to learn
    env.record_final_map = learners_need_map
    W, N, dev = env.num_envs, env.config.num_predators, env.device
    returns = torch.zeros(W, N, dtype=torch.float64, device=dev)
    prey_returns = torch.zeros(W, dtype=torch.float64, device=dev)
    captures = torch.zeros(W, dtype=torch.int64, device=dev)
    hits = torch.zeros(W, 8, dtype=torch.int64, device=dev)
    steps = torch.zeros(W, dtype=torch.int64, device=dev)
    playing = torch.ones(W, dtype=torch.bool, device=dev)
    for t in range(env.config.max_steps):
        global_map = env.global_map() if needs_map else None
        predator_actions = predators.act(env, obs, epsilon, global_map)
        prey_actions = prey.act(env, obs, epsilon, global_map)
        before = None if on_step is None else Snapshot(env.config, env.obstacles, env.predator_pos, env.prey_pos,
                                                        env.prey_alive)  # copies: the env's readers copy
        res = env.step(predator_actions, prey_actions)
        next_map = env.global_map() if learners_need_map else None
        for team, actions in ((predators, predator_actions), (prey, prey_actions)):
            team.observe(obs, actions, res, global_map, next_map)
        for team in learners:
            if config is not None and _update_due(team, config):
                team.update()
        returns += res.predator_rewards.double() * playing[:, None]
        prey_returns += res.prey_rewards.double().sum(1) * playing
        captures += res.info.captures * playing
        hits += res.info.hits_by_k * playing[:, None]
        steps += playing
        if on_step is not None:
            on_step(before, predator_actions, prey_actions, res, t, returns, captures)
        playing &= ~(res.terminated | res.truncated)
        obs = res.obs
        if stop_when_done and not bool(playing.any()):
            break
    return GameTotals(returns.cpu(), prey_returns.cpu(), captures.cpu(), hits.cpu(), steps.cpu())


def _update_due(team: LearningTeam, config: TrainConfig) -> bool:
    """Whether a learning team updates after this step (on-policy: a full rollout; replay: learn_every)."""
    if team.on_policy:
        return team.learner.ready()
    k = config.learn_every
    return k > 0 and team.steps >= config.learning_starts and team.steps % k == 0


def updates_after_game(team: LearningTeam, config: TrainConfig) -> None:
    """Algorithm 1's per-episode schedule: ``updates_per_episode`` batches after each game (replay learners)."""
    if team.learning and not team.on_policy and config.learn_every == 0 and team.steps >= config.learning_starts:
        for _ in range(config.updates_per_episode):
            team.update()
