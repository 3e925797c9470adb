"""Property-based invariants of the batched pursuit world (PursuitEnv).

Random small configs and random actions; after every step:
- bodies stay inside the grid and never overlap each other or obstacles;
- predators move at most one cell (Chebyshev) per step, prey at most ceil(prey_speed);
- graded team reward per world = sum over prey of k^2 (from hits_by_k), prey rewards and captures
  agree with hits_by_k;
- the global state and the views are consistent with the positions.
Also: determinism (same seed and actions, same trajectory), and E batched worlds seeded
s, s+1, ... equal E single worlds seeded s+e.
"""

from __future__ import annotations

import math

import numpy as np
import torch
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from pursuit_marl import ConfigError
from pursuit_marl.env import PursuitConfig, PursuitEnv
from pursuit_marl.env.config import MAX_HITTERS_BY_SIZE

SETTINGS = dict(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.too_slow])
FEW = dict(SETTINGS, max_examples=12)  # the determinism tests play several envs per example


@st.composite
def configs(draw, reward_mode=None, attack_miss_penalty=None):
    size = draw(st.sampled_from([1, 2]))
    height = draw(st.integers(5, 10))
    width = draw(st.integers(5, 12))
    num_predators = draw(st.integers(1, 6 if size == 1 else 3))
    num_prey = draw(st.integers(1, 3))
    free = height * width - size * size * num_predators - num_prey
    num_obstacles = draw(st.integers(0, max(0, min(8, free))))
    threshold = draw(st.integers(1, min(num_predators, MAX_HITTERS_BY_SIZE[size], 3)))
    kw = dict(
        height=height, width=width, predator_size=size, num_predators=num_predators, num_prey=num_prey,
        num_obstacles=num_obstacles, capture_threshold=threshold,
        prey_speed=draw(st.sampled_from([0.5, 1.0, 1.5, 2.0, 2.5, 3.0])),
        reward_mode=reward_mode or draw(st.sampled_from(["graded", "sparse"])),
        respawn_prey=draw(st.booleans()),
        max_steps=draw(st.integers(3, 25)),
        attack_miss_penalty=draw(st.sampled_from([0.0, -0.5])) if attack_miss_penalty is None else attack_miss_penalty,
        predator_view_radius=draw(st.integers(1, 4)),
        prey_view_radius=draw(st.integers(1, 4)),
    )
    try:
        return PursuitConfig(**kw)
    except ConfigError:
        assume(False)


def random_actions(rng: np.random.Generator, E: int, cfg: PursuitConfig, attack_bias: float):
    pa = rng.integers(0, 17, size=(E, cfg.num_predators))
    attack = rng.random((E, cfg.num_predators)) < attack_bias
    pa = np.where(attack, rng.integers(9, 17, size=pa.shape), pa)
    qa = rng.integers(0, 9, size=(E, cfg.num_prey))
    return torch.as_tensor(pa, dtype=torch.int64), torch.as_tensor(qa, dtype=torch.int64)


def check_bodies(env: PursuitEnv) -> None:
    cfg = env.config
    s = cfg.predator_size
    obstacles = env.obstacles.cpu().numpy()
    pred = env.predator_pos.cpu().numpy()
    prey = env.prey_pos.cpu().numpy()
    alive = env.prey_alive.cpu().numpy()
    state = env.global_map().cpu().numpy()
    for e in range(env.num_envs):
        cover = np.zeros((cfg.height, cfg.width), dtype=np.int64)
        want_pred = np.zeros_like(cover)
        for i in range(cfg.num_predators):
            r, c = pred[e, i]
            assert 0 <= r and r + s <= cfg.height and 0 <= c and c + s <= cfg.width, f"predator {i} at {(r, c)}"
            cover[r : r + s, c : c + s] += 1
            want_pred[r : r + s, c : c + s] = 1
        want_prey = np.zeros_like(cover)
        for j in range(cfg.num_prey):
            if alive[e, j]:
                r, c = prey[e, j]
                assert 0 <= r < cfg.height and 0 <= c < cfg.width, f"prey {j} at {(r, c)}"
                cover[r, c] += 1
                want_prey[r, c] = 1
        assert cover.max() <= 1, f"world {e}: bodies overlap"
        assert not (cover.astype(bool) & obstacles[e]).any(), f"world {e}: a body covers an obstacle"
        assert obstacles[e].sum() == cfg.num_obstacles
        assert np.array_equal(state[e, 0], obstacles[e].astype(np.uint8))
        assert np.array_equal(state[e, 1], want_pred.astype(np.uint8))
        assert np.array_equal(state[e, 2], want_prey.astype(np.uint8))


