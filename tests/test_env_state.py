"""Setting and reading the batched world's state: set_state checks what it is given, the readable
state is a copy, and a set state plays on exactly as the reference world does from it."""

from __future__ import annotations

import importlib.util
import sys

import numpy as np
import pytest
import torch

from pursuit_marl import ConfigError
from pursuit_marl.env import PursuitConfig, PursuitEnv
from pursuit_marl.env import kernels
from pursuit_marl.env.kernels import KernelChoice
from pursuit_marl.env.reference import ReferenceWorld

CFG = PursuitConfig(height=7, width=7, num_predators=2, num_prey=1, capture_threshold=2, max_steps=20)


def fresh(kernels=None) -> PursuitEnv:
    env = PursuitEnv(CFG, num_envs=2, seed=0, kernels=kernels)
    env.reset()
    return env


@pytest.mark.parametrize("kernels", [KernelChoice("numpy"), KernelChoice("torch"), KernelChoice("torch", sync_free=True)])
def test_a_set_state_plays_on_as_the_reference(kernels):
    env = fresh(kernels)
    obstacles = torch.zeros(2, 7, 7, dtype=torch.bool)
    obstacles[:, 3, 3] = True
    pred = torch.tensor([[[2, 2], [2, 4]], [[0, 0], [6, 6]]])
    prey = torch.tensor([[[1, 3]], [[5, 5]]])
    env.set_state(obstacles=obstacles, predator_pos=pred, prey_pos=prey, step_count=torch.tensor([5, 19]))
    assert torch.equal(env.obstacles, obstacles) and torch.equal(env.predator_pos, pred)
    assert env.step_count.tolist() == [5, 19]
    refs = [ReferenceWorld(CFG, obstacles[e].numpy(), pred[e].tolist(), prey[e].tolist(), step_count=[5, 19][e])
            for e in range(2)]
    for e in range(2):  # the features' memory is kept; the views follow the new state
        assert np.array_equal(env.observe().predator_view[e].numpy(), refs[e].observe().predator_view)
    res = env.step(torch.tensor([[10, 16], [3, 0]]), torch.tensor([[0], [7]]))  # world 0: both attack prey (1, 3)
    out = [refs[e].step(*([[10, 16], [3, 0]][e], [[0], [7]][e]), res.info.draws.priority[e].tolist(),
                        [tuple(p) for p in res.info.draws.respawn_pos[e].tolist()]) for e in range(2)]
    assert res.predator_rewards.tolist() == [o.predator_rewards for o in out]
    assert res.info.captures.tolist() == [1, 0]
    assert res.truncated.tolist() == [False, True]  # world 1 was set at step 19 of 20
    assert env.step_count.tolist() == [6, 0]
    assert np.array_equal(res.info.final_obs.predator_view[0].numpy(), out[0].obs.predator_view)


def test_readable_state_is_a_copy():
    env = fresh()
    before = env.global_map().clone()
    env.predator_pos[0, 0] = torch.tensor([6, 6])
    env.prey_alive[:] = False
    env.obstacles[:] = True
    assert torch.equal(env.global_map(), before)


@pytest.mark.parametrize("kwargs, match", [
    (dict(predator_pos=torch.zeros(2, 3, 2, dtype=torch.int64)), r"predator_pos must have shape \(2, 2, 2\)"),
    (dict(predator_pos=torch.zeros(2, 2, 2)), "predator_pos must be an integer array"),
    (dict(obstacles=torch.zeros(2, 7, 7, dtype=torch.int64)), "obstacles must be a bool array"),
    (dict(predator_pos=torch.tensor([[[0, 0], [0, 7]]] * 2)), r"world 0: predator 1 covers \(0, 7\), outside"),
    (dict(predator_pos=torch.tensor([[[1, 1], [1, 1]]] * 2)), r"predator 1 and predator 0 both cover \(1, 1\)"),
    (dict(predator_pos=torch.tensor([[[1, 1], [2, 2]]] * 2), prey_pos=torch.tensor([[[2, 2]]] * 2)),
     r"prey 0 and predator 1 both cover \(2, 2\)"),
    (dict(obstacles=torch.ones(2, 7, 7, dtype=torch.bool)), "an obstacle"),
    (dict(step_count=torch.tensor([0, 20])), r"step_count must lie in 0\.\.19"),
])
def test_set_state_refuses_an_illegal_state_and_changes_nothing(kwargs, match):
    env = fresh()
    before = env.global_map().clone(), env.step_count.clone()
    with pytest.raises(ValueError, match=match):
        env.set_state(**kwargs)
    assert torch.equal(env.global_map(), before[0]) and torch.equal(env.step_count, before[1])


