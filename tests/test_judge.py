"""The library's judge of a run (training/judge.py, `pursuit-marl judge`), the teacher option and the team-capture
recipe."""

from __future__ import annotations

import json

import pytest
import torch

from helpers import TINY_WORLD, smallest_run_config
from pursuit_marl.cli import main
from pursuit_marl.env import NUM_PREDATOR_ACTIONS, PursuitConfig, PursuitEnv
from pursuit_marl.env.config import NUM_MOVE_ACTIONS
from pursuit_marl.errors import ConfigError
from pursuit_marl.learners.dqn import large_margin_loss
from pursuit_marl.learners.transition import Transition
from pursuit_marl.training.capture_team import scripted
from pursuit_marl.training.config import TrainConfig
from pursuit_marl.training.judge import judge_run
from pursuit_marl.training.run import train
from pursuit_marl.training.shaping import strike_costs
from pursuit_marl.training.teams import LearningTeam, make_learner, teaching_worlds


@pytest.fixture(scope="module")
def small_run(tmp_path_factory):
    return train(smallest_run_config(), tmp_path_factory.mktemp("judge") / "run")


def test_judge_run_compares_the_final_checkpoint_with_greedy_and_the_capture_team(small_run):
    judged = judge_run(small_run, games=6, seed=77, opponents=("flee",))
    assert set(judged) == {"flee"}
    row = judged["flee"]
    for team in ("learned", "greedy", "capture", "random"):
        assert {team, f"{team}_median", f"{team}_captures", f"{team}_capture_rate",
                f"{team}_held_where_uncapturable"} <= set(row)
    # the verdicts follow from their intervals: on the return (and the median game), and on captures
    assert row["beats_greedy"] == (row["difference_ci95"][0] > 0 and row["learned_median"] > row["greedy_median"])
    assert row["beats_capture_on_captures"] == (row["capture_captures_difference_ci95"][0] > 0)
    assert row["greedy_captures_difference"] == pytest.approx(row["learned_captures"] - row["greedy_captures"])
    assert row["games"] == 6 and row["games_seed"] == 77 and row["capture_rule"] == "the paper's"
    # the machine the run trained on, as its summary recorded it: what its CPU-minutes are worth
    assert row["machine"] == json.loads((small_run / "summary.json").read_text())["machine"] and row["machine"]["cpu"]
    walls = judge_run(small_run, games=6, seed=77, opponents=("flee",), walls_count=True)["flee"]
    assert walls["capture_rule"] == "walls count"


def test_judge_command_prints_the_table_and_writes_json(small_run, tmp_path, capsys):
    out = tmp_path / "judged.json"
    assert main(["judge", str(small_run), "--games", "4", "--opponents", "flee", "--json", str(out)]) == 0
    text = capsys.readouterr().out
    assert "beat greedy on the return" in text and "beat the capture team on the return" in text
    saved = json.loads(out.read_text())
    assert saved["games"] == 4 and saved["judged"][0]["flee"]["seed"] == 0


def test_judge_command_refuses_an_unknown_opponent(small_run, capsys):
    assert main(["judge", str(small_run), "--opponents", "flee,wolves"]) == 2
    assert "--opponents" in capsys.readouterr().err


def test_teaching_worlds_spread_the_share_evenly_over_each_run():
    taught = teaching_worlds(0.5, 8, 2)
    assert taught.tolist() == [False, True] * 8
    assert int(teaching_worlds(0.25, 8, 1).sum()) == 2


def test_a_teacher_plays_its_worlds_while_the_team_learns():
    cfg = smallest_run_config(teacher="capture", teacher_share=0.5, num_envs=4)
    world = cfg.world()
    env = PursuitEnv(world, num_envs=4, seed=5)
    obs = env.reset()
    learner = make_learner(cfg.algo, cfg.learner_config(), world, "predator", torch.device("cpu"), (0,), 4)
    team = LearningTeam("predator", learner, cfg)
    team.take_teacher(scripted("capture", "predator", world))
    actions = team.act(env, obs, 1.0, None)
    alone = scripted("capture", "predator", world).act(env, obs, 1.0, None)
    taught = teaching_worlds(0.5, 4, 1)
    assert torch.equal(actions[taught], alone[taught])
    team.frozen = True  # playing as it ships: the learned team alone
    frozen = team.act(env, obs, 0.0, None)
    assert torch.equal(frozen, learner.act(obs.predator_view, obs.predator_features, 0.0))


def test_the_large_margin_loss_is_zero_once_the_teachers_move_leads_by_the_margin():
    q = torch.tensor([[[1.0, 0.0, 0.5], [0.0, 2.0, 1.5], [3.0, 0.0, 0.0]]])  # (1 network, 3 transitions, 3 actions)
    action = torch.tensor([[0, 1, 1]])
    # leads by 0.5 < margin 0.8: 0.5 + 0.8 - 1.0; leads by 0.5: 1.5 + 0.8 - 2.0; trails: 3.0 + 0.8 - 0.0
    demonstrated = torch.tensor([[True, True, False]])
    assert large_margin_loss(q, action, demonstrated, 0.8).tolist() == pytest.approx([(0.3 + 0.3) / 2])
    assert large_margin_loss(q, action, demonstrated, 0.4).tolist() == pytest.approx([0.0])
    assert large_margin_loss(q, action, torch.zeros_like(demonstrated), 0.8).tolist() == [0.0]  # none: no loss


