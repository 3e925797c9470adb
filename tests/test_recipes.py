"""The project's recipe (training/recipes.py): its settings load for every paper world, options given beside it
win, it is recorded in config.json, and a run of it trains, resumes and is judged by `evaluate --run`."""

from __future__ import annotations

import json

import pytest

from pursuit_marl.cli import main
from pursuit_marl.env import PRESETS
from pursuit_marl.errors import ConfigError
from pursuit_marl.training.config import TrainConfig
from pursuit_marl.training.recipes import RECIPES, recipe_settings


@pytest.mark.parametrize("preset", sorted(p for p in PRESETS if not p.endswith("-2x2")))
def test_the_recipe_loads_in_every_paper_world(preset):
    config = TrainConfig.of(recipe="team-hunt", preset=preset)
    world = config.world()
    assert world.obs_team_sightings and world.obs_team_coverage
    assert config.learner_config().mode == "centralised"
    assert config.prey == "learned" and config.prey_path().endswith(f"prey/{preset}/seed0")
    assert config.shaping > 0 and config.search_shaping > 0 and 0 < config.flee_share < 1
    schedule = RECIPES["team-hunt"].schedules.get(preset, RECIPES["team-hunt"].schedules["paper-20x20-8v2"])
    assert config.episodes == schedule["episodes"] and config.num_envs == schedule["num_envs"]


def test_options_given_beside_the_recipe_win_and_world_fields_merge():
    config = TrainConfig.of(recipe="team-hunt", preset="paper-15x15-4v1", lr=1e-4, episodes=7,
                            env={"num_obstacles": 5})
    assert config.learner_config().lr == 1e-4 and config.episodes == 7
    assert config.env == {"obs_team_sightings": True, "obs_team_coverage": True, "num_obstacles": 5}
    assert config.recipe == "team-hunt"
    # what config.json holds loads back to the same run (the recipe under fields that already hold it)
    assert TrainConfig.from_dict(config.to_dict()) == config


