"""Team sightings (PursuitConfig.obs_team_sightings): what each predator's features say about where the team saw
the prey, checked on constructed states against values worked out by hand from the rule (env/sightings.py).

The reference world states the same rule in plain loops; tests/test_reference_parity.py compares the two on random
games (two of its configs switch sightings on: 2x2 bodies, and prey that leave the game)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from pursuit_marl.env import PursuitConfig, PursuitEnv
from pursuit_marl.env.kernels import KernelChoice
from pursuit_marl.env.config import SIGHTING_FEATURES

STAY = 0
KERNELS = {"numpy": KernelChoice("numpy", "pairwise", False), "torch": KernelChoice("torch", "pairwise", False)}


def world(kernels="numpy", **fields):
    base = dict(height=10, width=12, num_predators=2, num_prey=2, max_steps=50, capture_threshold=2,
                obs_team_sightings=True)
    cfg = PursuitConfig(**{**base, **fields})
    env = PursuitEnv(cfg, num_envs=1, seed=3, kernels=KERNELS[kernels])
    env.reset()
    return cfg, env


def sightings(cfg, obs, predator: int) -> np.ndarray:
    """(M, 4) the sighting block of one predator's features: [known, row offset, col offset, age] per prey."""
    block = obs.predator_features[0, predator, -SIGHTING_FEATURES * cfg.num_prey:]
    return block.reshape(cfg.num_prey, SIGHTING_FEATURES).numpy().astype(np.float64)


def place(env, predators, prey, obstacles=None, alive=None):
    cfg = env.config
    env.set_state(predator_pos=torch.tensor([predators]), prey_pos=torch.tensor([prey]),
                  obstacles=torch.zeros(1, cfg.height, cfg.width, dtype=torch.bool) if obstacles is None else obstacles,
                  prey_alive=None if alive is None else torch.tensor([alive]))
    return env.observe()


def stay(env):
    return env.step(torch.zeros(1, env.config.num_predators, dtype=torch.int64),
                    torch.zeros(1, env.config.num_prey, dtype=torch.int64))


def test_the_option_adds_four_features_per_prey_to_predators_only():
    plain = PursuitConfig.preset("paper-20x20-8v2")
    shared = PursuitConfig.preset("paper-20x20-8v2", obs_team_sightings=True)
    assert shared.feature_size("predator") == plain.feature_size("predator") + 4 * 2
    assert shared.feature_size("prey") == plain.feature_size("prey")
    assert not plain.obs_team_sightings  # the paper's worlds: off


@pytest.mark.parametrize("kernels", sorted(KERNELS))
def test_a_prey_seen_by_one_predator_is_known_to_the_other_with_its_offset(kernels):
    cfg, env = world(kernels)
    # predator 0 at (2, 2) sees the prey at (2, 5) (distance 3 = the radius); predator 1 at (8, 10) sees nothing
    obs = place(env, [(2, 2), (8, 10)], [(2, 5), (9, 0)])
    far = sightings(cfg, obs, 1)
    # prey 0 is known; prey 1 at (9, 0) is 10 columns from predator 1, seen by nobody: unknown, last
    np.testing.assert_allclose(far[0], [1, (2 - 8) / 9, (5 - 10) / 11, 0], rtol=1e-6)
    np.testing.assert_allclose(far[1], [0, 0, 0, 1])
    near = sightings(cfg, obs, 0)
    np.testing.assert_allclose(near[0], [1, 0, 3 / 11, 0], rtol=1e-6)


def test_the_view_radius_is_euclidean_from_the_body_centre():
    cfg, env = world()
    # (3, 1) away: distance sqrt(10) > 3, not seen; (2, 2) away: sqrt(8) <= 3, seen
    obs = place(env, [(4, 4), (0, 11)], [(7, 5), (9, 11)])
    assert sightings(cfg, obs, 0)[:, 0].tolist() == [0, 0]
    obs = place(env, [(4, 4), (0, 11)], [(6, 6), (9, 11)])
    assert sightings(cfg, obs, 0)[0, 0] == 1


def test_a_2x2_body_sees_from_its_centre():
    cfg, env = world(predator_size=2, num_predators=2)
    # body (2, 2)-(3, 3), centre (2.5, 2.5); prey at (2, 6): offsets (-0.5, 3.5), distance sqrt(12.5) <= 3.5?
    # the radius is 3: 12.5 > 9, not seen; at (2, 5): (-0.5, 2.5), 6.5 <= 9, seen
    obs = place(env, [(2, 2), (7, 9)], [(2, 6), (0, 11)])
    assert sightings(cfg, obs, 0)[0, 0] == 0
    obs = place(env, [(2, 2), (7, 9)], [(2, 5), (0, 11)])
    np.testing.assert_allclose(sightings(cfg, obs, 0)[0], [1, -0.5 / 9, 2.5 / 11, 0], rtol=1e-6)


