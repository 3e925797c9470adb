"""The PettingZoo adapter passes PettingZoo's own API and seed tests."""

import numpy as np
import pytest
from pettingzoo.test import parallel_api_test, parallel_seed_test

import pursuit_marl
from pursuit_marl import ConfigError


@pytest.mark.parametrize(
    "kwargs",
    [
        dict(preset_or_config="paper-15x15-4v1", max_steps=60),
        dict(preset_or_config="paper-20x20-8v2-2x2", max_steps=40, prey_policy="random"),
        dict(preset_or_config="paper-15x15-4v1", max_steps=60, learning_prey=True, respawn_prey=False,
             capture_threshold=1),
    ],
)
def test_parallel_api(kwargs):
    env = pursuit_marl.parallel_env(**kwargs)
    parallel_api_test(env, num_cycles=100)


def test_parallel_seed():
    parallel_seed_test(lambda: pursuit_marl.parallel_env("paper-15x15-4v1", max_steps=50))
    parallel_seed_test(lambda: pursuit_marl.parallel_env("paper-15x15-4v1", max_steps=50, learning_prey=True))


def test_episode_runs_to_truncation_and_spaces_are_stable():
    env = pursuit_marl.parallel_env("paper-15x15-4v1", max_steps=25, render_mode="rgb_array")
    obs, infos = env.reset(seed=3)
    assert env.observation_space("predator_0") is env.observation_space("predator_0")
    assert set(obs) == {f"predator_{i}" for i in range(4)}
    assert obs["predator_0"]["view"].shape == (4, 7, 7)
    steps = 0
    while env.agents:
        obs, rew, term, trunc, info = env.step({a: env.action_space(a).sample() for a in env.agents})
        steps += 1
        frame = env.render()
    assert steps == 25 and all(trunc.values())
    assert frame.shape[2] == 3 and frame.dtype == np.uint8


def test_learning_prey_leave_when_captured_without_respawn():
    # capture threshold 1 and prey standing still next to greedy attacks is hard to script here, so
    # check the bookkeeping directly: a prey that is terminated is no longer an agent.
    env = pursuit_marl.parallel_env("paper-15x15-4v1", learning_prey=True, respawn_prey=False,
                                    capture_threshold=1, max_steps=400, height=5, width=5)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    for _ in range(400):
        if not env.agents:
            break
        acts = {a: int(rng.integers(9, 17)) if a.startswith("predator") else 0 for a in env.agents}
        obs, rew, term, trunc, info = env.step(acts)
        for a, t in term.items():
            if t:
                assert a not in env.agents
    assert not env.agents  # the single prey was captured (terminated) or time ran out


def test_bad_arguments_are_clear():
    with pytest.raises(ConfigError, match="prey_policy"):
        pursuit_marl.parallel_env("paper-15x15-4v1", prey_policy="smart")
    with pytest.raises(ConfigError, match="unknown preset"):
        pursuit_marl.parallel_env("paper-99x99")
    with pytest.raises(ConfigError, match="num_obstacles"):
        pursuit_marl.parallel_env("paper-15x15-4v1", num_obstacles=-1)
