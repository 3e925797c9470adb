"""The command line does what was asked, or says why not in one line: `--resume` refuses what changes a
run and says when there is nothing to do, a run group's folder is named as one, options an algorithm
does not use are refused together, and argparse's errors are one line."""

from __future__ import annotations

import json

import pytest

from pursuit_marl.cli import main

RUN = ["--num-envs", "1", "--set", "max_steps=20", "--updates-per-episode", "1", "--batch-size", "16",
       "--replay-capacity", "256", "--hidden", "16", "--checkpoint-every", "2", "--eval-points", "0", "--no-progress"]


@pytest.fixture
def finished(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["train", "--out", str(out), "--episodes", "4", *RUN]) == 0
    capsys.readouterr()
    return out


def _err_line(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    return err[0]


def test_a_finished_run_asked_for_fewer_episodes_says_there_is_nothing_to_do(finished, capsys):
    before = (finished / "metrics.csv").read_text()
    assert main(["train", "--out", str(finished), "--resume", "--episodes", "3"]) == 0
    out = capsys.readouterr().out
    assert "finished already (4 episodes), nothing to do" in out and "--episodes N, N above 4" in out
    assert "written" not in out
    assert (finished / "metrics.csv").read_text() == before


def test_a_finished_run_resumed_with_other_settings_is_refused(finished, capsys):
    assert main(["train", "--out", str(finished), "--resume", "--lr", "0.5"]) == 2
    line = _err_line(capsys)
    assert "cannot resume" in line and "lr (0.0001 -> 0.5)" in line
    assert json.loads((finished / "config.json").read_text()).get("lr") != 0.5  # unset: the algorithm's default


def test_a_config_json_edited_since_the_checkpoint_is_refused(finished, capsys):
    path = finished / "config.json"
    path.write_text(path.read_text().replace('"batch_size": 16', '"batch_size": 32'))
    assert main(["train", "--out", str(finished), "--resume", "--episodes", "6"]) == 2
    line = _err_line(capsys)
    assert "config.json was changed since the run's last checkpoint" in line and "batch_size (16 -> 32)" in line
    assert not (finished / "checkpoints" / "ep-000006").exists()


def test_a_run_group_folder_is_named_as_one(tmp_path, capsys):
    group = tmp_path / "g"
    assert main(["train", "--out", str(group), "--seeds", "0,1", "--episodes", "2", *RUN]) == 0
    capsys.readouterr()
    assert main(["train", "--out", str(group), "--resume"]) == 2
    line = _err_line(capsys)
    assert "holds a run group (seed0, seed1)" in line and f"--out {group} --seeds 0,1 --resume" in line
    for command in (["evaluate", "--run", str(group)], ["render", "--run", str(group), "--out", str(tmp_path / "x.gif")]):
        assert main(command) == 2
        line = _err_line(capsys)
        assert "holds a run group (seed0, seed1), not one run" in line and str(group / "seed0") in line


def test_resume_without_a_checkpoint_says_it_starts_again(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["train", "--out", str(out), "--episodes", "1", *RUN, "--checkpoint-every", "5"]) == 0
    # a run killed after its first episode, before any checkpoint: metrics but no checkpoint
    import shutil

    shutil.rmtree(out / "checkpoints")
    (out / "summary.json").unlink()
    capsys.readouterr()
    assert main(["train", "--out", str(out), "--resume", "--episodes", "2"]) == 0
    assert "has no checkpoint yet: the run starts again from episode 0" in capsys.readouterr().err


def test_reproduce_counts_seeds_with_num_seeds_and_names_trains_list(tmp_path, capsys):
    assert main(["reproduce", "fig4", "--budget", "smoke", "--seeds", "0,1", "--out", str(tmp_path / "r")]) == 2
    line = _err_line(capsys)
    assert "reproduce takes --num-seeds N" in line and "not --seeds 0,1" in line
    assert not (tmp_path / "r").exists()


def test_argparse_errors_are_one_line(capsys):
    with pytest.raises(SystemExit) as exit_:
        main(["train", "--out", "x", "--no-such-option"])
    assert exit_.value.code == 2
    line = _err_line(capsys)
    assert line.startswith("pursuit-marl train: error: unrecognized arguments: --no-such-option")
    assert "pursuit-marl train --help" in line


def test_forbidden_options_are_reported_together(tmp_path, capsys):
    assert main(["train", "--algo", "ippo", "--out", str(tmp_path / "x"), "--batch-size", "4",
                 "--replay-capacity", "100"]) == 2
    line = _err_line(capsys)
    assert "batch_size is not a setting of ippo" in line and "replay_capacity is not a setting of ippo" in line


def test_a_replay_schedule_given_to_an_on_policy_algorithm_is_refused(tmp_path, capsys):
    assert main(["train", "--algo", "ippo", "--out", str(tmp_path / "x"), "--updates-per-episode", "3"]) == 2
    line = _err_line(capsys)
    assert "--updates-per-episode is not used by ippo" in line and "--n-steps" in line
    assert not (tmp_path / "x").exists()
