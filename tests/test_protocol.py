"""The experiments' protocol, rule by rule: each test fails when its rule is broken.

The evidence audit planted five one-line bugs that the tests of the code they touch did not see:
prey that freeze one episode late; frozen prey that act with the training epsilon; prey that take
the predators' mode; a centralised learner whose batch is not scaled by N; strong claims judged
with the plain 10% margin. Each has a test here that fails when it is planted.
"""

import json

import pytest
import torch
from synthetic_runs import fig11_verdicts
from helpers import tiny_dqn_config

from pursuit_marl.experiments.specs.claims import MARGIN_REL, STRONG_MARGIN_REL
from pursuit_marl.experiments.specs.figures import FIGURES
from pursuit_marl.experiments.judging.verdicts import FAILS, HOLDS
from pursuit_marl.learners.registry import ALGORITHM_NAMES, DQN_FAMILY
from pursuit_marl.training.prey import PREY_LEARNER
from pursuit_marl.training.run import train
from pursuit_marl.training.teams import LearningTeam, build_teams, make_learner


# ---------------------------------------------------------------------------- prey that learn, then freeze


def test_prey_stop_learning_after_exactly_their_episodes(tmp_path):
    """With prey_train_episodes=k the prey store k games of steps and no more (freezing one episode late
    stores a (k+1)-th)."""
    cfg = tiny_dqn_config(prey="learned", prey_train_episodes=2, episodes=4, updates_per_episode=2, checkpoint_every=4,
               eval_points=0)
    run = train(cfg, tmp_path / "run")
    from safetensors.torch import load_file

    tensors = load_file(str(sorted((run / "checkpoints").glob("ep-*"))[-1] / "tensors.safetensors"))
    max_steps = cfg.world().max_steps
    assert int(tensors["prey.counters.team_steps"]) == 2 * max_steps
    assert int(tensors["predator.counters.team_steps"]) == 4 * max_steps
    team, _ = _prey_team(cfg)
    team.train_episodes = 3
    for episode, frozen in ((0, False), (1, False), (2, True)):
        team.end_of_episode(episode)
        assert team.frozen == frozen, episode


def _prey_team(cfg, worlds=6):
    world = cfg.world()
    learner = make_learner("dueling_dqn", cfg.prey_learner_config(), world, "prey", torch.device("cpu"), [0], worlds)
    return LearningTeam("prey", learner, cfg), world


def test_frozen_prey_act_greedily_whatever_the_training_epsilon():
    from pursuit_marl.env import PursuitEnv

    cfg = tiny_dqn_config(prey="learned")
    team, world = _prey_team(cfg)
    team.frozen = True
    env = PursuitEnv(world, num_envs=6, seed=3)
    obs = env.reset(seed=list(range(6)))
    greedy = team.act(env, obs, 0.0, None)
    for _ in range(5):  # at epsilon 1 a learning team's actions are all random; a frozen team's stay greedy
        assert torch.equal(team.act(env, obs, 1.0, None), greedy)
    team.frozen = False
    assert any(not torch.equal(team.act(env, obs, 1.0, None), greedy) for _ in range(5))


@pytest.mark.parametrize("algo", ALGORITHM_NAMES)
def test_prey_settings_are_the_prey_own_whatever_the_predators_run(algo):
    """Prey trained beside any predators have the prey's own block: no mode, rate or batch of the predators'."""
    from pursuit_marl.training.config import TrainConfig
    from helpers import TINY_WORLD

    extra = {"mode": "centralised"} if algo in DQN_FAMILY else {}
    cfg = TrainConfig.of(preset="paper-15x15-4v1", env=TINY_WORLD, algo=algo, prey="learned", lr=0.0123, **extra)
    prey = cfg.prey_learner_config()
    assert prey.mode == "distributed" and prey.lr == PREY_LEARNER["lr"] and prey.batch_size == PREY_LEARNER["batch_size"]
    assert tuple(prey.hidden) == PREY_LEARNER["hidden"] and prey.target_update == PREY_LEARNER["target_update"]
    teams = build_teams(cfg, cfg.world(), torch.device("cpu"), for_play=True)
    prey_team = next(t for t in teams if t.side == "prey")
    assert not prey_team.learner.centralised


