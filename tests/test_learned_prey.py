"""Prey that learn: trained on their own (--team prey), alongside predators (--prey learned), or loaded."""

import json

import pytest
import torch

from pursuit_marl import CheckpointError, ConfigError
from pursuit_marl.cli import main
from pursuit_marl.training.evaluation import compare_teams
from pursuit_marl.training.loaded_run import load_run
from pursuit_marl.training.run import train
from pursuit_marl.training.teams import scripted_team

from helpers import rows, tiny_dqn_config


@pytest.mark.slow
def test_learned_prey_escape_greedy_predators_more_often_than_random_prey(tmp_path):
    """Prey trained against greedy predators are worth hunting: greedy predators score no more per game
    against them than against random prey (the rule every world's shared prey are checked by)."""
    from pursuit_marl.experiments.running.prey_runs import finish_artifact

    run = train(tiny_dqn_config(team="prey", prey="flee", episodes=40, seed=3, eval_points=0), tmp_path / "prey")
    check = finish_artifact(run, games=128)
    table = check["worlds"][0]["table"]
    assert check["worth_hunting"] and (run / "prey.safetensors").is_file() and (run / "check.json").is_file()
    assert table["greedy_vs_trained"]["team_return_mean"] <= table["greedy_vs_random"]["team_return_mean"]
    assert table["greedy_vs_random"]["games"] == 128 and "hits_per_game" in table["random_vs_flee"]
    loaded = load_run(run, games=64)
    # two prey teams on the same games against the same greedy predators: compared by the prey's return
    prey = compare_teams(loaded.world, loaded.prey, scripted_team("random", "prey"), scripted_team("greedy", "predator"),
                         64, seed=777, names=("learned", "random"))
    assert prey.quantity == "prey return" and prey.a.idle_when_blind is None
    assert prey.a.captures_per_game < 0.7 * prey.b.captures_per_game, prey
    assert prey.a.mean > prey.b.mean and prey.difference.mean == pytest.approx(prey.a.mean - prey.b.mean)


def test_prey_learn_for_a_period_then_freeze(tmp_path):
    run = train(tiny_dqn_config(prey="learned", prey_train_episodes=2, episodes=4, updates_per_episode=3,
                                checkpoint_every=1), tmp_path / "both")
    states = sorted((run / "checkpoints").glob("ep-*"))
    teams = json.loads((states[-1] / "state.json").read_text())["teams"]
    assert {t["side"]: t.get("frozen") for t in teams} == {"predator": False, "prey": True}
    # resume keeps the prey frozen
    train(tiny_dqn_config(prey="learned", prey_train_episodes=2, episodes=6, updates_per_episode=3, checkpoint_every=1),
          run, resume=True)
    assert [int(r["episode"]) for r in rows(run)] == list(range(6))
    assert load_run(run, games=2).prey.frozen


def test_prey_checkpoint_loads_a_trained_prey_team(tmp_path):
    prey_run = train(tiny_dqn_config(team="prey", prey="flee", episodes=2, updates_per_episode=3), tmp_path / "prey")
    both = train(tiny_dqn_config(prey="learned", prey_checkpoint=str(prey_run), episodes=2, updates_per_episode=3),
                 tmp_path / "p")
    mine = load_run(both).prey.learner.state_dict()
    theirs = load_run(prey_run).prey.learner.state_dict()
    for key in mine:
        if key.startswith("online."):
            assert (mine[key] == theirs[key]).all(), key  # loaded and frozen: the weights did not move
    with pytest.raises(CheckpointError, match="no trained prey"):
        train(tiny_dqn_config(prey="learned", prey_checkpoint=str(_predators_only(tmp_path)), episodes=1),
              tmp_path / "x")
    assert main(["evaluate", "--run", str(prey_run), "--games", "4"]) == 0
    result = json.loads((prey_run / "evaluation.json").read_text())
    assert set(result) >= {"learned", "flee", "random"} and result["predators"] == "greedy"
    assert list(result["comparisons"]) == ["learned_vs_flee"]  # the prey run's prey against fleeing prey
    assert result["comparisons"]["learned_vs_flee"]["quantity"] == "prey return"


def _predators_only(tmp_path):
    return train(tiny_dqn_config(episodes=1, updates_per_episode=1), tmp_path / "predators_only")


def test_prey_options_are_validated():
    with pytest.raises(ConfigError, match="prey_checkpoint"):
        tiny_dqn_config(prey="flee", prey_checkpoint="somewhere")
    with pytest.raises(ConfigError, match="team"):
        tiny_dqn_config(team="prey", prey="learned")


