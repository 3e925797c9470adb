"""The two sides of a game as the rollout loop sees them: a scripted team or a learning team.

A team picks its own observations out of the world's, acts for all worlds at once, and
(if it learns) stores each step and updates when the rollout loop says so. The loop
treats predators and prey alike, which is how prey can learn too. A learning team of a
run group acts for all of the group's runs (S x E worlds) with one learner holding every
run's members (:mod:`pursuit_marl.learners.base`).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Sequence

import torch

from ..env import NUM_PREDATOR_ACTIONS, NUM_PREY_ACTIONS, PursuitConfig
from ..env.policies import make_policy, scripted_actions
from ..learners.config import LearnerConfig
from ..learners.registry import ALGORITHMS
from ..learners.schedules import make_epsilon_schedule
from ..learners.transition import Transition
from ..deprecations import renamed_attribute, warn_renamed
from .config import TrainConfig
from .prey import load_prey_into
from .rundir import load_run_config
from .shaping import shaped_rewards, strike_costs

_EPS_REFERENCE_EPISODES = 500  # eps_scale: schedules are written for a 500-episode run and stretched to the run
PREY_SEED_OFFSET = 7919  # learned prey of run seed s use seed s + 7919 (apart from the predators' streams)


def epsilon_schedule(config: TrainConfig):
    """The run's epsilon schedule, optionally stretched to its number of episodes."""
    if config.eps_schedule == "piecewise":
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
    needs_global_map = False  # needs env.global_map() each step (to act on it, or to learn from it)
    needs_state = renamed_attribute("Team", "needs_state", "needs_global_map")

    def __init_subclass__(cls, **kwargs) -> None:
        # a team written for an earlier version says what it needs under the earlier name: keep it working
        super().__init_subclass__(**kwargs)
        if "needs_state" in cls.__dict__ and "needs_global_map" not in cls.__dict__:
            warn_renamed(f"{cls.__name__}.needs_state", f"{cls.__name__}.needs_global_map")
            cls.needs_global_map = cls.__dict__["needs_state"]
    learning = False  # stores steps and updates (the rollout loop calls observe and update)

    def start_episode(self) -> None:
        pass

    def act(self, env, obs, epsilon: float, global_map) -> torch.Tensor:
        raise NotImplementedError

    def observe(self, obs, actions, res, global_map, next_global_map) -> None:
        pass

    def state_tensors(self, run: int = 0) -> dict[str, torch.Tensor]:
        return {}

    def load_state_tensors(self, tensors: dict[str, torch.Tensor], run: int = 0) -> None:
        pass

    def describe(self) -> dict[str, Any]:
        return {"side": self.side}


class WrappedTeam(Team):
    """A team that plays through another (``inner``): everything it does not override goes to the inner team, so
    a wrapper that watches or swaps some actions (evaluation's watched team, the hybrids) says only that."""

    def __init__(self, inner: Team):
        self.inner, self.side = inner, inner.side

    @property
    def needs_global_map(self) -> bool:
        return self.inner.needs_global_map

    def start_episode(self) -> None:
        self.inner.start_episode()

    def act(self, env, obs, epsilon, global_map):
        return self.inner.act(env, obs, epsilon, global_map)

    def observe(self, obs, actions, res, global_map, next_global_map) -> None:
        self.inner.observe(obs, actions, res, global_map, next_global_map)  # a recurrent team resets its memory here


class ScriptedTeam(Team):
    def __init__(self, name: str, side: str, world: PursuitConfig):
        make_policy(name, side, world)  # a clear error for an unknown name, now
        self.name, self.side = name, side

    def act(self, env, obs, epsilon, global_map):
        return scripted_actions(self.name, self.side, env, obs)

    def describe(self):
        return {"side": self.side, "scripted": self.name}


def teaching_worlds(share: float, worlds: int, runs: int) -> torch.Tensor:
    """(runs * worlds,) bool: the worlds a teacher plays, ``share`` of each run's spread evenly (world e when
    floor((e + 1) * share) > floor(e * share)): apart from the first worlds, where flee_share puts fleeing prey."""
    e = torch.arange(worlds, dtype=torch.float64)
    return (torch.floor((e + 1) * share) > torch.floor(e * share)).repeat(runs)


