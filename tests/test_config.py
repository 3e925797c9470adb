"""PursuitConfig: every validation error names its field, presets load, and MAX_HITTERS_BY_SIZE is right."""

from __future__ import annotations

import dataclasses
import itertools
import re

import pytest

from pursuit_marl import ConfigError
from pursuit_marl.env.config import MAX_HITTERS_BY_SIZE, PRESETS, PursuitConfig
from pursuit_marl.env.reference import attack_cells, body_cells


def field_error(name: str, value) -> str:
    """Regex for the message of an invalid field: it names the field and the value given."""
    return re.escape(f"PursuitConfig.{name}={value!r} is invalid")


# ---------------------------------------------------------------------- defaults and derived sizes
def test_defaults_are_the_rule_books():
    c = PursuitConfig()
    assert (c.height, c.width, c.num_obstacles) == (20, 20, 0)
    assert (c.num_predators, c.predator_size, c.num_prey) == (8, 1, 2)
    assert (c.max_steps, c.capture_threshold, c.respawn_prey, c.prey_speed) == (400, 4, True, 1.5)
    assert (c.reward_mode, c.capture_reward, c.move_penalty, c.attack_miss_penalty) == ("graded", 4.0, -0.2, 0.0)
    assert c.prey_capture_penalty == -10.0 and c.capture_counts_walls is False  # the paper's capture rule
    assert (c.predator_view_radius, c.prey_view_radius) == (3, 4)
    assert c.predator_window == 7 and c.prey_window == 9
    assert PursuitConfig(predator_size=2).predator_window == 8
    assert c.feature_size("predator") == 8 + 17 + 1 + 2
    assert c.feature_size("prey") == 2 + 9 + 1 + 2
    off = PursuitConfig(obs_agent_index=False, obs_last_action=False, obs_last_reward=False, obs_position=False)
    assert off.feature_size("predator") == 0 and off.feature_size("prey") == 0
    # what the team has seen (beyond the paper): 4 features per prey, then a 4 x 4 coverage map; predators only
    team = PursuitConfig(obs_team_sightings=True, obs_team_coverage=True)
    assert team.feature_size("predator") == 8 + 17 + 1 + 2 + 4 * 2 + 16
    assert team.feature_size("prey") == c.feature_size("prey")


# ---------------------------------------------------------------------- every ConfigError path
INT_FIELDS = [
    "height", "width", "num_obstacles", "num_predators", "predator_size", "num_prey", "max_steps",
    "capture_threshold", "predator_view_radius", "prey_view_radius",
]
BOOL_FIELDS = ["capture_counts_walls", "respawn_prey", "obs_agent_index", "obs_last_action", "obs_last_reward", "obs_position",
               "obs_team_sightings", "obs_team_coverage"]
FLOAT_FIELDS = ["prey_speed", "capture_reward", "move_penalty", "attack_miss_penalty", "prey_capture_penalty"]


def test_field_lists_cover_the_dataclass():
    names = {f.name for f in dataclasses.fields(PursuitConfig)}
    assert names == set(INT_FIELDS) | set(BOOL_FIELDS) | set(FLOAT_FIELDS) | {"reward_mode"}


@pytest.mark.parametrize("name", INT_FIELDS)
@pytest.mark.parametrize("bad", [3.0, "4", True, None])
def test_int_fields_reject_non_integers(name, bad):
    with pytest.raises(ConfigError, match=field_error(name, bad) + ".*integer"):
        PursuitConfig(**{name: bad})


@pytest.mark.parametrize("name", BOOL_FIELDS)
@pytest.mark.parametrize("bad", [1, 0, "yes", None])
def test_bool_fields_reject_non_bools(name, bad):
    with pytest.raises(ConfigError, match=field_error(name, bad) + ".*true or false"):
        PursuitConfig(**{name: bad})


@pytest.mark.parametrize("name", FLOAT_FIELDS)
@pytest.mark.parametrize("bad", [float("nan"), float("inf"), -float("inf"), "1.5", True, None])
def test_float_fields_reject_non_finite_or_non_numbers(name, bad):
    with pytest.raises(ConfigError, match=field_error(name, bad) + ".*finite number"):
        PursuitConfig(**{name: bad})


