"""Run directories: failed starts leave nothing behind, a run in use is locked, checkpoints survive failures."""

from __future__ import annotations

import contextlib
import csv
import errno
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch

from pursuit_marl import CheckpointError, ConfigError
from pursuit_marl.cli import main
from pursuit_marl.training import checkpoint as ckpt_mod
from pursuit_marl.training.checkpoint import CheckpointWarning, load_latest_checkpoint, save_checkpoint
from pursuit_marl.training.config import TrainConfig
from pursuit_marl.training.rundir import run_directory
from pursuit_marl.training.run import train

from helpers import smallest_run_config


def episodes_logged(run: Path) -> list[int]:
    with open(run / "metrics.csv", newline="") as f:
        return [int(r["episode"]) for r in csv.DictReader(f)]


# ------------------------------------------------------------------------------------ failed starts
def test_failed_first_start_leaves_no_run_dir_and_the_corrected_command_runs(tmp_path, no_cuda, capsys):
    out = tmp_path / "D"
    with pytest.raises(ConfigError, match="no CUDA device"):
        train(smallest_run_config(device="cuda"), out)
    assert not out.exists()
    with pytest.raises(CheckpointError, match="does not exist"):
        train(smallest_run_config(prey="learned", prey_checkpoint=str(tmp_path / "bad")), out)
    assert not out.exists()
    # the same through the command line, then the corrected command (neither --resume nor a new --out needed)
    args = ["train", "--out", str(out), "--preset", "paper-15x15-4v1", "--episodes", "1", "--num-envs", "1",
            "--updates-per-episode", "1", "--batch-size", "8", "--hidden", "8", "--replay-capacity", "1000",
            "--no-progress", "--prey", "random"] + [a for k, v in smallest_run_config().env.items()
                                                     for a in ("--set", f"{k}={v}")]
    assert main(args + ["--device", "cuda"]) == 2
    assert "no CUDA device" in capsys.readouterr().err
    assert not out.exists()
    assert main(args) == 0
    assert episodes_logged(out) == [0]


def test_failed_start_in_an_existing_dir_keeps_the_dir_and_what_else_it_held(tmp_path, no_cuda):
    out = tmp_path / "D"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    with pytest.raises(ConfigError):
        train(smallest_run_config(device="cuda"), out)
    assert sorted(p.name for p in out.iterdir()) == ["notes.txt"]


def test_leftovers_of_a_killed_start_do_not_block_a_new_run(tmp_path):
    """kill -9 before the first episode leaves config.json alone; it holds nothing worth keeping."""
    out = tmp_path / "D"
    out.mkdir()
    (out / "config.json").write_text(json.dumps(smallest_run_config(lr=0.5).to_dict()))
    train(smallest_run_config(), out)  # a new run, other settings, no --resume: not "already holds a run"
    assert episodes_logged(out) == [0, 1]
    (out / "config.json").write_text(json.dumps(smallest_run_config(lr=0.5).to_dict()))
    for p in (out / "metrics.csv", out / "summary.json"):
        p.unlink()
    import shutil
    shutil.rmtree(out / "checkpoints")
    # --resume of nothing: starts it, not "cannot resume with different settings"
    train(smallest_run_config(), out, resume=True)
    assert TrainConfig.from_dict(json.loads((out / "config.json").read_text())) == smallest_run_config()


def test_resume_of_a_missing_run_is_an_error_saying_how_to_start_one(tmp_path, capsys):
    out = tmp_path / "nothing"
    with pytest.raises(ConfigError, match="without --resume"):
        train(smallest_run_config(), out, resume=True)
    assert not out.exists()
    assert main(["train", "--out", str(out), "--resume", "--no-progress"]) == 2
    assert "nothing to resume" in capsys.readouterr().err
    assert not out.exists()


def test_failed_resume_puts_back_config_and_summary(tmp_path, monkeypatch):
    out = train(smallest_run_config(), tmp_path / "D")
    before = {n: (out / n).read_text() for n in ("config.json", "summary.json")}

    def fail(*args, **kwargs):
        raise ConfigError("a start that fails")
    monkeypatch.setattr("pursuit_marl.training.run.build_teams", fail)
    with pytest.raises(ConfigError, match="a start that fails"):
        train(smallest_run_config(episodes=4), out, resume=True)
    assert {n: (out / n).read_text() for n in before} == before  # still a finished 2-episode run
    monkeypatch.undo()
    train(smallest_run_config(episodes=4), out, resume=True)
    assert episodes_logged(out) == [0, 1, 2, 3]


# ------------------------------------------------------------------------------------ the lock
HOLDER = """
import sys, time
from pathlib import Path
from pursuit_marl.training.config import TrainConfig
from pursuit_marl.training.rundir import run_directory
cfg = TrainConfig.from_dict(__import__("json").loads(sys.argv[2]))
with run_directory(cfg, sys.argv[1], resume=True):
    Path(sys.argv[3]).write_text("holding")
    time.sleep(120)
"""


