"""The two sides of a game as the training loop sees them: a scripted team or a learning team.

A team picks its own observations out of the world's, acts for all E worlds at
once, and (if it learns) stores each step and updates on its schedule. The loop
treats predators and prey alike, which is how prey can learn too.
"""

from __future__ import annotations

from typing import Any

import torch

from ..env import NUM_PREDATOR_ACTIONS, NUM_PREY_ACTIONS, PursuitConfig
from ..env.policies import make_policy, scripted_actions
from ..errors import ConfigError
from ..learners.schedules import make_epsilon_schedule
from .config import DQN_ALGOS, TrainConfig

_EPS_REFERENCE_EPISODES = 500  # eps_scale: schedules are written for a 500-episode run and stretched to the run


def epsilon_schedule(config: TrainConfig):
    """The run's epsilon schedule, optionally stretched to its number of episodes."""
    if config.epsilon == "piecewise":
        points = tuple((float(b), float(e)) for b, e in config.eps_points)
        if config.eps_scale:
            points = tuple((b / _EPS_REFERENCE_EPISODES, e) for b, e in points)
            return make_epsilon_schedule("piecewise", points=points, total_episodes=config.episodes)
        return make_epsilon_schedule("piecewise", points=points)
    if config.eps_scale:
        return make_epsilon_schedule("exponential", eps0=config.eps_start, decay=config.eps_decay ** _EPS_REFERENCE_EPISODES,
                                     eps_min=config.eps_min, total_episodes=config.episodes)
    return make_epsilon_schedule("exponential", eps0=config.eps_start, decay=config.eps_decay, eps_min=config.eps_min)


def team_obs(obs, side: str) -> tuple[torch.Tensor, torch.Tensor]:
    if side == "predator":
        return obs.predator_view, obs.predator_features
    return obs.prey_view, obs.prey_features


class Team:
    """Interface of a side of the game (scripted teams implement only ``act``)."""

    side: str
    wants_state = False

    def start_episode(self) -> None:
        pass

    def act(self, env, obs, epsilon: float, state) -> torch.Tensor:
        raise NotImplementedError

    def observe(self, obs, actions, res, state, next_state, final_state=None) -> float | None:
        return None

    def end_of_episode(self, episode: int) -> float | None:
        return None

    def state_tensors(self) -> dict[str, torch.Tensor]:
        return {}

    def load_state_tensors(self, tensors: dict[str, torch.Tensor]) -> None:
        pass

    def describe(self) -> dict[str, Any]:
        return {"side": self.side}


class ScriptedTeam(Team):
    def __init__(self, name: str, side: str, world: PursuitConfig):
        make_policy(name, side, world)  # a clear error for an unknown name, now
        self.name, self.side = name, side

    def act(self, env, obs, epsilon, state):
        return scripted_actions(self.name, self.side, env, obs)

    def describe(self):
        return {"side": self.side, "scripted": self.name}


