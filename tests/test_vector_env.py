"""The SB3 vector face: E worlds as E x N single-predator environments (pursuit_marl.env.vector_env)."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import VecCheckNan, VecMonitor

from pursuit_marl import ConfigError
from pursuit_marl.env import PursuitConfig, PursuitEnv
from pursuit_marl.env.vector_env import PursuitVecEnv

SMALL = dict(preset_or_config="paper-15x15-4v1", max_steps=6, capture_threshold=1)


def test_spaces_shapes_and_auto_reset_follow_sb3_conventions():
    venv = PursuitVecEnv(num_worlds=3, prey_policy="random", **SMALL)
    assert venv.num_envs == 12 and venv.action_space.n == 17
    obs = venv.reset()
    assert obs.shape == (12,) + venv.observation_space.shape and obs.dtype == np.float32
    assert all(venv.observation_space.contains(o) for o in obs)
    rng = np.random.default_rng(0)
    for t in range(1, 8):
        actions = rng.integers(0, 17, size=12)
        obs, rewards, dones, infos = venv.step(actions)
        assert obs.shape == (12, venv.observation_space.shape[0]) and rewards.dtype == np.float32
        assert dones.dtype == np.bool_ and len(infos) == 12
        for k in range(12):
            assert ("terminal_observation" in infos[k]) == bool(dones[k])
        if t == 6:  # the 6-step episodes end together, cut off by the time limit
            assert dones.all() and all(i["TimeLimit.truncated"] for i in infos)
            assert not np.array_equal(obs, np.stack([i["terminal_observation"] for i in infos]))
        else:
            assert not dones.any()


def test_the_vector_face_is_the_batched_world_flattened():
    """Rewards, observations and terminal observations are exactly the world's, predator by predator."""
    venv = PursuitVecEnv(num_worlds=2, prey_policy="flee", seed=5, **SMALL)
    world = PursuitEnv(PursuitConfig.preset("paper-15x15-4v1", max_steps=6, capture_threshold=1), num_envs=2, seed=5)
    from pursuit_marl.env.policies import scripted_actions

    obs, wobs = venv.reset(), world.reset()
    rng = np.random.default_rng(1)
    for _ in range(8):
        actions = rng.integers(0, 17, size=8)
        want = torch.cat([wobs.predator_view.reshape(8, -1).float(), wobs.predator_features.reshape(8, -1)], 1)
        assert np.array_equal(obs, want.numpy())
        qa = scripted_actions("flee", "prey", world, wobs)
        res = world.step(torch.as_tensor(actions).view(2, 4), qa)
        obs, rewards, dones, infos = venv.step(actions)
        assert np.array_equal(rewards, res.predator_rewards.reshape(-1).numpy())
        assert np.array_equal(dones, np.repeat((res.terminated | res.truncated).numpy(), 4))
        wobs = res.obs


def test_termination_is_not_reported_as_truncation():
    venv = PursuitVecEnv("paper-15x15-4v1", num_worlds=4, prey_policy="random", respawn_prey=False,
                         capture_threshold=1, max_steps=200, height=5, width=5)
    venv.reset()
    rng = np.random.default_rng(0)
    ends = []
    for _ in range(200):
        _, _, dones, infos = venv.step(rng.integers(9, 17, size=16))  # attacks only: prey get caught
        ends += [infos[k]["TimeLimit.truncated"] for k in np.nonzero(dones)[0]]
    assert ends and not any(ends)  # every end was a capture of all prey (terminated)


def test_seeded_runs_repeat_and_bad_input_is_clear():
    def run():
        venv = PursuitVecEnv(num_worlds=2, prey_policy="random", **SMALL)
        venv.seed(11)
        out = [venv.reset()]
        for t in range(7):
            out.append(venv.step(np.full(8, t % 17))[0])
        return np.stack(out)

    assert np.array_equal(run(), run())
    venv = PursuitVecEnv(num_worlds=2, **SMALL)
    with pytest.raises(RuntimeError, match="before reset"):
        venv.step(np.zeros(8, dtype=np.int64))
    venv.reset()
    with pytest.raises(ValueError, match="8 integer actions"):
        venv.step(np.zeros(8) + 0.5)
    with pytest.raises(ConfigError, match="prey_policy"):
        PursuitVecEnv(num_worlds=1, prey_policy="smart")
    assert venv.get_attr("render_mode") == [None] * 8 and venv.env_is_wrapped(object) == [False] * 8


def test_a_prey_policy_can_be_any_callable():
    calls = []

    def stay(world, obs):
        calls.append(obs.prey_view.shape)
        return torch.zeros(world.num_envs, world.M, dtype=torch.int64)

    venv = PursuitVecEnv(num_worlds=2, prey_policy=stay, **SMALL)
    venv.reset()
    venv.step(np.zeros(8, dtype=np.int64))
    assert calls == [(2, 1, 4, 9, 9)]


def test_sb3_ppo_trains_through_the_vector_face():
    venv = VecMonitor(VecCheckNan(PursuitVecEnv(num_worlds=4, prey_policy="random", **SMALL), raise_exception=True))
    model = PPO("MlpPolicy", venv, n_steps=16, batch_size=64, n_epochs=1, seed=0, device="cpu",
                policy_kwargs=dict(net_arch=[32]))
    before = [p.detach().clone() for p in model.policy.parameters()]
    model.learn(total_timesteps=512)
    assert model.num_timesteps >= 512
    assert any(not torch.equal(a, b) for a, b in zip(before, model.policy.parameters()))
    assert len(model.ep_info_buffer) > 0  # VecMonitor saw whole episodes end (done at the time limit)


def test_seed_none_leaves_numpys_global_generator_alone():
    """SB3 calls seed(None) for a fresh seed: it is drawn from the OS, not from the user's np.random state."""
    import numpy as np

    from pursuit_marl.env.vector_env import PursuitVecEnv

    venv = PursuitVecEnv("paper-15x15-4v1", num_worlds=2)
    np.random.seed(123)
    before = np.random.get_state()[1].copy()
    first = venv.seed(None)
    assert (np.random.get_state()[1] == before).all()
    assert len(set(first)) == 2 and venv.seed(None) != first  # a fresh seed each time (collisions: 1 in 2**31)
