"""What several test files share: tiny training runs and their checks, the run-group cases, the kernel
variants and parity worlds, and the actor-critic rollouts of the learner tests.

A test file imports these from here (``from helpers import ...``), never from another test file, so
that each test file can be run, moved or deleted on its own. The fixtures that several files use are in
conftest.py, where pytest finds them; the synthetic run directories of the report's tests in synthetic_runs.py.
"""

from __future__ import annotations

import copy
import csv
from pathlib import Path

import pytest
import torch
from torch import nn

from pursuit_marl.env.kernels import KernelChoice, compiled_available
from pursuit_marl.learners.ensemble import copy_network_member_to_torch
from pursuit_marl.learners.transition import Transition
from pursuit_marl.training.checkpoint import latest_checkpoint, load_checkpoint
from pursuit_marl.training.config import TrainConfig
from pursuit_marl.training.evaluation import compare_teams
from pursuit_marl.training.metrics import TIMING_COLUMNS
from pursuit_marl.training.run import train
from pursuit_marl.training.teams import scripted_team
from pursuit_marl.training.loaded_run import load_run

# ---------------------------------------------------------------------- tiny training runs
#: two predators against one prey on 7x7: a team learns to capture here in seconds
TINY_WORLD = dict(height=7, width=7, num_predators=2, num_prey=1, capture_threshold=2, max_steps=50)
#: three predators and short games: runs that differ in more than one agent, compared bit for bit
GROUP_WORLD = dict(height=7, width=7, num_predators=3, num_prey=1, capture_threshold=2, max_steps=16)


def _tiny(base: dict, overrides: dict) -> TrainConfig:
    """A run on the 15x15 preset's rules in a tiny world against random prey, without a progress bar."""
    return TrainConfig.of(**{"preset": "paper-15x15-4v1", "env": TINY_WORLD, "prey": "random", "progress": False,
                             **base, **overrides})


def tiny_dqn_config(**kw) -> TrainConfig:
    """Dueling DQN settings that beat random predators on TINY_WORLD in 40 episodes."""
    return _tiny(dict(episodes=40, num_envs=8, updates_per_episode=40, batch_size=128, lr=1e-3, hidden=(64, 64),
                      target_update=100, replay_capacity=50_000, eps_points=((0, 1.0), (20, 0.1), (40, 0.05)),
                      checkpoint_every=40), kw)


def tiny_value_decomposition_config(algo: str, **kw) -> TrainConfig:
    """VDN or QMIX settings that beat random predators on TINY_WORLD."""
    # a short horizon (gamma 0.8) suits the immediate hit rewards; seeds 1, 2 gave VDN 10.0, 10.8 and QMIX 9.2,
    # 9.4 against 0.6 for random predators (13-20 s each on the loaded 2-core machine; 20 episodes were too few)
    return _tiny(dict(algo=algo, episodes=30, num_envs=8, updates_per_episode=30, batch_size=64, lr=1e-3, gamma=0.8,
                      hidden=(64, 64), target_update=100, replay_capacity=20_000,
                      eps_points=((0, 1.0), (15, 0.1), (30, 0.05)), checkpoint_every=30, seed=1), kw)


def tiny_ppo_config(algo: str, **kw) -> TrainConfig:
    """IPPO or MAPPO settings that beat random predators on TINY_WORLD."""
    # as A2C's test: many worlds, short rollouts, a short horizon; epsilon > 0 only means "sample". With 2 epochs
    # MAPPO's seed 1 scored 4.5 on an AMD EPYC (10.3 on an Intel VM: the arithmetic differs) against the bar
    # of 5.6; with 4, seeds 1-8 scored 9.5-29.9 (MAPPO) and seeds 1-6 8.1-23.2 (IPPO) there, against 0.6
    # for random predators (about 11 CPU-s each)
    return _tiny(dict(algo=algo, episodes=30, num_envs=32, hidden=(64, 64), lr=3e-3, gamma=0.8, n_steps=10, epochs=4,
                      minibatches=2, eps_points=((0, 1.0),), checkpoint_every=30, seed=1), kw)


