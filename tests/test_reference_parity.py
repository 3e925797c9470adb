"""The batched torch world (PursuitEnv) against the plain-Python reference world, step by step.

For each config a batch of E worlds is stepped with random actions. Each world
has its own :class:`ReferenceWorld`, built from the env's state after every
reset and fed the step's random draws (``res.info.draws``: priority and respawn
cells). After every step the two must agree exactly on positions, alive flags,
the global state, observations (views and features; ``final_obs`` for the
finished step), rewards, hits_by_k, captures, terminated and truncated.

Action policies (drawn per world per episode) include a "hunter" that attacks
any prey it can hit and otherwise walks toward the nearest prey, so that
captures and blocked moves really happen; the test counts both and fails if it
did not see them, so it cannot pass vacuously.

Every kernel variant (``kernels.KernelChoice``: NumPy or torch arrays, pairwise,
scatter or compiled moves, views by team, joint or compiled, with and without
``sync_free``) is forced in turn, with few worlds
(E = 6) and with many (E = 128, short episodes so that every world auto-resets; the edit loop,
``-m "not slow"``, runs only the variant 128 worlds get by default with many),
across the worlds of ``PARITY_WORLDS`` in tests/helpers.py (2x2 bodies, obstacles,
sparse and graded, respawn on and off); the test checks that the variant asked for is the one
that ran.
"""

from __future__ import annotations

import numpy as np
import pytest
import torch

import dataclasses

from pursuit_marl.env import PursuitConfig, PursuitEnv
from pursuit_marl.env.config import DIRECTIONS
from pursuit_marl.env.kernels import KernelChoice, compiled_available
from pursuit_marl.env.reference import ReferenceWorld, attack_cells

from helpers import PARITY_WORLDS, VARIANTS, default_variant, variant_params

E = 6

#: Allowed difference of the position features, in float32 units in the last place. The rule book's
#: value is row / (height - 1), correctly rounded, so 0 (exact) is required; raise it only to debug.
POSITION_ULPS = 0
EPISODES_PER_CONFIG = 32  # 7 configs x 32 = 224 episodes


def ref_from_env(cfg: PursuitConfig, env: PursuitEnv, e: int) -> ReferenceWorld:
    assert int(env.step_count[e]) == 0, "a fresh episode starts at step 0"
    return ReferenceWorld(
        cfg,
        env.obstacles[e].cpu().numpy(),
        [tuple(p) for p in env.predator_pos[e].tolist()],
        [tuple(p) for p in env.prey_pos[e].tolist()],
        env.prey_alive[e].tolist(),
    )


def assert_obs_equal(cfg: PursuitConfig, obs, e: int, ref_obs, where: str, position_ulps: int = POSITION_ULPS) -> None:
    """Views and features must be identical; the two position features (the last two entries when
    ``obs_position`` is on) may differ by ``position_ulps`` units in the last place (see
    test_position_feature_is_the_exact_quotient for the strict check)."""
    for name in ("predator_view", "predator_features", "prey_view", "prey_features"):
        got = getattr(obs, name)[e].cpu().numpy()
        want = getattr(ref_obs, name)
        assert got.shape == want.shape, f"{where}: {name} shape {got.shape} != reference {want.shape}"
        assert got.dtype == want.dtype, f"{where}: {name} dtype {got.dtype} != reference {want.dtype}"
        if name.endswith("features") and position_ulps and cfg.obs_position:
            np.testing.assert_array_max_ulp(got[..., -2:], want[..., -2:], maxulp=position_ulps)
            got, want = got[..., :-2], want[..., :-2]
        if not np.array_equal(got, want):
            bad = np.argwhere(got != want)
            raise AssertionError(
                f"{where}: {name} differs at {len(bad)} entries, first {bad[:5].tolist()}: "
                f"env {got[tuple(bad[0])]} vs reference {want[tuple(bad[0])]}"
            )


def assert_state_equal(env: PursuitEnv, e: int, ref: ReferenceWorld, where: str) -> None:
    assert [tuple(p) for p in env.predator_pos[e].tolist()] == ref.predator_pos, (
        f"{where}: predator positions env {env.predator_pos[e].tolist()} vs reference {ref.predator_pos}"
    )
    alive = env.prey_alive[e].tolist()
    assert alive == ref.prey_alive, f"{where}: prey alive env {alive} vs reference {ref.prey_alive}"
    env_prey = [tuple(p) if a else None for p, a in zip(env.prey_pos[e].tolist(), alive)]
    ref_prey = [p if a else None for p, a in zip(ref.prey_pos, ref.prey_alive)]
    assert env_prey == ref_prey, f"{where}: prey positions env {env_prey} vs reference {ref_prey}"
    assert int(env.step_count[e]) == ref.step_count, f"{where}: step count"
    assert np.array_equal(env.global_map()[e].cpu().numpy(), ref.global_map()), f"{where}: global state differs"


