"""What a newcomer meets first: help pages, evaluate's table, render's options, plot's messages, the demo."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest
import torch
from PIL import Image

from pursuit_marl import ConfigError
from pursuit_marl.cli import build_parser, main
from pursuit_marl.cli.demo import DEMO_CONFIG
from pursuit_marl.cli.play import run_demo
from pursuit_marl.env import PursuitConfig
from pursuit_marl.env.render import render_frame, save_animation
from pursuit_marl.learners.registry import DQN_FAMILY
from pursuit_marl.deprecations import renamed_message
from pursuit_marl.training.play import play_episode
from pursuit_marl.training.config import TrainConfig
from pursuit_marl.training.metrics import metric_columns
from pursuit_marl.training.run import train
from pursuit_marl.training.teams import scripted_team

import helpers

TINY_WORLD = dict(helpers.TINY_WORLD, max_steps=20)
GOLD = np.array([255, 190, 0])  # the ring drawn around a captured prey


def help_of(argv: list[str], capsys) -> str:
    with pytest.raises(SystemExit):
        main(argv + ["--help"])
    return capsys.readouterr().out


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory) -> Path:
    cfg = TrainConfig.of(preset="paper-15x15-4v1", env=TINY_WORLD, episodes=2, num_envs=2, updates_per_episode=2,
                      batch_size=8, hidden=(8,), replay_capacity=1000, prey="random", progress=False)
    return train(cfg, tmp_path_factory.mktemp("runs") / "tiny")


# ------------------------------------------------------------------------------------ help pages
def test_help_pages_say_what_the_tool_is_and_show_defaults(capsys):
    top = help_of([], capsys)
    assert "registered below" not in top and "render | demo" not in top
    assert "reinforcement learning" in top and "pursuit-marl demo" in top
    ev = help_of(["evaluate"], capsys)
    assert "(default: 100)" in ev and "(default: 12345)" in ev and "(default: cpu)" in ev
    rd = help_of(["render"], capsys)
    for default in ("(default: 20)", "(default: 8)", "(default: episode.gif)", "(default: 0)"):
        assert default in rd, default
    assert "(default: None)" not in ev + rd


def test_every_command_runs_a_function_and_its_help_shows_no_internals(capsys):
    # main runs COMMANDS[name]: a command the parser has and COMMANDS lacks would end in a KeyError; train's
    # options default to a marker object, which a help page must never print ("<object object at 0x...>")
    from pursuit_marl.cli import COMMANDS

    names = set(build_parser().commands)
    assert names == set(COMMANDS) and {"train", "evaluate", "render", "demo", "reproduce"} <= names
    for name in sorted(names):
        text = help_of([name], capsys)
        assert f"usage: pursuit-marl {name}" in text and "object at 0x" not in text, name


def test_demo_help_states_the_episodes_the_demo_trains(capsys):
    text = " ".join(help_of(["demo"], capsys).split())
    assert f"for {DEMO_CONFIG.episodes} episodes" in text
    assert f"(default: {DEMO_CONFIG.episodes})" in text
    assert build_parser().parse_args(["demo"]).episodes == DEMO_CONFIG.episodes


# ------------------------------------------------------------------------------------ evaluate
def test_evaluate_prints_a_short_table_and_writes_the_json(tiny_run, capsys):
    assert main(["evaluate", "--run", str(tiny_run), "--games", "6"]) == 0
    out = capsys.readouterr().out
    lines = out.strip().splitlines()
    assert len(lines) <= 16 and "{" not in out
    rows = {line.split()[0]: line for line in lines if line.split()[0] in ("learned", "greedy", "capture", "random")
            and "(" in line.split()[2]}
    assert set(rows) == {"learned", "greedy", "capture", "random"}
    saved = json.loads((tiny_run / "evaluation.json").read_text())
    for name, line in rows.items():
        e = saved[name]
        assert f"{e['team_return_mean']:.1f} ({e['team_return_ci95'][0]:.1f}..{e['team_return_ci95'][1]:.1f})" in line
        assert f"{e['captures_per_game']:.2f} ({e['captures_ci95'][0]:.2f}" in line
        assert f"  {e['median_team_return']:.1f}  " in line and f"{e['idle_when_blind']:.0%}" in line
        assert f"{e['capture_rate']:.0%} ({e['capture_rate_ci95'][0]:.0%}" in line  # judged by captures too
    assert "learned - greedy" in out and "paired" in out
    # the question users ask: does the final checkpoint beat greedy, paired game by game on the same seeds
    compared = saved["comparisons"]["learned_vs_greedy"]
    assert compared["a"]["name"] == "learned" and compared["b"]["name"] == "greedy" and compared["games"] == 6
    assert compared["difference"] == pytest.approx(compared["a"]["mean"] - compared["b"]["mean"])
    assert compared["a"]["mean"] == pytest.approx(saved["learned"]["team_return_mean"])
    assert compared["beats"] == (compared["difference_ci95"][0] > 0 and compared["a"]["median"] > compared["b"]["median"])
    verdict = "learned beats greedy" if compared["beats"] else "learned does not beat greedy"
    assert any(line.startswith(verdict + " on the team return: the paired CI") for line in lines)
    assert main(["evaluate", "--run", str(tiny_run), "--games", "6", "--json", str(tiny_run / "e2.json")]) == 0
    assert json.loads((tiny_run / "e2.json").read_text())["learned"] == saved["learned"]
    assert f"wrote {tiny_run / 'e2.json'}" in capsys.readouterr().out
    assert main(["evaluate", "--run", str(tiny_run), "--games", "6", "--json"]) == 0
    assert json.loads(capsys.readouterr().out.split("\nwrote ")[0])["learned"] == saved["learned"]


def test_evaluate_keeps_its_old_option_names_with_a_warning(tiny_run, capsys, tmp_path):
    """--episodes (now --games) and --out (now --json PATH) still work, each with a one-line warning."""
    assert main(["evaluate", "--run", str(tiny_run), "--episodes", "4", "--out", str(tmp_path / "old.json")]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["pursuit-marl evaluate: warning: " + renamed_message("--episodes", "--games"),
                   "pursuit-marl evaluate: warning: " + renamed_message("--out", "--json PATH")]
    assert json.loads((tmp_path / "old.json").read_text())["games"] == 4
    assert "--episodes" not in help_of(["evaluate"], capsys)


def test_evaluate_on_a_missing_cuda_device_is_one_line(tiny_run, capsys, monkeypatch):
    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    assert main(["evaluate", "--run", str(tiny_run), "--device", "cuda"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "no CUDA device" in err and "--device cpu" in err


def test_evaluate_in_another_world(tiny_run, capsys, tmp_path):
    assert main(["evaluate", "--run", str(tiny_run), "--games", "4", "--set", "height=9", "--set",
                 "num_obstacles=6", "--json", str(tmp_path / "far.json")]) == 0
    assert "not the world it trained in" in capsys.readouterr().out
    world = json.loads((tmp_path / "far.json").read_text())["world"]
    assert (world["height"], world["width"], world["num_obstacles"]) == (9, 7, 6)


# ------------------------------------------------------------------------------------ render
def test_render_plays_a_trained_team_in_another_world_where_it_fits(tiny_run, tmp_path, capsys):
    gif = tmp_path / "big.gif"
    assert main(["render", "--run", str(tiny_run), "--set", "height=12", "--set", "width=12", "--set",
                 "num_obstacles=10", "--set", "max_steps=5", "--out", str(gif)]) == 0
    out = capsys.readouterr().out
    assert "predators: learned" in out and "in a world it did not train in" in out
    assert Image.open(gif).size == (12 * 20, 12 * 20 + 18)
    # --preset with --run: the preset's world, which must fit (2 predators here, the preset has 4)
    assert main(["render", "--run", str(tiny_run), "--preset", "paper-30x30-8v2", "--out", str(gif)]) == 2
    err = capsys.readouterr().err
    assert "num_predators=2 (this world: 8)" in err and "--set num_predators=2" in err
    assert main(["render", "--run", str(tiny_run), "--preset", "paper-30x30-8v2", "--set", "num_predators=2",
                 "--set", "capture_threshold=2", "--set", "max_steps=3", "--out", str(gif)]) == 0
    assert Image.open(gif).size == (30 * 20, 30 * 20 + 18)
    capsys.readouterr()
    assert main(["render", "--run", str(tiny_run), "--set", "predator_view_radius=2", "--out", str(gif)]) == 2
    assert "predator_view_radius=3" in capsys.readouterr().err


def test_render_predators_with_a_run_replaces_the_trained_team_and_says_so(tiny_run, tmp_path, capsys):
    assert main(["render", "--run", str(tiny_run), "--predators", "random", "--set", "max_steps=3", "--out",
                 str(tmp_path / "r.gif")]) == 0
    assert "predators: scripted random; prey: scripted random" in capsys.readouterr().out


def test_render_writes_a_real_png_for_png_names(tmp_path, capsys):
    png = tmp_path / "x.png"
    assert main(["render", "--preset", "paper-15x15-4v1", "--set", "max_steps=5", "--out", str(png)]) == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with Image.open(png) as im:
        assert im.format == "PNG" and im.n_frames == 6
    gif = tmp_path / "x.gif"
    assert main(["render", "--preset", "paper-15x15-4v1", "--set", "max_steps=5", "--out", str(gif)]) == 0
    assert gif.read_bytes()[:6] == b"GIF89a"
    capsys.readouterr()
    assert main(["render", "--out", str(tmp_path / "x.mp4")]) == 2
    assert ".gif or .png" in capsys.readouterr().err
    assert not (tmp_path / "x.mp4").exists()


@pytest.mark.parametrize("option", ["--fps", "--cell"])
@pytest.mark.parametrize("value", ["0", "-3", "fast"])
def test_render_fps_and_cell_out_of_range_are_one_line_errors(option, value, capsys):
    with pytest.raises(SystemExit) as exit_:
        main(["render", option, value])
    assert exit_.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert f"argument {option}" in err[-1] and "Traceback" not in "\n".join(err)


def test_library_render_checks_its_options_too(tmp_path):
    from pursuit_marl.env import PursuitEnv

    env = PursuitEnv(PursuitConfig(**TINY_WORLD), num_envs=1, seed=0)
    env.reset()
    with pytest.raises(ConfigError, match="cell must be"):
        render_frame(env, cell=0)
    frame = render_frame(env)
    with pytest.raises(ConfigError, match="fps must be"):
        save_animation([frame], tmp_path / "a.gif", fps=0)
    assert not list(tmp_path.iterdir())


def test_frames_ring_every_capture_and_only_captures():
    world = PursuitConfig(height=6, width=6, num_predators=4, num_prey=1, capture_threshold=2, max_steps=60)
    ep = play_episode(world, scripted_team("greedy", "predator"), scripted_team("random", "prey"), seed=3,
                      render=True)
    assert ep.captures > 0
    ringed = sum(bool((frame == GOLD).all(-1).any()) for frame in ep.frames)
    assert ringed == ep.captures  # one prey, so one ringed frame per capture, and no ring without one
    assert ep.capture_frames == [i for i, f in enumerate(ep.frames) if (f == GOLD).all(-1).any()]


# ------------------------------------------------------------------------------------ plot
def _fake_run(results: Path, figure: str) -> None:
    d = results / figure / "distributed" / "seed0"
    d.mkdir(parents=True)
    cols = metric_columns(8)
    with open(d / "metrics.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(cols)
        w.writerow([0 if c == "episode" else 1.0 for c in cols])
    (d / "config.json").write_text(json.dumps(TrainConfig.of(episodes=1).to_dict()))


def test_plot_of_a_figure_not_in_the_results_names_the_ones_there(tmp_path, capsys):
    _fake_run(tmp_path, "fig4")
    assert main(["plot", str(tmp_path), "--figure", "fig5"]) == 2
    err = capsys.readouterr().err
    assert "no runs of fig5" in err and "holds runs of fig4" in err and "reproduce fig5" in err
    assert main(["plot", str(tmp_path / "nowhere")]) == 2
    assert "does not exist" in capsys.readouterr().err


# ------------------------------------------------------------------------------------ the demo
@pytest.mark.slow
def test_demo_end_to_end_writes_its_table_plot_and_gifs(tmp_path, capsys):
    evaluation = run_demo(tmp_path / "demo", episodes=2)
    out = capsys.readouterr().out
    assert {"learned", "greedy", "random"} <= set(evaluation)
    assert "learned - greedy" in out
    for name in ("demo.png", "greedy_team.gif", "learned_team.gif", "evaluation.json"):
        assert (tmp_path / "demo" / name).stat().st_size > 0, name
    with Image.open(tmp_path / "demo" / "greedy_team.gif") as gif:  # the greedy team's GIF shows a capture
        rings = sum(bool((np.asarray(gif.convert("RGB")) == GOLD).all(-1).any()) for _ in _frames(gif))
    assert rings > 0
    run_demo(tmp_path / "demo", episodes=2)  # a rerun reuses the finished run instead of refusing
    again = capsys.readouterr().out
    assert "trained already: 2 episodes" in again and "trained 2 episodes in" not in again  # not "in 0 s"


def _frames(im):
    for i in range(im.n_frames):
        im.seek(i)
        yield i


def test_version_and_report_default_out(tmp_path, capsys, monkeypatch):
    """`--version` prints the version; `report RESULTS` without --out writes RESULTS/reproduction.md, never
    the committed docs/reproduction.md of the folder it is run from."""
    import pursuit_marl
    from synthetic_runs import write_run

    with pytest.raises(SystemExit) as exit_:
        main(["--version"])
    assert exit_.value.code == 0 and capsys.readouterr().out.strip() == f"pursuit-marl {pursuit_marl.__version__}"
    results = tmp_path / "results"
    for seed in range(2):
        write_run(results / "fig10" / "piecewise" / f"seed{seed}", np.linspace(0, 5, 12), seed=seed)
    monkeypatch.chdir(tmp_path)
    assert main(["report", str(results)]) == 0
    assert (results / "reproduction.md").is_file() and not (tmp_path / "docs").exists()


def test_what_a_newcomer_mistypes_is_refused_in_one_line(tiny_run, tmp_path, capsys):
    """An empty item in a list, one evaluation game, no worker: each a one-line error, and nothing left behind."""
    for argv, message in ((["train", "--out", str(tmp_path / "x"), "--seeds", "0,,1"], "empty items"),
                          (["train", "--out", str(tmp_path / "x"), "--hidden", "64,,64"], "empty items"),
                          (["evaluate", "--run", str(tiny_run), "--games", "1"], "two games"),
                          (["reproduce", "fig10", "--budget", "smoke", "--workers", "0", "--out",
                            str(tmp_path / "r")], "--workers must be >= 1")):
        try:
            rc = main(argv)
        except SystemExit as err:  # argparse's own errors
            rc = err.code
        err = capsys.readouterr().err
        assert rc == 2 and message in err and "Traceback" not in err, (argv, err)
    assert not (tmp_path / "x").exists() and not (tmp_path / "r").exists()


def test_evaluate_in_another_world_keeps_the_runs_own_evaluation(tiny_run, capsys):
    assert main(["evaluate", "--run", str(tiny_run), "--games", "4"]) == 0
    own = (tiny_run / "evaluation.json").read_text()
    assert main(["evaluate", "--run", str(tiny_run), "--games", "4", "--set", "height=9"]) == 0
    assert (tiny_run / "evaluation.json").read_text() == own and "left as it was" in capsys.readouterr().out
    assert main(["evaluate", "--run", str(tiny_run), "--games", "4", "--prey", "flee"]) == 0
    assert (tiny_run / "evaluation.json").read_text() == own


def test_help_pages_say_every_default_in_the_users_words(capsys):
    train = help_of(["train"], capsys)
    flat = " ".join(train.split())
    for algo in DQN_FAMILY:  # set by the name, and said so
        assert algo in flat.split("--double, --no-double")[1].split("--dueling,")[0]
    assert "3 * streams" not in flat and "``" not in flat
    reproduce = " ".join(help_of(["reproduce"], capsys).split())
    assert "(default: quick)" in reproduce
    report = " ".join(help_of(["report"], capsys).split())
    assert "regenerated from the committed data" in report and "default RESULTS/reproduction.md" in report


def test_a_runs_files_are_all_readable_alike(tiny_run):
    """The checkpoint's tensors are written with the mode of the run's other files (safetensors makes 0600)."""
    import stat

    mode = lambda p: stat.S_IMODE(p.stat().st_mode)
    tensors = sorted(tiny_run.glob("checkpoints/ep-*/tensors.safetensors"))
    assert tensors and all(mode(t) == 0o644 for t in tensors)
    assert mode(tiny_run / "metrics.csv") & 0o044 == 0o044  # the others are group- and world-readable too
