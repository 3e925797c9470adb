"""The `train` and `evaluate` subcommands; options are generated from TrainConfig's fields."""

from __future__ import annotations

import argparse
import json
import types
import typing
from dataclasses import MISSING, fields
from pathlib import Path

from ..env import PursuitConfig
from ..errors import ConfigError
from ..learners.registry import ALGORITHMS, field_defaults
from ..options import parse_overrides
from ..renamed import RenamedOption
from .config import ALGOS, LEARNER_FIELDS, OLD_NAMES, TrainConfig, field_help, learner_field_types

_NOT_GIVEN = object()  # argparse default of an option left out (so only what was typed overrides)
_CHOICES = {"algo": ALGOS, "prey": ("flee", "random", "learned"), "team": ("predator", "prey"),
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
        only = "" if len(algos) == len(ALGOS) else f"; used by {', '.join(algos)}"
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
            group.add_argument(flag, action=argparse.BooleanOptionalAction, default=_NOT_GIVEN, help=help_text)
        elif name == "eps_points":
            group.add_argument(flag, type=_parse_points, default=_NOT_GIVEN, metavar="EP:EPS,...", help=help_text)
        elif typing.get_origin(base) is tuple:
            group.add_argument(flag, type=_parse_ints, default=_NOT_GIVEN, metavar="N,N", help=help_text)
        else:
            cast = {int: int, float: float, str: str}.get(base, str)
            typ = (lambda t, c=cast: _parse_none(t, c)) if type(None) in args else cast
            group.add_argument(flag, type=typ, default=_NOT_GIVEN, metavar=name.upper(), help=help_text,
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
    return {name: getattr(args, name) for name in _option_names() if getattr(args, name, _NOT_GIVEN) is not _NOT_GIVEN}


def config_from_args(args, base: dict | None = None) -> TrainConfig:
    """Defaults (or ``base``), then the --config file, then the flags given on the command line."""
    data = dict(base or {})
    if args.config:
        data.update(TrainConfig.from_file(args.config).to_dict())
    given = _given(args)
    data.update(given)
    if args.set:
        data["env"] = {**data.get("env", {}), **parse_overrides(args.set)}
    config = TrainConfig.from_dict(data)
    _refuse_unused_schedule(config, given)
    return config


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


def _parse_seeds(text: str) -> tuple[int, ...]:
    seeds = _parse_ints(text)
    if not seeds or any(s < 0 for s in seeds) or len(set(seeds)) != len(seeds):
        raise argparse.ArgumentTypeError(f"expected distinct seeds >= 0 like 0,1,2, got {text!r}")
    return seeds


def cmd_train(args) -> int:
    from .run import train_group

    out = Path(args.out)
    seeds = args.seeds
    if seeds is not None and getattr(args, "seed", _NOT_GIVEN) is not _NOT_GIVEN:
        raise ConfigError("give --seed N (one run in --out) or --seeds A,B,... (one run per seed in --out/seed<k>), not both")
    outs = [out / f"seed{s}" for s in seeds] if seeds is not None else [out]
    base = None
    if args.resume and not args.config:
        # resuming: the run's own config, with only what was given on this command line changed
        from .trained import load_run_config

        saved = next((d for d in outs if (d / "config.json").exists()), None)
        if saved is not None:
            base = load_run_config(saved).to_dict()
    config = config_from_args(args, base)
    configs = [config.replace(seed=s) for s in seeds] if seeds is not None else [config]
    from .rundir import finished_episodes, is_finished, what_was_saved

    done = {o: finished_episodes(o) for o, c in zip(outs, configs) if args.resume and is_finished(o, c)}
    try:
        written = train_group(configs, outs, resume=args.resume)
    except KeyboardInterrupt as stop:  # Ctrl-C or SIGTERM: the run directories are closed and unlocked
        stop.detail = what_was_saved(outs, configs, f"pursuit-marl train --out {out} --resume")
        raise
    trained = [o for o in written if o not in done]
    if trained:
        print(f"run{'s' if len(trained) > 1 else ''} written to {', '.join(map(str, trained))}")
    for o, episodes in done.items():
        print(f"{o}: finished already ({episodes} episodes), nothing to do; to train it for longer, resume with "
              f"--episodes N, N above {episodes}")
    return 0


def cmd_evaluate(args) -> int:
    """Play predators (a run's, or scripted ones) beside scripted baselines against one prey team, on the same
    fixed games; print the table (or the JSON) and write the JSON."""
    from ..options import world_from_args
    from .evaluation import play_fixed_games, summarise
    from .metrics import mean_ci95
    from ..devices import check_device
    from .trained import load_run_config, load_trained
    from .teams import ScriptedTeam, load_prey_team

    if args.episodes < 2:
        raise ConfigError(f"--episodes must be >= 2 (a confidence interval needs two games), got {args.episodes}")
    if args.run is None and args.predators is None:
        raise ConfigError("give --run DIR (a training run's predators) or --predators greedy|random (scripted ones)")
    if args.run is not None and args.predators is not None:
        raise ConfigError("give --run DIR or --predators NAME, not both: with --run the scripted teams play beside "
                          "the run's anyway")
    if args.prey and args.prey_run:
        raise ConfigError("give --prey NAME (scripted prey) or --prey-run DIR (trained prey), not both")
    check_device(args.device)
    trained = None
    if args.run is not None:
        world = world_from_args(args, base=load_run_config(args.run).world()) if (args.preset or args.set) else None
        trained = load_trained(args.run, num_envs=args.episodes, device=args.device, world=world)
        world = trained.world
    else:
        base = load_run_config(args.prey_run).world() if args.prey_run and not args.preset else None
        world = world_from_args(args, base=base)
    seed = args.seed
    result = {"run": None if args.run is None else str(args.run), "episodes": args.episodes, "seed": seed,
              "world": world.to_dict(),
              "checkpoint": None if trained is None else trained.checkpoint.name,
              "team": "predator" if trained is None else trained.config.team,
              "own_world": trained is None or world == trained.config.world()}
    if args.prey_run:
        prey = load_prey_team(args.prey_run, world, [load_run_config(args.prey_run).seed], args.episodes, args.device)
        prey_name = f"trained ({args.prey_run})"
    elif args.prey or trained is None:
        prey, prey_name = ScriptedTeam(args.prey or "flee", "prey", world), f"scripted {args.prey or 'flee'}"
    else:
        prey, prey_name = trained.side("prey"), trained.describe("prey", args.run)
    greedy, random_ = ScriptedTeam("greedy", "predator", world), ScriptedTeam("random", "predator", world)
    if result["team"] == "prey":
        # a prey run: the learned prey against scripted prey, all chased by the greedy predators
        contenders = {"learned": (greedy, trained.side("prey")), "flee": (greedy, ScriptedTeam("flee", "prey", world)),
                      "random": (greedy, ScriptedTeam("random", "prey", world))}
        result["predators"] = "greedy"
    else:
        scripted = {"greedy": greedy, "random": random_}
        first = ("learned", trained.side("predator")) if trained is not None else (args.predators,
                                                                                  scripted.pop(args.predators))
        contenders = {first[0]: (first[1], prey), **{name: (team, prey) for name, team in scripted.items()}}
        result["prey"] = prey_name
    own = "prey_returns" if result["team"] == "prey" else "team"  # what the measured side maximises, per game
    per_game = {}
    for name, (predators, prey_team) in contenders.items():
        games = play_fixed_games(world, predators, prey_team, args.episodes, seed, device=args.device)
        result[name] = summarise(games)
        per_game[name] = games["returns"].sum(1) if own == "team" else games["prey_returns"]
    names = list(contenders)
    diff = mean_ci95((per_game[names[0]] - per_game[names[1]]).tolist())
    result["compared"] = [names[0], names[1]]
    result[f"{names[0]}_minus_{names[1]}"] = {"quantity": "prey return" if own != "team" else "team return",
                                              "mean": diff[0], "ci95": [diff[1], diff[2]]}
    # the run's own evaluation.json holds its own world and prey only; anything else is written where --out says
    own = args.run is not None and result["own_world"] and not (args.prey or args.prey_run)
    out = Path(args.out) if args.out else (Path(args.run) / "evaluation.json" if own else None)
    if out is not None:
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(json.dumps(result, indent=1) + "\n")
    if args.json:
        print(json.dumps(result, indent=1))
    else:
        print(evaluation_table(result, names))
    if out is not None:
        print(f"wrote {out}")
    elif args.run is not None:
        print(f"(not the run's own world and prey: {Path(args.run) / 'evaluation.json'} left as it was; "
              f"--out FILE writes this one)")
    return 0


def evaluation_table(result: dict, names: list[str]) -> str:
    """The evaluation as a few lines a person reads: one row per team, means with 95% CIs."""
    prey_run = result["team"] == "prey"
    w = result["world"]
    n, s = result["episodes"], result["seed"]
    who = "prey (chased by greedy predators)" if prey_run else "predator team"
    head = (f"{n} games on seeds {s}..{s + n - 1}, {w['height']}x{w['width']} world, {w['num_predators']} predators, "
            f"{w['num_prey']} prey, {w['num_obstacles']} obstacles, {w['max_steps']} steps"
            + ("" if result["own_world"] else " (not the world it trained in)")
            + (f"; {result['checkpoint']}" if result.get("checkpoint") else "")
            + (f"; prey: {result['prey']}" if isinstance(result.get("prey"), str) else ""))
    ci = lambda m, lohi, f: f"{m:{f}} ({lohi[0]:{f}}..{lohi[1]:{f}})"
    ret = "predators' return / game" if prey_run else "team return / game"
    rows = [(who, ret, "hits / game", "captures / game") + (("prey return / game",) if prey_run else ()) + ("P",)]
    for name in names:
        e = result[name]
        row = (name, ci(e["team_return_mean"], e["team_return_ci95"], ".1f"), ci(e["hits_per_game"], e["hits_ci95"], ".1f"),
               ci(e["captures_per_game"], e["captures_ci95"], ".2f"))
        if prey_run:
            row += (ci(e["prey_return_mean"], e["prey_return_ci95"], ".1f"),)
        rows.append(row + (f"{e['cooperative_capability_P']:.3f}",))
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    lines = [head] + ["  ".join(c.ljust(wd) if i == 0 else c.rjust(wd) for i, (c, wd) in enumerate(zip(r, widths)))
                      for r in rows]
    a, b = result["compared"]
    d = result[f"{a}_minus_{b}"]
    lo, hi = d["ci95"]
    verdict = "better" if lo > 0 else "worse" if hi < 0 else "no clear difference"
    lines.append(f"{a} - {b}: {d['mean']:+.1f} {d['quantity']} per game (95% CI {lo:+.1f}..{hi:+.1f}, "
                 f"paired on the same seeds): {verdict}")
    lines.append("(means with 95% confidence intervals; P: cooperative capability, smaller = more equal shares)")
    return "\n".join(lines)


def register(sub) -> None:
    p = sub.add_parser("train", help="train a team (every hyper-parameter is an option)",
                       description="Train a team. Every hyper-parameter is an option; --config reads a JSON file of "
                                   "the same fields (options given here win). With --seeds, the runs of several "
                                   "seeds train together in one process (a run group), each written to "
                                   "OUT/seed<k> exactly as a run of that seed alone.")
    p.add_argument("--config", help="a JSON file of TrainConfig fields (command-line options override it)")
    p.add_argument("--out", required=True, help="run directory (config.json, metrics.csv, checkpoints/); "
                                               "with --seeds, the parent of one run directory per seed")
    p.add_argument("--seeds", type=_parse_seeds, default=None, metavar="A,B,...",
                   help="train these seeds as one run group (one process), into OUT/seed<k> (default: one run, --seed)")
    p.add_argument("--resume", action="store_true", help="continue the run(s) in --out from their last checkpoint")
    p.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE",
                   help="override a world (PursuitConfig) field, e.g. --set num_obstacles=40 (repeatable)")
    add_train_options(p)
    p.set_defaults(func=cmd_train)

    from ..options import HelpFormatter, add_world_args

    p = sub.add_parser("evaluate", formatter_class=HelpFormatter,
                       help="play predators greedily beside scripted baselines against one prey team, on the same seeds",
                       description="Play a run's trained predators (--run) or scripted ones (--predators) greedily in "
                                   "--episodes worlds, beside the scripted greedy and random predators, all against the "
                                   "same prey (scripted --prey, the trained prey of a run or prey artifact --prey-run, "
                                   "or the run's own) on the same seeds; print team return, hits and captures per game "
                                   "with 95% confidence intervals, and write everything as JSON. --preset and --set "
                                   "play in another world where the networks fit (e.g. --set num_obstacles=20).")
    p.add_argument("--run", default=None, help="a training run directory whose predators play (or, for a prey run, "
                                               "whose prey are chased by greedy predators)")
    p.add_argument("--predators", choices=["greedy", "random"], default=None,
                   help="without --run: scripted predators to evaluate, beside the other scripted team")
    p.add_argument("--episodes", type=int, default=100, help="games to play (as parallel worlds)")
    p.add_argument("--seed", type=int, default=12345, help="world e plays seed + e (the same for every team)")
    p.add_argument("--prey", choices=["flee", "random"], default=None,
                   help="scripted prey to play against (default: the run's own prey; without --run: flee)")
    p.add_argument("--prey-run", default=None, metavar="DIR",
                   help="play against trained prey: a prey artifact (e.g. results/quick/prey/paper-20x20-8v2/seed0) "
                        "or a run that trained prey; without --run the games are played in its world (--set changes it, "
                        "--preset replaces it)")
    add_world_args(p, with_run=True)
    p.add_argument("--device", default="cpu", help="torch device: cpu or cuda[:i]")
    p.add_argument("--out", default=None, help="where to write the JSON (default: RUN/evaluation.json; without --run "
                                               "none is written)")
    p.add_argument("--json", action="store_true", help="print the whole JSON instead of the table")
    p.set_defaults(func=cmd_evaluate)