def scripted_team(name: str, side: str, world: PursuitConfig | None = None) -> ScriptedTeam:
    """A scripted team ('random'/'greedy' predators, 'random'/'flee' prey); an unknown name is a clear error now.
    (training/capture_team.scripted also knows the capture team.)

    It acts on the world it plays in (``env.config``); ``world`` (default: the default world) only checks the name.
    """
    return ScriptedTeam(name, side, PursuitConfig() if world is None else world)


class LearningTeam(Team):
    """A learner playing one side for the runs of a group; frozen after ``train_episodes`` if given.

    Updates are made by the rollout loop (:mod:`pursuit_marl.training.rollout`) calling
    :meth:`update`; the losses of an episode's updates are kept per run until
    :meth:`take_losses`.
    """

    def __init__(self, side: str, learner, config: TrainConfig, train_episodes: int | None = None):
        self.side, self.learner, self.config = side, learner, config
        self._world = config.world()  # the shaping reads the world's sizes
        self.train_episodes = train_episodes
        self.frozen = False
        # the exploration of the frozen team: 0 (greedy), or a judged run's recorded eval_epsilon (for the
        # policy-gradient learners any value above 0 samples from the policy)
        self.play_epsilon = 0.0
        self.acts_on_map = bool(learner.config.global_state)  # the agents' networks take the global map as input
        self.on_policy = bool(learner.on_policy)
        self.steps = 0  # env steps stored, per world
        self.teacher: Team | None = None  # a scripted team playing some worlds while it learns (config.teacher,
        # set by the training loop through take_teacher: training/run.py)
        self._losses: list[torch.Tensor] = []  # (n_nets,) per update since the last take_losses

    @property
    def learning(self) -> bool:
        return not self.frozen

    @property
    def needs_global_map(self) -> bool:
        """Whether the rollout loop computes env.global_map() for this team: to act on it, or to learn from it
        (a mixer or a centralised critic learns on it while the agents act on their own views)."""
        return self.acts_on_map or (not self.frozen and self.learner.needs_global_map(self.learner.config))

    def start_episode(self) -> None:
        self.learner.break_streams()

    def take_teacher(self, teacher: Team) -> None:
        """Let ``teacher`` play the config's teacher_share of the worlds while this team learns; a learner that
        learns from demonstrations (DQN's demo_margin) is told which worlds are the teacher's."""
        self.teacher = teacher
        self.learner.mark_demonstrations(self._taught_worlds())

    def _taught_worlds(self) -> torch.Tensor:
        return teaching_worlds(self.config.teacher_share, self.learner.num_envs, self.learner.num_runs)

    def act(self, env, obs, epsilon, global_map):
        view, feat = team_obs(obs, self.side)
        eps = self.play_epsilon if self.frozen else epsilon
        kwargs = {"global_map": global_map} if self.acts_on_map else {}
        actions = self.learner.act(view, feat, eps, **kwargs)
        if self.teacher is not None and not self.frozen:  # the teacher's worlds: its moves, stored as the team's
            taught = self._taught_worlds().to(actions.device)
            actions = torch.where(taught[:, None], self.teacher.act(env, obs, epsilon, global_map), actions)
        return actions

    def observe(self, obs, actions, res, global_map, next_global_map):
        if self.frozen:  # a recurrent learner's worlds that reset start from a zero state
            self.learner.reset_hidden(res.terminated | res.truncated)
            return
        view, feat = team_obs(obs, self.side)
        nview, nfeat = team_obs(res.obs, self.side)
        fview, ffeat = team_obs(res.info.final_obs, self.side)
        rewards = res.predator_rewards if self.side == "predator" else res.prey_rewards
        if self.config.strike_cost and self.side == "predator":  # read on the world's reward, before the shaping
            rewards = strike_costs(rewards, actions, self.config.strike_cost)
        if (self.config.shaping or self.config.search_shaping) and self.side == "predator":
            # the learner's signal only (training/shaping.py): what is logged and judged is the world's reward
            rewards = shaped_rewards(self._world, rewards, feat, ffeat, res.terminated, self.learner.config.gamma,
                                     self.config.shaping, self.config.search_shaping)
        step = Transition(view, feat, actions, rewards, res.terminated, res.truncated, nview, nfeat, fview, ffeat)
        if self.needs_global_map:
            # next_global_map follows an auto-reset; a finished world bootstraps from its map before the reset
            step = step._replace(global_map=global_map, next_global_map=next_global_map,
                                 final_global_map=res.info.final_global_map)
        self.learner.observe(step)
        self.steps += 1

    def update(self) -> None:
        """One update of the learner; its per-member loss is kept for this episode's metrics."""
        self._losses.append(self.learner.update()[self.learner.loss_key].detach())

    def take_losses(self) -> list[float | None]:
        """Each run's mean loss over the updates since the last call (None for a run without any), then
        forget them. Summed exactly (math.fsum), so a run's figure does not depend on its group."""
        if not self._losses:
            return [None] * self.learner.num_runs
        losses = torch.stack(self._losses).double().cpu()  # (U, n_nets)
        self._losses = []
        k = self.learner.members_per_run
        return [math.fsum(losses[:, r * k:(r + 1) * k].reshape(-1).tolist()) / (losses.shape[0] * k)
                for r in range(self.learner.num_runs)]

    def end_of_episode(self, episode: int) -> None:
        if self.train_episodes is not None and episode + 1 >= self.train_episodes:
            self.frozen = True

    def state_tensors(self, run: int = 0):
        out = {f"{self.side}.{k}": v for k, v in self.learner.state_dict(run).items()}
        out[f"{self.side}.counters.frozen"] = torch.tensor(int(self.frozen))
        out[f"{self.side}.counters.team_steps"] = torch.tensor(self.steps, dtype=torch.int64)
        return out

    def load_state_tensors(self, tensors, run: int = 0):
        prefix = self.side + "."
        mine = {k[len(prefix):]: v for k, v in tensors.items() if k.startswith(prefix)}
        self.frozen = bool(int(mine.pop("counters.frozen")))
        self.steps = int(mine.pop("counters.team_steps"))
        self.learner.load_state_dict(mine, run)

    def describe(self):
        return {"side": self.side, "algo": self.learner.config.algorithm, "frozen": self.frozen}


