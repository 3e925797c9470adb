"""`pursuit-marl train` and `pursuit-marl evaluate`: what each does with its parsed options (parser.py holds the
options; train's are generated from TrainConfig's fields, training/config_options.py)."""

from __future__ import annotations

import json
import sys
from pathlib import Path

from ..errors import ConfigError
from ..training.config_options import NOT_GIVEN, config_from_args


def cmd_train(args) -> int:
    from ..training.run import train_group

    out = Path(args.out)
    seeds = args.seeds
    if seeds is not None and getattr(args, "seed", NOT_GIVEN) is not NOT_GIVEN:
        raise ConfigError("give --seed N (one run in --out) or --seeds A,B,... (one run per seed in --out/seed<k>), not both")
    outs = [out / f"seed{s}" for s in seeds] if seeds is not None else [out]
    base = None
    if args.resume and not args.config:
        # resuming: the run's own config, with only what was given on this command line changed
        from ..training.rundir import load_run_config

        saved = next((d for d in outs if (d / "config.json").exists()), None)
        if saved is not None:
            base = load_run_config(saved).to_dict()
    config = config_from_args(args, base)
    configs = [config.replace(seed=s) for s in seeds] if seeds is not None else [config]
    from ..training.rundir import finished_episodes, is_finished, what_was_saved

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
    from ..training.evaluation import compare_games, play_team, summarise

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
              **{name: summarise(games.played, world) for name, games in played.items()},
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
    notes = sys.stderr if args.json == "-" else sys.stdout  # printed JSON stays one JSON document
    if out is not None:
        print(f"wrote {out}", file=notes)
    elif run is not None:
        print(f"(not the run's own world, prey and policy: {run.path / 'evaluation.json'} left as it was; "
              f"--json FILE writes this one)", file=notes)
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
    from ..training.loaded_run import load_prey_run, load_run
    from .options import run_world_from_args, world_from_args

    world = run_world_from_args(args)  # of the run, or else of the trained prey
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
    from ..training.hybrids import hybrid_team
    from ..training.capture_team import SCRIPTED_PREDATORS
    from ..training.capture_team import scripted as scripted_team
    from ..training.teams import ScriptedTeam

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
    scripted = {"greedy": greedy, "capture": scripted_team("capture", "predator", world),
                "random": ScriptedTeam("random", "predator", world)}
    if args.predators in SCRIPTED_PREDATORS and args.predators not in scripted:
        scripted = {args.predators: scripted_team(args.predators, "predator", world), **scripted}
    if run is None:
        return "predator", {args.predators: scripted.pop(args.predators), **scripted}, opponent, name
    teams = {"learned": run.predators}
    if args.hybrid:
        teams[args.hybrid] = hybrid_team(args.hybrid, run.predators, world)
    return "predator", {**teams, **scripted}, opponent, name


def _compared(side: str, names: list[str]) -> list[tuple[str, str]]:
    """The pairs compared: the judged team (and a hybrid) against greedy, and the learned team against the capture
    team; a prey run's prey against fleeing prey; scripted predators against greedy (greedy against random)."""
    if side == "prey":
        return [("learned", "flee")]
    if names[0] != "learned":
        return [(names[0], "greedy" if names[0] != "greedy" else "random")]
    return [(name, "greedy") for name in names if name not in ("greedy", "random", "capture")] + [
        ("learned", "capture")]


def _json_path(args) -> Path | None:
    """Where --json PATH (or the deprecated --out PATH) writes the result; None where neither names a file."""
    if args.out is not None:
        return Path(args.out)
    return Path(args.json) if args.json not in (None, "-") else None


def _first_capture(e: dict) -> str:
    """The steps to the first capture: median / mean, '>N' where most games had none (censored at N)."""
    at = e["first_capture_censored_at"]
    median = f">{at}" if e["first_capture_median"] >= at else f"{e['first_capture_median']:.0f}"
    return f"{median} / {e['first_capture_mean']:.0f}"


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
    rows = [(who, ret, "median", "hits / game", "captures / game", "capture rate", "first capture", "held")
            + (("prey return / game",) if prey_run else ("idle when blind",)) + ("P",)]
    for name in names:
        e = result[name]
        row = (name, ci(e["team_return_mean"], e["team_return_ci95"], ".1f"), f"{e['median_team_return']:.1f}",
               ci(e["hits_per_game"], e["hits_ci95"], ".1f"), ci(e["captures_per_game"], e["captures_ci95"], ".2f"),
               ci(e["capture_rate"], e["capture_rate_ci95"], ".0%"), _first_capture(e),
               f"{e['held_where_uncapturable']:.0%} / {e['held_below_threshold']:.0%}")
        last = ci(e["prey_return_mean"], e["prey_return_ci95"], ".1f") if prey_run else f"{e['idle_when_blind']:.0%}"
        row += (last,)
        rows.append(row + (f"{e['cooperative_capability_P']:.3f}",))
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    lines = [head] + ["  ".join(c.ljust(wd) if i == 0 else c.rjust(wd) for i, (c, wd) in enumerate(zip(r, widths)))
                      for r in rows]
    lines += [line for c in comparisons for line in c.lines()]
    rule = "the walls-count rule (beyond the paper)" if w.get("capture_counts_walls") else "the paper's rule"
    lines.append(f"(means with 95% CIs; median: the median game; captures under {rule}; capture rate: games with at "
                 "least one (Wilson CI); first capture: median / mean step, a game without one counted at its last "
                 "step (censored); held: the share of the hit reward earned on prey where fewer predators than the "
                 "capture threshold can strike (no capture there under the paper's rule) / with fewer strikes than "
                 "the threshold; idle "
                 "when blind: steps in which a predator that sees no prey stays or attacks an empty cell; P: "
                 "cooperative capability, smaller = more equal shares)")
    return "\n".join(lines)


def cmd_judge(args) -> int:
    """Judge each run's final checkpoint (training/judge.py) and print the table; --json writes the rows."""
    from ..training.judge import GAMES_SEED, OPPONENTS, judge_run, judged_lines
    from ..training.rundir import load_run_config

    opponents = tuple(o for o in args.opponents.split(",") if o)
    if args.games < 2 or not opponents or any(o not in OPPONENTS for o in opponents):
        raise ConfigError(f"judge: --games must be >= 2 and --opponents a comma-separated list of "
                          f"{', '.join(OPPONENTS)} (got --games {args.games}, --opponents {args.opponents!r})")
    seed = GAMES_SEED if args.seed is None else args.seed
    kept: dict = {}  # the scripted teams' games, played once where every run meets them (fleeing prey)
    judged = [judge_run(run, args.games, seed, opponents, walls_count=args.walls_count, scripted_games=kept)
              for run in args.runs]
    world = load_run_config(Path(args.runs[0])).preset
    print("\n".join(judged_lines(world, "judged", judged, args.games)))
    if args.json:
        Path(args.json).write_text(json.dumps({"games": args.games, "games_seed": seed, "runs": args.runs,
                                               "judged": judged}, indent=1) + "\n")
        print(f"wrote {args.json}")
    return 0