class LearningTeam(Team):
    """A learner (DQN family, DRQN or A2C) playing one side; frozen after ``train_episodes`` if given."""

    def __init__(self, side: str, learner, config: TrainConfig, train_episodes: int | None = None):
        self.side, self.learner, self.config = side, learner, config
        self.train_episodes = train_episodes
        self.frozen = False
        self.wants_state = bool(getattr(learner.config, "global_state", False))
        self.on_policy = bool(getattr(learner, "on_policy", False))
        self._steps = 0

    def start_episode(self) -> None:
        self.learner.break_streams()

    def act(self, env, obs, epsilon, state):
        view, feat = team_obs(obs, self.side)
        eps = 0.0 if self.frozen else epsilon
        kwargs = {"global_state": state} if self.wants_state else {}
        return self.learner.act(view, feat, eps, **kwargs)

    def observe(self, obs, actions, res, state, next_state, final_state=None):
        if self.frozen:
            if hasattr(self.learner, "reset_hidden"):  # recurrent: a world that reset starts from a zero state
                self.learner.reset_hidden(res.terminated | res.truncated)
            return None
        view, feat = team_obs(obs, self.side)
        nview, nfeat = team_obs(res.obs, self.side)
        fview, ffeat = team_obs(res.info.final_obs, self.side)
        rewards = res.predator_rewards if self.side == "predator" else res.prey_rewards
        kwargs = {}
        if self.wants_state:
            # next_state follows an auto-reset; a finished world bootstraps from its state before the reset
            kwargs = dict(global_state=state, next_global_state=next_state, final_global_state=final_state)
        self.learner.observe(view, feat, actions, rewards, res.terminated, res.truncated, nview, nfeat, fview, ffeat,
                             **kwargs)
        self._steps += res.terminated.numel()
        cfg = self.config
        if self.on_policy:
            if self.learner.ready():
                return _loss_value(self.learner.update())
            return None
        if cfg.learn_every > 0 and self._steps >= cfg.learning_starts and (self._steps // res.terminated.numel()) % cfg.learn_every == 0:
            return _loss_value(self.learner.update())
        return None

    def end_of_episode(self, episode: int):
        if self.frozen:
            return None
        result = None
        cfg = self.config
        if not self.on_policy and cfg.learn_every == 0 and self._steps >= cfg.learning_starts:
            total = None
            for _ in range(cfg.updates_per_episode):
                loss = self.learner.update()["td_loss"].mean()
                total = loss if total is None else total + loss
            if total is not None:
                result = float(total) / cfg.updates_per_episode
        if self.train_episodes is not None and episode + 1 >= self.train_episodes:
            self.frozen = True
        return result

    def state_tensors(self):
        out = {f"{self.side}.{k}": v for k, v in self.learner.state_dict().items()}
        out[f"{self.side}.counters.frozen"] = torch.tensor(int(self.frozen))
        out[f"{self.side}.counters.team_steps"] = torch.tensor(self._steps, dtype=torch.int64)
        return out

    def load_state_tensors(self, tensors):
        prefix = self.side + "."
        mine = {k[len(prefix):]: v for k, v in tensors.items() if k.startswith(prefix)}
        self.frozen = bool(int(mine.pop("counters.frozen")))
        self._steps = int(mine.pop("counters.team_steps"))
        self.learner.load_state_dict(mine)

    def describe(self):
        return {"side": self.side, "algo": self.config.algo, "frozen": self.frozen}


def _loss_value(out: dict) -> float:
    key = "td_loss" if "td_loss" in out else "loss"
    return float(out[key].mean())


def make_learner(config: TrainConfig, world: PursuitConfig, side: str, device, seed: int, num_envs: int | None = None,
                 algo: str | None = None, mode: str | None = None, replay_capacity: int | None = None):
    """The learner of one side of the game, built from the run's config."""
    algo = algo or config.algo
    mode = mode or config.mode
    E = num_envs or config.num_envs
    n = world.num_predators if side == "predator" else world.num_prey
    window = world.predator_window if side == "predator" else world.prey_window
    common = dict(num_agents=n, num_envs=E, view_shape=(4, window, window), feature_size=world.feature_size(side),
                  num_actions=NUM_PREDATOR_ACTIONS if side == "predator" else NUM_PREY_ACTIONS,
                  global_shape=(3, world.height, world.width) if (config.global_state and mode == "centralised") else None,
                  device=device, seed=seed)
    capacity = replay_capacity or config.replay_capacity
    if algo in DQN_ALGOS:
        from ..learners.dqn import DQNConfig, DQNLearner

        dqn = DQNConfig.preset(
            algo, mode=mode, global_state=common["global_shape"] is not None, torso=config.torso,
            hidden=tuple(config.hidden), dueling_agg=config.dueling_agg, lr=config.lr, gamma=config.gamma,
            batch_size=config.batch_size, target_update=config.target_update, grad_clip=config.grad_clip,
            loss=config.loss, replay_capacity=max(capacity, 3 * E * n), precision=config.precision,
        )
        return DQNLearner(dqn, **common)
    if algo == "drqn":
        from ..learners.drqn import make_drqn_learner

        return make_drqn_learner(config, mode=mode, replay_capacity=capacity, **common)
    if algo == "a2c":
        from ..learners.a2c import make_a2c_learner

        return make_a2c_learner(config, mode=mode, **common)
    raise ConfigError(f"unknown algo {algo!r}")


def build_teams(config: TrainConfig, world: PursuitConfig, device, num_envs: int | None = None,
                for_play: bool = False) -> list[Team]:
    """The predator and prey teams of a run. ``for_play`` builds them with minimal replay (evaluation, rendering)."""
    cap = 1 if for_play else None  # make_learner raises tiny capacities to 3 slots per stream
    if config.team == "prey":
        prey_learner = make_learner(config, world, "prey", device, config.seed, num_envs, replay_capacity=cap)
        return [ScriptedTeam("greedy", "predator", world), LearningTeam("prey", prey_learner, config)]
    teams: list[Team] = [LearningTeam("predator", make_learner(config, world, "predator", device, config.seed,
                                                              num_envs, replay_capacity=cap), config)]
    if config.prey == "learned":
        # the paper trains its prey with the same distributed duelling DQN "for a period of time"
        prey_learner = make_learner(config, world, "prey", device, config.seed + 7919, num_envs,
                                    algo="dueling_dqn", mode="distributed", replay_capacity=cap)
        prey = LearningTeam("prey", prey_learner, config, train_episodes=config.prey_train_episodes)
        if config.prey_checkpoint:
            from .policies import load_prey_into

            load_prey_into(prey, config.prey_checkpoint)
            prey.frozen = True
        teams.append(prey)
    else:
        teams.append(ScriptedTeam(config.prey, "prey", world))
    return teams
