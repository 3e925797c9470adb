"""Old names kept for users' code and scripts still work, and each use says the new name (DeprecationWarning)."""

from __future__ import annotations

import re

import pytest

from pursuit_marl.deprecations import renamed_message


def warned(old: str, new: str) -> str:
    """The warning of an old name, as a pattern (its one wording: test_every_old_name_is_said_in_one_wording)."""
    return re.escape(renamed_message(old, new))


def test_the_step_draws_old_name_warns_and_is_the_new_class():
    import pursuit_marl.env as env
    from pursuit_marl.env import core

    with pytest.warns(DeprecationWarning, match=warned("pursuit_marl.env.Draws", "pursuit_marl.env.ReplayDraws")):
        assert env.Draws is env.ReplayDraws
    with pytest.warns(DeprecationWarning, match="ReplayDraws"):
        from pursuit_marl.env.core import Draws
    assert Draws is core.ReplayDraws
    with pytest.raises(AttributeError, match="has no attribute 'Drawz'"):
        env.Drawz  # noqa: B018  (any other missing name is still an error)


def test_the_schedule_kinds_old_name_is_read_from_config_files_and_the_command_line(tmp_path, capsys):
    from pursuit_marl.cli import build_parser
    from pursuit_marl.errors import ConfigError
    from pursuit_marl.training.config_options import config_from_args, train_settings
    from pursuit_marl.training.config import TrainConfig

    # config.json of earlier versions says "epsilon": the same field, under its name now
    old = TrainConfig.from_dict({"epsilon": "exponential", "episodes": 3})
    assert old.eps_schedule == "exponential" and old == TrainConfig.of(eps_schedule="exponential", episodes=3)
    assert "epsilon" not in old.to_dict() and old.to_dict()["eps_schedule"] == "exponential"
    path = tmp_path / "run.json"
    path.write_text('{"epsilon": "exponential"}')
    assert TrainConfig.from_file(path).eps_schedule == "exponential"
    with pytest.raises(ConfigError, match="epsilon='exponential' .* and eps_schedule='piecewise' disagree"):
        TrainConfig.from_dict({"epsilon": "exponential", "eps_schedule": "piecewise"})
    # the option's earlier name sets the field and says it is deprecated; it is not in --help
    args = build_parser().parse_args(["train", "--out", str(tmp_path / "r"), "--epsilon", "exponential"])
    assert config_from_args(args).eps_schedule == "exponential"
    assert renamed_message("--epsilon", "--eps-schedule") in capsys.readouterr().err
    args = build_parser().parse_args(["train", "--out", str(tmp_path / "r")])
    assert config_from_args(args).eps_schedule == "piecewise" and not capsys.readouterr().err
    with pytest.raises(SystemExit):  # its values are checked as the new option's are
        build_parser().parse_args(["train", "--out", "r", "--epsilon", "linear"])
    assert "invalid choice: 'linear'" in capsys.readouterr().err
    train = build_parser()._subparsers._group_actions[0].choices["train"]
    assert "--eps-schedule" in train.format_help() and "--epsilon" not in train.format_help()
    assert train_settings(["epsilon=exponential"]) == {"eps_schedule": "exponential"}


def test_the_committed_run_directories_of_earlier_names_still_load_and_count_as_finished():
    # results/quick was written when eps_schedule was called epsilon; it is data, and stays as written
    import json
    from pathlib import Path

    from pursuit_marl.experiments.running.plan import expand
    from pursuit_marl.experiments.running.results_tree import run_state
    from pursuit_marl.experiments.specs.figures import BUDGETS, figures_for
    from pursuit_marl.training.config import TrainConfig

    root = Path(__file__).resolve().parents[1] / "results" / "quick"
    paths = sorted(root.rglob("config.json"))
    assert len(paths) > 100, "results/quick is the committed data this test reads"
    for path in paths:
        saved = json.loads(path.read_text())
        assert "epsilon" in saved and "eps_schedule" not in saved, path  # written under the earlier name
        assert TrainConfig.from_dict(saved).eps_schedule == saved["epsilon"], path
    # fig10 compares the two schedule kinds: its runs, planned now under the new name, are the committed ones
    runs = expand(figures_for("fig10"), BUDGETS["quick"], None, root)
    assert {r.config.eps_schedule for r in runs} == {"piecewise", "exponential"}
    assert [run_state(r) for r in runs] == ["finished"] * len(runs)