def group_config(**kw) -> TrainConfig:
    """Four short episodes on GROUP_WORLD, a checkpoint every two: the runs compared bit for bit."""
    return _tiny(dict(env=GROUP_WORLD, episodes=4, num_envs=3, updates_per_episode=3, lr=1e-3, hidden=(16, 16),
                      grad_clip=1.0, eps_points=((0, 1.0), (3, 0.2)), checkpoint_every=2), kw)


def smallest_run_config(**kw) -> TrainConfig:
    """Two episodes of ten steps with one update each, a checkpoint after each: a run directory in seconds."""
    return _tiny(dict(env=dict(TINY_WORLD, max_steps=10), episodes=2, num_envs=2, updates_per_episode=1,
                      batch_size=8, hidden=(8,), replay_capacity=1000, checkpoint_every=1), kw)


def csv_rows(path: Path, drop=TIMING_COLUMNS) -> list[dict]:
    """The rows of a CSV file, the columns in ``drop`` left out (by default the timing ones, which differ
    between two runs of one config)."""
    with open(path, newline="") as f:
        return [{k: v for k, v in r.items() if k not in drop} for r in csv.DictReader(f)]


def rows(run: Path) -> list[dict]:
    """Every column of a run's metrics.csv."""
    return csv_rows(run / "metrics.csv", drop=())


def untimed_rows(run: Path) -> list[dict]:
    """A run's metrics.csv without the timing columns: what two runs of one config must agree on."""
    return csv_rows(run / "metrics.csv")


def metrics_of_two_runs(cfg: TrainConfig, tmp_path: Path) -> tuple[list[dict], list[dict]]:
    """The metrics.csv rows, timing columns left out, of two runs of one config."""
    a, b = train(cfg, tmp_path / "a"), train(cfg, tmp_path / "b")
    return untimed_rows(a), untimed_rows(b)


def evaluate_against_random(run: Path, games: int = 64, seed: int = 999) -> tuple[float, float]:
    loaded = load_run(run, games, scripted={"prey": "random"})
    compared = compare_teams(loaded.world, loaded.predators, scripted_team("random", "predator"), loaded.prey, games,
                             seed)
    return compared.a.mean, compared.b.mean


def assert_beats_random_predators(run: Path) -> None:
    """The learned team's return is clearly above random predators' on common seeds."""
    ours, rand = evaluate_against_random(run)
    # random predators almost never hit twice at once; a learned team must do clearly better
    assert ours > rand + 5.0, (ours, rand)
    assert ours > 3 * max(rand, 1.0), (ours, rand)


def assert_repeatable_resumable_playable(cfg: TrainConfig, tmp_path) -> None:
    """Two runs of ``cfg`` (2 episodes, a checkpoint each) log the same metrics; one resumes to a third
    episode; ``evaluate`` and ``render --run`` play its result."""
    from pursuit_marl.cli import main

    ra, rb = metrics_of_two_runs(cfg, tmp_path)
    assert len(ra) == 2 and ra == rb and all(r["loss"] not in ("", "nan") for r in ra)
    run = tmp_path / "a"
    train(cfg.replace(episodes=3), run, resume=True)
    assert [int(r["episode"]) for r in rows(run)] == [0, 1, 2]
    assert main(["evaluate", "--run", str(run), "--games", "3"]) == 0
    assert main(["render", "--run", str(run), "--out", str(tmp_path / "ep.gif")]) == 0
    assert (tmp_path / "ep.gif").stat().st_size > 0


