"""A run stopped at any moment and resumed is the run that was never stopped.

For every algorithm (the cases of the run-group tests: the DQN family, DRQN, A2C, VDN, QMIX,
IPPO, MAPPO, centralised and global-state variants, learning prey, a prey run), a run is
stopped dead at three different points - in the middle of a game, between a game and its
updates, and between writing a checkpoint's replay file and the checkpoint itself - and
resumed after each; its metrics.csv (timing columns aside) and every tensor of its final
checkpoint must equal those of the same run never stopped. That needs the replay memories
(written incrementally beside the checkpoints), the rollouts of the on-policy learners and
every random stream in the checkpoint. A real ``kill -9`` of a run group is in
tests/test_run_groups.py.
"""

from __future__ import annotations

import csv

import pytest
import torch

from pursuit_marl.env import PursuitEnv
from pursuit_marl.training import run as run_module
from pursuit_marl.training.checkpoint import CHECKPOINTS_DIR, REPLAY_DIR, latest_checkpoint, load_checkpoint
from pursuit_marl.training.metrics import MetricsLog, metric_columns
from pursuit_marl.training.run import train, train_group

from helpers import ALGORITHM_CASES, algorithm_params, assert_same_run, group_config, untimed_rows


class _Killed(BaseException):
    """Stands for kill -9: nothing catches it, and nothing after it runs."""


def _kill_at(monkeypatch, target, name: str, call: int) -> None:
    """Make the ``call``-th call of ``target.name`` die (once)."""
    original = getattr(target, name)
    count = {"n": 0}

    def wrapper(*args, **kwargs):
        count["n"] += 1
        if count["n"] == call:
            raise _Killed(f"{name} call {call}")
        return original(*args, **kwargs)

    monkeypatch.setattr(target, name, wrapper)


# (what dies, at which call): mid-game (a world step), after a game before its updates, and after a
# checkpoint's replay files were written but before the checkpoint that lists them
KILLS = ((PursuitEnv, "step", 16 * 3 + 5), (run_module, "updates_after_game", 4), (run_module, "save_checkpoint", 1))


def _stopped_and_resumed(config, out, monkeypatch, kills=KILLS, seeds=None) -> None:
    configs = [config] if seeds is None else [config.replace(seed=s) for s in seeds]
    outs = [out] if seeds is None else [out / f"seed{s}" for s in seeds]
    for target, name, call in kills:
        with monkeypatch.context() as m:
            _kill_at(m, target, name, call)
            with pytest.raises(_Killed):
                train_group(configs, outs, resume=(outs[0] / "config.json").exists())
    train_group(configs, outs, resume=True)


@pytest.mark.parametrize("name", algorithm_params())
def test_a_run_stopped_three_times_equals_the_run_never_stopped(tmp_path, monkeypatch, name):
    config = group_config(**ALGORITHM_CASES[name], episodes=8, checkpoint_every=2, eval_points=0)
    whole = train(config, tmp_path / "whole")
    _stopped_and_resumed(config, tmp_path / "stopped", monkeypatch)
    assert_same_run(whole, tmp_path / "stopped")


def test_a_run_group_stopped_three_times_equals_the_group_never_stopped(tmp_path, monkeypatch):
    config = group_config(**ALGORITHM_CASES["dueling_dqn"], episodes=8, checkpoint_every=2, eval_points=2, eval_games=2)
    seeds = (0, 5)
    whole = train_group([config.replace(seed=s) for s in seeds], [tmp_path / "whole" / f"seed{s}" for s in seeds])
    _stopped_and_resumed(config, tmp_path / "stopped", monkeypatch, seeds=seeds)
    for s, w in zip(seeds, whole):
        assert_same_run(w, tmp_path / "stopped" / f"seed{s}")
        evals = [[{k: v for k, v in r.items() if k != "cpu_time"} for r in csv.DictReader(open(d / "eval.csv"))]
                 for d in (w, tmp_path / "stopped" / f"seed{s}")]
        assert len(evals[0]) == 3 and evals[0] == evals[1]  # before training and at 2 points (fleeing prey)


