"""Ctrl-C and SIGTERM stop `train` and `reproduce` at once and cleanly, and the rerun resumes.

Each test starts a real process in a session of its own (as a terminal starts a job), sends
the signal as a user or a cluster does (Ctrl-C: SIGINT to the whole process group; SIGTERM: to
the main process only), and checks the exit code, the one-line message, that no process of
the job is left, that every run directory's lock is released, and that the same command
resumes the runs.
"""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

fcntl = pytest.importorskip("fcntl")

from pursuit_marl.stopping import Interrupted  # noqa: E402

pytestmark = pytest.mark.skipif(sys.platform == "win32", reason="POSIX signals")

SMALL_RUN = ["--num-envs", "1", "--set", "max_steps=20", "--updates-per-episode", "1", "--batch-size", "16",
             "--replay-capacity", "256", "--hidden", "16", "--checkpoint-every", "1", "--eval-points", "0",
             "--no-progress"]

# `reproduce` at the smoke budget, but with runs as long as PM_EPISODES says (the signal must find them training)
DRIVER = textwrap.dedent("""
    import dataclasses, os, sys
    from pursuit_marl.experiments.specs import budgets
    smoke = budgets.BUDGETS["smoke"]
    budgets.BUDGETS["smoke"] = dataclasses.replace(smoke, episodes={"default": int(os.environ["PM_EPISODES"])})
    from pursuit_marl.cli import main
    if __name__ == "__main__":
        sys.exit(main(sys.argv[1:]))
""")


def _env(**extra) -> dict:
    return {**os.environ, "OMP_NUM_THREADS": "1", "PYTHONWARNINGS": "ignore", **extra}


def _rows(path: Path) -> int:
    try:
        with open(path, newline="") as f:
            return max(0, sum(1 for r in csv.reader(f) if r) - 1)
    except OSError:
        return 0


def _wait_for(predicate, proc: subprocess.Popen, timeout: float = 240.0) -> None:
    t0 = time.monotonic()
    while not predicate():
        if proc.poll() is not None:
            out, err = proc.communicate()
            pytest.fail(f"the job ended before it was stopped (rc {proc.returncode}):\n{out}\n{err}")
        if time.monotonic() - t0 > timeout:
            proc.kill()
            pytest.fail("the job did not start training in time")
        time.sleep(0.2)


def _group_gone(pgid: int, timeout: float = 20.0) -> bool:
    """Whether every process of the job's group has ended (the resource tracker may take a moment)."""
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        try:
            os.killpg(pgid, 0)
        except ProcessLookupError:
            return True
        time.sleep(0.2)
    return False


