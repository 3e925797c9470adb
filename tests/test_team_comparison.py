"""One comparison of teams (training/evaluation.py): two teams on the same fixed games, paired game by game,
with the blind predators' idle share; and the hybrid team that borrows greedy's search (training/hybrids.py)."""

import pytest
import torch

from pursuit_marl.env import NUM_PREDATOR_ACTIONS, PursuitConfig, PursuitEnv
from pursuit_marl.env.config import NUM_MOVE_ACTIONS
from pursuit_marl.training.evaluation import TeamGames, compare_games, compare_teams, play_fixed_games
from pursuit_marl.training.hybrids import WalkWhenBlind, blind_predators, hybrid_team
from pursuit_marl.training.metrics import mean_ci95, paired_difference
from pursuit_marl.training.teams import ScriptedTeam, Team

SMALL = PursuitConfig.preset("paper-15x15-4v1", height=9, width=9, num_predators=3, num_prey=1, max_steps=40,
                             capture_threshold=2)


def scripted(name: str, side: str = "predator", world: PursuitConfig = SMALL) -> ScriptedTeam:
    return ScriptedTeam(name, side, world)


def test_two_teams_meet_the_same_games_and_are_paired_game_by_game():
    compared = compare_teams(SMALL, scripted("greedy"), scripted("random"), scripted("flee", "prey"), 32, seed=5,
                             names=("greedy", "random"))
    greedy, rand = compared.a, compared.b
    assert compared.games == 32 and compared.quantity == "team return" and (greedy.name, rand.name) == ("greedy", "random")
    m, lo, hi = mean_ci95([a - b for a, b in zip(greedy.returns, rand.returns)])
    assert compared.difference.mean == pytest.approx(m) and compared.difference.ci95 == pytest.approx((lo, hi))
    assert compared.difference.mean == pytest.approx(greedy.mean - rand.mean)
    # each side's games are those play_fixed_games plays on the same seeds
    alone = play_fixed_games(SMALL, scripted("greedy"), scripted("flee", "prey"), 32, 5)
    assert list(greedy.returns) == alone["returns"].sum(1).tolist() and list(greedy.captures) == alone["captures"].tolist()
    assert compared.beats and not compare_games(rand, greedy, 5).beats
    # the same team twice meets the same games: nothing to tell them apart
    same = compare_teams(SMALL, scripted("greedy"), scripted("greedy"), scripted("flee", "prey"), 32, seed=5)
    assert same.difference.mean == 0.0 and same.difference.ci95 == (0.0, 0.0) and not same.beats


def test_beating_needs_the_paired_interval_above_zero_and_a_higher_median_game():
    """Winning big in a few games is not beating: a's median game has to be above b's too."""
    b = TeamGames("b", "predator", (1.0,) * 20, (0,) * 20)
    a = TeamGames("a", "predator", (1.0,) * 11 + (10.0,) * 9, (0,) * 20)
    compared = compare_games(a, b, seed=0)
    assert compared.difference.above_zero and a.median == b.median == 1.0
    assert not compared.beats
    assert "the paired CI is above 0 and its median game (1.0) is not above b's (1.0)" in compared.lines()[1]
    higher = TeamGames("a", "predator", (1.0,) * 9 + (10.0,) * 11, (0,) * 20)
    assert compare_games(higher, b, seed=0).beats and higher.median == 10.0
    with pytest.raises(ValueError, match="one side on the same games"):
        compare_games(a, TeamGames("c", "predator", (1.0,) * 19, (0,) * 19), seed=0)
    with pytest.raises(ValueError, match="in pairs"):
        paired_difference([1.0, 2.0], [1.0])


def test_prey_teams_are_compared_by_the_prey_return_against_the_same_predators():
    compared = compare_teams(SMALL, scripted("flee", "prey"), scripted("random", "prey"), scripted("greedy"), 16, seed=3)
    assert compared.quantity == "prey return" and compared.a.idle_when_blind is None
    alone = play_fixed_games(SMALL, scripted("greedy"), scripted("flee", "prey"), 16, 3)
    assert list(compared.a.returns) == alone["prey_returns"].tolist()
    with pytest.raises(ValueError, match="of one side"):
        compare_teams(SMALL, scripted("flee", "prey"), scripted("greedy"), scripted("greedy"), 4, seed=0)


def test_idle_when_blind_is_the_share_of_blind_steps_a_predator_does_not_move():
    """Random predators do not move in 9 of their 17 actions (8 of them attacks); greedy ones wander with a
    move draw (1 in 9 stays) and never attack an empty cell."""
    world = PursuitConfig.preset("paper-20x20-8v2", max_steps=100)
    shares = {}
    for name in ("random", "greedy"):
        played = play_fixed_games(world, scripted(name, world=world), scripted("flee", "prey", world), 16, 0)
        assert 5000 < int(played["blind_steps"]) <= 16 * 100 * 8
        compared = compare_teams(world, scripted(name, world=world), scripted(name, world=world),
                                 scripted("flee", "prey", world), 16, seed=0)
        shares[name] = compared.a.idle_when_blind, compared.a.attacks_when_blind
    assert shares["random"] == pytest.approx((9 / 17, 8 / 17), abs=0.03)
    assert shares["greedy"] == pytest.approx((1 / 9, 0), abs=0.03)


def test_blind_steps_are_counted_in_each_worlds_first_game_only():
    """Games that end early (the last prey captured, no respawn) restart to keep the others company: their later
    steps are not the judged games', and are not counted."""
    world = PursuitConfig.preset("paper-15x15-4v1", height=7, width=7, num_predators=2, num_prey=1, max_steps=60,
                                 capture_threshold=1, respawn_prey=False)
    played = play_fixed_games(world, scripted("greedy", world=world), scripted("random", "prey", world), 32, 11)
    steps = played["steps"]
    assert int(steps.min()) < int(steps.max())  # some games ended before others
    assert 0 < int(played["blind_steps"]) <= int(steps.sum()) * world.num_predators


class AlwaysAttack(Team):
    side = "predator"

    def act(self, env, obs, epsilon, state):
        return torch.full(obs.predator_view.shape[:2], NUM_PREDATOR_ACTIONS - 1)


def test_walk_when_blind_keeps_the_learned_action_where_a_prey_is_seen_and_wanders_elsewhere():
    """The hybrid that splits the gap to greedy: a predator that sees a prey takes the learned team's action, one
    that sees none greedy's random move (any of the 9 moves, stay among them), whatever the learned team chose."""
    world = PursuitConfig.preset("paper-15x15-4v1")
    env = PursuitEnv(world, num_envs=256, seed=0)
    obs = env.reset()
    walk = hybrid_team("walk_when_blind", AlwaysAttack(), world)
    assert isinstance(walk, WalkWhenBlind)
    blind = blind_predators(obs)
    assert blind.any() and (~blind).any()
    actions = walk.act(env, obs, 0.0, None)
    assert (actions[~blind] == NUM_PREDATOR_ACTIONS - 1).all()
    assert (actions[blind] < NUM_MOVE_ACTIONS).all()
    assert len(actions[blind].unique()) == NUM_MOVE_ACTIONS  # a random walk, not one move
    # judged as a team of its own: it searches as greedy does
    compared = compare_teams(world, walk, scripted("greedy", world=world), scripted("flee", "prey", world), 8, seed=0)
    assert compared.a.idle_when_blind == pytest.approx(compared.b.idle_when_blind, abs=0.05)
    with pytest.raises(Exception, match="unknown hybrid"):
        hybrid_team("teleport", AlwaysAttack(), world)