# ---------------------------------------------------------------------- every algorithm, by name
REPLAY = dict(batch_size=16, target_update=4, replay_capacity=2000)  # the replay learners' settings
DRQN = dict(algo="drqn", batch_size=4, seq_len=4, burn_in=2, rnn_hidden=8, target_update=4, replay_capacity=2000)
#: group_config's overrides for every algorithm and variant that a run group or a stopped run must get right
ALGORITHM_CASES = {
    "dueling_dqn": REPLAY,
    "double_dqn-huber": dict(REPLAY, algo="double_dqn", loss="huber"),
    "centralised-global": dict(REPLAY, mode="centralised", global_state=True),
    "learn_every": dict(REPLAY, learn_every=4, learning_starts=8),
    "conv-torso": dict(REPLAY, torso="conv", conv_channels=(4,), conv_dense=16, feature_dense=8),
    "drqn": DRQN,
    "drqn-centralised-dueling-double": dict(DRQN, mode="centralised", dueling=True, double=True),
    "a2c": dict(algo="a2c", n_steps=4),
    "vdn": dict(REPLAY, algo="vdn"),
    "qmix": dict(REPLAY, algo="qmix"),
    "qmix-distributed": dict(REPLAY, algo="qmix", mode="distributed"),
    "ippo": dict(algo="ippo", n_steps=4, epochs=2, minibatches=3),
    "mappo": dict(algo="mappo", n_steps=4, epochs=2, minibatches=2),
    "mappo-distributed-team": dict(algo="mappo", n_steps=4, epochs=2, minibatches=2, mode="distributed",
                                   team_reward=True),
    "learned-prey": dict(REPLAY, prey="learned", prey_train_episodes=2),
    "team-prey": dict(REPLAY, team="prey", prey="flee"),
}

#: one case per kind of learner (replay, recurrent replay, value decomposition, actor-critic, PPO, learning prey):
#: the edit loop (``-m "not slow"``) checks these; `make test` checks every case
FAST_ALGORITHM_CASES = ("dueling_dqn", "drqn", "qmix", "a2c", "ippo", "learned-prey")


def algorithm_params() -> list:
    """ALGORITHM_CASES as pytest parameters, those outside FAST_ALGORITHM_CASES marked slow."""
    return [pytest.param(name, marks=[] if name in FAST_ALGORITHM_CASES else [pytest.mark.slow])
            for name in ALGORITHM_CASES]


def final_tensors(run: Path) -> dict[str, torch.Tensor]:
    return load_checkpoint(latest_checkpoint(run))[0]


def assert_same_run(a: Path, b: Path) -> None:
    """Every metric but the timing ones and every tensor of the final checkpoint are equal, bit for bit."""
    ra, rb = untimed_rows(a), untimed_rows(b)
    assert len(ra) > 0 and ra == rb, f"{a} and {b}: metrics differ"
    ta, tb = final_tensors(a), final_tensors(b)
    assert set(ta) == set(tb)
    for k in ta:
        assert ta[k].dtype == tb[k].dtype and torch.equal(ta[k], tb[k]), f"{a} and {b}: {k} differs"