def test_the_global_maps_old_names_warn_and_give_the_map():
    import torch

    from pursuit_marl.env import PursuitConfig, PursuitEnv

    env = PursuitEnv(PursuitConfig.preset("paper-15x15-4v1", max_steps=3), num_envs=2, seed=5)
    env.reset()
    with pytest.warns(DeprecationWarning, match=warned("PursuitEnv.state()", "PursuitEnv.global_map()")):
        assert torch.equal(env.state(), env.global_map())
    with pytest.warns(DeprecationWarning, match="record_final_map"):
        env.record_final_state = True
    assert env.record_final_map is True
    with pytest.warns(DeprecationWarning, match="record_final_map"):
        assert env.record_final_state is True
    res = env.step(torch.zeros(2, env.N, dtype=torch.int64), torch.zeros(2, env.M, dtype=torch.int64))
    assert res.info.final_global_map is not None
    with pytest.warns(DeprecationWarning, match=warned("StepInfo.final_state", "StepInfo.final_global_map")):
        assert res.info.final_state is res.info.final_global_map


def test_a_teams_old_needs_state_reads_and_sets_needs_global_map():
    from pursuit_marl.training.teams import Team, scripted_team

    class Wrapper(Team):  # a user's team that copies another's need, as a script of an earlier version did
        def __init__(self, inner: Team):
            self.side, self.needs_state = inner.side, inner.needs_state

    with pytest.warns(DeprecationWarning, match=warned("Team.needs_state", "Team.needs_global_map")):
        wrapper = Wrapper(scripted_team("greedy", "predator"))
    assert wrapper.needs_global_map is False
    with pytest.warns(DeprecationWarning, match="needs_global_map"):
        wrapper.needs_state = True
    assert wrapper.needs_global_map is True and Team.needs_global_map is False  # the instance's own, not the class's


def test_a_team_class_that_says_its_need_under_the_old_name_still_gets_the_map():
    from pursuit_marl.training.teams import Team

    with pytest.warns(DeprecationWarning, match=warned("Watcher.needs_state", "Watcher.needs_global_map")):
        class Watcher(Team):  # a wrapper of an earlier version: the rollout loop reads needs_global_map
            side = "predator"

            @property
            def needs_state(self) -> bool:
                return True

    assert Watcher().needs_global_map is True


def test_play_s_old_module_warns_and_serves_the_new_one():
    import pursuit_marl.play as old
    from pursuit_marl.training import play

    with pytest.warns(DeprecationWarning, match=warned("pursuit_marl.play.play_episode",
                                                             "pursuit_marl.training.play.play_episode")):
        from pursuit_marl.play import play_episode
    assert play_episode is play.play_episode
    with pytest.warns(DeprecationWarning, match="training.play.EpisodeSummary"):
        assert old.EpisodeSummary is play.EpisodeSummary
    with pytest.raises(AttributeError, match="has no attribute 'play_episod'"):
        old.play_episod  # noqa: B018


@pytest.mark.parametrize("old,new,name", [
    ("pursuit_marl.renamed", "pursuit_marl.deprecations", "warn_renamed"),
    ("pursuit_marl.training.settings", "pursuit_marl.training.config_options", "config_from_args"),
    ("pursuit_marl.training.trained", "pursuit_marl.training.loaded_run", "load_run"),
])
def test_a_renamed_modules_old_path_warns_and_serves_the_new_one(old, new, name):
    import importlib

    before, after = importlib.import_module(old), importlib.import_module(new)
    with pytest.warns(DeprecationWarning, match=warned(f"{old}.{name}", f"{new}.{name}")):
        assert getattr(before, name) is getattr(after, name)
    with pytest.raises(AttributeError, match="has no attribute 'nothing_here'"):
        before.nothing_here  # noqa: B018


def test_every_old_name_is_said_in_one_wording_with_the_release_it_goes_in():
    import ast
    from pathlib import Path

    import pursuit_marl
    from pursuit_marl.deprecations import REMOVED_IN

    assert renamed_message("old", "new") == f"old is deprecated and will be removed in pursuit-marl {REMOVED_IN}: use new"
    pyproject = (Path(__file__).resolve().parents[1] / "pyproject.toml").read_text()
    assert f'\nversion = "{pursuit_marl.__version__}"\n' in pyproject
    release = lambda v: tuple(int(x) for x in v.split(".")[:2])  # noqa: E731
    assert release(pursuit_marl.__version__) < release(REMOVED_IN), \
        f"pursuit-marl {REMOVED_IN} removes the old names that deprecations.py serves: remove them, or move REMOVED_IN on"
    # the one mechanism: nothing else in the package warns of a deprecation or words one
    root = Path(pursuit_marl.__file__).parent
    for path in sorted(root.rglob("*.py")):
        if path.name == "deprecations.py":
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Constant) and isinstance(node.value, str):
                assert "is deprecated" not in node.value, f"{path}: word it with renamed.warn_renamed"
            if isinstance(node, ast.Name):
                assert node.id != "DeprecationWarning", f"{path}: warn with renamed.warn_renamed"