# ---------------------------------------------------------------------- action policies
def hunter_actions(ref: ReferenceWorld, rng: np.random.Generator) -> list[int]:
    """Attack a prey in reach if any (random choice among the directions that hit); else step toward
    the nearest alive prey (with some noise)."""
    actions = []
    alive = [ref.prey_pos[j] for j in range(ref.M) if ref.prey_alive[j]]
    for i in range(ref.N):
        pos = ref.predator_pos[i]
        hitting = [d for d in range(8) if any(p in attack_cells(pos, ref.size, d) for p in alive)]
        if hitting and rng.random() < 0.9:
            actions.append(9 + int(rng.choice(hitting)))
            continue
        if not alive or rng.random() < 0.2:
            actions.append(int(rng.integers(0, 17)))
            continue
        r, c = pos
        target = min(alive, key=lambda p: abs(p[0] - r) + abs(p[1] - c))
        dr = int(np.sign(target[0] - r))
        dc = int(np.sign(target[1] - c))
        if (dr, dc) == (0, 0):
            actions.append(0)
        else:
            actions.append(1 + DIRECTIONS.index((dr, dc)))
    return actions


def draw_actions(mode: str, ref: ReferenceWorld, rng: np.random.Generator) -> tuple[list[int], list[int]]:
    if mode == "uniform":
        pa = rng.integers(0, 17, size=ref.N).tolist()
    elif mode == "attacky":
        pa = [int(rng.integers(9, 17)) if rng.random() < 0.7 else int(rng.integers(0, 9)) for _ in range(ref.N)]
    else:
        pa = hunter_actions(ref, rng)
    qa = rng.integers(0, 9, size=ref.M).tolist()
    if mode == "hunter" and rng.random() < 0.5:
        qa = [0 if rng.random() < 0.5 else a for a in qa]  # slower-moving prey are easier to catch
    return pa, qa


MODES = ("uniform", "attacky", "hunter", "hunter")


# ---------------------------------------------------------------------- the parity run
def run_parity(cfg: PursuitConfig, seed: int, episodes: int, num_envs: int = E,
               kernels: KernelChoice | None = None, check_room: bool = False) -> dict[str, int]:
    """``check_room``: also check each step's room to strike every prey against the reference's plain search
    (slow in Python: the default kernels' runs of every world check it; the rule that reads it is checked always)."""
    rng = np.random.default_rng(seed)
    E = num_envs
    env = PursuitEnv(cfg, num_envs=E, device="cpu", seed=seed, kernels=kernels)
    if kernels is not None:
        assert env.kernels == kernels, f"asked for {kernels}, ran {env.kernels}"
    obs = env.reset()
    refs = [ref_from_env(cfg, env, e) for e in range(E)]
    modes = [MODES[int(rng.integers(len(MODES)))] for _ in range(E)]
    for e in range(E):
        assert_state_equal(env, e, refs[e], f"world {e} after reset")
        assert_obs_equal(cfg, obs, e, refs[e].observe(), f"world {e} after reset")

    counts = dict(
        episodes=0, captures=0, blocked=0, multi_hits=0, terminated=0, truncated=0, steps=0, wall_captures=0,
        priority_losses=0, losses_to_failed_claims=0,
    )
    step = 0
    while counts["episodes"] < episodes:
        step += 1
        assert step < 50 * cfg.max_steps, "parity run did not finish enough episodes"
        acts = [draw_actions(modes[e], refs[e], rng) for e in range(E)]
        pa = torch.tensor([a[0] for a in acts], dtype=torch.int64)
        qa = torch.tensor([a[1] for a in acts], dtype=torch.int64)
        res = env.step(pa, qa)
        prio = res.info.draws.priority.tolist()
        respawn = res.info.draws.respawn_pos.tolist()
        for e in range(E):
            ref = refs[e]
            where = f"world {e}, episode {int(env.episode_index[e])}, step {ref.step_count} ({modes[e]})"
            room = ([ref.most_strikers(ref.prey_pos[j]) if ref.prey_alive[j] else 0 for j in range(cfg.num_prey)]
                    if check_room else None)
            out = ref.step(acts[e][0], acts[e][1], prio[e], [tuple(p) for p in respawn[e]])
            assert res.info.prey_hits[e].tolist() == out.hits, f"{where}: each prey's hits"
            assert room is None or res.info.strike_room[e].tolist() == room, f"{where}: room to strike each prey"
            assert res.predator_rewards[e].tolist() == np.float32(out.predator_rewards).tolist(), (
                f"{where}: predator rewards env {res.predator_rewards[e].tolist()} vs reference "
                f"{out.predator_rewards} (actions {acts[e][0]})"
            )
            assert res.prey_rewards[e].tolist() == np.float32(out.prey_rewards).tolist(), (
                f"{where}: prey rewards env {res.prey_rewards[e].tolist()} vs reference {out.prey_rewards}"
            )
            assert res.info.hits_by_k[e].tolist() == out.hits_by_k, f"{where}: hits_by_k"
            assert int(res.info.captures[e]) == out.captures, f"{where}: captures"
            assert bool(res.terminated[e]) == out.terminated, f"{where}: terminated"
            assert bool(res.truncated[e]) == out.truncated, f"{where}: truncated"
            if not (out.terminated or out.truncated):
                assert_state_equal(env, e, ref, where)  # positions first: the most direct message
            assert_obs_equal(cfg, res.info.final_obs, e, out.obs, f"{where}: final_obs")
            counts["captures"] += out.captures
            counts["wall_captures"] += sum(c and h < cfg.capture_threshold for c, h in zip(out.captured, out.hits))
            counts["blocked"] += out.blocked
            counts["multi_hits"] += sum(out.hits_by_k[1:])
            counts["steps"] += 1
            if out.terminated or out.truncated:
                for key in ref.stats:
                    counts[key] += ref.stats[key]
                counts["episodes"] += 1
                counts["terminated"] += out.terminated
                counts["truncated"] += out.truncated
                refs[e] = ref_from_env(cfg, env, e)
                modes[e] = MODES[int(rng.integers(len(MODES)))]
                assert_state_equal(env, e, refs[e], f"{where}: after auto-reset")
                assert_obs_equal(cfg, res.obs, e, refs[e].observe(), f"{where}: obs after auto-reset")
            else:
                assert_obs_equal(cfg, res.obs, e, out.obs, f"{where}: obs")
    for ref in refs:
        for key in ref.stats:
            counts[key] += ref.stats[key]
    return counts


