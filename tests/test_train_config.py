"""TrainConfig: each hyper-parameter declared once (in its learner's config), its real default on --help,
wrong values and types as one-line errors naming the field."""

from __future__ import annotations

import argparse
import json
import re

import pytest

from pursuit_marl import ConfigError
from pursuit_marl.cli import build_parser, main
from pursuit_marl.learners.a2c import A2CConfig
from pursuit_marl.learners.dqn import DQNConfig
from pursuit_marl.learners.registry import ALGORITHMS, config_fields
from pursuit_marl.training.config import LEARNER_FIELDS, TrainConfig


def test_learner_fields_are_the_learner_configs_own():
    assert set(LEARNER_FIELDS) == set(config_fields())
    # the range is the learner config's: the same value fails in both, with the same words
    for field, value in (("lr", 2.0), ("hidden", tuple(range(1, 10))), ("gamma", -0.1), ("batch_size", 0)):
        with pytest.raises(ConfigError) as direct:
            DQNConfig(**{field: value})
        with pytest.raises(ConfigError) as via_run:
            TrainConfig.of(**{field: value})
        assert str(direct.value) in str(via_run.value)


def test_unset_learner_fields_take_each_algorithms_own_default():
    assert "lr" not in TrainConfig().learner and TrainConfig.of(lr=1e-3).learner == {"lr": 1e-3}
    assert TrainConfig.of(algo="a2c").learner_config().lr == A2CConfig().lr
    assert TrainConfig.of(algo="dqn").learner_config().lr == DQNConfig().lr != A2CConfig().lr
    assert TrainConfig.of(algo="a2c", gae_lambda=None).learner_config().gae_lambda is None  # None is a value
    assert "lr" not in TrainConfig.of().to_dict() and TrainConfig.of(lr=1e-3).to_dict()["lr"] == 1e-3
    assert TrainConfig.from_dict(TrainConfig.of(lr=1e-3).to_dict()) == TrainConfig.of(lr=1e-3)
    # nested or flat, the same config; fields visible in the source (no field is made at run time)
    assert TrainConfig.from_dict({"learner": {"lr": 1e-3}}) == TrainConfig.of(lr=1e-3) == TrainConfig(learner={"lr": 1e-3})
    assert "learner" in TrainConfig.__dataclass_fields__ and "lr" not in TrainConfig.__dataclass_fields__
    assert TrainConfig.of(lr=1e-3).replace(batch_size=64).learner == {"lr": 1e-3, "batch_size": 64}
    assert TrainConfig.of().resolved()["batch_size"] == DQNConfig().batch_size


@pytest.mark.parametrize("fields, words", [
    ({"lr": "fast"}, "lr='fast' is invalid"),
    ({"episodes": "many"}, "episodes='many' is invalid"),
    ({"hidden": "big"}, "hidden='big' is invalid"),
    ({"eps_start": "high"}, "eps_start='high' is invalid"),
    ({"algo": "a2c", "batch_size": 4}, "batch_size is not a setting of a2c"),
    ({"algo": "dqn", "dueling": True}, "dueling is set by the algorithm's name"),
    ({"drqn_dueling": True}, "drqn_dueling is now dueling"),
])
def test_wrong_values_in_a_config_file_are_one_line_errors(tmp_path, capsys, fields, words):
    path = tmp_path / "run.json"
    path.write_text(json.dumps(fields))
    assert main(["train", "--config", str(path), "--out", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err
    assert words in err and "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "r").exists()


def test_train_help_shows_every_option_with_its_real_default_once():
    train = build_parser()._subparsers._group_actions[0].choices["train"]
    text = train.format_help()
    assert "object at" not in text and "<the algorithm" not in text
    for action in train._actions:  # every option shown (an earlier name of one is hidden: test_deprecations.py)
        if action.option_strings and action.dest not in ("help", "config", "out", "seeds", "resume", "set") \
                and action.help != argparse.SUPPRESS:
            assert action.help.count("(default:") == 1, action.dest
    assert re.search(r"--lr LR\s+Adam learning rate.*0\.0001 for dueling_dqn.*0\.0007 for a2c", " ".join(text.split()))
    assert all(name in text for name in ALGORITHMS)


@pytest.mark.parametrize("algo, extra", [("vdn", {}), ("qmix", {}), ("ippo", {}), ("mappo", {}),
                                         ("dueling_dqn", {"mode": "centralised"})])
def test_a_shared_network_without_the_agent_index_is_refused_in_one_line(algo, extra, capsys):
    """One network for every agent cannot tell them apart without the agent index in its input."""
    with pytest.raises(ConfigError, match="needs the agent index"):
        TrainConfig.of(algo=algo, env={"obs_agent_index": False}, **extra)
    TrainConfig.of(algo=algo, **extra)  # with the index: fine
    if algo in ("ippo", "mappo", "dueling_dqn"):
        TrainConfig.of(algo=algo, env={"obs_agent_index": False}, mode="distributed")  # own networks: fine
    from pursuit_marl.cli import main

    argv = ["train", "--algo", algo, "--set", "obs_agent_index=false", "--out", "/nonexistent/never"]
    argv += [f"--{k.replace('_', '-')}={v}" for k, v in extra.items()]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "obs_agent_index" in err


def test_settings_given_as_strings_read_as_the_train_options_read_them():
    """FIELD=VALUE strings (a benchmark's --set) give the values `train`'s own flags would, world fields in env."""
    from pursuit_marl.training.config_options import train_settings

    parsed = train_settings(["eps_points=0:1.0,100:0.2,200:0.05", "hidden=64,64", "eps_scale=true", "lr=3e-3",
                             "num-envs=8", "max_steps=20"])
    flags = build_parser().parse_args(["train", "--out", "r", "--eps-points", "0:1.0,100:0.2,200:0.05", "--hidden", "64,64",
                                       "--eps-scale", "--lr", "3e-3", "--num-envs", "8", "--set", "max_steps=20"])
    from pursuit_marl.training.config_options import config_from_args

    assert TrainConfig.from_dict(parsed) == config_from_args(flags)
    assert parsed["env"] == {"max_steps": 20} and parsed["hidden"] == (64, 64)


@pytest.mark.parametrize("pair, words", [("hiden=3", "'hiden=3'"), ("lr", "'lr'"), ("lr=abc", "--lr"),
                                         ("hidden=64,,64", "--hidden"), ("double=maybe", "double"),
                                         ("algo=foo", "--algo")])
def test_a_bad_setting_string_is_one_line_naming_it(pair, words):
    from pursuit_marl.training.config_options import train_settings

    with pytest.raises(ConfigError, match=re.escape(words)):
        train_settings([pair])