def test_set_state_before_reset_and_bad_kernels_are_clear():
    with pytest.raises(RuntimeError, match="before reset"):
        PursuitEnv(CFG).set_state(step_count=torch.zeros(1, dtype=torch.int64))
    with pytest.raises(ConfigError, match="scatter.*1x1"):
        PursuitEnv(PursuitConfig.preset("paper-15x15-4v1-2x2"), kernels=KernelChoice("torch", "scatter"))
    with pytest.raises(ConfigError, match="numpy"):
        PursuitEnv(CFG, kernels=KernelChoice("numpy", "pairwise", sync_free=True))
    with pytest.raises(ConfigError, match="KernelChoice"):
        PursuitEnv(CFG, kernels="fast")
    with pytest.raises(ConfigError, match="views='joint' needs arrays='numpy'"):
        PursuitEnv(CFG, kernels=KernelChoice("torch", views="joint"))
    with pytest.raises(ConfigError, match="views="):
        PursuitEnv(CFG, kernels=KernelChoice("numpy", views="merged"))
    with pytest.raises(ConfigError, match="moves='compiled' needs arrays='numpy'"):
        PursuitEnv(CFG, kernels=KernelChoice("torch", "compiled"))
    with pytest.raises(ConfigError, match="views='compiled' needs arrays='numpy'"):
        PursuitEnv(CFG, kernels=KernelChoice("torch", views="compiled"))


def test_compiled_available_says_whether_numba_imports(monkeypatch):
    kernels.compiled_available.cache_clear()
    try:
        monkeypatch.setitem(sys.modules, "numba", None)  # an import of numba now raises ImportError
        assert kernels.compiled_available() is False
        monkeypatch.undo()
        kernels.compiled_available.cache_clear()
        assert kernels.compiled_available() is (importlib.util.find_spec("numba") is not None)
    finally:
        kernels.compiled_available.cache_clear()


def test_without_numba_the_compiled_kernels_are_refused_and_not_chosen(monkeypatch):
    """numba is optional (the [fast] extra): without it a forced compiled kernel is a one-line error
    saying what to install, and the default falls back to the NumPy kernels (same results)."""
    monkeypatch.setattr(kernels, "compiled_available", lambda: False)
    for choice in (KernelChoice("numpy", "compiled", views="compiled"), KernelChoice("numpy", views="compiled")):
        with pytest.raises(ConfigError, match=r"needs numba.*pip install 'pursuit-marl\[fast\]'"):
            PursuitEnv(CFG, kernels=choice)
    assert PursuitEnv(CFG, num_envs=1).kernels == KernelChoice("numpy", "pairwise", False, "joint")
    assert PursuitEnv(CFG, num_envs=4).kernels == KernelChoice("numpy", "pairwise", False, "by_team")


def test_prey_out_of_the_game_can_be_set_and_stay_out():
    cfg = PursuitConfig(height=7, width=7, num_predators=2, num_prey=2, capture_threshold=2, respawn_prey=False)
    env = PursuitEnv(cfg, num_envs=1)
    env.reset()
    env.set_state(prey_alive=torch.tensor([[True, False]]))
    res = env.step(torch.zeros(1, 2, dtype=torch.int64), torch.zeros(1, 2, dtype=torch.int64))
    assert env.prey_alive.tolist() == [[True, False]] and not res.obs.prey_view[0, 1].any()
    assert not res.obs.prey_features[0, 1].any()