def test_an_artifact_is_the_prey_network_alone_and_plays_as_the_run(tmp_path):
    """A prey artifact keeps only the prey's online network; loaded into a run it plays exactly as the
    prey run's own checkpoint does; a damaged or missing one is a one-line error."""
    from pursuit_marl.training.prey import PREY_WEIGHTS, export_artifact, load_prey_into, prey_tensors
    from pursuit_marl.training.rundir import load_run_config
    from pursuit_marl.training.teams import build_prey_team

    prey_run = train(tiny_dqn_config(team="prey", prey="flee", episodes=2, updates_per_episode=3, eval_points=0),
                     tmp_path / "p")
    export_artifact(prey_run)
    weights, _ = prey_tensors(prey_run)
    assert weights and all(k.startswith("prey.online.") for k in weights)
    config = load_run_config(prey_run)
    world = config.world()
    a, b = (build_prey_team(config, world, [0], 4) for _ in range(2))
    load_prey_into(a, prey_run)
    load_prey_into(b, prey_run)
    for key, value in a.learner.state_dict().items():
        if key.startswith(("online.", "target.")):
            assert torch.equal(value, b.learner.state_dict()[key])
    (prey_run / PREY_WEIGHTS).write_bytes(b"not safetensors")
    with pytest.raises(CheckpointError, match="corrupt"):
        prey_tensors(prey_run)
    with pytest.raises(CheckpointError, match="does not exist"):
        prey_tensors(tmp_path / "nowhere")


def test_evaluate_plays_any_predators_against_any_prey(tmp_path, capsys):
    """`evaluate --predators greedy --prey-run DIR` without a run; --json prints the JSON; bad pairs are refused."""
    prey_run = train(tiny_dqn_config(team="prey", prey="flee", episodes=2, updates_per_episode=3, eval_points=0),
                     tmp_path / "p")
    world = ["--preset", "paper-15x15-4v1"] + [f"--set={k}={v}" for k, v in
                                                {"height": 7, "width": 7, "num_predators": 2, "num_prey": 1,
                                                 "capture_threshold": 2, "max_steps": 50}.items()]
    assert main(["evaluate", "--predators", "greedy", "--prey-run", str(prey_run), "--games", "8", "--json",
                 *world]) == 0
    result = json.loads(capsys.readouterr().out)
    assert list(result["comparisons"]) == ["greedy_vs_random"] and result["prey"].startswith("trained (")
    assert result["greedy"]["games"] == 8 and result["run"] is None
    assert main(["evaluate", "--predators", "random", "--prey", "random", "--games", "4", *world]) == 0
    table = capsys.readouterr().out
    assert "random - greedy" in table and "hits / game" in table and "prey: scripted random" in table
    predators = train(tiny_dqn_config(episodes=2, updates_per_episode=2, eval_points=0), tmp_path / "run")
    assert main(["evaluate", "--run", str(predators), "--prey-run", str(prey_run), "--games", "4"]) == 0
    assert "learned - greedy" in capsys.readouterr().out
    for argv, message in ((["evaluate"], "give --run DIR"),
                          (["evaluate", "--predators", "greedy", "--hybrid", "walk_when_blind"], "give --run DIR"),
                          (["evaluate", "--run", str(prey_run), "--hybrid", "walk_when_blind"], "predator team"),
                          (["evaluate", "--run", str(predators), "--predators", "greedy"], "not both"),
                          (["evaluate", "--predators", "greedy", "--prey", "flee", "--prey-run", str(prey_run)],
                           "not both")):
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert message in err and len(err.strip().splitlines()) == 1 and "Traceback" not in err


def test_the_committed_prey_are_found_from_any_working_directory(tmp_path, monkeypatch):
    from pathlib import Path

    import pursuit_marl.training.prey as prey
    from pursuit_marl.errors import CheckpointError
    from pursuit_marl.experiments.specs.figures import BUDGETS, FIGURES, run_config
    from pursuit_marl.training.recipes import RECIPES

    repo = Path(__file__).resolve().parents[1]
    monkeypatch.chdir(repo)  # at the repository's root a config names them relative to it (no machine's folders)
    assert RECIPES["team-hunt"].config("paper-15x15-4v1")["prey_checkpoint"] == "results/quick/prey/paper-15x15-4v1/seed{seed}"
    monkeypatch.chdir(tmp_path)
    assert prey.committed_prey() == repo / "results" / "quick" / "prey" and prey.committed_prey().is_dir()
    fig = FIGURES["fig5"]
    assert Path(run_config(fig, fig.variants[0], BUDGETS["quick"], 0).eval_prey_path()).is_dir()
    recipe = RECIPES["team-hunt"].config("paper-20x20-8v2")["prey_checkpoint"]
    assert Path(recipe.format(seed=0)).is_dir()
    # an installed package without the repository: one line that says where they were looked for and why
    monkeypatch.setattr(prey, "__file__", str(tmp_path / "site-packages" / "pursuit_marl" / "training" / "prey.py"))
    with pytest.raises(CheckpointError, match=r"committed trained prey are not at .*results/quick/prey: they come "
                                              r"with the repository") as err:
        prey.committed_prey()
    assert "\n" not in str(err.value)