def check_obs_basic(env: PursuitEnv, obs) -> None:
    """Views are 0/1, channels 0-2 vanish outside the mask, dead prey see and show nothing."""
    for view in (obs.predator_view, obs.prey_view):
        v = view.cpu().numpy()
        assert v.dtype == np.uint8 and v.max() <= 1
        mask = v[:, :, 3:4]
        assert not (v[:, :, :3] * (1 - mask)).any()
    alive = env.prey_alive.cpu().numpy()
    pv = obs.prey_view.cpu().numpy()
    pf = obs.prey_features.cpu().numpy()
    for e, j in zip(*np.nonzero(~alive)):
        assert not pv[e, j].any() and not pf[e, j].any()
    for e, j in zip(*np.nonzero(alive)):
        assert pv[e, j, 3].any()


# ---------------------------------------------------------------------- invariants along random play
@settings(**SETTINGS)
@given(cfg=configs(), seed=st.integers(0, 10_000), attack_bias=st.sampled_from([0.0, 0.3, 0.8]))
def test_bodies_movement_and_rewards(cfg, seed, attack_bias):
    E = 3
    env = PursuitEnv(cfg, num_envs=E, seed=seed)
    obs = env.reset()
    check_bodies(env)
    check_obs_basic(env, obs)
    rng = np.random.default_rng(seed)
    prey_reach = math.ceil(cfg.prey_speed)
    for _ in range(2 * cfg.max_steps + 3):
        pred_before = env.predator_pos.clone()
        prey_before = env.prey_pos.clone()
        alive_before = env.prey_alive.clone()
        count_before = env.step_count.clone()
        pa, qa = random_actions(rng, E, cfg, attack_bias)
        res = env.step(pa, qa)
        check_bodies(env)
        check_obs_basic(env, res.obs)
        done = (res.terminated | res.truncated).tolist()
        hbk = res.info.hits_by_k
        k = torch.arange(1, 9)
        for e in range(E):
            # info and rewards agree with each other
            assert int(res.info.captures[e]) == int(hbk[e, cfg.capture_threshold - 1 :].sum())
            prey_sum = float(res.prey_rewards[e].sum())
            want = -float((hbk[e] * k).sum()) + cfg.prey_capture_penalty * int(res.info.captures[e])
            assert math.isclose(prey_sum, want, abs_tol=1e-4)
            if cfg.reward_mode == "graded" and cfg.attack_miss_penalty == 0.0:
                assert float(res.predator_rewards[e].sum()) == float((hbk[e] * k * k).sum())
            attacking = pa[e] >= 9
            assert (res.predator_rewards[e][~attacking & (pa[e] == 0)] == 0).all()
            if bool(res.terminated[e]):
                assert not cfg.respawn_prey, "only worlds without respawn terminate"
            if done[e]:
                assert int(env.step_count[e]) == 0
                continue
            assert bool(env.prey_alive[e].any()), "a world that goes on has prey left"
            assert int(env.step_count[e]) == int(count_before[e]) + 1
            # movement per step
            step_pred = (env.predator_pos[e] - pred_before[e]).abs().amax(-1)
            assert int(step_pred.max()) <= 1
            assert (step_pred[attacking | (pa[e] == 0)] == 0).all(), "attacking or staying predators moved"
            respawned = res.info.draws.respawn_pos[e, :, 0] >= 0
            still = alive_before[e] & env.prey_alive[e] & ~respawned
            step_prey = (env.prey_pos[e] - prey_before[e]).abs().amax(-1)
            assert int(step_prey[still].max()) <= prey_reach if bool(still.any()) else True
            assert (step_prey[still & (qa[e] == 0)] == 0).all()
            # the priority draw is a permutation
            assert sorted(res.info.draws.priority[e].tolist()) == list(range(cfg.num_predators + cfg.num_prey))


