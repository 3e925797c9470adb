"""The world reproduces recorded trajectories bit for bit (tests/data/golden, made by tests/data/make_golden.py).

The files were recorded from the core as it was before its rewrite; every output
of every step (observations after auto-reset, final observations and states of
finished worlds, rewards, flags, info, random draws, and the state) must be
identical. Scripted games also check that the scripted policies, fed from the
world's own generator, choose the recorded actions again.
"""

from __future__ import annotations

import json
import os
import sys

import numpy as np
import pytest
import torch

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "data"))

import make_golden  # noqa: E402  (tests/data is not a package)
from make_golden import GOLDEN_DIR, OBS_FIELDS, STATE_FIELDS, make_config, pack_views  # noqa: E402

from pursuit_marl.env import PursuitEnv  # noqa: E402
from pursuit_marl.env.policies import scripted_actions  # noqa: E402

from helpers import VARIANTS, default_variant, variant_params  # noqa: E402  (every kernel variant, by name)

CASES = sorted(make_golden.CASES)


def load(name: str) -> dict[str, np.ndarray]:
    path = os.path.join(GOLDEN_DIR, f"{name}.npz")
    with np.load(path) as data:
        return {k: data[k] for k in data.files}


def same(got: np.ndarray, want: np.ndarray, where: str) -> None:
    """Equal bit for bit (floats compared as their bits, so -0.0 is not 0.0)."""
    assert got.shape == want.shape, f"{where}: shape {got.shape}, recorded {want.shape}"
    assert got.dtype == want.dtype, f"{where}: dtype {got.dtype}, recorded {want.dtype}"
    if got.dtype.kind == "f":
        got, want = got.view(f"u{got.itemsize}"), want.view(f"u{want.itemsize}")
    if not np.array_equal(got, want):
        bad = np.argwhere(got != want)
        raise AssertionError(f"{where}: {len(bad)} entries differ, first at {bad[0].tolist()}: "
                             f"{got[tuple(bad[0])]} vs recorded {want[tuple(bad[0])]}")


def packed(field: str, value: torch.Tensor) -> np.ndarray:
    v = value.cpu().numpy()
    return pack_views(v) if field.endswith("view") else v


def current_state(env: PursuitEnv) -> dict[str, np.ndarray]:
    out = make_golden.state_of(env)
    out["obstacles"] = np.packbits(out["obstacles"].reshape(env.num_envs, -1), axis=-1)
    return out


