"""The rule book as pure functions of an explicit state (env/rules.py, env/state.py): one step is a
function of (state, actions, draws) alone, the same for NumPy and torch arrays and for every kernel, and
the host's hints change no bit of it."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch

from pursuit_marl.env import PursuitConfig, PursuitEnv
from pursuit_marl.env.policies import scripted_actions
from pursuit_marl.env.rules import NO_HINTS, StepDraws, observe, step_rules
from pursuit_marl.env.state import WorldState

from helpers import PARITY_WORLDS, VARIANTS, variant_params

E = 3


def trajectory(name: str, config: dict, kernels, steps: int = 40):
    """The world state (as numpy) after every step of a scripted random game (auto-resets included)."""
    cfg = PursuitConfig(**config)
    env = PursuitEnv(cfg, num_envs=E, seed=11, kernels=kernels)
    env.reset()
    g = torch.Generator().manual_seed(4)
    states = [env.world_state]
    for _ in range(steps):
        env.step(torch.randint(0, 17, (E, cfg.num_predators), generator=g),
                 torch.randint(0, 9, (E, cfg.num_prey), generator=g))
        states.append(env.world_state)
    return [WorldState(*(f.numpy() for f in s)) for s in states]


@pytest.mark.parametrize("variant", variant_params())
@pytest.mark.parametrize("config", list(PARITY_WORLDS), ids=list(PARITY_WORLDS))
def test_every_kernel_gives_the_same_states(config, variant):
    """The whole state (seeds, keys, counters, cells, the feature memory and the static grids), compared
    field by field after every step with the plain NumPy kernels'."""
    if VARIANTS[variant].moves == "scatter" and PARITY_WORLDS[config].get("predator_size", 1) != 1:
        pytest.skip("scatter moves are for 1x1 predators only (refused otherwise)")
    base = trajectory(config, PARITY_WORLDS[config], VARIANTS["numpy-pairwise"])
    other = trajectory(config, PARITY_WORLDS[config], VARIANTS[variant])
    for t, (a, b) in enumerate(zip(base, other)):
        for field in WorldState._fields:
            assert np.array_equal(getattr(a, field), getattr(b, field)), f"{variant}: step {t}, {field}"


@pytest.mark.parametrize("variant", ["numpy-pairwise", "torch-pairwise"])
def test_a_step_is_a_pure_function_of_state_actions_and_draws(variant):
    """step_rules changes none of its inputs, gives the same result twice, and gives it without the host's
    hints (the path that reads nothing on the host computes every world in full)."""
    cfg = PursuitConfig(**PARITY_WORLDS["7x11-graded-respawn"])
    env = PursuitEnv(cfg, num_envs=E, seed=2, kernels=VARIANTS[variant])
    env.reset()
    rules, xp = env.rules, env.rules.xp
    captures, obs = 0, env.observe()
    for _ in range(60):  # greedy predators and random prey: captures and respawns happen
        state, hints = env._state, dataclasses.replace(env._hints)
        actions = xp.asarray(torch.cat([scripted_actions("greedy", "predator", env, obs),
                                        scripted_actions("random", "prey", env, obs)], 1).numpy())
        draws = StepDraws(*env._draws.values(state.world_key, state.step_count, hints.steps))
        kept = WorldState(*(xp.copy(x) for x in state))
        first, out = step_rules(rules, state, actions, draws, hints)
        again, out2 = step_rules(rules, state, actions, draws, hints)
        plain, out3 = step_rules(rules, state, actions, draws, NO_HINTS)
        for field in WorldState._fields:
            assert np.array_equal(np.asarray(getattr(state, field)), np.asarray(getattr(kept, field))), field
            for other in (again, plain):
                assert np.array_equal(np.asarray(getattr(first, field)), np.asarray(getattr(other, field))), field
        for a, b, c in zip(out, out2, out3):
            assert np.array_equal(np.asarray(a), np.asarray(b)) and np.array_equal(np.asarray(a), np.asarray(c))
        for a, b in zip(observe(rules, first, NO_HINTS), observe(rules, first, hints)):
            assert np.array_equal(np.asarray(a), np.asarray(b))
        captures += int(np.asarray(out.captured).sum())
        obs = env.step(actions[:, :cfg.num_predators], actions[:, cfg.num_predators:]).obs
    assert captures > 0, "captures and respawns must happen for the test to mean something"


def test_world_state_is_a_copy_and_set_state_builds_one():
    cfg = PursuitConfig(height=7, width=7, num_predators=2, num_prey=1, capture_threshold=2, max_steps=20)
    env = PursuitEnv(cfg, num_envs=2, seed=0)
    env.reset()
    state = env.world_state
    state.cell[:] = 0
    state.step_count[:] = 7
    assert not torch.equal(env.world_state.cell, state.cell) and env.step_count.tolist() == [0, 0]
    obstacles = torch.zeros(2, 7, 7, dtype=torch.bool)
    obstacles[:, 3, 3] = True
    env.set_state(obstacles=obstacles, predator_pos=torch.tensor([[[0, 0], [0, 2]]] * 2),
                  prey_pos=torch.tensor([[[6, 6]]] * 2), step_count=torch.tensor([4, 5]))
    after = env.world_state
    assert torch.equal(after.obstacles, obstacles) and after.step_count.tolist() == [4, 5]
    assert torch.equal(after.world_key, state.world_key) and torch.equal(after.episode, state.episode)
    # the derived grids follow the obstacles: the obstacle's cell is a wall of the moves
    grid = env.rules.grid
    assert bool(after.walls[0, (3 + grid.pad) * grid.width + 3 + grid.pad])
    walls, view_source = env.rules.static_grids(env.rules.xp.asarray(obstacles.numpy()))
    assert np.array_equal(after.walls.numpy(), np.asarray(walls))
    assert np.array_equal(after.view_source.numpy(), np.asarray(view_source))