@pytest.mark.parametrize("name", sorted(PARITY_WORLDS))
def test_batched_env_matches_reference(name):
    cfg = PursuitConfig(**PARITY_WORLDS[name])
    counts = run_parity(cfg, seed=1000 + sorted(PARITY_WORLDS).index(name) * 17, episodes=EPISODES_PER_CONFIG,
                        check_room=True)
    print(name, counts)
    # Not vacuous: the run must have exercised captures, blocked moves and multi-predator hits.
    assert counts["episodes"] >= EPISODES_PER_CONFIG
    assert counts["captures"] > 0, counts
    assert counts["blocked"] > 0, counts
    if cfg.num_predators >= 2:
        assert counts["multi_hits"] > 0, counts
    if not cfg.respawn_prey:
        assert counts["terminated"] > 0, counts
    # the walls-count rule captured prey with fewer strikes than the threshold, where walls stood in for the rest
    assert (counts["wall_captures"] > 0) == cfg.capture_counts_walls, counts
    assert counts["truncated"] > 0, counts
    assert counts["priority_losses"] > 0, counts
    # Some claims lost only to higher-priority claims that failed themselves (the "every claim counts" clause of
    # the move rule), so parity covers that clause too: 2x2 bodies, which claim several cells, make it happen.
    if cfg.predator_size == 2:
        assert counts["losses_to_failed_claims"] > 0, counts


def variant_configs(variant: str, many: bool = False):
    """The configs a variant can run (scatter moves: 1x1 predators only). With many worlds, four
    that still cover 2x2 bodies (where the variant allows them), obstacles, sparse and graded,
    respawn on and off."""
    names = [name for name in sorted(PARITY_WORLDS)
             if VARIANTS[variant].moves != "scatter" or PARITY_WORLDS[name].get("predator_size", 1) == 1]
    if many:
        keep = {"7x11-graded-respawn", "9x7-fast-norespawn", "6x6-crowded-sparse", "8x8-2x2-sparse-norespawn",
                "12x9-8v2" if VARIANTS[variant].moves == "scatter" else "10x12-2x2-graded"}
        names = [n for n in names if n in keep][:4]
    return names


def assert_exercised(counts: dict[str, int], cfgs: list[PursuitConfig]) -> None:
    assert counts["captures"] > 0 and counts["blocked"] > 0 and counts["multi_hits"] > 0, counts
    assert counts["truncated"] > 0 and counts["priority_losses"] > 0, counts
    if any(not c.respawn_prey for c in cfgs):
        assert counts["terminated"] > 0, counts


