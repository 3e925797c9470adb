"""Record golden trajectories of the batched world (tests/data/golden/*.npz).

Usage::

    .venv/bin/python tests/data/make_golden.py        # rewrites every file of CASES

These files pin the world's outputs bit for bit: ``tests/test_golden.py`` replays
each recorded game (same config, seeds and actions) and requires every output to
be identical. They were first made from the core as it stood before its rewrite
(commit "golden trajectories of today's core"), so a faster or tidier core has to
reproduce the old one exactly. Rerun this script only when the rules themselves
change on purpose, and say so in the commit.

What is stored per case (numpy arrays; views bit-packed, then compressed):

- ``actions_pred`` (T, E, N), ``actions_prey`` (T, E, M): the actions played;
- after ``reset``: ``reset_*`` observations and state;
- per step t: rewards, terminated, truncated, hits_by_k, captures, captured,
  priority, respawn_pos, the observation after auto-reset, the state after the
  step (positions, prey alive, obstacles, step and episode counters), and, for
  the (step, world) pairs that finished, ``final_obs`` and ``final_state``.

The cases cover the presets, 2x2 bodies, obstacles, sparse and graded rewards,
respawn on and off, E = 1 and E >= 128 (so that each kernel the core had then
was run: pairwise and grid moves, the flat many-world moves, both view paths,
the index_select lookups of large batches), scripted and random actions, and
auto-resets (short episodes).
"""

from __future__ import annotations

import json
import os
import sys
from typing import Any

import numpy as np
import torch

HERE = os.path.dirname(os.path.abspath(__file__))
GOLDEN_DIR = os.path.join(HERE, "golden")

OBS_FIELDS = ("predator_view", "predator_features", "prey_view", "prey_features")
STATE_FIELDS = ("predator_pos", "prey_pos", "prey_alive", "obstacles", "step_count", "episode_index")

#: name -> (config: preset name + overrides, E, seed, steps, actions, kernel forced or None, seed list or None)
CASES: dict[str, dict[str, Any]] = {
    "e1-paper-8v2-scripted": dict(
        preset="paper-20x20-8v2", overrides=dict(max_steps=120, capture_threshold=2), E=1, seed=3, steps=260,
        actions="scripted"),
    "e1-obstacles40-random": dict(
        preset="paper-20x20-8v2-obstacles40", overrides=dict(max_steps=50), E=1, seed=11, steps=130,
        actions="random"),
    "e1-15x15-2x2-sparse-norespawn": dict(
        preset="paper-15x15-4v1-2x2", overrides=dict(max_steps=40, reward_mode="sparse", respawn_prey=False,
                                                     capture_threshold=1, attack_miss_penalty=-0.5),
        E=1, seed=5, steps=150, actions="scripted"),
    "e4-20x20-2x2-obstacles": dict(
        preset="paper-20x20-8v2-obstacles40-2x2", overrides=dict(max_steps=30, capture_threshold=2, prey_speed=2.5),
        E=4, seed=7, steps=70, actions="random"),
    "e3-grid-kernel-crowded": dict(
        preset=None, overrides=dict(height=6, width=6, num_obstacles=3, num_predators=10, num_prey=3,
                                    capture_threshold=2, predator_view_radius=1, prey_view_radius=1,
                                    max_steps=20, respawn_prey=False, prey_speed=0.7),
        E=3, seed=2, steps=60, actions="random"),
    "e3-forced-grid-2x2": dict(
        preset=None, overrides=dict(height=9, width=9, num_obstacles=4, num_predators=3, predator_size=2,
                                    num_prey=2, capture_threshold=1, max_steps=25, reward_mode="sparse",
                                    obs_agent_index=False, prey_speed=3.0),
        E=3, seed=9, steps=60, actions="random", kernel="grid"),
    "e128-obstacles40-random": dict(
        preset="paper-20x20-8v2-obstacles40", overrides=dict(max_steps=12, capture_threshold=1), E=128, seed=100,
        steps=20, actions="random"),
    "e128-30x30-2x2-sparse-norespawn": dict(
        preset="paper-30x30-8v2-2x2", overrides=dict(max_steps=10, reward_mode="sparse", respawn_prey=False,
                                                     capture_threshold=1, predator_view_radius=2),
        E=128, seed=200, steps=22, actions="scripted"),
    "e520-7x7-respawn-per-world-seeds": dict(
        preset=None, overrides=dict(height=7, width=7, num_obstacles=2, num_predators=8, num_prey=2,
                                    capture_threshold=1, predator_view_radius=1, prey_view_radius=2,
                                    max_steps=5, obs_last_reward=False),
        E=520, seed=0, steps=7, actions="random", seeds=[(7 * e + 3) % 1000 for e in range(520)]),
    "e160-15x15-4v1-norespawn-fast": dict(
        preset="paper-15x15-4v1", overrides=dict(max_steps=9, respawn_prey=False, capture_threshold=1,
                                                 prey_speed=2.5, obs_position=False),
        E=160, seed=31, steps=20, actions="random"),
}


def make_config(case: dict[str, Any]):
    from pursuit_marl.env import PursuitConfig

    if case["preset"] is None:
        return PursuitConfig(**case["overrides"])
    return PursuitConfig.preset(case["preset"], **case["overrides"])


