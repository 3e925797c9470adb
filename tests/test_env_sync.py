"""``step`` never waits for the device on the sync-free path (the default on CUDA).

On the CPU there is nothing to wait for, so the test counts instead: every call
that reads a tensor's value on the host (``item``, ``bool``, ``int``, ``tolist``,
``numpy``, ``nonzero``, ``torch.equal``, ...) and every host array moved to the
device by the world's arrays is counted while the sync-free torch world steps
through captures, respawns, terminations and auto-resets; the count must be 0.
On a CUDA machine, ``test_cuda_step_never_synchronises`` runs the same games
under ``torch.cuda.set_sync_debug_mode("error")``, which raises on any
synchronisation (the lead's GPU check script runs the tests marked ``cuda``).
"""

from __future__ import annotations

import contextlib

import pytest
import torch

from pursuit_marl.env import PursuitConfig, PursuitEnv
from pursuit_marl.env.arrays import TorchArrays
from pursuit_marl.env.kernels import KernelChoice
from pursuit_marl.env.policies import scripted_actions

HOST_READS = [(torch.Tensor, name) for name in
              ("item", "__bool__", "__int__", "__float__", "__index__", "tolist", "numpy", "nonzero", "masked_select")]
HOST_READS += [(torch, "equal"), (torch, "nonzero"), (torch, "masked_select"), (TorchArrays, "asarray")]

#: games that go through every branch of a step: captures and respawns, terminations, truncations
GAMES = {
    "respawn": dict(height=7, width=7, num_predators=6, num_prey=2, capture_threshold=1, max_steps=6),
    "no-respawn-2x2": dict(height=8, width=8, num_predators=3, predator_size=2, num_prey=2, capture_threshold=1,
                           respawn_prey=False, max_steps=7, num_obstacles=3, reward_mode="sparse"),
}


@contextlib.contextmanager
def counting_host_reads():
    """Count calls of the functions in HOST_READS (dict name -> calls) while the block runs."""
    counts: dict[str, int] = {}
    saved = []
    for owner, name in HOST_READS:
        original = getattr(owner, name)
        saved.append((owner, name, original))

        def counted(*args, __original=original, __key=f"{owner.__name__}.{name}", **kwargs):
            counts[__key] = counts.get(__key, 0) + 1
            return __original(*args, **kwargs)

        setattr(owner, name, counted)
    try:
        yield counts
    finally:
        for owner, name, original in saved:
            setattr(owner, name, original)


@pytest.mark.parametrize("game,moves", [("respawn", "pairwise"), ("respawn", "scatter"), ("no-respawn-2x2", "pairwise")])
def test_sync_free_step_reads_nothing_on_the_host(game, moves):
    cfg = PursuitConfig(**GAMES[game])
    env = PursuitEnv(cfg, num_envs=16, seed=0, kernels=KernelChoice("torch", moves, sync_free=True))
    obs = env.reset(seed=3)
    seen = {"captures": 0, "terminated": 0, "truncated": 0}
    for t in range(3 * cfg.max_steps):
        pa = scripted_actions("greedy", "predator", env, obs)  # outside the count: the policy is not the step
        qa = torch.randint(0, 9, (16, cfg.num_prey), generator=torch.Generator().manual_seed(t))
        with counting_host_reads() as counts:
            res = env.step(pa, qa)
        assert not counts, f"step {t} read the device on the host: {counts}"
        obs = res.obs
        seen["captures"] += int(res.info.captures.sum())
        seen["terminated"] += int(res.terminated.sum())
        seen["truncated"] += int(res.truncated.sum())
    # not vacuous: the steps counted went through captures and both kinds of episode end
    assert seen["captures"] > 0 and seen["truncated"] > 0, seen
    if not cfg.respawn_prey:
        assert seen["terminated"] > 0, seen


def test_the_counter_sees_a_host_read():
    """The count is not blind: the default CPU world (which may read flags) is seen reading."""
    env = PursuitEnv(PursuitConfig(**GAMES["respawn"]), num_envs=16, seed=0,
                     kernels=KernelChoice("torch", "pairwise", sync_free=False))
    env.reset()
    with counting_host_reads() as counts:
        env.step(torch.full((16, 6), 9), torch.zeros(16, 2, dtype=torch.int64))
    assert counts, "a world that reads flags on the host was not seen reading"


@pytest.mark.cuda
@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs a CUDA device")
@pytest.mark.parametrize("game", sorted(GAMES))
def test_cuda_step_never_synchronises(game):
    cfg = PursuitConfig(**GAMES[game])
    env = PursuitEnv(cfg, num_envs=256, device="cuda", seed=0)
    assert env.kernels.sync_free, env.kernels
    obs = env.reset(seed=3)
    for t in range(3 * cfg.max_steps):
        pa = scripted_actions("greedy", "predator", env, obs)
        qa = torch.randint(0, 9, (256, cfg.num_prey), device="cuda")
        torch.cuda.set_sync_debug_mode("error")
        try:
            res = env.step(pa, qa)
        finally:
            torch.cuda.set_sync_debug_mode("default")
        obs = res.obs
    torch.cuda.synchronize()