# ---------------------------------------------------------------------- the world's kernel variants
#: worlds that the kernel variants are checked on against the reference world (tests/test_reference_parity.py)
PARITY_WORLDS = {
    # 1x1 predators, non-square grid, obstacles, graded, respawn, speed 1.5
    "7x11-graded-respawn": dict(
        height=7, width=11, num_obstacles=5, num_predators=4, num_prey=2, capture_threshold=2,
        prey_speed=1.5, max_steps=30,
    ),
    # 2x2 predators, sparse, no respawn, speed 1
    "8x8-2x2-sparse-norespawn": dict(
        height=8, width=8, num_obstacles=3, num_predators=3, predator_size=2, num_prey=1,
        capture_threshold=2, reward_mode="sparse", respawn_prey=False, prey_speed=1.0, max_steps=25,
    ),
    # 1x1, no respawn, fast prey (2.5), miss penalty, threshold 1
    "9x7-fast-norespawn": dict(
        height=9, width=7, num_obstacles=2, num_predators=6, num_prey=3, capture_threshold=1,
        respawn_prey=False, prey_speed=2.5, attack_miss_penalty=-0.5, max_steps=20,
        obs_team_sightings=True, obs_team_coverage=True,  # prey leave the game: their sightings are forgotten
    ),
    # 2x2 predators, graded, respawn, some feature parts off, non-default radii
    "10x12-2x2-graded": dict(
        height=10, width=12, num_obstacles=6, num_predators=4, predator_size=2, num_prey=2,
        capture_threshold=2, prey_speed=1.5, max_steps=30, obs_agent_index=False, obs_last_reward=True,
        predator_view_radius=2, prey_view_radius=3, obs_team_sightings=True,  # 2x2 bodies' centres
    ),
    # crowded small grid, sparse with respawn and a miss penalty
    "6x6-crowded-sparse": dict(
        height=6, width=6, num_obstacles=4, num_predators=5, num_prey=2, capture_threshold=3,
        reward_mode="sparse", capture_reward=3.0, move_penalty=-0.25, attack_miss_penalty=-0.5,
        prey_speed=1.5, max_steps=40, predator_view_radius=2, prey_view_radius=3, obs_position=True,
    ),
    # the paper's team size (8v2, 1x1) on a small crowded grid; then 2x2 predators with speed-3 prey
    "12x9-8v2": dict(
        height=12, width=9, num_obstacles=10, num_predators=8, num_prey=2, capture_threshold=4,
        prey_speed=0.7, max_steps=30, obs_last_action=False, obs_team_coverage=True,  # 0.7: some steps 0 cells, inexact float
    ),
    # the walls-count capture rule (beyond the paper): 1x1 among obstacles; 2x2, where fewer bodies fit by a wall
    "7x7-walls-count": dict(
        height=7, width=7, num_obstacles=6, num_predators=5, num_prey=2, capture_threshold=4,
        capture_counts_walls=True, prey_speed=1.5, max_steps=30,
    ),
    "8x9-2x2-walls-count": dict(
        height=8, width=9, num_obstacles=4, num_predators=4, predator_size=2, num_prey=1, capture_threshold=3,
        capture_counts_walls=True, reward_mode="sparse", prey_speed=1.0, max_steps=30,
    ),
    "9x9-2x2-speed3": dict(
        height=9, width=9, num_obstacles=0, num_predators=4, predator_size=2, num_prey=2,
        capture_threshold=1, prey_speed=3.0, max_steps=20, respawn_prey=True, reward_mode="sparse",
    ),
}

#: every kernel variant, by a readable name
VARIANTS = {
    "numpy-pairwise": KernelChoice("numpy", "pairwise", False),
    "numpy-pairwise-joint-views": KernelChoice("numpy", "pairwise", False, "joint"),
    "numpy-compiled": KernelChoice("numpy", "compiled", False, "compiled"),
    "numpy-compiled-moves": KernelChoice("numpy", "compiled", False, "by_team"),
    "numpy-compiled-views": KernelChoice("numpy", "pairwise", False, "compiled"),
    "torch-pairwise": KernelChoice("torch", "pairwise", False),
    "torch-scatter": KernelChoice("torch", "scatter", False),
    "torch-pairwise-sync-free": KernelChoice("torch", "pairwise", True),
    "torch-scatter-sync-free": KernelChoice("torch", "scatter", True),
}


def default_variant(num_envs: int) -> str:
    """The name of the kernel variant that ``num_envs`` worlds of the parity world 12x9-8v2 get by default on the CPU."""
    from pursuit_marl.env import PursuitConfig
    from pursuit_marl.env.kernels import choose_kernels

    chosen = choose_kernels(PursuitConfig(**PARITY_WORLDS["12x9-8v2"]), num_envs, "cpu")
    return next(name for name, k in VARIANTS.items() if k == chosen)


def variant_params(names=None, slow_but=None):
    """The variants as pytest parameters; the compiled ones are skipped where numba is not installed
    (it is the optional [fast] extra, which `make test` installs). With ``slow_but``, every variant but that
    one is marked slow: the edit loop checks the one a world gets by default, `make test` all of them."""
    needs_numba = pytest.mark.skipif(not compiled_available(), reason="needs numba (pip install 'pursuit-marl[fast]')")
    params = []
    for name in (VARIANTS if names is None else names):
        marks = [needs_numba] if "compiled" in (VARIANTS[name].moves, VARIANTS[name].views) else []
        if slow_but is not None and name != slow_but:
            marks.append(pytest.mark.slow)
        params.append(pytest.param(name, marks=marks))
    return params