# ---------------------------------------------------------------------------- the data-fair centralised learner


@pytest.mark.parametrize("mode", ["distributed", "centralised"])
def test_the_centralised_learner_samples_n_times_the_batch(mode):
    """Centralised: one network samples N x batch_size per update from N x replay_capacity, as the N
    distributed learners do together."""
    cfg = tiny_dqn_config(mode=mode, batch_size=8, replay_capacity=64)
    world = cfg.world()
    learner = make_learner("dueling_dqn", cfg.learner_config(), world, "predator", torch.device("cpu"), [0], 2)
    N = world.num_predators
    team = LearningTeam("predator", learner, cfg)
    from pursuit_marl.env import PursuitEnv
    from pursuit_marl.training.rollout import play_games
    from pursuit_marl.training.teams import ScriptedTeam

    play_games(PursuitEnv(world, num_envs=2, seed=0), team, ScriptedTeam("random", "prey", world), [0, 1], 1.0)
    asked = []
    real = learner.memory.sample
    learner.memory.sample = lambda b: asked.append(b) or real(b)
    learner.update()
    scale = N if mode == "centralised" else 1
    assert asked == [8 * scale]
    assert learner.memory.capacity == 64 * scale


# ---------------------------------------------------------------------------- strong claims


def test_a_far_claim_needs_the_strong_margin_not_the_plain_one(tmp_path):
    """18% above: clear of the plain 10% margin, short of the strong 25% one: "far worse" does not hold,
    while the plain "early stage is better" test on the same runs holds."""
    assert STRONG_MARGIN_REL == 0.25 and MARGIN_REL == 0.10
    far, early = FIGURES["fig11"].claims[3].quote, FIGURES["fig11"].claims[2].quote
    v = fig11_verdicts(tmp_path / "a", dueling=118.0, others=100.0, noise=0.2, evaluations=12, rng_seed=1)
    assert v[far] == [FAILS, FAILS] and v[early] == [HOLDS, HOLDS]
    assert all(t.margin_fraction == STRONG_MARGIN_REL for t in FIGURES["fig11"].claims[3].tests)
    assert fig11_verdicts(tmp_path / "b", dueling=140.0, others=100.0, noise=0.2, evaluations=12,
                          rng_seed=1)[far] == [HOLDS, HOLDS]


# ---------------------------------------------------------------------------- the evaluations


def test_evaluations_draw_on_no_training_stream(tmp_path):
    """A run trains the same with and without its evaluations; the evaluations are each run's own in a group."""
    from helpers import untimed_rows
    from pursuit_marl.training.run import train_group

    cfg = tiny_dqn_config(episodes=4, updates_per_episode=2, eval_points=2, eval_games=6, prey="flee")
    with_eval = train(cfg, tmp_path / "with")
    without = train(cfg.replace(eval_points=0), tmp_path / "without")
    assert untimed_rows(with_eval) == untimed_rows(without)
    assert not (without / "eval.csv").exists()
    evals = (with_eval / "eval.csv").read_text().splitlines()
    assert [line.split(",")[:3] for line in evals[1:]] == [[str(e), str(e * 8), "flee"] for e in (0, 2, 4)]
    train_group([cfg.replace(seed=5), cfg], [tmp_path / "g5", tmp_path / "g0"])
    no_time = lambda p: [line.rsplit(",", 1)[0] for line in (p / "eval.csv").read_text().splitlines()]
    assert no_time(tmp_path / "g0") == no_time(with_eval)
    summary = json.loads((with_eval / "summary.json").read_text())
    assert summary["eval_cpu_time"] > 0 and summary["cpu_time"] > 0
