"""The recipe's training signals: potential-based shaping (training/shaping.py) and the mixture of opponents
(teams.MixedPreyTeam), checked against values worked out by hand on constructed states."""

from __future__ import annotations

import math

import pytest
import torch

from pursuit_marl.env import PursuitConfig, PursuitEnv
from pursuit_marl.env.kernels import KernelChoice
from pursuit_marl.errors import ConfigError
from pursuit_marl.training.config import TrainConfig
from pursuit_marl.training.shaping import potential, shaped_rewards
from pursuit_marl.training.teams import LearningTeam, MixedPreyTeam, ScriptedTeam, build_teams

WORLD = dict(height=10, width=12, num_predators=2, num_prey=1, capture_threshold=2, max_steps=100,
             obs_team_sightings=True, obs_team_coverage=True)


def placed(predators, prey):
    cfg = PursuitConfig(**WORLD)
    env = PursuitEnv(cfg, num_envs=1, seed=0, kernels=KernelChoice("numpy", "pairwise", False))
    env.reset()
    env.set_state(predator_pos=torch.tensor([predators]), prey_pos=torch.tensor([prey]),
                  obstacles=torch.zeros(1, cfg.height, cfg.width, dtype=torch.bool))
    return cfg, env


def test_the_pull_toward_the_prey_is_its_closeness_and_fades_with_the_sighting():
    cfg, env = placed([(2, 2), (8, 10)], [(2, 5)])  # predator 0 sees the prey 3 columns away
    features = env.observe().predator_features
    diagonal = math.hypot(9, 11)
    phi = potential(cfg, features, 2.0, 0.0)[0]
    assert phi[0].item() == pytest.approx(2.0 * (1 - 3 / diagonal), rel=1e-6)
    assert phi[1].item() == pytest.approx(2.0 * (1 - math.hypot(6, 5) / diagonal), rel=1e-6)
    env.set_state(prey_pos=torch.tensor([[(9, 0)]]))  # set afresh: the prey, now out of sight, is unknown
    assert potential(cfg, env.observe().predator_features, 2.0, 0.0).abs().max().item() == 0.0
    # an old sighting pulls less: 25 steps after the prey was last seen, half as much (horizon 50)
    cfg, env = placed([(2, 2), (8, 10)], [(2, 5)])
    east = 3
    env.step(torch.zeros(1, 2, dtype=torch.int64), torch.tensor([[east]]))  # 4 cells away: out of sight
    for _ in range(24):
        res = env.step(torch.zeros(1, 2, dtype=torch.int64), torch.zeros(1, 1, dtype=torch.int64))
    phi = potential(cfg, res.obs.predator_features, 2.0, 0.0)[0]
    assert phi[0].item() == pytest.approx(0.5 * 2.0 * (1 - 3 / diagonal), rel=1e-5)


def test_the_search_potential_is_minus_the_team_s_staleness():
    cfg, env = placed([(2, 2), (8, 10)], [(5, 6)])
    features = env.observe().predator_features
    phi = potential(cfg, features, 0.0, 3.0)[0]
    assert torch.equal(phi, -3.0 * features[0, :, -16:].mean(-1))
    assert phi[0].item() == phi[1].item() < 0  # one value for the team, negative while anything is unseen


def test_shaped_rewards_add_gamma_phi_after_minus_phi_before_and_nothing_after_a_termination():
    cfg = PursuitConfig(**WORLD)
    before, after = torch.rand(3, 2, cfg.feature_size("predator")), torch.rand(3, 2, cfg.feature_size("predator"))
    rewards = torch.tensor([[1.0, 0.0], [0.0, 2.0], [4.0, 4.0]])
    terminated = torch.tensor([False, True, False])
    got = shaped_rewards(cfg, rewards, before, after, terminated, 0.9, 1.5, 0.5)
    phi0, phi1 = potential(cfg, before, 1.5, 0.5), potential(cfg, after, 1.5, 0.5)
    want = rewards + 0.9 * phi1 * torch.tensor([[1.0], [0.0], [1.0]]) - phi0
    torch.testing.assert_close(got, want)


def test_the_learner_sees_shaped_rewards_while_the_world_keeps_its_own():
    config = TrainConfig(preset="paper-15x15-4v1", env={"obs_team_sightings": True}, learner={"mode": "centralised"}, shaping=2.0,
                         num_envs=2, updates_per_episode=0, eval_points=0, progress=False)
    world = config.world()
    team = build_teams(config, world, torch.device("cpu"))[0]
    seen = []
    team.learner.observe = lambda step: seen.append(step.rewards.clone())
    env = PursuitEnv(world, num_envs=2, seed=4)
    env.reset()
    # in world 0 predator 0 sees the prey (2 cells away), in world 1 nobody does
    env.set_state(predator_pos=torch.tensor([[(1, 1), (13, 13), (13, 0), (0, 13)], [(1, 1), (13, 13), (13, 0), (0, 13)]]),
                  prey_pos=torch.tensor([[(1, 3)], [(7, 7)]]), obstacles=torch.zeros(2, 15, 15, dtype=torch.bool))
    obs = env.observe()
    actions = team.act(env, obs, 0.0, None)
    res = env.step(actions, torch.zeros(2, 1, dtype=torch.int64))
    team.observe(obs, actions, res, None, None)
    gamma = team.learner.config.gamma
    want = shaped_rewards(world, res.predator_rewards, obs.predator_features, res.info.final_obs.predator_features,
                          res.terminated, gamma, 2.0, 0.0)
    torch.testing.assert_close(seen[0], want)
    assert not torch.equal(seen[0], res.predator_rewards)  # the world's rewards are not what the learner saw


@pytest.mark.parametrize("fields, wrong", [
    (dict(shaping=1.0), "obs_team_sightings"),
    (dict(search_shaping=1.0, env={"obs_team_sightings": True}), "obs_team_coverage"),
    (dict(shaping=-1.0, env={"obs_team_sightings": True}), ">= 0"),
    (dict(flee_share=0.5), "--prey-checkpoint"),
    (dict(flee_share=1.0, prey="learned", prey_checkpoint="x"), "0 <= flee_share < 1"),
])
def test_the_recipe_signals_refuse_what_they_cannot_use(fields, wrong):
    with pytest.raises(ConfigError, match=wrong):
        TrainConfig(preset="paper-15x15-4v1", **fields)


def test_a_mixture_of_opponents_gives_some_worlds_to_fleeing_prey():
    prey = "results/quick/prey/paper-15x15-4v1/seed{seed}"
    config = TrainConfig(preset="paper-15x15-4v1", prey="learned", prey_checkpoint=prey, flee_share=0.25, num_envs=4,
                         eval_points=0, progress=False)
    world = config.world()
    predators, mixed = build_teams(config, world, torch.device("cpu"), seeds=[0, 1])
    assert isinstance(mixed, MixedPreyTeam) and isinstance(mixed, LearningTeam) and mixed.frozen
    assert mixed.flee_worlds.tolist() == [True, False, False, False] * 2  # the first quarter of each run's worlds
    env = PursuitEnv(world, num_envs=8, seed=0)
    obs = env.reset()
    got = mixed.act(env, obs, 0.0, None)
    trained = LearningTeam.act(mixed, env, obs, 0.0, None)
    flee = ScriptedTeam("flee", "prey", world).act(env, obs, 0.0, None)
    assert torch.equal(got[mixed.flee_worlds], flee[mixed.flee_worlds])
    assert torch.equal(got[~mixed.flee_worlds], trained[~mixed.flee_worlds])
