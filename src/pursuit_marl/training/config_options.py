"""TrainConfig's fields as command-line options: ``train``'s options, and FIELD=VALUE settings for scripts.

Every field of :class:`~pursuit_marl.training.config.TrainConfig` and every learner hyper-parameter is one
``train`` option (:func:`add_train_options`), its help the field's docstring and its real default;
:func:`config_from_args` reads them back into a config, and :func:`train_settings` reads 'FIELD=VALUE'
strings exactly as those options read their values (for benchmarks and scripts that take settings as text);
:func:`parse_overrides` reads the world's FIELD=VALUE overrides (``--set``) as the world's own values.
"""

from __future__ import annotations

import argparse
import json
import types
import typing
from dataclasses import MISSING, fields

from ..env import PursuitConfig
from ..errors import ConfigError
from ..learners.registry import ALGORITHM_NAMES, ALGORITHMS, field_defaults
from ..deprecations import RenamedOption
from .config import LEARNER_FIELDS, OLD_NAMES, TrainConfig, field_help, learner_field_types

NOT_GIVEN = object()  # argparse default of an option left out (so only what was typed overrides)
_CHOICES = {"algo": ALGORITHM_NAMES, "prey": ("flee", "random", "learned"), "team": ("predator", "prey"),
            "eps_schedule": ("piecewise", "exponential")}


def _parse_none(text: str, cast):
    return None if text.lower() in ("none", "null", "off") else cast(text)


def _parse_ints(text: str) -> tuple:
    items = text.split(",")
    if any(not x.strip() for x in items):  # "64,,64" or a trailing comma: a value left out
        raise argparse.ArgumentTypeError(f"expected comma-separated integers without empty items, got {text!r}")
    try:
        return tuple(int(x) for x in items)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated integers, got {text!r}") from None


def _parse_points(text: str) -> tuple:
    try:
        pts = tuple((float(b), float(e)) for b, e in (p.split(":") for p in text.split(",") if p.strip()))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected EPISODE:EPSILON pairs like 0:1.0,200:0.2, got {text!r}") from None
    return tuple((int(b) if b.is_integer() else b, e) for b, e in pts)


def _show(value) -> str:
    """A default as a user types it on the command line."""
    if isinstance(value, tuple):
        if value and isinstance(value[0], tuple):
            return ",".join(f"{b}:{e}" for b, e in value)
        return ",".join(map(str, value))
    if value is None:
        return "none"
    return str(value).lower() if isinstance(value, bool) else str(value)


def _default_text(name: str) -> str:
    """'(default: X)' for a run field; for a learner field each algorithm's own default, once per value."""
    if name not in LEARNER_FIELDS:
        f = {f.name: f for f in _run_fields()}[name]
        default = f.default if f.default is not MISSING else f.default_factory()
        return f"(default: {_show(default)})"
    by_value: dict[str, list[str]] = {}
    for algo, value in field_defaults(name).items():
        by_value.setdefault(_show(value), []).append(algo)
    if len(by_value) == 1:
        (value, algos), = by_value.items()
        only = "" if len(algos) == len(ALGORITHM_NAMES) else f"; used by {', '.join(algos)}"
        return f"(default: {value}{only})"
    parts = sorted(by_value.items(), key=lambda kv: -len(kv[1]))
    text = "(default: " + "; ".join(f"{v} for {', '.join(a)}" for v, a in parts) + ")"
    fixed: dict[str, list[str]] = {}  # algorithms whose name sets the field (dqn: no double, dueling_dqn: duelling)
    for algo, spec in ALGORITHMS.items():
        if name in spec.fixed:
            fixed.setdefault(_show(spec.fixed[name]), []).append(algo)
    if fixed:
        text += " (set by the algorithm's name: " + "; ".join(f"{v} for {', '.join(a)}" for v, a in fixed.items()) + ")"
    return text


def add_train_options(p: argparse.ArgumentParser) -> None:
    """One option per TrainConfig field, its help the field's docstring and its real default (for a
    learner hyper-parameter, each algorithm's own); values left unset to detect what was given."""
    hints = {**typing.get_type_hints(TrainConfig), **learner_field_types()}
    docs = field_help()
    run_group = p.add_argument_group("run options")
    learner_group = p.add_argument_group("learner hyper-parameters (each algorithm has its own defaults)")
    for name in _option_names():
        group = learner_group if name in LEARNER_FIELDS else run_group
        flag = _flag(name)
        help_text = f"{docs.get(name, '')} {_default_text(name)}".replace("%", "%%")
        hint = hints[name]
        union = typing.get_origin(hint) in (typing.Union, types.UnionType)  # X | None: the option takes "none"
        args = typing.get_args(hint) if union else ()
        base = next((a for a in args if a is not type(None)), hint) if args else hint
        if base is bool:
            group.add_argument(flag, action=argparse.BooleanOptionalAction, default=NOT_GIVEN, help=help_text)
        elif name == "eps_points":
            group.add_argument(flag, type=_parse_points, default=NOT_GIVEN, metavar="EP:EPS,...", help=help_text)
        elif typing.get_origin(base) is tuple:
            group.add_argument(flag, type=_parse_ints, default=NOT_GIVEN, metavar="N,N", help=help_text)
        else:
            cast = {int: int, float: float, str: str}.get(base, str)
            typ = (lambda t, c=cast: _parse_none(t, c)) if type(None) in args else cast
            group.add_argument(flag, type=typ, default=NOT_GIVEN, metavar=name.upper(), help=help_text,
                               choices=_CHOICES.get(name))
    for old, new in OLD_NAMES.items():  # earlier names of options, kept for users' scripts
        action = next(a for a in p._actions if a.dest == new)
        run_group.add_argument(_flag(old), dest=new, action=RenamedOption, new=_flag(new), type=action.type,
                               choices=action.choices, metavar=action.metavar)