def test_obstacles_do_not_hide_a_prey_and_edges_count_as_cells():
    cfg, env = world()
    walls = torch.zeros(1, cfg.height, cfg.width, dtype=torch.bool)
    walls[0, 0, 1:4] = True  # a wall between the predator and the prey in the corner
    obs = place(env, [(1, 2), (9, 11)], [(0, 0), (9, 5)], obstacles=walls)
    np.testing.assert_allclose(sightings(cfg, obs, 1)[0], [1, (0 - 9) / 9, (0 - 11) / 11, 0], rtol=1e-6)


def test_the_team_remembers_where_it_last_saw_a_prey_and_how_long_ago():
    cfg, env = world()
    place(env, [(2, 2), (8, 10)], [(2, 5), (9, 0)])
    east = 3
    res = env.step(torch.zeros(1, 2, dtype=torch.int64), torch.tensor([[east, STAY]]))  # one cell on step 0
    assert env.prey_pos[0, 0].tolist() == [2, 6]  # 4 cells from predator 0: out of everyone's view
    for steps in range(1, 4):
        if steps > 1:
            res = stay(env)
        got = sightings(cfg, res.obs, 1)[0]
        np.testing.assert_allclose(got, [1, (2 - 8) / 9, (5 - 10) / 11, steps / 50], rtol=1e-6)


def test_known_prey_come_nearest_first_for_each_predator():
    cfg, env = world(num_predators=2)
    obs = place(env, [(1, 1), (8, 10)], [(8, 7), (1, 4)])  # each predator sees one prey
    first = sightings(cfg, obs, 0)
    assert first[0, 1:3].tolist() == pytest.approx([0, 3 / 11])  # prey 1, 3 cells away, first for predator 0
    second = sightings(cfg, obs, 1)
    assert second[0, 1:3].tolist() == pytest.approx([0, -3 / 11])  # prey 0 first for predator 1


def test_a_new_episode_and_a_prey_out_of_the_game_forget():
    cfg, env = world(respawn_prey=False, capture_threshold=1, num_prey=2, max_steps=5)
    place(env, [(2, 2), (8, 10)], [(2, 3), (8, 11)])
    attack_east = 9 + 2  # attacks are 9..16 in the move order N, NE, E, ...
    res = env.step(torch.tensor([[attack_east, STAY]]), torch.zeros(1, 2, dtype=torch.int64))
    assert res.info.captures.item() == 1
    left = sightings(cfg, res.obs, 1)
    assert left[:, 0].tolist() == [1, 0]  # only prey 1 is still known (nearest first: the captured one is gone)
    np.testing.assert_allclose(left[1], [0, 0, 0, 1])
    for _ in range(4):  # to the end of the episode: the next one starts from what its first state shows
        res = stay(env)
    assert res.truncated.item()
    # the new episode's memory is exactly what its first state shows (both prey back in the game)
    predators, prey = env.predator_pos[0].tolist(), env.prey_pos[0].tolist()
    seen_now = [any((pr - r) ** 2 + (pc - c) ** 2 <= 9 for r, c in predators) for pr, pc in prey]
    got = sightings(cfg, res.obs, 0)
    assert sorted(got[:, 0].tolist()) == sorted(float(s) for s in seen_now)
    assert all(got[got[:, 0] == 1, 3] == 0)  # seen now: age 0


def test_the_paper_world_is_unchanged_by_the_option_apart_from_the_features():
    """The option only adds features: the same seed and actions give the same game, the same views and the same
    leading features."""
    plain, shared = (PursuitConfig.preset("paper-15x15-4v1", max_steps=30, obs_team_sightings=flag)
                     for flag in (False, True))
    a, b = PursuitEnv(plain, num_envs=4, seed=9), PursuitEnv(shared, num_envs=4, seed=9)
    oa, ob = a.reset(), b.reset()
    g = torch.Generator().manual_seed(0)
    for _ in range(40):
        pred, prey = torch.randint(0, 17, (4, 4), generator=g), torch.randint(0, 9, (4, 1), generator=g)
        ra, rb = a.step(pred, prey), b.step(pred, prey)
        assert torch.equal(ra.predator_rewards, rb.predator_rewards)
        assert torch.equal(ra.obs.predator_view, rb.obs.predator_view)
        assert torch.equal(ra.obs.predator_features, rb.obs.predator_features[..., :plain.feature_size("predator")])
        assert torch.equal(ra.obs.prey_features, rb.obs.prey_features)