def test_float_fields_accept_ints():
    c = PursuitConfig(prey_speed=1, capture_reward=5, move_penalty=0, attack_miss_penalty=-1, prey_capture_penalty=-3)
    assert c.prey_speed == 1 and c.capture_reward == 5


RANGE_ERRORS = [
    # (overrides, field, allowed-text fragment)
    (dict(height=4), "height", "5..512"),
    (dict(height=513), "height", "5..512"),
    (dict(width=4), "width", "5..512"),
    (dict(width=513), "width", "5..512"),
    (dict(num_obstacles=-1), "num_obstacles", ">= 0"),
    (dict(num_predators=0), "num_predators", ">= 1"),
    (dict(num_predators=-3), "num_predators", ">= 1"),
    (dict(predator_size=3), "predator_size", "1 or 2"),
    (dict(predator_size=0), "predator_size", "1 or 2"),
    (dict(num_prey=0), "num_prey", ">= 1"),
    (dict(max_steps=0), "max_steps", ">= 1"),
    (dict(capture_threshold=0), "capture_threshold", "1..8"),
    (dict(capture_threshold=9), "capture_threshold", "1..8"),
    (dict(num_predators=3, capture_threshold=4), "capture_threshold", "1..3"),
    (dict(predator_size=2, capture_threshold=5), "capture_threshold", "1..4"),
    (dict(predator_size=2, num_predators=2, capture_threshold=3), "capture_threshold", "1..2"),
    (dict(prey_speed=0), "prey_speed", "0 < prey_speed <= 3"),
    (dict(prey_speed=-1.0), "prey_speed", "0 < prey_speed <= 3"),
    (dict(prey_speed=3.01), "prey_speed", "0 < prey_speed <= 3"),
    (dict(reward_mode="dense"), "reward_mode", "'graded' or 'sparse'"),
    (dict(reward_mode=1), "reward_mode", "'graded' or 'sparse'"),
    (dict(predator_view_radius=0), "predator_view_radius", "1..16"),
    (dict(predator_view_radius=17), "predator_view_radius", "1..16"),
    (dict(prey_view_radius=0), "prey_view_radius", "1..16"),
    (dict(prey_view_radius=17), "prey_view_radius", "1..16"),
]


@pytest.mark.parametrize("overrides,name,allowed", RANGE_ERRORS, ids=[f"{r[1]}={list(r[0].values())}" for r in RANGE_ERRORS])
def test_range_errors_name_field_value_and_range(overrides, name, allowed):
    with pytest.raises(ConfigError, match=field_error(name, overrides[name]) + ".*" + re.escape(allowed)):
        PursuitConfig(**overrides)


def test_range_edges_are_accepted():
    PursuitConfig(height=5, width=512, num_predators=1, capture_threshold=1)
    PursuitConfig(prey_speed=3.0)
    PursuitConfig(prey_speed=0.01)
    PursuitConfig(capture_threshold=8)
    PursuitConfig(predator_size=2, capture_threshold=4)
    PursuitConfig(predator_view_radius=16, prey_view_radius=1)


def test_crowded_world_is_rejected_at_config_time():
    with pytest.raises(ConfigError, match=r"too crowded.*20 obstacles.*4 predators x 1 cells.*2 prey = 26.*5x5.*25"):
        PursuitConfig(height=5, width=5, num_obstacles=20, num_predators=4, num_prey=2)
    with pytest.raises(ConfigError, match=r"too crowded.*4 predators x 4 cells"):
        PursuitConfig(height=5, width=5, num_obstacles=8, num_predators=4, predator_size=2, num_prey=2)
    # exactly full is allowed
    PursuitConfig(height=5, width=5, num_obstacles=19, num_predators=4, num_prey=2)


def test_2x2_placement_guarantee_is_checked():
    with pytest.raises(ConfigError, match=r"3 predators of size 2 cannot be guaranteed a place on a 5x5 grid"):
        PursuitConfig(height=5, width=5, num_predators=3, predator_size=2, num_prey=1, capture_threshold=2)
    PursuitConfig(height=5, width=5, num_predators=2, predator_size=2, num_prey=1, capture_threshold=2)


