"""The benchmark scripts' own logic that decides what they measure (benchmarks/ is not a package); the judging
they call is the library's (tests/test_team_comparison.py)."""

import importlib.util
import json
from pathlib import Path

import pytest

BENCHMARKS = Path(__file__).resolve().parent.parent / "benchmarks"


def _load(name: str):
    spec = importlib.util.spec_from_file_location(name, BENCHMARKS / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.slow  # trains and judges: seconds
def test_final_vs_greedy_judges_the_final_checkpoint_on_paired_games(tmp_path, capsys):
    """Its verdict reads the final checkpoint only, against each opponent asked for (the trained prey of the
    world among them): paired with greedy on the same games, median above greedy's."""
    from pursuit_marl.training.run import train
    from helpers import TINY_WORLD, tiny_dqn_config

    fvg = _load("final_vs_greedy")
    prey_dir = tmp_path / "prey"
    prey = tiny_dqn_config(team="prey", prey="flee", episodes=2, updates_per_episode=2, eval_points=0)
    train(prey, prey_dir / "seed0")
    train(prey.replace(seed=1), prey_dir / "seed1")
    world = [x for k, v in TINY_WORLD.items() for x in ("--set", f"{k}={v}")]
    argv = ["--cpu-minutes", "5", "--episodes", "2", "--seeds", "0,1", "--games", "8", "--out", str(tmp_path / "r"),
            "--prey", "flee,trained", "--prey-dir", str(prey_dir), *world, "--set", "num_envs=2",
            "--set", "updates_per_episode=2"]
    assert fvg.main(argv) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    result = json.loads(lines[-1])
    assert set(result["opponents"]) == {"flee", "trained"}
    for opponent, words in (("flee", "fleeing prey"), ("trained", "the world's trained prey")):
        judged = result["opponents"][opponent]
        assert (f"paper-15x15-4v1 (against {words}): {judged['beat_greedy']} of 2 seeds beat greedy at the final "
                "checkpoint") in lines
        for row in judged["seeds"]:
            assert row["episodes"] == 2 and row["beats_greedy"] == (row["difference_ci95"][0] > 0
                                                                    and row["learned_median"] > row["greedy_median"])
            assert row["difference"] == pytest.approx(row["learned"] - row["greedy"])
            # greedy predators that see no prey wander: they stay only when the wander draw says stay (1 in 9)
            assert 0.0 <= row["learned_idle_when_blind"] <= 1.0 and row["greedy_idle_when_blind"] < 0.3
            assert row["learned_attacks_when_blind"] <= row["learned_idle_when_blind"]
            assert row["greedy_attacks_when_blind"] == 0.0  # greedy attacks only a prey next to it
            assert row["walk_when_blind_difference"] == pytest.approx(row["walk_when_blind"] - row["greedy"])
            # judged by captures too, beside the scripted capture team (training/judge.py)
            assert row["greedy_captures_difference"] == pytest.approx(row["learned_captures"] - row["greedy_captures"])
            assert "capture_captures" in row and "beats_capture_on_captures" in row
    assert fvg.main(argv[:10] + ["--prey-dir", str(tmp_path / "none")]) == 2
    assert "no trained prey" in capsys.readouterr().err
    assert fvg.main(argv[:10] + ["--prey", "flee,wolves"]) == 2
    assert "wolves" in capsys.readouterr().err


@pytest.mark.slow  # trains and judges: seconds
def test_schedule_ab_compares_arms_by_their_final_checkpoints_paired_by_seed(tmp_path, capsys):
    """Every arm's runs are trained with its own settings and judged at the end; the comparison pairs seeds."""
    from helpers import TINY_WORLD

    ab = _load("schedule_ab")
    world = " ".join(f"{k}={v}" for k, v in TINY_WORLD.items())
    common = f"{world} num_envs=2 updates_per_episode=2 episodes=2"
    argv = ["--world", "paper-15x15-4v1", "--seeds", "0,1", "--games", "8", "--prey", "flee,random",
            "--out", str(tmp_path / "ab"), "--arm", f"base:{common}", "--arm", f"small:{common} hidden=16"]
    assert ab.main(argv) == 0
    table = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert set(table) == {"flee", "random"} and list(table["flee"]) == ["base", "small"]
    for opponent in table.values():
        assert opponent["base"]["against_first"] == 0.0
        small, base = opponent["small"], opponent["base"]
        assert small["against_first"] == pytest.approx(small["learned"] - base["learned"])
        assert small["episodes"] == [2, 2]
        assert small["walk_when_blind_ci95"][0] <= small["walk_when_blind"] <= small["walk_when_blind_ci95"][1]
    small_config = json.loads((tmp_path / "ab" / "small" / "seed0" / "config.json").read_text())
    assert small_config["hidden"] == [16]
    with pytest.raises(SystemExit, match="NAME:FIELD=VALUE"):
        ab.main(argv[:8] + ["--arm", "no-colon"])
    with pytest.raises(SystemExit, match="same NAME"):
        ab.main(argv[:8] + ["--arm", f"base:{common}", "--arm", "base:"])


@pytest.mark.slow
def test_schedule_ab_arms_trained_at_once_give_the_table_of_arms_trained_in_turn(tmp_path, capsys):
    """--workers 2 trains the arms in two processes: the same runs, the same table, each arm's printout whole."""
    from helpers import TINY_WORLD

    ab = _load("schedule_ab")
    world = " ".join(f"{k}={v}" for k, v in TINY_WORLD.items())
    common = f"{world} num_envs=2 updates_per_episode=2 episodes=2"
    tables, outs = {}, {}
    for workers in (1, 2):
        argv = ["--world", "paper-15x15-4v1", "--seeds", "0", "--games", "4", "--prey", "flee",
                "--out", str(tmp_path / f"w{workers}"), "--arm", f"base:{common}", "--arm", f"small:{common} hidden=16",
                "--workers", str(workers)]
        assert ab.main(argv) == 0
        outs[workers] = capsys.readouterr().out
        tables[workers] = json.loads(outs[workers].strip().splitlines()[-1])
    assert tables[2] == tables[1]
    # each arm's own table whole (header, its seed's row, its verdict), then the comparison
    lines = outs[2].splitlines()
    headers = [i for i, line in enumerate(lines) if line.startswith("seed  cpu-min")]
    assert len(headers) == 2
    for i in headers:
        assert lines[i + 1].split()[0] == "0" and "seeds beat greedy at the final checkpoint" in lines[i + 2]
    assert headers[1] < next(i for i, line in enumerate(lines) if line.startswith("arm "))
    with pytest.raises(SystemExit, match="--workers must be >= 1"):
        ab.main(argv[:-1] + ["0"])


def test_the_matmul_peak_grows_its_squares_only_while_one_product_is_quick(monkeypatch):
    """Where a precision has no fast kernels one 2048^2 product takes many seconds (bfloat16 without bfloat16
    units): the peak stops at the first square product slower than its timing window, and still times the
    update's own shapes."""
    import time

    import torch

    bench = _load("_learner_bench")
    rows, real_bmm = [], torch.bmm

    def slow_bmm(a, b):
        rows.append(a.shape[1])
        time.sleep(0.02)
        return real_bmm(a, b)

    monkeypatch.setattr(torch, "bmm", slow_bmm)
    peak, which = bench.matmul_peak(torch.float32, [(2, 8, 16, 4)], [1], seconds=0.03)
    assert 512 in rows and 1024 not in rows and 2048 not in rows, sorted(set(rows))
    assert 8 in rows and peak > 0 and which


def test_the_peak_of_a_bfloat16_update_is_of_the_products_it_runs(monkeypatch):
    """An emulated bfloat16 update multiplies in float32 (learners/precision.py): its peak is float32's."""
    import torch

    from pursuit_marl.learners import precision

    bench = _load("_learner_bench")
    monkeypatch.setattr(precision, "_cpu_bfloat16_units", lambda: False)
    assert bench.product_dtype("bfloat16") == torch.float32
    monkeypatch.setattr(precision, "_cpu_bfloat16_units", lambda: True)
    assert bench.product_dtype("bfloat16") == torch.bfloat16
    assert bench.product_dtype("float32") == torch.float32
