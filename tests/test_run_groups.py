"""Run groups: S seeds trained in one process give, for each seed, exactly what the seed's run alone gives.

Compared bit for bit at the smoke scale in float32 on the CPU: every column of metrics.csv
but the timing ones, and every tensor of the final checkpoint (weights, target weights, Adam
moments, counters, draw streams). A kill -9 of a group resumes every run from its own last
checkpoint, to exactly the run never interrupted (tests/test_exact_resume.py stops every
algorithm at three points).
"""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch

from pursuit_marl import ConfigError
from pursuit_marl.cli import main
from pursuit_marl.training.checkpoint import latest_checkpoint, load_checkpoint
from pursuit_marl.training.config import TrainConfig
from pursuit_marl.training.metrics import TIMING_COLUMNS
from pursuit_marl.training.run import train, train_group

TINY = dict(height=7, width=7, num_predators=3, num_prey=1, capture_threshold=2, max_steps=16)
SEEDS = (0, 3, 11)


REPLAY = dict(batch_size=16, target_update=4, replay_capacity=2000)  # the replay learners' settings


def tiny(**kw) -> TrainConfig:
    base = dict(preset="paper-15x15-4v1", env=TINY, episodes=4, num_envs=3, updates_per_episode=3, lr=1e-3,
                hidden=(16, 16), grad_clip=1.0, eps_points=((0, 1.0), (3, 0.2)), prey="random", progress=False,
                checkpoint_every=2)
    base.update(kw)
    return TrainConfig.of(**base)


def rows(run: Path) -> list[dict]:
    with open(run / "metrics.csv", newline="") as f:
        return [{k: v for k, v in r.items() if k not in TIMING_COLUMNS} for r in csv.DictReader(f)]


def final_tensors(run: Path) -> dict[str, torch.Tensor]:
    return load_checkpoint(latest_checkpoint(run))[0]


def assert_same_run(a: Path, b: Path) -> None:
    ra, rb = rows(a), rows(b)
    assert len(ra) > 0 and ra == rb, f"{a} and {b}: metrics differ"
    ta, tb = final_tensors(a), final_tensors(b)
    assert set(ta) == set(tb)
    for k in ta:
        assert ta[k].dtype == tb[k].dtype and torch.equal(ta[k], tb[k]), f"{a} and {b}: {k} differs"


def assert_group_equals_separate_runs(cfg: TrainConfig, tmp_path: Path, seeds=SEEDS) -> None:
    configs = [cfg.replace(seed=s) for s in seeds]
    group = train_group(configs, [tmp_path / "group" / f"seed{s}" for s in seeds])
    alone = [train(c, tmp_path / "alone" / f"seed{c.seed}") for c in configs]
    for g, a in zip(group, alone):
        assert_same_run(g, a)
    # not vacuous: the runs of a group differ from each other, and learned something to compare
    assert rows(group[0]) != rows(group[1])
    assert all(r["loss"] not in ("", "nan") for r in rows(group[0])[1:])


DRQN = dict(algo="drqn", batch_size=4, seq_len=4, burn_in=2, rnn_hidden=8, target_update=4, replay_capacity=2000)
CASES = {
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
    "mappo-distributed-team": dict(algo="mappo", n_steps=4, epochs=2, minibatches=2, mode="distributed", team_reward=True),
    "learned-prey": dict(REPLAY, prey="learned", prey_train_episodes=2),
    "team-prey": dict(REPLAY, team="prey", prey="flee"),
}


@pytest.mark.parametrize("name", list(CASES))
def test_group_equals_separate_runs(tmp_path, name):
    assert_group_equals_separate_runs(tiny(**CASES[name]), tmp_path)


def test_group_of_two_threads_equals_separate_runs(tmp_path):
    """The update's products may be split across threads: still every run's own numbers."""
    before = torch.get_num_threads()
    torch.set_num_threads(2)
    try:
        assert_group_equals_separate_runs(tiny(**REPLAY), tmp_path, seeds=(1, 2))
    finally:
        torch.set_num_threads(before)