def test_replay_is_written_incrementally_pruned_and_dropped_at_the_end(tmp_path, monkeypatch):
    """Each checkpoint adds the slots its episodes wrote (not the whole memory), until the chain adds up
    to twice the memory; files no kept checkpoint needs are gone; a finished run keeps none."""
    config = group_config(**{**ALGORITHM_CASES["dueling_dqn"], "replay_capacity": 600}, episodes=30, checkpoint_every=2,
                          eval_points=0)
    out = tmp_path / "run"
    with monkeypatch.context() as m:
        _kill_at(m, run_module, "updates_after_game", 27)  # episode 26: after the checkpoint of episode 26
        with pytest.raises(_Killed):
            train(config, out)
    state = load_checkpoint(latest_checkpoint(out))[1]
    assert state["episode"] == 26
    chain = state["replay"]["predator"]
    assert chain[0][0].endswith("-base.safetensors") and all(rel.endswith("-delta.safetensors") for rel, _ in chain[1:])
    slots = 3 * (600 // 3)  # 3 worlds' streams of 200 slots each
    # a game of 16 steps advances a stream 18 slots (the reset's, 16 steps, the final observation's): 2 games
    # per checkpoint, and the slot the last checkpoint ended on once more
    per_checkpoint = 3 * (2 * 18 + 1)
    assert len(chain) > 1 and all(rows <= per_checkpoint for _, rows in chain[1:])
    assert sum(rows for _, rows in chain) <= 2 * slots
    assert chain[0][1] == slots  # the chain started again (at episode 22) from a whole copy of the memory
    replay_dir = out / CHECKPOINTS_DIR / REPLAY_DIR
    on_disk = {f"{REPLAY_DIR}/{p.name}" for p in replay_dir.glob("*.safetensors")}
    kept = set()
    for ckpt in (out / CHECKPOINTS_DIR).glob("ep-*"):
        for side_chain in load_checkpoint(ckpt)[1]["replay"].values():
            kept.update(rel for rel, _ in side_chain)
    assert on_disk == kept
    train(config, out, resume=True)
    assert not replay_dir.exists()
    assert load_checkpoint(latest_checkpoint(out))[1]["replay_dropped"] is True
    with pytest.warns(UserWarning, match="replay memory was not kept"):
        train(config.replace(episodes=32), out, resume=True)


def test_a_partial_last_line_of_metrics_is_cut_on_resume(tmp_path):
    path = tmp_path / "metrics.csv"
    columns = metric_columns(2)
    log = MetricsLog(path, columns)
    for e in range(3):
        log.write({c: (e if c == "episode" else 0.5) for c in columns})
    log.close()
    with open(path, "a") as f:
        f.write("1")  # a kill in the middle of episode 13's row, say: '1' of '13,...'
    MetricsLog(path, columns, resume_from_episode=2).close()
    with open(path, newline="") as f:
        assert [r["episode"] for r in csv.DictReader(f)] == ["0", "1"]


def test_the_rollout_of_an_on_policy_run_spans_the_resume(tmp_path, monkeypatch):
    """n_steps that does not divide the game: the rollout in the checkpoint carries over into the resumed run."""
    config = group_config(algo="a2c", n_steps=5, episodes=6, checkpoint_every=2, eval_points=0)
    whole = train(config, tmp_path / "whole")
    tensors = load_checkpoint(latest_checkpoint(whole))[0]
    assert int(tensors["predator.rollout.len"]) > 0  # 6 games of 16 steps: 96 = 19 x 5 + 1
    _stopped_and_resumed(config, tmp_path / "stopped", monkeypatch, kills=KILLS[1:])
    assert_same_run(whole, tmp_path / "stopped")
    assert untimed_rows(whole) == untimed_rows(tmp_path / "stopped")
    assert torch.equal(tensors["predator.rollout.view"],
                       load_checkpoint(latest_checkpoint(tmp_path / "stopped"))[0]["predator.rollout.view"])
