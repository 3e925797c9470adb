"""The `train` and `evaluate` subcommands (train's options are generated from TrainConfig's fields: settings.py)."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from ..errors import ConfigError
from .settings import NOT_GIVEN, add_train_options, config_from_args, parse_seeds


def cmd_train(args) -> int:
    from .run import train_group

    out = Path(args.out)
    seeds = args.seeds
    if seeds is not None and getattr(args, "seed", NOT_GIVEN) is not NOT_GIVEN:
        raise ConfigError("give --seed N (one run in --out) or --seeds A,B,... (one run per seed in --out/seed<k>), not both")
    outs = [out / f"seed{s}" for s in seeds] if seeds is not None else [out]
    base = None
    if args.resume and not args.config:
        # resuming: the run's own config, with only what was given on this command line changed
        from .rundir import load_run_config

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
    """Play the judged team (a run's learned team, or scripted predators) beside the scripted teams of its side,
    all against one opponent on the same fixed games; print the table and the paired comparisons with greedy
    (or the JSON) and write the JSON."""
    from ..devices import check_device
    from .evaluation import compare_games, play_team, summarise

    _refuse_bad_evaluate_args(args)
    check_device(args.device)
    run, prey_run, world = _load_evaluated(args)
    side, teams, opponent, opponent_name = _lineup(args, run, prey_run, world)
    played = {name: play_team(world, name, team, opponent, args.games, args.seed, args.device)
              for name, team in teams.items()}
    comparisons = [compare_games(played[a], played[b], args.seed) for a, b in _compared(side, list(teams))]
    result = {"run": None if run is None else str(run.path), "games": args.games, "seed": args.seed,
              "world": world.to_dict(), "checkpoint": None if run is None else run.checkpoint.name,
              "team": side, "own_world": run is None or run.own_world,
              "eval_epsilon": None if run is None else run.side(side).play_epsilon,
              ("predators" if side == "prey" else "prey"): opponent_name,
              **{name: summarise(games.played) for name, games in played.items()},
              "comparisons": {f"{c.a.name}_vs_{c.b.name}": c.to_dict() for c in comparisons}}
    # the run's own evaluation.json holds its own world, prey and evaluation policy only; anything else is written
    # where --json says
    own = (run is not None and run.own_world and not (args.prey or args.prey_run)
           and args.eval_epsilon in (None, run.config.eval_epsilon))
    out = _json_path(args) or (run.path / "evaluation.json" if own else None)
    if out is not None:
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(json.dumps(result, indent=1) + "\n")
    if args.json == "-":
        print(json.dumps(result, indent=1))
    else:
        print(evaluation_table(result, list(teams), comparisons))
    if out is not None:
        print(f"wrote {out}")
    elif run is not None:
        print(f"(not the run's own world, prey and policy: {run.path / 'evaluation.json'} left as it was; "
              f"--json FILE writes this one)")
    return 0


def _refuse_bad_evaluate_args(args) -> None:
    if args.games < 2:
        raise ConfigError(f"--games must be >= 2 (a confidence interval needs two games), got {args.games}")
    if args.run is None and args.predators is None:
        raise ConfigError("give --run DIR (a training run's predators) or --predators greedy|random (scripted ones)")
    if args.run is not None and args.predators is not None:
        raise ConfigError("give --run DIR or --predators NAME, not both: with --run the scripted teams play beside "
                          "the run's anyway")
    if args.prey and args.prey_run:
        raise ConfigError("give --prey NAME (scripted prey) or --prey-run DIR (trained prey), not both")
    if args.run is None and (args.hybrid or args.eval_epsilon is not None):
        option = "--hybrid" if args.hybrid else "--eval-epsilon"
        raise ConfigError(f"{option} plays a run's learned team: give --run DIR")
    if args.eval_epsilon is not None and not 0 <= args.eval_epsilon <= 1:
        raise ConfigError(f"--eval-epsilon must be in [0, 1], got {args.eval_epsilon}")


def _load_evaluated(args):
    """(the run of --run or None, the trained prey of --prey-run or None, the world the games are played in)."""
    from ..options import parse_overrides, world_from_args
    from .trained import load_prey_run, load_run

    # --preset replaces the world; --set alone changes the world of the run (or of the trained prey)
    world = world_from_args(args) if args.preset else (parse_overrides(args.set) or None)
    run = prey_run = None
    if args.run is not None:
        run = load_run(args.run, args.games, args.device, world=world, epsilon=args.eval_epsilon)
        world = run.world
    if args.prey_run:
        prey_run = load_prey_run(args.prey_run, args.games, args.device, world=world)
        world = prey_run.world
    if run is None and prey_run is None:
        world = world_from_args(args)
    return run, prey_run, world


def _lineup(args, run, prey_run, world):
    """(the side judged, its teams by name (the judged one first), the opponent they all meet, its name)."""
    from .hybrids import hybrid_team
    from .teams import ScriptedTeam

    greedy = ScriptedTeam("greedy", "predator", world)
    if run is not None and run.config.team == "prey":  # a prey run: its prey and the scripted ones, chased by greedy
        if args.hybrid:
            hybrid_team(args.hybrid, run.prey, world)  # refused: a hybrid is a predator team
        teams = {"learned": run.prey, **{n: ScriptedTeam(n, "prey", world) for n in ("flee", "random")}}
        return "prey", teams, greedy, "greedy"
    if prey_run is not None:
        opponent, name = prey_run.prey, f"trained ({prey_run.path})"
    elif args.prey or run is None:
        opponent, name = ScriptedTeam(args.prey or "flee", "prey", world), f"scripted {args.prey or 'flee'}"
    else:
        opponent, name = run.prey, run.describe("prey")
    scripted = {"greedy": greedy, "random": ScriptedTeam("random", "predator", world)}
    if run is None:
        return "predator", {args.predators: scripted.pop(args.predators), **scripted}, opponent, name
    teams = {"learned": run.predators}
    if args.hybrid:
        teams[args.hybrid] = hybrid_team(args.hybrid, run.predators, world)
    return "predator", {**teams, **scripted}, opponent, name


def _compared(side: str, names: list[str]) -> list[tuple[str, str]]:
    """The pairs compared: the judged team (and a hybrid) against greedy; a prey run's prey against fleeing
    prey; scripted predators against the other scripted team."""
    if side == "prey":
        return [("learned", "flee")]
    if names[0] != "learned":
        return [(names[0], names[1])]
    return [(name, "greedy") for name in names if name not in ("greedy", "random")]


def _json_path(args) -> Path | None:
    """Where --json PATH (or the deprecated --out PATH) writes the result; None where neither names a file."""
    if args.out is not None:
        return Path(args.out)
    return Path(args.json) if args.json not in (None, "-") else None


def evaluation_table(result: dict, names: list[str], comparisons) -> str:
    """The evaluation as a few lines a person reads: one row per team (means with 95% CIs, the median game, the
    share of blind steps its predators do not move), then each paired comparison."""
    prey_run = result["team"] == "prey"
    w = result["world"]
    n, s = result["games"], result["seed"]
    head = (f"{n} games on seeds {s}..{s + n - 1}, {w['height']}x{w['width']} world, {w['num_predators']} predators, "
            f"{w['num_prey']} prey, {w['num_obstacles']} obstacles, {w['max_steps']} steps"
            + ("" if result["own_world"] else " (not the world it trained in)")
            + (f"; {result['checkpoint']}" if result.get("checkpoint") else "")
            + (f", playing epsilon {result['eval_epsilon']:g}" if result.get("eval_epsilon") else "")
            + (f"; prey: {result['prey']}" if isinstance(result.get("prey"), str) else ""))
    ci = lambda m, lohi, f: f"{m:{f}} ({lohi[0]:{f}}..{lohi[1]:{f}})"
    who = "prey (chased by greedy predators)" if prey_run else "predator team"
    ret = "predators' return / game" if prey_run else "team return / game"
    rows = [(who, ret, "median", "hits / game", "captures / game")
            + (("prey return / game",) if prey_run else ("idle when blind",)) + ("P",)]
    for name in names:
        e = result[name]
        row = (name, ci(e["team_return_mean"], e["team_return_ci95"], ".1f"), f"{e['median_team_return']:.1f}",
               ci(e["hits_per_game"], e["hits_ci95"], ".1f"), ci(e["captures_per_game"], e["captures_ci95"], ".2f"))
        last = ci(e["prey_return_mean"], e["prey_return_ci95"], ".1f") if prey_run else f"{e['idle_when_blind']:.0%}"
        row += (last,)
        rows.append(row + (f"{e['cooperative_capability_P']:.3f}",))
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    lines = [head] + ["  ".join(c.ljust(wd) if i == 0 else c.rjust(wd) for i, (c, wd) in enumerate(zip(r, widths)))
                      for r in rows]
    lines += [line for c in comparisons for line in c.lines()]
    lines.append("(means with 95% CIs; median: the median game; idle when blind: steps in which a predator that sees "
                 "no prey stays or attacks an empty cell; P: cooperative capability, smaller = more equal shares)")
    return "\n".join(lines)


def register(sub) -> None:
    _register_train(sub)
    _register_evaluate(sub)


def _register_train(sub) -> None:
    p = sub.add_parser("train", help="train a team (every hyper-parameter is an option)",
                       description="Train a team. Every hyper-parameter is an option; --config reads a JSON file of "
                                   "the same fields (options given here win). With --seeds, the runs of several "
                                   "seeds train together in one process (a run group), each written to "
                                   "OUT/seed<k> exactly as a run of that seed alone.")
    p.add_argument("--config", help="a JSON file of TrainConfig fields (command-line options override it)")
    p.add_argument("--out", required=True, help="run directory (config.json, metrics.csv, checkpoints/); "
                                               "with --seeds, the parent of one run directory per seed")
    p.add_argument("--seeds", type=parse_seeds, default=None, metavar="A,B,...",
                   help="train these seeds as one run group (one process), into OUT/seed<k> (default: one run, --seed)")
    p.add_argument("--resume", action="store_true", help="continue the run(s) in --out from their last checkpoint")
    p.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE",
                   help="override a world (PursuitConfig) field, e.g. --set num_obstacles=40 (repeatable)")
    add_train_options(p)
    p.set_defaults(func=cmd_train)


class _Deprecated(argparse.Action):
    """An old name of an option: it still works, with a one-line warning naming the new one."""

    def __init__(self, option_strings, dest, new: str, **kwargs):
        self.new = new
        super().__init__(option_strings, dest, **kwargs)

    def __call__(self, parser, namespace, values, option_string=None):
        print(f"{parser.prog}: warning: {option_string} is deprecated; use {self.new}", file=sys.stderr)
        setattr(namespace, self.dest, values)


def parse_evaluate(argv: list[str]) -> argparse.Namespace:
    """``evaluate``'s options read from ``argv``, as the command line reads them (for the demo, which evaluates its
    run as the command does)."""
    sub = argparse.ArgumentParser(prog="pursuit-marl").add_subparsers()
    _register_evaluate(sub)
    return sub.choices["evaluate"].parse_args(argv)


def _register_evaluate(sub) -> None:
    from ..options import HelpFormatter, add_world_args
    from .hybrids import HYBRIDS

    p = sub.add_parser("evaluate", formatter_class=HelpFormatter,
                       help="does a run's final checkpoint beat greedy? its team beside the scripted ones, on the same "
                            "games",
                       description="Play a run's learned team from its newest checkpoint (--run) or scripted predators "
                                   "(--predators) in --games worlds, beside the scripted greedy and random predators, "
                                   "all against the same prey (scripted --prey, the trained prey of a run or prey "
                                   "artifact --prey-run, or the run's own) on the same seeds; print team return, the "
                                   "median game, hits, captures and how often a predator that sees no prey stays idle, "
                                   "then the learned team against greedy paired game by game (the difference with its "
                                   "95% CI, and whether it beats greedy: CI above 0 and a higher median game); write "
                                   "everything as JSON. The learned team plays as the run records (its eval_epsilon; "
                                   "greedy by default). --preset and --set play in another world where the networks "
                                   "fit (e.g. --set num_obstacles=20).")
    p.add_argument("--run", default=None, help="a training run directory whose predators play (or, for a prey run, "
                                               "whose prey are chased by greedy predators)")
    p.add_argument("--predators", choices=["greedy", "random"], default=None,
                   help="without --run: scripted predators to evaluate, beside the other scripted team")
    p.add_argument("--games", type=int, default=100, help="games played (parallel worlds), >= 2")
    p.add_argument("--episodes", dest="games", type=int, action=_Deprecated, new="--games", help=argparse.SUPPRESS)
    p.add_argument("--seed", type=int, default=12345, help="world e plays seed + e (the same for every team)")
    p.add_argument("--prey", choices=["flee", "random"], default=None,
                   help="scripted prey to play against (default: the run's own prey; without --run: flee)")
    p.add_argument("--prey-run", default=None, metavar="DIR",
                   help="play against trained prey: a prey artifact (e.g. results/quick/prey/paper-20x20-8v2/seed0) "
                        "or a run that trained prey; without --run the games are played in its world (--set changes it, "
                        "--preset replaces it)")
    p.add_argument("--eval-epsilon", type=float, default=None, metavar="EPSILON",
                   help="with --run: the learned team's exploration while it plays, in [0, 1] (a2c, ippo, mappo: above "
                        "0 samples from the policy) (default: the run's recorded eval_epsilon, 0 unless it set one)")
    p.add_argument("--hybrid", choices=sorted(HYBRIDS), default=None,
                   help="with --run: also play this hybrid of the learned team (walk_when_blind: greedy's random move "
                        "wherever a predator sees no prey) and compare it with greedy; it does not count as learned")
    add_world_args(p, with_run=True)
    p.add_argument("--device", default="cpu", help="torch device: cpu or cuda[:i]")
    p.add_argument("--json", nargs="?", const="-", default=None, metavar="PATH",
                   help="write the whole result as JSON to PATH instead of RUN/evaluation.json (which is written only "
                        "where the run plays its own world and prey); --json alone (or --json -) prints it instead "
                        "of the table")
    p.add_argument("--out", action=_Deprecated, new="--json PATH", default=None, help=argparse.SUPPRESS)
    p.set_defaults(func=cmd_evaluate)
