"""Prey that learn: trained on their own (--team prey), alongside predators (--prey learned), or loaded."""

import json

import pytest

from pursuit_marl import CheckpointError, ConfigError
from pursuit_marl.cli import main
from pursuit_marl.play import scripted_team
from pursuit_marl.training.evaluation import play_fixed_games, summarise
from pursuit_marl.training.policies import load_teams
from pursuit_marl.training.run import train

from test_training import tiny, rows


def test_learned_prey_escape_greedy_predators_more_often_than_random_prey(tmp_path):
    run = train(tiny(team="prey", prey="flee", episodes=40, seed=3), tmp_path / "prey")
    config, teams = load_teams(run, num_envs=64)
    world = config.world()
    by = {t.side: t for t in teams}
    greedy = scripted_team("greedy", "predator")
    learned = summarise(play_fixed_games(world, greedy, by["prey"], 64, seed=777))
    rand = summarise(play_fixed_games(world, greedy, scripted_team("random", "prey"), 64, seed=777))
    assert learned["captures_per_game"] < 0.7 * rand["captures_per_game"], (learned, rand)
    assert learned["prey_return_mean"] > rand["prey_return_mean"]


def test_prey_learn_for_a_period_then_freeze(tmp_path):
    run = train(tiny(prey="learned", prey_train_episodes=2, episodes=4, updates_per_episode=3, checkpoint_every=1),
                tmp_path / "both")
    states = sorted((run / "checkpoints").glob("ep-*"))
    teams = json.loads((states[-1] / "state.json").read_text())["teams"]
    assert {t["side"]: t.get("frozen") for t in teams} == {"predator": False, "prey": True}
    # resume keeps the prey frozen
    train(tiny(prey="learned", prey_train_episodes=2, episodes=6, updates_per_episode=3, checkpoint_every=1),
          run, resume=True)
    assert [int(r["episode"]) for r in rows(run)] == list(range(6))
    _, teams = load_teams(run, num_envs=2)
    assert any(t.side == "prey" and t.frozen for t in teams)


def test_prey_checkpoint_loads_a_trained_prey_team(tmp_path):
    prey_run = train(tiny(team="prey", prey="flee", episodes=2, updates_per_episode=3), tmp_path / "prey")
    both = train(tiny(prey="learned", prey_checkpoint=str(prey_run), episodes=2, updates_per_episode=3), tmp_path / "p")
    _, teams = load_teams(both, num_envs=1)
    _, prey_teams = load_teams(prey_run, num_envs=1)
    mine = {t.side: t for t in teams}["prey"].learner.state_dict()
    theirs = {t.side: t for t in prey_teams}["prey"].learner.state_dict()
    for key in mine:
        if key.startswith("online."):
            assert (mine[key] == theirs[key]).all(), key  # loaded and frozen: the weights did not move
    with pytest.raises(CheckpointError, match="no trained prey"):
        train(tiny(prey="learned", prey_checkpoint=str(_predators_only(tmp_path)), episodes=1), tmp_path / "x")
    assert main(["evaluate", "--run", str(prey_run), "--episodes", "4"]) == 0
    result = json.loads((prey_run / "evaluation.json").read_text())
    assert set(result) >= {"learned", "flee", "random"} and result["predators"] == "greedy"


def _predators_only(tmp_path):
    return train(tiny(episodes=1, updates_per_episode=1), tmp_path / "predators_only")


def test_prey_options_are_validated():
    with pytest.raises(ConfigError, match="prey_checkpoint"):
        tiny(prey="flee", prey_checkpoint="somewhere")
    with pytest.raises(ConfigError, match="team"):
        tiny(team="prey", prey="learned")