@settings(**SETTINGS)
@given(cfg=configs(reward_mode="graded", attack_miss_penalty=0.0), seed=st.integers(0, 10_000))
def test_graded_team_reward_is_sum_of_k_squared(cfg, seed):
    E = 4
    env = PursuitEnv(cfg, num_envs=E, seed=seed)
    env.reset()
    rng = np.random.default_rng(seed + 1)
    k = torch.arange(1, 9)
    for _ in range(cfg.max_steps):
        res = env.step(*random_actions(rng, E, cfg, 0.9))
        team = res.predator_rewards.sum(1)
        want = (res.info.hits_by_k * k * k).sum(1).to(torch.float32)
        assert torch.equal(team, want)
        assert (res.predator_rewards >= 0).all()
    # each individual reward is a sum of k's, so it is a non-negative integer
    assert torch.equal(res.predator_rewards, res.predator_rewards.round())


# ---------------------------------------------------------------------- determinism
def play(env: PursuitEnv, actions) -> list:
    out = [tuple(t.clone() for t in env.reset())]
    for pa, qa in actions:
        res = env.step(pa, qa)
        out.append(
            (
                *res.obs, *res.info.final_obs, res.predator_rewards, res.prey_rewards, res.terminated, res.truncated,
                res.info.hits_by_k, res.info.captures, res.info.draws.priority, res.info.draws.respawn_pos,
                env.predator_pos.clone(), env.prey_pos.clone(), env.prey_alive.clone(), env.obstacles.clone(),
                env.step_count.clone(), env.episode_index.clone(),
            )
        )
    return out


def assert_same(a: list, b: list, what: str) -> None:
    assert len(a) == len(b)
    for t, (x, y) in enumerate(zip(a, b)):
        for n, (u, v) in enumerate(zip(x, y)):
            assert u.shape == v.shape and torch.equal(u, v), f"{what}: step {t}, item {n} differs"


@settings(**FEW)
@given(cfg=configs(), seed=st.integers(0, 10_000), E=st.integers(1, 3))
def test_same_seed_and_actions_same_trajectory(cfg, seed, E):
    rng = np.random.default_rng(seed)
    actions = [random_actions(rng, E, cfg, 0.5) for _ in range(2 * cfg.max_steps + 2)]
    a = play(PursuitEnv(cfg, num_envs=E, seed=seed), actions)
    b = play(PursuitEnv(cfg, num_envs=E, seed=seed), actions)
    assert_same(a, b, "two envs with the same seed")
    env = PursuitEnv(cfg, num_envs=E, seed=seed + 1)
    play(env, actions[:3])
    env.reset(seed=seed)  # re-seeding (and play's reset() keeps that seed) gives the first trajectory again
    assert_same(a, play(env, actions), "reset(seed=...) re-seeds")


@settings(**FEW)
@given(cfg=configs(), seed=st.integers(0, 10_000), E=st.integers(2, 4))
def test_batched_worlds_equal_single_worlds(cfg, seed, E):
    rng = np.random.default_rng(seed)
    actions = [random_actions(rng, E, cfg, 0.5) for _ in range(2 * cfg.max_steps + 2)]
    batched = play(PursuitEnv(cfg, num_envs=E, seed=seed), actions)
    for e in range(E):
        single = play(
            PursuitEnv(cfg, num_envs=1, seed=seed + e), [(pa[e : e + 1], qa[e : e + 1]) for pa, qa in actions]
        )
        sliced = [tuple(u[e : e + 1] for u in step) for step in batched]
        assert_same(sliced, single, f"batched world {e} vs single world seeded {seed + e}")


def test_uniform_is_deterministic_and_per_world():
    cfg = PursuitConfig(height=8, width=8, num_predators=2, num_prey=1, capture_threshold=1)
    a = PursuitEnv(cfg, num_envs=3, seed=11)
    a.reset()
    b = PursuitEnv(cfg, num_envs=1, seed=12)
    b.reset()
    ua = a.uniform(5, (4,))
    assert ua.shape == (3, 4) and bool(((ua >= 0) & (ua < 1)).all())
    assert torch.equal(ua, a.uniform(5, (4,)))
    assert torch.equal(ua[1:2], b.uniform(5, (4,)))
    assert not torch.equal(ua, a.uniform(6, (4,)))