# ---------------------------------------------------------------------- actor-critic rollouts
#: agents, worlds, actions, features and view shape of the actor-critic learner tests (A2C, PPO, team rewards)
N, E, A, FEAT = 3, 4, 5, 6
VIEW = (4, 3, 3)


def gae_by_definition(r, v, nv, term, trunc, gamma, lam):
    """A_t = sum_{k=t}^{j} (gamma lam)^{k-t} delta_k, j the first episode end at or after t (or T-1)."""
    T = len(r)
    out = []
    for t in range(T):
        total, coef = 0.0, 1.0
        for k in range(t, T):
            delta = r[k] + gamma * (0.0 if term[k] else nv[k]) - v[k]
            total += coef * delta
            if term[k] or trunc[k]:
                break
            coef *= gamma * lam
        out.append(total)
    return out


def nstep_by_definition(r, nv, term, trunc, gamma):
    """G_t = sum_{k=t}^{j} gamma^{k-t} r_k + gamma^{j-t+1} (1 - term_j) V(s'_j), j as above."""
    T = len(r)
    out = []
    for t in range(T):
        total, disc = 0.0, 1.0
        for k in range(t, T):
            total += disc * r[k]
            if term[k] or trunc[k] or k == T - 1:
                total += disc * gamma * (0.0 if term[k] else nv[k])
                break
            disc *= gamma
        out.append(total)
    return out


def advantages_by_definition(r, v, nv, term, trunc, gamma, lam):
    """(advantages, returns) of one column: GAE with lambda ``lam``, or n-step returns when it is None."""
    if lam is None:
        ret = nstep_by_definition(r, nv, term, trunc, gamma)
        return [g - vt for g, vt in zip(ret, v)], ret
    adv = gae_by_definition(r, v, nv, term, trunc, gamma, lam)
    return adv, [a + vt for a, vt in zip(adv, v)]


def random_flags(g, shape, p=0.2):
    u = torch.rand(shape, generator=g)
    return u < p, (u >= p) & (u < 2 * p)  # terminated, truncated: never both


def make_rollout(g, T, cut_after=None):
    """T env steps of E worlds: obs[t+1] is step t's next obs (a new episode's first where it ended)."""
    def obs():
        return (torch.rand(E, N, *VIEW, generator=g) < 0.4).to(torch.uint8), torch.randn(E, N, FEAT, generator=g)

    steps, cur = [], obs()
    for t in range(T):
        term, trunc = random_flags(g, (E,), 0.2)
        nxt = obs()
        final = obs()  # the finished episode's last observation, distinct from the auto-reset one
        done = (term | trunc)[:, None]
        final = (torch.where(done[..., None, None, None], final[0], nxt[0]),
                 torch.where(done[..., None], final[1], nxt[1]))
        steps.append(dict(view=cur[0], feat=cur[1], action=torch.randint(0, A, (E, N), generator=g),
                          reward=torch.randn(E, N, generator=g), term=term, trunc=trunc,
                          next_view=nxt[0], next_feat=nxt[1], final_view=final[0], final_feat=final[1]))
        cur = obs() if cut_after == t else nxt  # a cut: the worlds are reset outside the loop
    return steps


def feed(learner, steps, cut_after=None):
    for t, s in enumerate(steps):
        learner.observe(Transition(s["view"], s["feat"], s["action"], s["reward"], s["term"], s["trunc"],
                                   s["next_view"], s["next_feat"], s["final_view"], s["final_feat"]))
        if t == cut_after:
            learner.break_streams()


def assert_members_equal(ensemble: nn.Module, refs: list[nn.Module], name: str) -> None:
    """Member i of the ensemble holds the weights of ordinary network refs[i] (to float tolerance)."""
    for i, net in enumerate(refs):
        mine = copy.deepcopy(net)
        copy_network_member_to_torch(ensemble, i, mine)
        for (k, a), (_, b) in zip(mine.named_parameters(), net.named_parameters()):
            torch.testing.assert_close(a, b, atol=1e-5, rtol=1e-4, msg=f"{name}: member {i} {k}")