def random_actions(rng: np.random.Generator, E: int, N: int, M: int) -> tuple[torch.Tensor, torch.Tensor]:
    """Uniform actions, with attacks made more likely so that hits and captures happen."""
    pa = rng.integers(0, 17, size=(E, N))
    pa = np.where(rng.random((E, N)) < 0.4, rng.integers(9, 17, size=(E, N)), pa)
    qa = np.where(rng.random((E, M)) < 0.3, 0, rng.integers(0, 9, size=(E, M)))
    return torch.as_tensor(pa, dtype=torch.int64), torch.as_tensor(qa, dtype=torch.int64)


def pack_views(view: np.ndarray) -> np.ndarray:
    """0/1 uint8 views (..., C, h, w) as bits along the flattened last three axes."""
    return np.packbits(view.reshape(*view.shape[:-3], -1), axis=-1)


def state_of(env) -> dict[str, np.ndarray]:
    out = {name: getattr(env, name).cpu().numpy().copy() for name in STATE_FIELDS}
    # positions of prey that are not in the game are unspecified: pin them as -1
    out["prey_pos"] = np.where(out["prey_alive"][..., None], out["prey_pos"], -1)
    return out


def record(name: str, case: dict[str, Any]) -> dict[str, np.ndarray]:
    from pursuit_marl.env import PursuitEnv
    from pursuit_marl.env import core
    from pursuit_marl.env.policies import scripted_actions

    cfg = make_config(case)
    E, N, M = case["E"], cfg.num_predators, cfg.num_prey
    old_kernel = getattr(core, "KERNEL", None)
    if case.get("kernel"):
        core.KERNEL = case["kernel"]
    try:
        env = PursuitEnv(cfg, num_envs=E, seed=case["seed"])
    finally:
        if case.get("kernel"):
            core.KERNEL = old_kernel
    env.record_final_map = True
    obs = env.reset(seed=case.get("seeds"))
    rng = np.random.default_rng(case["seed"])
    rec: dict[str, list] = {}

    def add(key, value):
        rec.setdefault(key, []).append(np.asarray(value))

    first = {f"reset_{k}": v for k, v in state_of(env).items()}
    for f in OBS_FIELDS:
        v = getattr(obs, f).cpu().numpy()
        first[f"reset_{f}"] = pack_views(v) if f.endswith("view") else v
    final_rows = []
    for t in range(case["steps"]):
        if case["actions"] == "scripted":
            pa = scripted_actions("greedy", "predator", env, obs)
            qa = scripted_actions("flee", "prey", env, obs)
        else:
            pa, qa = random_actions(rng, E, N, M)
        res = env.step(pa, qa)
        obs = res.obs
        add("actions_pred", pa.numpy())
        add("actions_prey", qa.numpy())
        add("predator_rewards", res.predator_rewards.numpy())
        add("prey_rewards", res.prey_rewards.numpy())
        add("terminated", res.terminated.numpy())
        add("truncated", res.truncated.numpy())
        for f in ("hits_by_k", "captures", "captured"):
            add(f, getattr(res.info, f).numpy())
        add("priority", res.info.draws.priority.numpy())
        add("respawn_pos", res.info.draws.respawn_pos.numpy())
        for f in OBS_FIELDS:
            v = getattr(res.obs, f).numpy()
            add(f, pack_views(v) if f.endswith("view") else v)
        for k, v in state_of(env).items():
            if k == "obstacles":
                v = np.packbits(v.reshape(E, -1), axis=-1)
            add(k, v)
        done = (res.terminated | res.truncated).numpy()
        for e in np.nonzero(done)[0]:
            row = {"t": t, "e": int(e), "final_state": res.info.final_global_map[e].numpy()}
            for f in OBS_FIELDS:
                v = getattr(res.info.final_obs, f)[e].numpy()
                row[f] = pack_views(v) if f.endswith("view") else v
            final_rows.append(row)
        # final_obs equals obs where the world did not finish; that is checked by the test, not stored
    out = {k: np.stack(v) for k, v in rec.items()}
    out.update(first)
    out["final_t"] = np.array([r["t"] for r in final_rows], dtype=np.int64)
    out["final_e"] = np.array([r["e"] for r in final_rows], dtype=np.int64)
    for f in OBS_FIELDS + ("final_state",):
        key = f"final_{f}" if f != "final_state" else "final_state"
        out[key] = np.stack([r[f] for r in final_rows]) if final_rows else np.zeros((0,), np.uint8)
    out["meta"] = np.array(json.dumps({**case, "name": name}))
    return out


def summary(data: dict[str, np.ndarray]) -> str:
    caps = int(data["captures"].sum())
    hits = int(data["hits_by_k"].sum())
    ends = int(data["terminated"].sum()), int(data["truncated"].sum())
    return f"captures {caps}, prey hit {hits}, terminated {ends[0]}, truncated {ends[1]}"


def main(argv: list[str]) -> None:
    os.makedirs(GOLDEN_DIR, exist_ok=True)
    names = argv or list(CASES)
    total = 0
    for name in names:
        data = record(name, CASES[name])
        path = os.path.join(GOLDEN_DIR, f"{name}.npz")
        np.savez_compressed(path, **data)
        size = os.path.getsize(path)
        total += size
        print(f"{name}: {size / 1024:.0f} KiB; {summary(data)}")
    print(f"total {total / 1024:.0f} KiB")


if __name__ == "__main__":
    torch.set_num_threads(1)
    main(sys.argv[1:])