def _lock_free(run_dir: Path) -> bool:
    with open(run_dir / ".lock", "a+") as f:
        try:
            fcntl.flock(f.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            return False
        fcntl.flock(f.fileno(), fcntl.LOCK_UN)
        return True


def _stop(proc: subprocess.Popen, signum: int, whole_group: bool) -> tuple[int, str, str]:
    if whole_group:
        os.killpg(proc.pid, signum)  # what a terminal's Ctrl-C does
    else:
        os.kill(proc.pid, signum)  # what a cluster's scheduler does
    try:
        out, err = proc.communicate(timeout=120)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        pytest.fail("the job did not stop within 120 s of the signal")
    return proc.returncode, out, err


def _message(err: str, command: str) -> str:
    lines = [line for line in err.splitlines() if line.strip()]
    assert lines, "no message"
    assert "Traceback" not in err, err
    assert len(lines) == 1, err
    assert lines[0].startswith(f"pursuit-marl {command}: stopped ("), lines[0]
    return lines[0]


@pytest.mark.slow
@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=["ctrl-c", "sigterm"])
def test_train_stops_at_once_and_resumes(tmp_path, signum):
    out = tmp_path / "run"
    cmd = [sys.executable, "-m", "pursuit_marl.cli", "train", "--out", str(out), "--episodes", "100000", *SMALL_RUN]
    proc = subprocess.Popen(cmd, env=_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    _wait_for(lambda: _rows(out / "metrics.csv") >= 3, proc)
    rc, _, err = _stop(proc, signum, whole_group=signum == signal.SIGINT)
    assert rc == 128 + signum
    line = _message(err, "train")
    assert ("Ctrl-C" if signum == signal.SIGINT else "SIGTERM") in line
    assert "the checkpoint of episode" in line and f"pursuit-marl train --out {out} --resume" in line
    assert _group_gone(proc.pid)
    assert _lock_free(out)
    assert not (out / "summary.json").exists()  # interrupted, not finished

    ckpt = int((out / "checkpoints" / "latest").read_text().strip().split("-")[1])
    episodes = ckpt + 2
    done = subprocess.run([sys.executable, "-m", "pursuit_marl.cli", "train", "--out", str(out), "--resume",
                           "--episodes", str(episodes)], env=_env(), capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    with open(out / "metrics.csv", newline="") as f:
        assert [int(r["episode"]) for r in csv.DictReader(f)] == list(range(episodes))
    assert json.loads((out / "summary.json").read_text())["episodes"] == episodes


def _reproduce(tmp_path: Path, episodes: int, workers: int = 2, **popen) -> subprocess.Popen:
    driver = tmp_path / "driver.py"
    driver.write_text(DRIVER)
    cmd = [sys.executable, str(driver), "reproduce", "fig4", "--budget", "smoke", "--workers", str(workers),
           "--out", str(tmp_path / "results"), "--no-plots"]
    return subprocess.Popen(cmd, env=_env(PM_EPISODES=str(episodes)), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, **popen)


def _fig4_runs(tmp_path: Path) -> list[Path]:
    return sorted(p.parent for p in (tmp_path / "results" / "fig4").glob("*/seed*/config.json"))


@pytest.mark.slow
@pytest.mark.parametrize("signum,whole_group,workers", [(signal.SIGINT, True, 2), (signal.SIGTERM, False, 2),
                                                        (signal.SIGINT, True, 1)],
                         ids=["ctrl-c-to-the-group", "sigterm-to-the-parent", "ctrl-c-one-worker"])
def test_reproduce_stops_every_worker_and_resumes(tmp_path, signum, whole_group, workers):
    # long enough to be stopped part-way: the stop comes within a poll (0.2 s) of a run's second episode, and
    # at most a few episodes later every worker has stopped (60 episodes checked the same, three times slower)
    episodes = 20
    proc = _reproduce(tmp_path, episodes, workers, start_new_session=True)
    _wait_for(lambda: any(_rows(r / "metrics.csv") >= 2 for r in _fig4_runs(tmp_path)), proc)
    rc, stdout, err = _stop(proc, signum, whole_group)
    assert rc == 128 + signum, err
    line = _message(err, "reproduce")
    assert "every worker stopped" in line and "run the same command again" in line
    assert _group_gone(proc.pid), "a worker outlived the job"
    runs = _fig4_runs(tmp_path)
    assert runs and all(_lock_free(r) for r in runs)
    assert not any((r / "summary.json").exists() for r in runs)  # interrupted runs are not finished
    assert "failed" not in stdout

    checkpoints = [int((r / "checkpoints" / "latest").read_text().split("-")[1])
                   for r in runs if (r / "checkpoints" / "latest").exists()]
    assert checkpoints and max(checkpoints) < episodes, "no run had checkpointed, or one had finished"
    again = _reproduce(tmp_path, episodes)
    out, err = again.communicate(timeout=600)
    assert again.returncode == 0, err
    assert f"({len(runs)} to resume)" in out, out  # every run the stop left behind goes on
    for r in _fig4_runs(tmp_path):
        with open(r / "metrics.csv", newline="") as f:
            assert [int(row["episode"]) for row in csv.DictReader(f)] == list(range(episodes)), r


def test_a_group_stopped_in_a_worker_is_interrupted_not_failed(monkeypatch):
    from pursuit_marl import stopping
    from pursuit_marl.experiments.running import execute

    monkeypatch.setattr(execute, "execute_group", lambda *a, **k: (_ for _ in ()).throw(Interrupted(signal.SIGTERM)))
    assert execute.execute_in_worker([], [], False, "x")[1] == execute.INTERRUPTED
    with pytest.raises(KeyboardInterrupt):  # in the main process a stop stops everything
        execute.execute_safely([], [], False, "x")
    monkeypatch.setattr(execute, "execute_group", lambda *a, **k: 1.0)
    monkeypatch.setattr(stopping._STOP, "is_set", lambda: True)  # the parent asked this worker to stop
    assert execute.execute_in_worker([], [], False, "x") == (0.0, execute.INTERRUPTED)