def test_an_unknown_recipe_is_a_one_line_error(capsys, tmp_path):
    with pytest.raises(ConfigError, match="unknown recipe 'fast'; choose one of: team-capture, team-hunt"):
        recipe_settings("fast", "paper-15x15-4v1")
    assert main(["train", "--recipe", "fast", "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "unknown recipe 'fast'" in err[0]
    assert not (tmp_path / "x").exists()


@pytest.mark.slow
def test_a_recipe_run_trains_on_a_tiny_world_resumes_and_is_judged(tmp_path, capsys):
    """The recipe end to end at the smallest scale: its world options, shaping and mixture of trained and fleeing
    prey (the committed prey of paper-15x15-4v1) train; evaluate --run plays its final checkpoint against greedy."""
    out = tmp_path / "run"
    common = ["--recipe", "team-hunt", "--preset", "paper-15x15-4v1", "--num-envs", "4", "--updates-per-episode", "2",
              "--batch-size", "16", "--eval-points", "1", "--eval-games", "4", "--no-progress", "--out", str(out)]
    assert main(["train", *common, "--episodes", "1"]) == 0
    assert main(["train", *common, "--episodes", "2", "--resume"]) == 0
    saved = json.loads((out / "config.json").read_text())
    assert saved["recipe"] == "team-hunt" and saved["episodes"] == 2 and saved["flee_share"] == 0.5
    assert saved["env"] == {"obs_team_sightings": True, "obs_team_coverage": True}
    rows = (out / "eval.csv").read_text().splitlines()
    assert {r.split(",")[2] for r in rows[1:]} == {"trained", "flee"}
    capsys.readouterr()
    assert main(["evaluate", "--run", str(out), "--prey", "flee", "--games", "4", "--json", "-"]) == 0
    judged = json.loads(capsys.readouterr().out)
    assert judged["comparisons"]["learned_vs_greedy"]["games"] == 4


def _judged_row(seed: int, learned: float, greedy: float, beats: bool) -> dict:
    return {"seed": seed, "cpu_minutes": 7.5, "episodes": 320, "learned": learned, "greedy": greedy, "random": 0.5,
            "learned_median": learned, "greedy_median": greedy, "random_median": 0.0,
            "difference": learned - greedy, "difference_ci95": [learned - greedy - 1, learned - greedy + 1],
            "beats_greedy": beats}


def _write_judged(path, rows: list[tuple[float, float, bool]]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    judged = [{"flee": _judged_row(s, *r), "trained": _judged_row(s, r[0] / 2, r[1], r[2])} for s, r in enumerate(rows)]
    path.write_text(json.dumps({"world": "paper-15x15-4v1", "method": "x", "games": 1000, "judged": judged}))


def test_the_reports_recipe_section_counts_seeds_and_shares_of_greedy_from_the_judged_files(tmp_path):
    """The report's "Beyond the paper" section and finding read results/recipe beside the results tree: the seeds
    that beat greedy, each team's share of greedy's return, and a baseline's row only where it is committed."""
    from pursuit_marl.experiments.reporting.recipe_results import recipe_findings, recipe_markdown

    results = tmp_path / "quick"
    results.mkdir()
    assert recipe_markdown(results) == [] and recipe_findings(results) == ()  # no recipe folder: no section
    world = tmp_path / "recipe" / "paper-15x15-4v1"
    _write_judged(world / "judged.json", [(300.0, 100.0, True), (200.0, 100.0, True), (50.0, 100.0, False)])
    text = "\n".join(recipe_markdown(results))
    trained, flee = [line for line in text.splitlines() if line.startswith("| the project's recipe")]
    assert "2 of 3" in flee and "183%" in flee  # fleeing prey: 550 / 300 of greedy's return
    assert "91.7%" in trained  # the trained prey (half the return here): 275 / 300
    assert "the paper's method" not in text
    _write_judged(world / "baselines" / "paper" / "judged.json", [(10.0, 100.0, False)] * 3)
    text = "\n".join(recipe_markdown(results))
    paper_rows = [line for line in text.splitlines() if line.startswith("| the paper's method")]
    assert len(paper_rows) == 2 and all("0 of 3" in line for line in paper_rows) and "| 10% |" in paper_rows[1]
    (finding,) = recipe_findings(results)
    assert "2 of 3 seeds against scripted fleeing prey (the paper's method: 0 of 3)" in finding


def test_the_recipe_section_gives_the_cpu_minutes_per_machine_where_seeds_ran_on_different_machines(tmp_path):
    """A CPU-minute buys different work on different machines: a baseline whose seeds ran on two says each one's
    CPU-minutes, seeds and episodes, not one median over both."""
    from pursuit_marl.experiments.reporting.recipe_results import recipe_markdown

    results = tmp_path / "quick"
    results.mkdir()
    world = tmp_path / "recipe" / "paper-15x15-4v1"
    _write_judged(world / "judged.json", [(300.0, 100.0, True)] * 3)
    baseline = world / "baselines" / "paper" / "judged.json"
    _write_judged(baseline, [(10.0, 100.0, False)] * 3)
    fast, slow = ({"cpu": "AMD EPYC", "cores": 2, "bfloat16": arithmetic} for arithmetic in ("autocast", "emulated"))
    judged = json.loads(baseline.read_text())
    for row, machine, cpu, episodes in zip(judged["judged"], (fast, fast, slow), (10.8, 11.0, 40.0), (620, 620, 511)):
        for opponent in row.values():
            opponent.update(machine=machine, cpu_minutes=cpu, episodes=episodes)
    baseline.write_text(json.dumps(judged))
    line = next(x for x in recipe_markdown(results) if x.startswith("| the paper's method"))
    assert ("10.9 (seeds 0, 1: AMD EPYC, 2 cores, bfloat16 autocast; 620 episodes); "
            "40 (seed 2: AMD EPYC, 2 cores, bfloat16 emulated; 511 episodes)") in line, line
    recipe = next(x for x in recipe_markdown(results) if x.startswith("| the project's recipe"))
    assert recipe.split(" | ")[1] == "7.5"  # one machine (here: not recorded): the median alone


def _capture_row(seed: int, learned: float, capture: float, held: float) -> dict:
    row = {"seed": seed}
    for team, captures in (("learned", learned), ("greedy", 0.0), ("capture", capture)):
        row.update({f"{team}_captures": captures, f"{team}_capture_rate": min(1.0, captures),
                    f"{team}_held_where_uncapturable": held if team == "learned" else 0.0})
    row["beats_capture_on_captures"] = learned > capture
    return row


def test_the_report_says_how_the_recipes_return_is_earned(tmp_path):
    """With the recipe runs judged by captures (judged-captures.json), the section has a table of captures per game
    and the share held where no capture was possible, and the first screen a finding that says the team holds."""
    from pursuit_marl.experiments.reporting.recipe_results import capture_findings, recipe_markdown

    results = tmp_path / "quick"
    results.mkdir()
    world = tmp_path / "recipe" / "paper-15x15-4v1"
    _write_judged(world / "judged.json", [(300.0, 100.0, True)] * 3)
    assert capture_findings(results) == ()  # judged on the return only: nothing said of captures
    rows = [(0.1, 3.0, 0.99), (0.05, 3.0, 0.98), (0.02, 3.0, 1.0)]
    judged = [{"flee": _capture_row(s, *r)} for s, r in enumerate(rows)]
    (world / "judged-captures.json").write_text(json.dumps({"games": 300, "games_seed": 5, "judged": judged}))
    text = "\n".join(recipe_markdown(results))
    assert "How its return is earned, under the paper's capture rule" in text
    line = next(x for x in text.splitlines() if x.startswith("| scripted fleeing prey | the recipe"))
    assert "| 0.05 (0.02-0.1) |" in line and "| 99% |" in line and "| 0 of 3 |" in line
    (finding,) = capture_findings(results)
    assert "holds the prey rather than capture it" in finding and "captures 0.05 prey per game" in finding
    assert "the scripted capture team 3" in finding


def test_the_reports_section_shows_the_capture_recipes_judged_runs(tmp_path):
    from pursuit_marl.experiments.reporting.recipe_results import recipe_markdown

    results = tmp_path / "quick"
    results.mkdir()
    _write_judged(tmp_path / "recipe" / "paper-15x15-4v1" / "judged.json", [(300.0, 100.0, True)] * 3)
    assert "team-capture" not in "\n".join(recipe_markdown(results))  # none committed: no such part
    world = tmp_path / "recipe-capture" / "paper-15x15-4v1"
    world.mkdir(parents=True)
    judged = [{"flee": _capture_row(s, 0.5, 3.0, 0.0)} for s in range(5)]
    (world / "judged.json").write_text(json.dumps({"games": 300, "games_seed": 5, "judged": judged}))
    text = "\n".join(recipe_markdown(results))
    assert "## The capture recipe (`train --recipe team-capture`)" in text
    line = next(x for x in text.splitlines() if x.startswith("| scripted fleeing prey | the capture recipe"))
    assert "| 0.5 (0.5-0.5) |" in line and "| 0 of 5 |" in line
