"""Run groups: S seeds trained in one process give, for each seed, exactly what the seed's run alone gives.

Compared bit for bit at the smoke scale in float32 on the CPU: every column of metrics.csv
but the timing ones, and every tensor of the final checkpoint (weights, target weights, Adam
moments, counters, draw streams). A kill -9 of a group resumes every run from its own last
checkpoint, to exactly the run never interrupted (tests/test_exact_resume.py stops every
algorithm at three points).
"""

from __future__ import annotations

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
from pursuit_marl.training.config import TrainConfig
from pursuit_marl.training.run import train, train_group

from helpers import ALGORITHM_CASES, REPLAY, assert_same_run, group_config, untimed_rows

SEEDS = (0, 3, 11)


def assert_group_equals_separate_runs(cfg: TrainConfig, tmp_path: Path, seeds=SEEDS) -> None:
    configs = [cfg.replace(seed=s) for s in seeds]
    group = train_group(configs, [tmp_path / "group" / f"seed{s}" for s in seeds])
    alone = [train(c, tmp_path / "alone" / f"seed{c.seed}") for c in configs]
    for g, a in zip(group, alone):
        assert_same_run(g, a)
    # not vacuous: the runs of a group differ from each other, and learned something to compare
    assert untimed_rows(group[0]) != untimed_rows(group[1])
    assert all(r["loss"] not in ("", "nan") for r in untimed_rows(group[0])[1:])


@pytest.mark.slow
@pytest.mark.parametrize("name", list(ALGORITHM_CASES))
def test_group_equals_separate_runs(tmp_path, name):
    assert_group_equals_separate_runs(group_config(**ALGORITHM_CASES[name]), tmp_path)


@pytest.mark.slow
def test_group_of_two_threads_equals_separate_runs(tmp_path):
    """The update's products may be split across threads: still every run's own numbers."""
    before = torch.get_num_threads()
    torch.set_num_threads(2)
    try:
        # two episodes of three updates: each of them splits its products across the threads as the four
        # episodes did (and two threads on two busy cores wait for each other at every product)
        assert_group_equals_separate_runs(group_config(**REPLAY, episodes=2), tmp_path, seeds=(1, 2))
    finally:
        torch.set_num_threads(before)


def test_runs_of_a_group_must_differ_in_their_seed_only(tmp_path):
    with pytest.raises(ConfigError, match="differ only in their seed; seed 1 differs in lr"):
        train_group([group_config(seed=0), group_config(seed=1, lr=0.5)], [tmp_path / "a", tmp_path / "b"])
    with pytest.raises(ConfigError, match="distinct seeds"):
        train_group([group_config(seed=0), group_config(seed=0)], [tmp_path / "a", tmp_path / "b"])
    with pytest.raises(ConfigError, match="one run directory per run"):
        train_group([group_config(seed=0), group_config(seed=1)], [tmp_path / "a"])
    # the learners' own defaults count: lr left unset is the algorithm's 1e-4, not a difference
    train_group([group_config(seed=0, lr=1e-4, episodes=1),
                 TrainConfig.of(**{**group_config(seed=1, episodes=1).to_dict(), "lr": 1e-4})],
                [tmp_path / "c", tmp_path / "d"])
    assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists()


@pytest.mark.slow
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


@pytest.mark.slow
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
        n = min(len(untimed_rows(r)) if (r / "metrics.csv").exists() else 0 for r in runs)
        if n >= 7 and all((r / "checkpoints" / "latest").exists() for r in runs):
            break
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    played = [len(untimed_rows(r)) for r in runs]
    assert all(0 < p < 24 for p in played), "the group must be killed mid-way for this test to mean anything"
    # simulate a kill between the runs' checkpoint writes: run 2 is one checkpoint behind the others
    ck = runs[2] / "checkpoints"
    older = sorted(p.name for p in ck.glob("ep-*"))
    if len(older) == 2:
        (ck / "latest").write_text(older[0] + "\n")
    assert main([*args, "--resume"]) == 0
    for r in runs:
        assert [int(x["episode"]) for x in untimed_rows(r)] == list(range(24)), r
        assert (r / "summary.json").exists()
    # each run continued from its own checkpoint (run 2 from an older one) to exactly what a run never
    # interrupted holds: every metric and every final tensor (the replay memories are in the checkpoints)
    alone = tmp_path / "alone"
    single = [a for a in args if a not in ("--seeds", "0,1,2")]
    single[single.index("--out") + 1] = str(alone)
    assert main([*single, "--seed", "2"]) == 0
    assert_same_run(alone, runs[2])
