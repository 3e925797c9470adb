"""Bad arguments at the public entry points give one line naming the argument, the value and what is allowed
(issue 24), never a traceback from inside torch or NumPy, never a silent wrong result."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import torch

import pursuit_marl
from pursuit_marl import ConfigError
from pursuit_marl.cli import main
from pursuit_marl.env import PursuitConfig, PursuitEnv
from pursuit_marl.env.vector_env import PursuitVecEnv

import helpers

SMALL = dict(preset_or_config="paper-15x15-4v1", max_steps=6)
TINY_WORLD = dict(helpers.TINY_WORLD, max_steps=8)


def one_line(err: pytest.ExceptionInfo) -> str:
    text = str(err.value)
    assert "\n" not in text, text
    return text


# ------------------------------------------------------------------------------------ the PettingZoo face
@pytest.mark.parametrize("seed", [-1, 2**32, 2**70, "a", 1.5, True, [3]])
def test_parallel_env_reset_rejects_a_bad_seed(seed):
    env = pursuit_marl.parallel_env(**SMALL)
    with pytest.raises(ConfigError, match="seed") as err:
        env.reset(seed=seed)
    text = one_line(err)
    assert repr(seed) in text and "2**32" in text and "None" in text


def test_parallel_env_reset_takes_every_seed_the_world_tells_apart():
    env = pursuit_marl.parallel_env(**SMALL)
    env.reset(seed=2**32 - 1)
    assert env.world.seed == 2**32 - 1
    a, _ = env.reset(seed=np.int64(5))  # NumPy integers are integers
    b, _ = env.reset(seed=5)
    assert all(np.array_equal(a[k]["view"], b[k]["view"]) for k in a)


@pytest.mark.parametrize("method", ["observation_space", "action_space"])
def test_spaces_of_an_unknown_agent_name_the_agent_and_the_valid_ones(method):
    env = pursuit_marl.parallel_env(**SMALL)
    with pytest.raises(ValueError, match="agent='bogus'") as err:
        getattr(env, method)("bogus")
    text = one_line(err)
    assert "predator_0" in text and "predator_3" in text and "prey_0" in text
    with pytest.raises(ValueError, match="agent="):
        getattr(env, method)(["not", "hashable"])
    assert getattr(env, method)("predator_3") is getattr(env, method + "s")["predator_3"]


def test_render_without_a_render_mode_warns_naming_render_mode():
    env = pursuit_marl.parallel_env(**SMALL)
    env.reset(seed=0)
    with pytest.warns(UserWarning, match="render_mode"):
        assert env.render() is None
    env = pursuit_marl.parallel_env(**SMALL, render_mode="rgb_array")
    env.reset(seed=0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert env.render().ndim == 3


# ------------------------------------------------------------------------------------ the world's device
@pytest.mark.parametrize("device", ["mps", "bogus", "cuda", "cuda:0", None, 1.5])
def test_world_on_a_device_torch_cannot_use_here_is_one_line(device, no_cuda):
    with pytest.raises(ConfigError, match="device") as err:
        PursuitEnv(PursuitConfig.preset("paper-15x15-4v1"), device=device)
    assert "PursuitEnv device=" in one_line(err) and "cpu" in str(err.value)
    with pytest.raises(ConfigError, match="device="):
        pursuit_marl.parallel_env(**SMALL, device=device)
    with pytest.raises(ConfigError, match="device="):
        PursuitVecEnv(num_worlds=1, device=device, **SMALL)


def test_env_and_training_share_one_device_check():
    from pursuit_marl.devices import check_device
    from pursuit_marl.env import core
    from pursuit_marl.experiments.running import runner
    from pursuit_marl.training import run

    assert core.check_device is check_device and run.check_device is check_device and runner.check_device is check_device
    assert check_device("cpu") == torch.device("cpu")
    with pytest.raises(ConfigError, match="^--device 'bogus' is not a torch device"):
        check_device("bogus")


# ------------------------------------------------------------------------------------ the SB3 face
@pytest.mark.parametrize("num_worlds", [0, -2, 1.5, "2", True])
def test_vec_env_reports_num_worlds_by_its_own_name(num_worlds):
    with pytest.raises(ConfigError, match="num_worlds") as err:
        PursuitVecEnv(num_worlds=num_worlds, **SMALL)
    text = one_line(err)
    assert repr(num_worlds) in text and ">= 1" in text and "num_envs=" not in text


# ------------------------------------------------------------------------------------ render --device
def render_args(tmp_path, *extra):
    return ["render", "--preset", "paper-15x15-4v1", "--set", "max_steps=4", "--out", str(tmp_path / "x.gif"),
            *extra]


def test_render_plays_on_the_device_given(tmp_path, capsys, monkeypatch):
    import pursuit_marl.training.play as play

    seen = []
    real = play.play_episode
    monkeypatch.setattr(play, "play_episode", lambda *a, **k: seen.append(k.get("device")) or real(*a, **k))
    assert main(render_args(tmp_path, "--device", "cpu")) == 0
    assert seen == ["cpu"] and (tmp_path / "x.gif").exists()


@pytest.mark.parametrize("device, says", [("bogus", "--device 'bogus' is not a torch device"),
                                          ("cuda", "no CUDA device")])
def test_render_on_a_bad_device_is_one_line(device, says, tmp_path, capsys, no_cuda):
    assert main(render_args(tmp_path, "--device", device)) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and says in err and err.startswith("pursuit-marl render: error: --device")
    assert not (tmp_path / "x.gif").exists()


def test_render_of_a_run_passes_the_device_to_its_teams(tmp_path, capsys, monkeypatch):
    from pursuit_marl.training import loaded_run as policies
    from pursuit_marl.training.config import TrainConfig
    from pursuit_marl.training.run import train

    run = train(TrainConfig.of(preset="paper-15x15-4v1", env=TINY_WORLD, episodes=1, num_envs=1, updates_per_episode=1,
                            batch_size=8, hidden=(8,), replay_capacity=1000, prey="random", progress=False),
                tmp_path / "run")
    seen = []
    real = policies.load_run
    monkeypatch.setattr(policies, "load_run", lambda *a, **k: seen.append(k.get("device")) or real(*a, **k))
    assert main(["render", "--run", str(run), "--out", str(tmp_path / "x.gif"), "--device", "cpu"]) == 0
    assert seen == ["cpu"]
    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    capsys.readouterr()
    assert main(["render", "--run", str(run), "--out", str(tmp_path / "y.gif"), "--device", "cuda"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "no CUDA device" in err and "--device cpu" in err