# ---------------------------------------------------------------------------- the coverage map
def coverage(cfg, obs, predator: int = 0) -> np.ndarray:
    """(B, B) the coverage map of one predator's features."""
    from pursuit_marl.env.config import COVERAGE_BLOCKS

    block = obs.predator_features[0, predator, -COVERAGE_BLOCKS ** 2:]
    return block.reshape(COVERAGE_BLOCKS, COVERAGE_BLOCKS).numpy().astype(np.float64)


def hand_coverage(cfg, seen_at: dict, step: int) -> np.ndarray:
    """The coverage map stated from the rule: blocks of rows r*4//H and columns c*4//W, each the mean of
    min(step - seen, 50) / 50 over its cells (50 for a cell not seen)."""
    total, count = np.zeros((4, 4)), np.zeros((4, 4))
    for r in range(cfg.height):
        for c in range(cfg.width):
            seen = seen_at.get((r, c))
            total[r * 4 // cfg.height, c * 4 // cfg.width] += 50 if seen is None else min(step - seen, 50)
            count[r * 4 // cfg.height, c * 4 // cfg.width] += 1
    return total / (count * 50)


def circle(cfg, top_left) -> set:
    r0, c0 = top_left
    R, s = cfg.predator_view_radius, cfg.predator_size
    return {(r, c) for r in range(cfg.height) for c in range(cfg.width)
            if (2 * r - 2 * r0 - (s - 1)) ** 2 + (2 * c - 2 * c0 - (s - 1)) ** 2 <= 4 * R * R}


@pytest.mark.parametrize("kernels", sorted(KERNELS))
def test_the_coverage_map_marks_what_the_team_sees_and_ages_the_rest(kernels):
    cfg, env = world(kernels, obs_team_sightings=False, obs_team_coverage=True, height=9, width=13)
    corner, middle = (0, 0), (4, 8)  # one predator's circle is cut by the grid's corner
    obs = place(env, [corner, middle], [(8, 3), (8, 12)])
    seen = {cell: 0 for cell in circle(cfg, corner) | circle(cfg, middle)}
    np.testing.assert_allclose(coverage(cfg, obs), hand_coverage(cfg, seen, 0), rtol=1e-6)
    np.testing.assert_array_equal(coverage(cfg, obs, 0), coverage(cfg, obs, 1))  # the team's map: one for all
    east, south = 3, 5
    for step in range(1, 4):  # predator 1 walks east, predator 0 south: old cells age, new ones are seen now
        res = env.step(torch.tensor([[south, east]]), torch.zeros(1, 2, dtype=torch.int64))
        predators = [tuple(p) for p in env.predator_pos[0].tolist()]
        seen.update({cell: step for p in predators for cell in circle(cfg, p)})
        np.testing.assert_allclose(coverage(cfg, res.obs), hand_coverage(cfg, seen, step), rtol=1e-6)


def test_the_coverage_map_of_a_2x2_team_among_obstacles():
    cfg, env = world(obs_team_sightings=False, obs_team_coverage=True, predator_size=2, num_obstacles=0)
    walls = torch.zeros(1, cfg.height, cfg.width, dtype=torch.bool)
    walls[0, 3, 2:7] = True  # obstacles are seen through, and are cells of the map like any other
    obs = place(env, [(1, 3), (6, 8)], [(9, 0), (0, 11)], obstacles=walls)
    seen = {cell: 0 for cell in circle(cfg, (1, 3)) | circle(cfg, (6, 8))}
    np.testing.assert_allclose(coverage(cfg, obs), hand_coverage(cfg, seen, 0), rtol=1e-6)


def test_a_new_episode_starts_a_fresh_coverage_map():
    cfg, env = world(obs_team_coverage=True, max_steps=3)
    place(env, [(0, 0), (9, 11)], [(5, 5), (5, 6)])
    for _ in range(3):
        res = stay(env)
    assert res.truncated.item()
    predators = [tuple(p) for p in env.predator_pos[0].tolist()]
    seen = {cell: 0 for p in predators for cell in circle(cfg, p)}
    np.testing.assert_allclose(coverage(cfg, res.obs), hand_coverage(cfg, seen, 0), rtol=1e-6)