def test_replace_revalidates():
    c = PursuitConfig()
    with pytest.raises(ConfigError, match=field_error("height", 2)):
        dataclasses.replace(c, height=2)
    assert dataclasses.replace(c, height=9).height == 9


def test_config_is_frozen():
    with pytest.raises(dataclasses.FrozenInstanceError):
        PursuitConfig().height = 10  # type: ignore[misc]


# ---------------------------------------------------------------------- presets and dicts
@pytest.mark.parametrize("name", sorted(PRESETS))
def test_every_preset_loads(name):
    c = PursuitConfig.preset(name)
    for key, value in PRESETS[name].items():
        assert getattr(c, key) == value
    assert c.predator_size == (2 if name.endswith("-2x2") else 1)


def test_paper_presets_have_the_papers_worlds():
    assert PursuitConfig.preset("paper-15x15-4v1").num_predators == 4
    assert PursuitConfig.preset("paper-20x20-8v2-obstacles40").num_obstacles == 40
    assert PursuitConfig.preset("paper-30x30-8v2").height == 30
    assert len(PRESETS) == 8


def test_preset_overrides_and_their_validation():
    c = PursuitConfig.preset("paper-20x20-8v2", reward_mode="sparse", max_steps=50)
    assert c.reward_mode == "sparse" and c.max_steps == 50 and c.num_predators == 8
    with pytest.raises(ConfigError, match=field_error("capture_threshold", 8)):
        PursuitConfig.preset("paper-20x20-8v2-2x2", capture_threshold=8)


def test_unknown_preset_lists_the_known_ones():
    with pytest.raises(ConfigError, match=r"unknown preset 'paper-99x99'.*paper-15x15-4v1.*paper-20x20-8v2"):
        PursuitConfig.preset("paper-99x99")


def test_unknown_fields_are_named():
    with pytest.raises(ConfigError, match=r"no field\(s\) bogus, speed; known fields are: .*height"):
        PursuitConfig.from_dict({"height": 10, "speed": 2, "bogus": 1})
    with pytest.raises(ConfigError, match=r"no field\(s\) grid_size"):
        PursuitConfig.preset("paper-15x15-4v1", grid_size=12)


def test_dict_round_trip():
    c = PursuitConfig.preset("paper-20x20-8v2-obstacles40-2x2", prey_speed=2.5)
    assert PursuitConfig.from_dict(c.to_dict()) == c


# ---------------------------------------------------------------------- MAX_HITTERS_BY_SIZE by brute force
def _max_hitters(size: int) -> int:
    """Most non-overlapping bodies of side ``size`` that can all hit one 1x1 prey (with some attack),
    by exhaustive search over every subset of the possible attacker positions."""
    prey = (10, 10)
    candidates = []
    for r in range(prey[0] - 3, prey[0] + 4):
        for c in range(prey[1] - 3, prey[1] + 4):
            cells = set(body_cells((r, c), size))
            if prey in cells:
                continue
            if any(prey in attack_cells((r, c), size, d) for d in range(8)):
                candidates.append(cells)
    for n in range(len(candidates), 0, -1):
        for combo in itertools.combinations(candidates, n):
            if sum(len(b) for b in combo) == len(set().union(*combo)):
                return n
    return 0


def test_max_hitters_by_size_by_brute_force():
    assert _max_hitters(1) == 8
    assert _max_hitters(2) == 4
    assert MAX_HITTERS_BY_SIZE == {1: _max_hitters(1), 2: _max_hitters(2)}


def test_four_2x2_hitters_are_achievable():
    # The pinwheel: four 2x2 bodies around prey (3,3), each hitting it.
    bodies = {(1, 2): 4, (2, 4): 6, (4, 3): 0, (3, 1): 2}  # top-left -> attack direction (S, W, N, E)
    cells = [cell for tl in bodies for cell in body_cells(tl, 2)]
    assert len(cells) == len(set(cells)) == 16 and (3, 3) not in cells
    for tl, d in bodies.items():
        assert (3, 3) in attack_cells(tl, 2, d)