@pytest.mark.slow
def test_a_run_in_use_is_locked_and_a_killed_holder_does_not_block_the_next(tmp_path, capsys):
    out = train(smallest_run_config(), tmp_path / "D")
    ready = tmp_path / "ready"
    holder = subprocess.Popen([sys.executable, "-c", HOLDER, str(out), json.dumps(smallest_run_config().to_dict()),
                               str(ready)])
    try:
        deadline = time.time() + 60
        while not ready.exists() and holder.poll() is None and time.time() < deadline:
            time.sleep(0.05)
        assert ready.exists(), "the holder process did not open the run"
        with pytest.raises(ConfigError, match=f"in use by another process \\(PID {holder.pid} "):
            train(smallest_run_config(episodes=3), out, resume=True)
        assert main(["train", "--out", str(out), "--resume", "--episodes", "3", "--no-progress"]) == 2
        assert f"PID {holder.pid}" in capsys.readouterr().err
        assert episodes_logged(out) == [0, 1]  # the refused process changed nothing
    finally:
        holder.send_signal(signal.SIGKILL)
        holder.wait()
    train(smallest_run_config(episodes=3), out, resume=True)  # the lock died with its holder
    assert episodes_logged(out) == [0, 1, 2]


def test_one_process_may_hold_several_run_dirs_but_not_one_twice(tmp_path):
    with contextlib.ExitStack() as stack:
        a = stack.enter_context(run_directory(smallest_run_config(), tmp_path / "a", resume=False))
        b = stack.enter_context(run_directory(smallest_run_config(seed=1), tmp_path / "b", resume=False))
        assert a != b and (a / "config.json").exists() and (b / "config.json").exists()
        with pytest.raises(ConfigError, match="already open"):
            with run_directory(smallest_run_config(), tmp_path / "a", resume=False):
                pass
        assert (a / "config.json").exists()  # the refused second opening undid nothing of the first


# ------------------------------------------------------------------------------------ checkpoints
def _disk_full_after(monkeypatch, good: int):
    """save_file works ``good`` times, then writes half a file and fails as a full disk does."""
    real, calls = ckpt_mod.save_file, []

    def save_file(tensors, filename):
        calls.append(filename)
        if len(calls) > good:
            Path(filename).write_bytes(b"half a file")
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), filename)
        real(tensors, filename)
    monkeypatch.setattr(ckpt_mod, "save_file", save_file)


def test_disk_full_during_a_checkpoint_keeps_the_previous_one_and_leaves_nothing_behind(tmp_path, monkeypatch):
    _disk_full_after(monkeypatch, good=4)  # a checkpoint is two files: its replay part, then its tensors
    out = tmp_path / "D"
    with pytest.raises(CheckpointError, match="No space left on device.*still ep-000002.*--resume"):
        train(smallest_run_config(episodes=4), out)
    names = sorted(p.name for p in (out / "checkpoints").iterdir())
    assert names == ["ep-000001", "ep-000002", "latest", "replay"]  # no .ep-*.tmp-* folder
    assert not [p for p in (out / "checkpoints" / "replay").iterdir() if p.name.startswith(".")]  # nor a tmp file
    assert load_latest_checkpoint(out)[0].name == "ep-000002"
    monkeypatch.undo()
    train(smallest_run_config(episodes=4), out, resume=True)  # space freed: the run goes on from the intact checkpoint
    assert episodes_logged(out) == [0, 1, 2, 3]


def test_a_failed_pointer_write_leaves_no_temporary_file(tmp_path, monkeypatch):
    tensors = {"w": torch.zeros(3)}
    save_checkpoint(tmp_path, 1, tensors, {})
    real = os.replace

    def replace(src, dst):
        if Path(dst).name == "latest":
            raise OSError(errno.ENOSPC, "No space left on device")
        real(src, dst)
    monkeypatch.setattr(ckpt_mod.os, "replace", replace)
    with pytest.raises(CheckpointError, match="No space left"):
        save_checkpoint(tmp_path, 2, tensors, {})
    monkeypatch.undo()
    assert not [p for p in (tmp_path / "checkpoints").iterdir() if ".tmp" in p.name]
    assert load_latest_checkpoint(tmp_path)[0].name == "ep-000001"


def _corrupt_latest(run: Path) -> Path:
    latest = run / "checkpoints" / (run / "checkpoints" / "latest").read_text().strip()
    (latest / "tensors.safetensors").write_bytes(b"not a safetensors file")
    return latest


def test_a_corrupt_latest_checkpoint_falls_back_to_the_previous_one(tmp_path, capsys):
    run = train(smallest_run_config(episodes=3), tmp_path / "D")
    bad = _corrupt_latest(run)
    assert main(["evaluate", "--run", str(run), "--games", "4"]) == 0
    captured = capsys.readouterr()
    assert "warning" in captured.err and str(bad / "tensors.safetensors") in captured.err
    assert json.loads((run / "evaluation.json").read_text())["checkpoint"] == "ep-000002"
    assert main(["render", "--run", str(run), "--out", str(tmp_path / "e.gif")]) == 0
    assert "ep-000002" in capsys.readouterr().out
    with pytest.warns(CheckpointWarning, match="ep-000003"):
        train(smallest_run_config(episodes=4), run, resume=True)
    assert episodes_logged(run) == [0, 1, 2, 3]  # episode 2 replayed from ep-000002, none duplicated
    assert load_latest_checkpoint(run)[0].name == "ep-000004"


def test_a_bad_latest_pointer_falls_back_without_advising_to_delete_the_checkpoints(tmp_path, capsys):
    run = train(smallest_run_config(episodes=2), tmp_path / "D")
    (run / "checkpoints" / "latest").write_text("ep-000099\n")
    assert main(["evaluate", "--run", str(run), "--games", "2"]) == 0
    err = capsys.readouterr().err
    assert "ep-000099" in err and "delete" not in err
    assert json.loads((run / "evaluation.json").read_text())["checkpoint"] == "ep-000002"
