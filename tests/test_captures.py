"""Judging by captures (training/captures.py) and the scripted capture team (training/capture_team.py)."""

from __future__ import annotations

import dataclasses

import pytest
import torch

from pursuit_marl.cli import main
from pursuit_marl.env import PursuitConfig, PursuitEnv
from pursuit_marl.training.captures import CaptureWatch, capture_summary, wilson_ci95
from pursuit_marl.training.evaluation import compare_games, play_fixed_games, play_team, summarise
from pursuit_marl.training.capture_team import scripted as scripted_team
from pursuit_marl.training.teams import ScriptedTeam

STAY, A_N, A_W, A_NW = 0, 9, 15, 16


def _corner_game(walls: bool, steps: int = 5):
    """Three predators beside a prey in the corner (0, 0), striking it every step: (watch, summary)."""
    world = PursuitConfig(height=7, width=7, num_predators=4, num_prey=1, max_steps=steps,
                          capture_counts_walls=walls)
    env = PursuitEnv(world, num_envs=1, seed=3)
    env.reset()
    env.set_state(predator_pos=torch.tensor([[[0, 1], [1, 0], [1, 1], [5, 5]]]), prey_pos=torch.tensor([[[0, 0]]]))
    watch = CaptureWatch(world, 1, "cpu")
    captures = hits = 0
    for _ in range(steps):
        res = env.step(torch.tensor([[A_W, A_N, A_NW, STAY]]), torch.tensor([[STAY]]))
        watch.add(res.info, None)
        captures += int(res.info.captures.sum())
        hits = hits + res.info.hits_by_k
        if captures:
            break
    games = {"captures": torch.tensor([captures]), "hits_by_k": hits, **watch.totals()}
    return watch, capture_summary(games, world), res


def test_a_prey_held_in_a_corner_is_all_hold_and_no_capture_under_the_papers_rule():
    watch, s, res = _corner_game(walls=False)
    assert res.info.strike_room.tolist() == [[3]] and res.info.prey_hits.tolist() == [[3]]
    assert s["captures_per_game"] == 0 and s["capture_rate"] == 0
    assert s["held_where_uncapturable"] == 1.0 and s["held_below_threshold"] == 1.0
    assert s["hits_by_k_per_game"][2] == 5  # five prey-steps hit by 3
    # no capture: the first capture is censored at the game's length, and said so
    assert s["first_capture_median"] == 5 and s["first_capture_censored"] == 1
    assert float(watch.hit_reward) == 5 * 9  # 3 predators earn 3 each, five steps


def test_the_walls_count_rule_captures_the_same_prey_at_once():
    _, s, res = _corner_game(walls=True)
    assert s["captures_per_game"] == 1 and s["capture_rate"] == 1
    assert s["first_capture_median"] == 1 and s["first_capture_censored"] == 0
    assert s["held_where_uncapturable"] == 1.0  # still earned where the paper's capture cannot happen


def test_wilson_interval_stays_in_range_and_is_not_empty_at_the_ends():
    for caught, n in ((0, 10), (10, 10), (3, 7), (0, 1)):
        lo, hi = wilson_ci95(caught, n)
        assert 0.0 <= lo <= caught / n <= hi <= 1.0 and hi > lo


FLEE = dict(height=12, width=12, num_predators=4, num_prey=1, max_steps=200)


def _games(world, predators, games=24, seed=500):
    return play_fixed_games(world, predators, ScriptedTeam("flee", "prey", world), games, seed)


def test_the_capture_team_captures_fleeing_prey_where_greedy_does_not():
    world = PursuitConfig(**FLEE)
    capture = play_team(world, "capture", scripted_team("capture", "predator", world),
                        ScriptedTeam("flee", "prey", world), 24, 500)
    greedy = play_team(world, "greedy", ScriptedTeam("greedy", "predator", world), ScriptedTeam("flee", "prey", world),
                       24, 500)
    c = compare_games(capture, greedy, 500)
    assert c.beats_on_captures, c.lines()
    assert c.to_dict()["beats_on_captures"] and c.capture_difference.mean > 0.5
    figures = capture.capture_figures(world)
    assert figures["capture_rate"] >= 0.5
    # it strikes only when the strike captures: none of its hit reward is earned short of a capture
    assert figures["held_below_threshold"] == 0 and figures["held_where_uncapturable"] == 0