def test_runs_of_a_group_must_differ_in_their_seed_only(tmp_path):
    with pytest.raises(ConfigError, match="differ only in their seed; seed 1 differs in lr"):
        train_group([tiny(seed=0), tiny(seed=1, lr=0.5)], [tmp_path / "a", tmp_path / "b"])
    with pytest.raises(ConfigError, match="distinct seeds"):
        train_group([tiny(seed=0), tiny(seed=0)], [tmp_path / "a", tmp_path / "b"])
    with pytest.raises(ConfigError, match="one run directory per run"):
        train_group([tiny(seed=0), tiny(seed=1)], [tmp_path / "a"])
    # the learners' own defaults count: lr left unset is the algorithm's 1e-4, not a difference
    train_group([tiny(seed=0, lr=1e-4, episodes=1), TrainConfig.of(**{**tiny(seed=1, episodes=1).to_dict(), "lr": 1e-4})],
                [tmp_path / "c", tmp_path / "d"])
    assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists()


def test_train_cli_seeds_writes_the_runs_of_separate_train_calls(tmp_path, capsys):
    args = ["train", "--preset", "paper-15x15-4v1", "--episodes", "2", "--num-envs", "2", "--updates-per-episode", "2",
            "--batch-size", "8", "--replay-capacity", "500", "--hidden", "8", "--no-progress", "--prey", "random"]
    for kv in ("height=7", "width=7", "num_predators=2", "num_prey=1", "capture_threshold=2", "max_steps=12"):
        args += ["--set", kv]
    assert main([*args, "--seeds", "4,2", "--out", str(tmp_path / "g")]) == 0
    assert "g/seed4" in capsys.readouterr().out
    for s in (4, 2):
        assert main([*args, "--seed", str(s), "--out", str(tmp_path / f"alone{s}")]) == 0
        assert_same_run(tmp_path / "g" / f"seed{s}", tmp_path / f"alone{s}")
        saved = json.loads((tmp_path / "g" / f"seed{s}" / "config.json").read_text())
        assert saved["seed"] == s
    assert main([*args, "--seeds", "1", "--seed", "1", "--out", str(tmp_path / "x")]) == 2
    assert "not both" in capsys.readouterr().err


def test_killed_group_resumes_every_run_from_its_own_checkpoint(tmp_path):
    out = tmp_path / "g"
    args = ["train", "--preset", "paper-15x15-4v1", "--out", str(out), "--seeds", "0,1,2", "--episodes", "24",
            "--num-envs", "2", "--updates-per-episode", "3", "--batch-size", "16", "--replay-capacity", "5000",
            "--hidden", "16", "--checkpoint-every", "3", "--no-progress", "--prey", "random"]
    for kv in ("height=7", "width=7", "num_predators=2", "num_prey=1", "capture_threshold=2", "max_steps=20"):
        args += ["--set", kv]
    code = "import sys; from pursuit_marl.cli import main; sys.exit(main(sys.argv[1:]))"
    proc = subprocess.Popen([sys.executable, "-c", code, *args], env={**os.environ, "OMP_NUM_THREADS": "1"})
    runs = [out / f"seed{s}" for s in range(3)]
    deadline = time.time() + 120
    while time.time() < deadline:
        n = min(len(rows(r)) if (r / "metrics.csv").exists() else 0 for r in runs)
        if n >= 7 and all((r / "checkpoints" / "latest").exists() for r in runs):
            break
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    played = [len(rows(r)) for r in runs]
    assert all(0 < p < 24 for p in played), "the group must be killed mid-way for this test to mean anything"
    # simulate a kill between the runs' checkpoint writes: run 2 is one checkpoint behind the others
    ck = runs[2] / "checkpoints"
    older = sorted(p.name for p in ck.glob("ep-*"))
    if len(older) == 2:
        (ck / "latest").write_text(older[0] + "\n")
    assert main([*args, "--resume"]) == 0
    for r in runs:
        assert [int(x["episode"]) for x in rows(r)] == list(range(24)), r
        assert (r / "summary.json").exists()
    # each run continued from its own checkpoint (run 2 from an older one) to exactly what a run never
    # interrupted holds: every metric and every final tensor (the replay memories are in the checkpoints)
    alone = tmp_path / "alone"
    single = [a for a in args if a not in ("--seeds", "0,1,2")]
    single[single.index("--out") + 1] = str(alone)
    assert main([*single, "--seed", "2"]) == 0
    assert_same_run(alone, runs[2])