def test_final_global_map_is_the_map_before_auto_reset():
    from pursuit_marl.env import PursuitConfig, PursuitEnv

    env = PursuitEnv(PursuitConfig(height=7, width=7, num_predators=2, num_prey=1, capture_threshold=2, max_steps=3), num_envs=2)
    env.reset()
    env.record_final_map = True
    zeros = torch.zeros(2, 2, dtype=torch.int64), torch.zeros(2, 1, dtype=torch.int64)
    for _ in range(2):
        res = env.step(*zeros)
        assert torch.equal(res.info.final_global_map, env.global_map())  # no reset: the map after the step
    before = env.global_map()
    res = env.step(*zeros)  # step 3 truncates and resets both worlds
    assert bool(res.truncated.all())
    assert torch.equal(res.info.final_global_map, before)  # nobody moved (all stayed) before the reset
    assert not torch.equal(env.global_map(), before)  # the new layout differs


def test_bad_actions_are_clear_errors_and_change_nothing():
    import pytest

    env = PursuitEnv(PursuitConfig.preset("paper-15x15-4v1"), num_envs=3, seed=0)
    env.reset()
    before = env.global_map().clone()
    ok_pred, ok_prey = torch.zeros(3, 4, dtype=torch.int64), torch.zeros(3, 1, dtype=torch.int64)
    for pred, prey, match in (
        (torch.full((3, 4), 17), ok_prey, r"predator_actions must lie in 0\.\.16, got values 17\.\.17"),
        (ok_pred, torch.full((3, 1), -1), r"prey_actions must lie in 0\.\.8, got values -1\.\.-1"),
        (ok_pred, torch.full((3, 1), 9), r"prey_actions must lie in 0\.\.8"),
        (ok_pred.float(), ok_prey, "predator_actions must be an integer tensor"),
        (ok_pred[:, :3], ok_prey, r"predator_actions must have shape \(3, 4\)"),
        (ok_pred, ok_prey[:2], r"prey_actions must have shape \(3, 1\)"),
        # both teams wrong: the predators' error is the one reported
        (torch.full((3, 4), 17), ok_prey[:2], r"predator_actions must lie in 0\.\.16"),
    ):
        with pytest.raises(ValueError, match=match):
            env.step(pred, prey)
    assert torch.equal(env.global_map(), before) and int(env.step_count.max()) == 0
    env.step(ok_pred, ok_prey)  # valid actions still step
    assert int(env.step_count.max()) == 1
    env.step([[0, 1, 2, 3]] * 3, np.array([[4]] * 3))  # nested lists and NumPy arrays are taken as well
    assert int(env.step_count.max()) == 2


@settings(**FEW)
@given(cfg=configs(), seed=st.integers(0, 10_000))
def test_per_world_seeds_equal_single_worlds(cfg, seed):
    """reset(seed=[s0, s1, ...]): world e plays exactly as a single world seeded s_e (how run groups seed)."""
    import pytest
    from pursuit_marl import ConfigError

    seeds = [seed + 7, seed, seed + 1_000_003]
    rng = np.random.default_rng(seed)
    actions = [random_actions(rng, 3, cfg, 0.5) for _ in range(2 * cfg.max_steps + 2)]
    env = PursuitEnv(cfg, num_envs=3, seed=99)
    env.reset(seed=seeds)
    batched = play(env, actions)  # play's reset() keeps the per-world seeds
    for e, s in enumerate(seeds):
        single = play(PursuitEnv(cfg, num_envs=1, seed=s), [(pa[e : e + 1], qa[e : e + 1]) for pa, qa in actions])
        assert_same([tuple(u[e : e + 1] for u in step) for step in batched], single, f"world {e} vs seed {s}")
    for bad in ([1, 2], [1, -2, 3], [1.0, 2, 3], -1):
        with pytest.raises(ConfigError, match="reset seed"):
            env.reset(seed=bad)