def replay(name: str, make_env=PursuitEnv) -> dict[str, int]:
    """Replay one recorded game through ``make_env(config, num_envs=, seed=)``; returns what it saw."""
    data = load(name)
    case = json.loads(str(data["meta"]))
    cfg = make_config(case)
    env = make_env(cfg, num_envs=case["E"], seed=case["seed"])
    env.record_final_map = True
    obs = env.reset(seed=case.get("seeds"))
    for f in OBS_FIELDS:
        same(packed(f, getattr(obs, f)), data[f"reset_{f}"], f"{name} reset {f}")
    for k, v in make_golden.state_of(env).items():
        same(v, data[f"reset_{k}"], f"{name} reset {k}")
    finals = {(int(t), int(e)): i for i, (t, e) in enumerate(zip(data["final_t"], data["final_e"]))}
    for t in range(len(data["actions_pred"])):
        pa = torch.as_tensor(data["actions_pred"][t])
        qa = torch.as_tensor(data["actions_prey"][t])
        if case["actions"] == "scripted":
            same(scripted_actions("greedy", "predator", env, obs).numpy(), pa.numpy(), f"{name} step {t} greedy")
            same(scripted_actions("flee", "prey", env, obs).numpy(), qa.numpy(), f"{name} step {t} flee")
        res = env.step(pa, qa)
        obs = res.obs
        where = f"{name} step {t}"
        same(res.predator_rewards.numpy(), data["predator_rewards"][t], f"{where} predator_rewards")
        same(res.prey_rewards.numpy(), data["prey_rewards"][t], f"{where} prey_rewards")
        same(res.terminated.numpy(), data["terminated"][t], f"{where} terminated")
        same(res.truncated.numpy(), data["truncated"][t], f"{where} truncated")
        for f in ("hits_by_k", "captures", "captured"):
            same(getattr(res.info, f).numpy(), data[f][t], f"{where} {f}")
        same(res.info.draws.priority.numpy(), data["priority"][t], f"{where} priority")
        same(res.info.draws.respawn_pos.numpy(), data["respawn_pos"][t], f"{where} respawn_pos")
        for f in OBS_FIELDS:
            same(packed(f, getattr(res.obs, f)), data[f][t], f"{where} obs.{f}")
        for k, v in current_state(env).items():
            same(v, data[k][t], f"{where} {k}")
        done = (res.terminated | res.truncated).numpy()
        for e in range(case["E"]):
            i = finals.get((t, e))
            assert (i is not None) == bool(done[e]), f"{where}: world {e} finished differently"
            for f in OBS_FIELDS:
                final = packed(f, getattr(res.info.final_obs, f)[e])
                if i is None:  # a world that goes on: final_obs is obs
                    same(final, packed(f, getattr(res.obs, f)[e]), f"{where} world {e} final_obs.{f}")
                else:
                    same(final, data[f"final_{f}"][i], f"{where} world {e} final_obs.{f}")
            if i is not None:
                same(res.info.final_global_map[e].numpy(), data["final_state"][i], f"{where} world {e} final_state")
    assert set(STATE_FIELDS) <= set(current_state(env))
    return {"steps": len(data["actions_pred"]), "captures": int(data["captures"].sum()),
            "finished": len(finals)}


@pytest.mark.parametrize("name", CASES)
def test_world_reproduces_recorded_trajectory(name):
    seen = replay(name)
    assert seen["steps"] > 0 and seen["finished"] > 0  # every case plays through an auto-reset


def test_recordings_hold_captures_and_both_endings():
    """Not vacuous: the recordings as a whole hold captures, terminations and truncations."""
    totals = {"captures": 0, "terminated": 0, "truncated": 0}
    for name in CASES:
        data = load(name)
        totals["captures"] += int(data["captures"].sum())
        totals["terminated"] += int(data["terminated"].sum())
        totals["truncated"] += int(data["truncated"].sum())
    assert all(v > 0 for v in totals.values()), totals


def test_a_changed_output_is_caught():
    """The comparison is strict: one flipped view bit in a recording fails the replay."""
    data = load(CASES[0])
    bits = data["predator_view"].copy()
    bits[len(bits) // 2].flat[0] ^= 1
    with pytest.raises(AssertionError, match="flipped: 1 entries differ"):
        same(bits, data["predator_view"], "flipped")


VARIANT_CASES = ["e3-forced-grid-2x2", "e3-grid-kernel-crowded", "e128-obstacles40-random",
                 "e128-30x30-2x2-sparse-norespawn", "e160-15x15-4v1-norespawn-fast"]


@pytest.mark.parametrize("variant", variant_params(slow_but=default_variant(128)))
def test_every_kernel_variant_reproduces_the_recordings(variant):
    """Each kernel variant, forced, replays recordings of few and many worlds bit for bit (the edit loop: the
    default variant of many worlds; the others are checked against the reference world there too)."""
    kernels = VARIANTS[variant]
    played = 0
    for name in VARIANT_CASES:
        case = json.loads(str(load(name)["meta"]))
        if kernels.moves == "scatter" and make_config(case).predator_size != 1:
            continue
        if kernels.sync_free and name.startswith("e128-30x30"):  # redraws 128 30x30 layouts a step: slow on a CPU
            continue
        replay(name, lambda cfg, **kw: PursuitEnv(cfg, kernels=kernels, **kw))
        played += 1
    assert played >= 3