def test_save_gif_warns_and_still_saves(tmp_path):
    import numpy as np

    from pursuit_marl.env import render

    with pytest.warns(DeprecationWarning, match=warned("pursuit_marl.env.render.save_gif",
                                                       "pursuit_marl.env.render.save_animation")):
        from pursuit_marl.env.render import save_gif
    assert save_gif is render.save_animation
    frames = [np.zeros((4, 4, 3), dtype=np.uint8), np.full((4, 4, 3), 255, dtype=np.uint8)]
    assert save_gif(frames, tmp_path / "a.gif").is_file()


def test_algos_warns_and_is_the_algorithm_names():
    from pursuit_marl.learners.registry import ALGORITHM_NAMES
    from pursuit_marl.training import config

    with pytest.warns(DeprecationWarning, match=warned("pursuit_marl.training.config.ALGOS",
                                                       "pursuit_marl.learners.registry.ALGORITHM_NAMES")):
        assert config.ALGOS is ALGORITHM_NAMES
    with pytest.raises(AttributeError, match="has no attribute 'ALGO'"):
        config.ALGO  # noqa: B018


def test_the_draws_old_name_is_declared_once_and_served_at_both_paths():
    import pursuit_marl.env as env
    from pursuit_marl.env import core

    assert core.RENAMED == {"Draws": ("ReplayDraws", core.ReplayDraws)}
    with pytest.warns(DeprecationWarning, match=warned("pursuit_marl.env.core.Draws", "pursuit_marl.env.core.ReplayDraws")):
        assert core.Draws is env.ReplayDraws


def test_t_ci95_warns_and_is_the_student_t_interval():
    from pursuit_marl.experiments.judging import inference
    from pursuit_marl.training.metrics import mean_ci95

    with pytest.warns(DeprecationWarning, match=warned("pursuit_marl.experiments.judging.inference.t_ci95",
                                                       "pursuit_marl.training.metrics.mean_ci95")):
        from pursuit_marl.experiments.judging.inference import t_ci95
    assert t_ci95 is mean_ci95 and t_ci95([1.0, 2.0, 3.0])[0] == 2.0
    with pytest.raises(AttributeError, match="has no attribute 't_ci9'"):
        inference.t_ci9  # noqa: B018


def test_a_learners_old_ten_argument_observe_warns_and_stores_the_same_step():
    """learner.observe(view, features, actions, ...) as it was called before the Transition: it still stores the
    step, with the one wording of a deprecation."""
    import torch

    from pursuit_marl.env import PursuitConfig, PursuitEnv
    from pursuit_marl.learners import Transition
    from pursuit_marl.training.teams import make_learner
    from helpers import smallest_run_config

    cfg = smallest_run_config()
    world = cfg.world()
    env = PursuitEnv(world, num_envs=2, seed=0)
    obs = env.reset()
    built = [make_learner(cfg.algo, cfg.learner_config(), world, "predator", torch.device("cpu"), (0,), 2)
             for _ in range(2)]
    actions = built[0].act(obs.predator_view, obs.predator_features, 1.0)
    res = env.step(actions, torch.zeros(2, world.num_prey, dtype=torch.int64))
    args = (obs.predator_view, obs.predator_features, actions, res.predator_rewards, res.terminated, res.truncated,
            res.obs.predator_view, res.obs.predator_features, res.info.final_obs.predator_view,
            res.info.final_obs.predator_features)
    built[0].observe(Transition(*args))
    with pytest.warns(DeprecationWarning, match=r"observe\(view, features, actions, \.\.\.\) is deprecated and will "
                                                r"be removed in pursuit-marl"):
        built[1].observe(*args)
    assert torch.equal(built[0].replay_positions(0), built[1].replay_positions(0))
    a, b = (learner.replay_changes(0) for learner in built)
    assert a and a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)
