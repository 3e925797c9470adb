"""On a CUDA device: the world as on the CPU, run groups, evaluation. Skipped without CUDA;
benchmarks/gpu_check.sh runs them on a GPU machine (``pytest -m cuda``)."""

from __future__ import annotations

import csv

import pytest
import torch

from helpers import GROUP_WORLD

pytestmark = [pytest.mark.cuda,
              pytest.mark.skipif(not torch.cuda.is_available(), reason="needs a CUDA device")]


def test_world_on_cuda_plays_the_cpu_worlds_game():
    from pursuit_marl.env import PursuitConfig, PursuitEnv
    from pursuit_marl.env.policies import scripted_actions

    cfg = PursuitConfig.preset("paper-20x20-8v2-obstacles40")
    envs = [PursuitEnv(cfg, num_envs=64, seed=3, device=d) for d in ("cpu", "cuda")]
    obs = [e.reset() for e in envs]
    for _ in range(60):
        results = []
        for e, o in zip(envs, obs):
            results.append(e.step(scripted_actions("greedy", "predator", e, o), scripted_actions("flee", "prey", e, o)))
        a, b = results
        assert torch.equal(a.predator_rewards, b.predator_rewards.cpu())
        assert torch.equal(a.obs.predator_view, b.obs.predator_view.cpu())
        assert torch.equal(envs[0].predator_pos, envs[1].predator_pos.cpu())
        obs = [r.obs for r in results]


def test_run_group_trains_on_cuda_and_matches_its_runs(tmp_path):
    from pursuit_marl.training.config import TrainConfig
    from pursuit_marl.training.run import train, train_group

    base = TrainConfig.of(preset="paper-15x15-4v1", env=GROUP_WORLD, episodes=3, num_envs=4, updates_per_episode=3,
                       batch_size=32, replay_capacity=2000, hidden=(32, 32), target_update=4, lr=1e-3,
                       eps_points=((0, 1.0), (2, 0.2)), prey="random", progress=False, checkpoint_every=3,
                       device="cuda")
    configs = [base.replace(seed=s) for s in (0, 1, 2)]
    group = train_group(configs, [tmp_path / "g" / f"seed{s}" for s in (0, 1, 2)])
    alone = train(configs[2], tmp_path / "alone")

    def rows(d):
        with open(d / "metrics.csv", newline="") as f:
            return list(csv.DictReader(f))

    g, a = rows(group[2]), rows(alone)
    assert len(g) == len(a) == 3
    # the first game is played at epsilon 1: the same random actions, so the same game, exactly
    assert g[0]["team_return"] == a[0]["team_return"]
    for rg, ra in zip(g, a):  # cuBLAS may choose other kernels for other batch counts: close, not equal
        assert float(rg["loss"]) == pytest.approx(float(ra["loss"]), rel=1e-3, abs=1e-5)


def test_env_step_makes_no_host_sync_on_cuda():
    from pursuit_marl.env import PursuitConfig, PursuitEnv

    env = PursuitEnv(PursuitConfig.preset("paper-20x20-8v2"), num_envs=256, device="cuda", seed=0)
    env.reset()
    pa = torch.zeros(256, 8, dtype=torch.int64, device="cuda")
    qa = torch.zeros(256, 2, dtype=torch.int64, device="cuda")
    env.step(pa, qa)  # warm-up (tables, first allocation)
    torch.cuda.synchronize()
    torch.cuda.set_sync_debug_mode("error")
    try:
        for _ in range(5):
            env.step(pa, qa)
    finally:
        torch.cuda.set_sync_debug_mode(0)


def test_evaluate_on_cuda(tmp_path):
    from pursuit_marl.cli import main
    from pursuit_marl.training.config import TrainConfig
    from pursuit_marl.training.run import train

    run = train(TrainConfig.of(preset="paper-15x15-4v1", env=GROUP_WORLD, episodes=1, num_envs=2, updates_per_episode=1,
                            batch_size=8, replay_capacity=500, hidden=(8,), prey="random", progress=False,
                            device="cuda"), tmp_path / "r")
    assert main(["evaluate", "--run", str(run), "--games", "8", "--device", "cuda"]) == 0