def make_learner(algo: str, learner_cfg: LearnerConfig, world: PursuitConfig, side: str, device,
                 seeds: Sequence[int], num_envs: int, for_play: bool = False):
    """The learner of one side of the game for the runs ``seeds`` (E = num_envs worlds each).

    ``for_play`` builds it with the smallest replay memory (evaluation and rendering do not learn).
    """
    n = world.num_predators if side == "predator" else world.num_prey
    window = world.predator_window if side == "predator" else world.prey_window
    learner_cls = ALGORITHMS[algo].learner_cls
    if for_play:
        learner_cfg = learner_cls.play_config(learner_cfg, num_envs)
    return learner_cls(
        learner_cfg, num_agents=n, num_envs=num_envs, view_shape=(4, window, window),
        feature_size=world.feature_size(side),
        num_actions=NUM_PREDATOR_ACTIONS if side == "predator" else NUM_PREY_ACTIONS,
        global_shape=(3, world.height, world.width) if learner_cls.needs_global_map(learner_cfg) else None,
        device=device, seeds=tuple(seeds))


def build_teams(config: TrainConfig, world: PursuitConfig, device, seeds: Sequence[int] | None = None,
                num_envs: int | None = None, for_play: bool = False) -> list[Team]:
    """The predator and prey teams of a run (or of a run group: one seed per run).

    ``num_envs`` worlds per run (default the config's); ``for_play`` builds learners with the
    smallest replay (evaluation, rendering).
    """
    seeds = (config.seed,) if seeds is None else tuple(seeds)
    E = config.num_envs if num_envs is None else num_envs
    if config.team == "prey":
        prey_learner = make_learner(config.algo, config.learner_config(), world, "prey", device, seeds, E, for_play)
        return [ScriptedTeam("greedy", "predator", world), LearningTeam("prey", prey_learner, config)]
    teams: list[Team] = [LearningTeam("predator", make_learner(config.algo, config.learner_config(), world,
                                                              "predator", device, seeds, E, for_play), config)]
    if config.prey == "learned" and config.prey_checkpoint:
        # trained prey, frozen, built as the run that trained them built them (the trainer loads them)
        teams.append(_trained_prey_team(config, world, device, seeds, E))
    elif config.prey == "learned":
        # the paper trains its prey with the same distributed duelling DQN "for a period of time"
        prey_learner = make_learner("dueling_dqn", config.prey_learner_config(), world, "prey", device,
                                    [s + PREY_SEED_OFFSET for s in seeds], E, for_play)
        teams.append(LearningTeam("prey", prey_learner, config, train_episodes=config.prey_train_episodes))
    else:
        teams.append(ScriptedTeam(config.prey, "prey", world))
    return teams