def test_the_capture_team_plays_the_same_games_the_same_way():
    world = PursuitConfig(**FLEE)
    a = _games(world, scripted_team("capture", "predator", world), games=6)
    b = _games(world, scripted_team("capture", "predator", world), games=6)
    assert torch.equal(a["captures"], b["captures"]) and torch.equal(a["capture_first"], b["capture_first"])


def test_the_capture_team_knows_only_what_its_predators_see():
    world = PursuitConfig(**FLEE)
    env = PursuitEnv(world, num_envs=1, seed=1)
    obs = env.reset()
    env.set_state(predator_pos=torch.tensor([[[0, 0], [0, 1], [1, 0], [1, 1]]]), prey_pos=torch.tensor([[[11, 11]]]))
    team, omniscient = scripted_team("capture", "predator", world), scripted_team("capture-global", "predator", world)
    team.act(env, obs, 0.0, None)
    omniscient.act(env, obs, 0.0, None)
    assert team.memory["known"].tolist() == [[False]] and team.memory["seen_map"][0, 11, 11].item() is False
    assert omniscient._remember(env)[0].tolist() == [[True]]
    env.set_state(prey_pos=torch.tensor([[[3, 3]]]))  # now within the view radius (3) of predator 3
    team.act(env, obs, 0.0, None)
    assert team.memory["known"].tolist() == [[True]] and team.memory["cell"].tolist() == [[[3, 3]]]


def test_the_capture_team_opens_the_trap_door_under_the_papers_rule():
    """A prey cornered by three predators cannot be captured there; the team steps one of them aside, next to
    the cell it leaves open, and captures the prey when it steps out."""
    world = PursuitConfig(height=9, width=9, num_predators=4, num_prey=1, max_steps=60)
    env = PursuitEnv(world, num_envs=1, seed=2)
    obs = env.reset()
    env.set_state(predator_pos=torch.tensor([[[0, 1], [1, 0], [1, 1], [3, 3]]]), prey_pos=torch.tensor([[[0, 0]]]))
    team, prey = scripted_team("capture", "predator", world), ScriptedTeam("flee", "prey", world)
    caught_at = None
    for t in range(60):
        actions = team.act(env, obs, 0.0, None)
        res = env.step(actions, prey.act(env, obs, 0.0, None))
        assert (res.info.prey_hits[res.info.prey_hits > 0] >= 4).all(), "struck without a capture"
        obs = res.obs
        if int(res.info.captures.sum()):
            caught_at = t
            break
    assert caught_at is not None


@pytest.mark.parametrize("walls", [False, True])
def test_summarise_carries_the_capture_figures(walls):
    world = dataclasses.replace(PursuitConfig(**FLEE), capture_counts_walls=walls)
    s = summarise(_games(world, ScriptedTeam("greedy", "predator", world), games=8), world)
    for key in ("capture_rate", "capture_rate_ci95", "first_capture_median", "first_capture_mean",
                "first_capture_censored", "hits_by_k_per_game", "held_where_uncapturable", "held_below_threshold"):
        assert key in s
    assert s["capture_rule"] == ("walls count" if walls else "the paper's")
    assert len(s["hits_by_k_per_game"]) == 8


def test_evaluate_prints_the_capture_figures_of_the_capture_team(capsys):
    assert main(["evaluate", "--preset", "paper-15x15-4v1", "--set", "max_steps=100", "--predators", "capture",
                 "--games", "4"]) == 0
    out = capsys.readouterr().out
    assert "capture rate" in out and "first capture" in out and "held" in out
    assert "capture - greedy" in out and "on captures" in out