def _flag(name: str) -> str:
    """The option of a TrainConfig field: ``batch_size`` -> ``--batch-size``."""
    return "--" + name.replace("_", "-")


def _run_fields():
    """TrainConfig's own fields but ``learner`` (whose keys are options of their own)."""
    return [f for f in fields(TrainConfig) if f.name != "learner"]


def _option_names() -> list[str]:
    """One ``train`` option per field: the run's (but env, given as --set FIELD=VALUE), then the learner's."""
    return [f.name for f in _run_fields() if f.name != "env"] + list(LEARNER_FIELDS)


def _given(args) -> dict:
    """The TrainConfig fields given on the command line (flat)."""
    return {name: getattr(args, name) for name in _option_names() if getattr(args, name, NOT_GIVEN) is not NOT_GIVEN}


def config_from_args(args, base: dict | None = None) -> TrainConfig:
    """Defaults (or ``base``), then the fields the --config file gives, then the flags given on the command line;
    a recipe named by any of them (``--recipe``) lies under all three (TrainConfig.from_dict)."""
    data = dict(base or {})
    if args.config:
        TrainConfig.from_file(args.config)  # a bad file is refused as itself, before anything is merged
        data.update(TrainConfig.read_file(args.config))
    given = _given(args)
    data.update(given)
    if args.set:
        data["env"] = {**data.get("env", {}), **parse_overrides(args.set)}
    config = TrainConfig.from_dict(data)
    _refuse_unused_schedule(config, given)
    return config


def parse_overrides(pairs: list[str]) -> dict:
    """'field=value' strings to a dict, values parsed as JSON where possible (numbers, true/false)."""
    out = {}
    for pair in pairs:
        if "=" not in pair:
            raise ConfigError(f"--set expects FIELD=VALUE, got {pair!r}")
        key, value = pair.split("=", 1)
        try:
            out[key.strip()] = json.loads(value)
        except json.JSONDecodeError:
            out[key.strip()] = value
    return out


def train_settings(pairs: list[str]) -> dict:
    """'FIELD=VALUE' settings of a run, for scripts that take them as strings: a training setting (TrainConfig's
    fields and the learner's) read exactly as ``train``'s own option for it reads its value (``hidden=64,64``,
    ``eps_points=0:1.0,100:0.05``, ``double=false``); a world field (``max_steps=20``, as ``train --set``
    takes it) goes into the result's ``env``."""
    parser = argparse.ArgumentParser(add_help=False, exit_on_error=False)
    add_train_options(parser)
    world_fields = {f.name for f in fields(PursuitConfig)}
    argv: list[str] = []
    env: dict = {}
    for pair in pairs:
        name, sep, value = pair.partition("=")
        name = name.strip().replace("-", "_")
        name = OLD_NAMES.get(name, name)
        if sep and name in world_fields:
            env.update(parse_overrides([f"{name}={value}"]))
            continue
        if not sep or name not in _option_names():
            raise ConfigError(f"expected FIELD=VALUE with FIELD a training setting (see `pursuit-marl train --help`) "
                              f"or a world field, got {pair!r}")
        action = next(a for a in parser._actions if a.dest == name)
        if isinstance(action, argparse.BooleanOptionalAction):
            if value.strip().lower() not in ("true", "false", "1", "0"):
                raise ConfigError(f"{name} is true or false, got {value!r}")
            argv.append(_flag(name) if value.strip().lower() in ("true", "1") else "--no-" + _flag(name)[2:])
        else:
            argv.append(f"{_flag(name)}={value}")
    try:
        args = parser.parse_args(argv)
    except argparse.ArgumentError as err:
        raise ConfigError(f"bad training setting: {err}") from None
    return {**_given(args), **({"env": env} if env else {})}


def apply_settings(config: TrainConfig, pairs: list[str]) -> TrainConfig:
    """``config`` with the 'FIELD=VALUE' settings ``pairs`` (:func:`train_settings`; world fields join its env)."""
    given = train_settings(pairs)
    env = {**config.env, **given.pop("env", {})}
    return TrainConfig.from_dict({**config.to_dict(), **given, "env": env})


#: Run fields that only the replay learners' update schedule reads.
REPLAY_SCHEDULE = ("updates_per_episode", "learn_every", "learning_starts")


def _refuse_unused_schedule(config: TrainConfig, given: dict) -> None:
    """An on-policy algorithm updates when its rollout is full: a replay schedule given for it would be ignored,
    so it is refused as a learner setting it lacks is (one line, every such option at once)."""
    if not ALGORITHMS[config.algo].learner_cls.on_policy:
        return
    unused = [name for name in REPLAY_SCHEDULE if name in given]
    if unused:
        flags = ", ".join(_flag(n) for n in unused)
        raise ConfigError(f"{flags} {'is' if len(unused) == 1 else 'are'} not used by {config.algo}: it updates "
                          f"whenever its rollout of n_steps steps is full (--n-steps); leave "
                          f"{'it' if len(unused) == 1 else 'them'} unset")


def parse_seeds(text: str) -> tuple[int, ...]:
    seeds = _parse_ints(text)
    if not seeds or any(s < 0 for s in seeds) or len(set(seeds)) != len(seeds):
        raise argparse.ArgumentTypeError(f"expected distinct seeds >= 0 like 0,1,2, got {text!r}")
    return seeds