def _trained_prey_team(config: TrainConfig, world: PursuitConfig, device, seeds: Sequence[int], E: int) -> Team:
    """The frozen prey team of runs that play trained prey (``prey_checkpoint``), built as the run that
    trained them built them (with the prey's own block where that run's config is gone)."""
    path = Path(config.replace(seed=seeds[0]).prey_path())
    prey_run = load_run_config(path) if (path / "config.json").is_file() else None
    team = build_prey_team(prey_run, world, [s + PREY_SEED_OFFSET for s in seeds], E, device, fallback=config)
    team.frozen = True
    if config.flee_share > 0:  # a mixture of opponents: some of each run's worlds get scripted fleeing prey
        flee_worlds = (torch.arange(E) < round(config.flee_share * E)).repeat(len(seeds)).to(device)
        return MixedPreyTeam(team, flee_worlds, world)
    return team


class MixedPreyTeam(LearningTeam):
    """Frozen trained prey that leave some worlds to scripted fleeing prey (``TrainConfig.flee_share``): the
    predators train against a mixture of opponents. ``flee_worlds`` (S*E,) bool: the worlds whose prey flee."""

    def __init__(self, trained: LearningTeam, flee_worlds: torch.Tensor, world: PursuitConfig):
        super().__init__("prey", trained.learner, trained.config)
        self.frozen = True
        self.flee_worlds, self.flee = flee_worlds, ScriptedTeam("flee", "prey", world)

    def act(self, env, obs, epsilon, global_map):
        trained = super().act(env, obs, epsilon, global_map)
        return torch.where(self.flee_worlds[:, None], self.flee.act(env, obs, epsilon, global_map), trained)

    def describe(self):
        return {**super().describe(), "flee_worlds": int(self.flee_worlds.sum())}


def build_prey_team(prey_run: TrainConfig | None, world: PursuitConfig, seeds: Sequence[int], num_envs: int,
                    device="cpu", fallback: TrainConfig | None = None) -> LearningTeam:
    """An (untrained) prey team for ``len(seeds)`` runs, built as the prey run ``prey_run`` built its prey
    (None: with the prey's own block, :meth:`TrainConfig.prey_learner_config` of ``fallback``)."""
    if prey_run is not None:
        algo, learner_cfg, owner = prey_run.algo, prey_run.learner_config(), prey_run
    else:
        algo, learner_cfg, owner = "dueling_dqn", fallback.prey_learner_config(), fallback
    learner = make_learner(algo, learner_cfg, world, "prey", torch.device(device), seeds, num_envs, for_play=True)
    return LearningTeam("prey", learner, owner)


def teams_by_side(teams: list[Team]) -> tuple[Team, Team]:
    by = {t.side: t for t in teams}
    return by["predator"], by["prey"]
