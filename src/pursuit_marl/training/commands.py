"""The `train` and `evaluate` subcommands; options are generated from TrainConfig's fields."""

from __future__ import annotations

import argparse
import json
import typing
from dataclasses import MISSING, fields
from pathlib import Path

from ..errors import ConfigError
from .config import TrainConfig

_UNSET = object()


def _parse_none(text: str, cast):
    return None if text.lower() in ("none", "null", "off") else cast(text)


def _parse_ints(text: str) -> tuple:
    try:
        return tuple(int(x) for x in text.split(",") if x.strip())
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated integers, got {text!r}") from None


def _parse_points(text: str) -> tuple:
    try:
        pts = tuple((float(b), float(e)) for b, e in (p.split(":") for p in text.split(",") if p.strip()))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected EPISODE:EPSILON pairs like 0:1.0,200:0.2, got {text!r}") from None
    return tuple((int(b) if b.is_integer() else b, e) for b, e in pts)


def add_train_options(p: argparse.ArgumentParser) -> None:
    """One option per TrainConfig field (help = the field's docstring); defaults left unset to detect use."""
    hints = typing.get_type_hints(TrainConfig)
    for f in fields(TrainConfig):
        if f.name == "env":
            continue  # given as --set FIELD=VALUE
        flag = "--" + f.name.replace("_", "-")
        default = f.default if f.default is not MISSING else f.default_factory()
        help_text = f"{f.metadata.get('help', '')} (default: {default})"
        hint = hints[f.name]
        if hint is bool:
            p.add_argument(flag, action=argparse.BooleanOptionalAction, default=argparse.SUPPRESS, help=help_text)
        elif f.name == "hidden":
            p.add_argument(flag, type=_parse_ints, default=_UNSET, metavar="N,N", help=help_text)
        elif f.name == "eps_points":
            p.add_argument(flag, type=_parse_points, default=_UNSET, metavar="EP:EPS,...", help=help_text)
        else:
            args = typing.get_args(hint)
            base = next((a for a in args if a is not type(None)), hint) if args else hint
            cast = {int: int, float: float, str: str}.get(base, str)
            typ = (lambda t, c=cast: _parse_none(t, c)) if type(None) in args else cast
            p.add_argument(flag, type=typ, default=_UNSET, metavar=f.name.upper(), help=help_text)


def config_from_args(args) -> TrainConfig:
    """Defaults, then the --config file, then the flags given on the command line."""
    from ..cli import parse_overrides

    data = {}
    if args.config:
        data = TrainConfig.from_file(args.config).to_dict()
    for f in fields(TrainConfig):
        value = getattr(args, f.name, _UNSET)
        if value is not _UNSET and f.name != "env":
            data[f.name] = value
    if args.set:
        data["env"] = {**data.get("env", {}), **parse_overrides(args.set)}
    return TrainConfig.from_dict(data)


def cmd_train(args) -> int:
    from .run import train

    config = config_from_args(args)
    if args.resume and not args.config and (Path(args.out) / "config.json").exists():
        # resuming: the run's own config, with only what was given on this command line changed
        from .policies import load_run_config

        saved = load_run_config(args.out).to_dict()
        given = {f.name: getattr(args, f.name) for f in fields(TrainConfig)
                 if getattr(args, f.name, _UNSET) is not _UNSET and f.name != "env"}
        config = TrainConfig.from_dict({**saved, **given})
    out = train(config, args.out, resume=args.resume)
    print(f"run written to {out}")
    return 0


def cmd_evaluate(args) -> int:
    from ..play import scripted_team
    from .evaluation import play_games, summarise
    from .policies import as_policy, load_teams

    if args.episodes < 1:
        raise ConfigError(f"--episodes must be >= 1, got {args.episodes}")
    config, teams = load_teams(args.run, num_envs=args.episodes, device=args.device)
    by = {t.side: t for t in teams}
    world = config.world()
    seed = args.seed
    result = {"run": str(args.run), "episodes": args.episodes, "seed": seed, "team": config.team, "world": world.to_dict()}
    if config.team == "prey":
        # a prey run: the learned prey against scripted prey, all chased by the greedy predators
        greedy = scripted_team("greedy", "predator")
        contenders = {"learned": (greedy, as_policy(by["prey"])), "flee": (greedy, scripted_team("flee", "prey")),
                      "random": (greedy, scripted_team("random", "prey"))}
        result["predators"] = "greedy"
    else:
        prey = scripted_team(args.prey, "prey") if args.prey else as_policy(by["prey"])
        contenders = {"learned": (as_policy(by["predator"]), prey), "greedy": (scripted_team("greedy", "predator"), prey),
                      "random": (scripted_team("random", "predator"), prey)}
        result["prey"] = args.prey or by["prey"].describe()
    for name, (predators, prey) in contenders.items():
        result[name] = summarise(play_games(world, predators, prey, args.episodes, seed, device=args.device))
    out = Path(args.out) if args.out else Path(args.run) / "evaluation.json"
    out.write_text(json.dumps(result, indent=1) + "\n")
    print(json.dumps({k: result[k] for k in contenders}, indent=1))
    print(f"wrote {out}")
    return 0


def register(sub) -> None:
    p = sub.add_parser("train", help="train a team (every hyper-parameter is an option)",
                       formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--config", help="a JSON file of TrainConfig fields (command-line options override it)")
    p.add_argument("--out", required=True, help="run directory (config.json, metrics.csv, checkpoints/)")
    p.add_argument("--resume", action="store_true", help="continue the run in --out from its last checkpoint")
    p.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE",
                   help="override a world (PursuitConfig) field, e.g. --set num_obstacles=40 (repeatable)")
    add_train_options(p)
    p.set_defaults(func=cmd_train)

    p = sub.add_parser("evaluate", help="play a trained team greedily beside scripted baselines on the same seeds")
    p.add_argument("--run", required=True, help="a training run directory")
    p.add_argument("--episodes", type=int, default=100, help="games to play (as parallel worlds)")
    p.add_argument("--seed", type=int, default=12345, help="world e plays seed + e (the same for every team)")
    p.add_argument("--prey", choices=["flee", "random"], default=None,
                   help="scripted prey to play against (default: the run's own prey)")
    p.add_argument("--device", default="cpu")
    p.add_argument("--out", default=None, help="where to write the JSON (default RUN/evaluation.json)")
    p.set_defaults(func=cmd_evaluate)