#: the variant that E worlds get by default (compiled moves and observations where numba is installed)
DEFAULT_FEW = default_variant(E)


@pytest.mark.parametrize("variant", variant_params([v for v in VARIANTS if v != DEFAULT_FEW]))
def test_each_kernel_variant_matches_reference_with_few_worlds(variant):
    """The default variant for few worlds runs test_batched_env_matches_reference; the others here."""
    total: dict[str, int] = {}
    cfgs = []
    for name in variant_configs(variant):
        cfgs.append(PursuitConfig(**PARITY_WORLDS[name]))
        counts = run_parity(cfgs[-1], seed=77 + sorted(PARITY_WORLDS).index(name), episodes=6,
                            kernels=VARIANTS[variant])
        total = {k: total.get(k, 0) + v for k, v in counts.items()}
    assert_exercised(total, cfgs)


def test_one_world_runs_its_own_default_and_matches_reference():
    """One world on the CPU gets its own default, chosen for speed (the compiled kernels where numba is
    installed, else the joint views); it plays as the rules say."""
    default = VARIANTS["numpy-compiled" if compiled_available() else "numpy-pairwise-joint-views"]
    total: dict[str, int] = {}
    cfgs = []
    for name in sorted(PARITY_WORLDS):
        cfgs.append(PursuitConfig(**PARITY_WORLDS[name]))
        assert PursuitEnv(cfgs[-1], num_envs=1).kernels == default
        counts = run_parity(cfgs[-1], seed=11, episodes=2, num_envs=1)
        total = {k: total.get(k, 0) + v for k, v in counts.items()}
    assert total["steps"] > 0 and total["captures"] > 0, total


#: the variant that 128 worlds get by default (the edit loop checks it with many worlds, `make test` every variant)
DEFAULT_MANY = default_variant(128)


@pytest.mark.parametrize("variant", variant_params(slow_but=DEFAULT_MANY))
def test_each_kernel_variant_matches_reference_with_many_worlds(variant):
    """E = 128 worlds of 8-step episodes: each world plays one episode and auto-resets."""
    total: dict[str, int] = {}
    cfgs = []
    for name in variant_configs(variant, many=True):
        cfgs.append(dataclasses.replace(PursuitConfig(**PARITY_WORLDS[name]), max_steps=8))
        counts = run_parity(cfgs[-1], seed=5 + sorted(PARITY_WORLDS).index(name), episodes=128, num_envs=128,
                            kernels=VARIANTS[variant])
        total = {k: total.get(k, 0) + v for k, v in counts.items()}
    assert_exercised(total, cfgs)


def test_reset_with_new_seed_matches_reference():
    cfg = PursuitConfig(**PARITY_WORLDS["7x11-graded-respawn"])
    env = PursuitEnv(cfg, num_envs=3, seed=5)
    for seed in (7, 123):
        obs = env.reset(seed=seed)
        for e in range(3):
            ref = ref_from_env(cfg, env, e)
            assert_obs_equal(cfg, obs, e, ref.observe(), f"reset(seed={seed}) world {e}")


@pytest.mark.parametrize("height,width", [(5, 5), (7, 11), (12, 9), (20, 20), (30, 30), (13, 37)])
def test_position_feature_is_the_exact_quotient(height, width):
    """The position features are row / (height - 1) and col / (width - 1), correctly rounded to float32,
    for every cell (the reference computes the IEEE float32 quotient)."""
    cfg = PursuitConfig(height=height, width=width, num_predators=1, num_prey=1, capture_threshold=1,
                        obs_agent_index=False, obs_last_action=False, obs_last_reward=False)
    cells = [(r, c) for r in range(height) for c in range(width)]
    env = PursuitEnv(cfg, num_envs=len(cells), seed=0)
    env.reset()
    env.set_state(obstacles=torch.zeros(len(cells), height, width, dtype=torch.bool),
                  predator_pos=torch.tensor(cells)[:, None, :],
                  prey_pos=torch.tensor([[(1, 1)] if cell == (0, 0) else [(0, 0)] for cell in cells]))
    features = env.observe().predator_features[:, 0].tolist()
    bad = []
    for (r, c), got in zip(cells, features):
        want = [float(np.float32(r) / np.float32(height - 1)), float(np.float32(c) / np.float32(width - 1))]
        if got != want:
            bad.append(((r, c), got, want))
    assert not bad, f"{len(bad)} cells with inexact position features, e.g. (cell, env, exact): {bad[:3]}"