@pytest.mark.parametrize("mode", ["centralised", "distributed"])
def test_the_margin_loss_makes_the_teachers_move_the_greedy_one_in_its_worlds(mode):
    cfg = smallest_run_config(teacher="capture", num_envs=4, mode=mode, demo_margin=1.0, demo_weight=10.0, lr=1e-2,
                              batch_size=64, hidden=(32,))
    world = cfg.world()

    def greedy_after_learning(demo: bool) -> torch.Tensor:
        learner = make_learner(cfg.algo, cfg.learner_config(), world, "predator", torch.device("cpu"), (0,), 4)
        if demo:
            learner.mark_demonstrations(teaching_worlds(0.5, 4, 1))
        env = PursuitEnv(world, num_envs=4, seed=3)
        obs, g = env.reset(), torch.Generator().manual_seed(0)
        for _ in range(30):  # the teacher's worlds (1 and 3) always play action 3, the others at random
            actions = torch.randint(0, NUM_PREDATOR_ACTIONS, (4, world.num_predators), generator=g)
            actions[1::2] = 3
            res = env.step(actions, torch.zeros(4, world.num_prey, dtype=torch.long))
            learner.observe(Transition(obs.predator_view, obs.predator_features, actions, res.predator_rewards,
                                       res.terminated, res.truncated, res.obs.predator_view, res.obs.predator_features,
                                       res.info.final_obs.predator_view, res.info.final_obs.predator_features))
            obs = res.obs
        for _ in range(60):
            learner.update()
        return learner.act(obs.predator_view, obs.predator_features, 0.0)

    taught = greedy_after_learning(True)
    assert (taught[1::2] == 3).all()  # the teacher's move leads in the teacher's worlds
    untaught = greedy_after_learning(False)
    assert not (untaught[1::2] == 3).all()  # without the margin loss, TD learning alone does not get there


def test_the_margin_loss_needs_a_teacher_and_a_learner_of_the_dqn_family():
    with pytest.raises(ConfigError, match="demo_margin.*teacher"):
        smallest_run_config(demo_margin=0.8)
    with pytest.raises(ConfigError, match="demo_margin"):
        smallest_run_config(algo="vdn", teacher="capture", demo_margin=0.8)
    with pytest.raises(ConfigError, match="demo_weight"):
        smallest_run_config(teacher="capture", demo_margin=0.8, demo_weight=0)


def test_a_run_with_a_teacher_trains(tmp_path):
    run = train(smallest_run_config(teacher="capture", demo_margin=0.8), tmp_path / "taught")
    saved = json.loads((run / "config.json").read_text())
    assert saved["teacher"] == "capture" and saved["demo_margin"] == 0.8


def test_teacher_settings_are_checked():
    with pytest.raises(ConfigError, match="teacher"):
        smallest_run_config(teacher="wolves")
    with pytest.raises(ConfigError, match="teacher_share"):
        smallest_run_config(teacher="capture", teacher_share=1.0)


def test_the_team_capture_recipe_learns_from_captures_beside_the_capture_team():
    cfg = TrainConfig.from_dict({"recipe": "team-capture", "preset": "paper-15x15-4v1"})
    world = cfg.world()
    assert cfg.teacher == "capture" and world.reward_mode == "sparse" and world.move_penalty == 0
    assert world.capture_counts_walls is False  # judged under the paper's capture rule
    assert cfg.learner_config().mode == "centralised" and world.obs_team_sightings and cfg.prey_checkpoint
    assert PursuitConfig.preset("paper-15x15-4v1").reward_mode == "graded"  # the paper's worlds stay as they are
    assert TINY_WORLD["num_predators"] == 2


def test_runs_judged_together_share_the_scripted_teams_games(small_run, tmp_path):
    """The scripted teams' games against fleeing prey are the same for every run: played once, read again, and
    the rows are those judged alone."""
    other = train(smallest_run_config(seed=1), tmp_path / "other")
    kept: dict = {}
    together = [judge_run(r, games=4, seed=9, opponents=("flee",), scripted_games=kept) for r in (small_run, other)]
    assert len(kept) == 3  # greedy, capture, random against fleeing prey: once each
    alone = judge_run(other, games=4, seed=9, opponents=("flee",))
    assert together[1] == alone


def test_a_strike_that_earns_nothing_costs_the_striker_in_its_learning_signal_only():
    rewards = torch.tensor([[4.0, 0.0, 0.0, -0.1]])
    actions = torch.tensor([[NUM_MOVE_ACTIONS, NUM_MOVE_ACTIONS + 3, 1, NUM_PREDATOR_ACTIONS - 1]])
    # the capturing strike is paid, the empty strike and the strike under a move penalty cost, a move does not
    assert strike_costs(rewards, actions, 0.5)[0].tolist() == pytest.approx([4.0, -0.5, 0.0, -0.6])
    # the team learns from it: every predator strikes on the first step of a game, where none captures
    cfg = smallest_run_config(strike_cost=0.5, num_envs=2)
    world = cfg.world()
    env = PursuitEnv(world, num_envs=2, seed=5)
    obs = env.reset()
    team = LearningTeam("predator", make_learner(cfg.algo, cfg.learner_config(), world, "predator",
                                                 torch.device("cpu"), (0,), 2), cfg)
    learned = []
    team.learner.observe = lambda step: learned.append(step.rewards)
    strikes = torch.full((2, world.num_predators), NUM_MOVE_ACTIONS, dtype=torch.long)
    res = env.step(strikes, torch.zeros(2, world.num_prey, dtype=torch.long))
    team.observe(obs, strikes, res, None, None)
    assert torch.equal(learned[0], res.predator_rewards - 0.5 * (res.predator_rewards <= 0))
    with pytest.raises(ConfigError, match="strike_cost"):
        smallest_run_config(strike_cost=-1.0)
    with pytest.raises(ConfigError, match="strike_cost"):
        smallest_run_config(strike_cost=0.5, team="prey")
