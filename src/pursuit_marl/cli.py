"""`pursuit-marl`: the command line of pursuit-marl.

Each subcommand is a small function over parsed arguments; errors users can fix
(bad config values, missing files, a full disk) are printed as one clear line,
exit code 2.
"""

from __future__ import annotations

import argparse
import sys
import textwrap
import warnings
from pathlib import Path

from .errors import CheckpointError, ConfigError
from .options import HelpFormatter, add_world_args, int_in, parse_overrides, world_from_args

DESCRIPTION = (
    "Cooperative multi-robot pursuit with multi-agent deep reinforcement learning: watch scripted or trained "
    "predator teams hunt prey, train a team (the paper's distributed duelling DQN or a baseline), evaluate it "
    "against scripted teams, and reproduce the paper's experiments."
)
EPILOG = """\
start here:
  pursuit-marl demo                      a team trains for a few minutes and beats the scripted greedy team
  pursuit-marl render --views            watch scripted greedy predators hunt fleeing prey (episode.gif)
  pursuit-marl train --help              every hyper-parameter of a training run
  pursuit-marl COMMAND --help            the options of any command
"""
def cmd_render(args) -> int:
    from .devices import check_device
    from .env.render import check_render_options
    from .play import play_episode
    from .training.teams import scripted_team

    check_render_options(args.out, args.fps, args.cell)  # before the episode is played
    check_device(args.device)
    if args.run:
        from .training.trained import load_run

        # --preset replaces the run's world, --set alone changes it
        world = world_from_args(args) if args.preset else (parse_overrides(args.set) or None)
        scripted = {side: name for side, name in (("predator", args.predators), ("prey", args.prey)) if name}
        run = load_run(args.run, games=1, device=args.device, world=world, scripted=scripted)
        world, predators, prey = run.world, run.predators, run.prey
        print(f"predators: {run.describe('predator')}; prey: {run.describe('prey')}"
              + ("" if run.own_world else "; in a world it did not train in"))
    else:
        world = world_from_args(args)
        predators = scripted_team(args.predators or "greedy", "predator", world)
        prey = scripted_team(args.prey or "flee", "prey", world)
    summary = play_episode(world, predators, prey, seed=args.seed, render=True, show_views=args.views, cell=args.cell,
                           device=args.device)
    path = summary.save(args.out, fps=args.fps)
    print(summary.describe())
    print(f"wrote {path} ({len(summary.frames)} frames)")
    return 0


def cmd_demo(args) -> int:
    import torch

    from .demo import run_demo

    # The demo's networks are small: a second intra-op thread only adds contention (on two shared cores
    # it made training several times slower, docs/benchmarks.md), so the demo runs on one.
    torch.set_num_threads(1)
    run_demo(args.out, seed=args.seed, episodes=args.episodes, train=not args.no_train)
    return 0


class _Parser(argparse.ArgumentParser):
    """An argument parser whose errors are the one line that matters, not the whole usage before it (train's
    usage alone is 40 lines); subcommands' parsers are of this class too (argparse makes them alike)."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (all options: {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    from .demo import DEMO_CONFIG, describe_demo

    parser = _Parser(prog="pursuit-marl", description=textwrap.fill(DESCRIPTION, 79), epilog=EPILOG,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    from . import __version__

    parser.add_argument("--version", action="version", version=f"pursuit-marl {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND", title="commands")
    parser.commands = sub.choices  # name -> the subcommand's parser (its errors name it)

    p = sub.add_parser("render", formatter_class=HelpFormatter, help="play one episode and save it as a GIF or PNG",
                       description="Play one episode and save it as an animated GIF or PNG: scripted teams in any "
                                   "world, or a trained team (--run) in its own world or another one where its "
                                   "networks fit (--preset, --set).")
    add_world_args(p, with_run=True)
    p.add_argument("--run", help="a training run directory: render its trained team")
    p.add_argument("--predators", default=None, choices=["greedy", "random"],
                   help="scripted predators (default: greedy; with --run: the run's trained predators, which this "
                        "replaces)")
    p.add_argument("--prey", default=None, choices=["flee", "random"],
                   help="scripted prey (default: flee; with --run: the run's own prey, which this replaces)")
    p.add_argument("--seed", type=int, default=0, help="seed of the episode's world")
    p.add_argument("--out", default="episode.gif", help="the file to write: .gif, or .png (an animated PNG)")
    p.add_argument("--views", action="store_true", help="shade each predator's visible cells")
    p.add_argument("--cell", type=int_in(4, 100), default=20, help="pixels per grid cell, 4..100")
    p.add_argument("--fps", type=int_in(1, 50), default=8, help="frames per second, 1..50")
    p.add_argument("--device", default="cpu", help="torch device the episode (and a --run's networks) plays on: "
                                                   "cpu or cuda[:i]")
    p.set_defaults(func=cmd_render)

    p = sub.add_parser("demo", formatter_class=HelpFormatter,
                       help="a team trains for a few minutes, then plays the scripted teams: table, plot, GIFs",
                       description=describe_demo())
    p.add_argument("--seed", type=int, default=0, help="seed of the training run and of the rendered episodes")
    p.add_argument("--out", default="demo", help="output directory")
    p.add_argument("--episodes", type=int_in(1, 100_000), default=DEMO_CONFIG.episodes,
                   help="training episodes of the demo team")
    p.add_argument("--no-train", action="store_true", help="only the scripted teams (seconds)")
    p.set_defaults(func=cmd_demo)

    for register in _EXTRA_COMMANDS:
        register(sub)
    return parser


def _register_training_commands(sub) -> None:
    from .training.commands import register

    register(sub)


def _register_experiment_commands(sub) -> None:  # reproduce | plot | report
    from .experiments.commands import register

    register(sub)


_EXTRA_COMMANDS = [_register_training_commands, _register_experiment_commands]


def _one_line_warning(message, category, filename, lineno, file=None, line=None):
    print(f"pursuit-marl: warning: {message}", file=sys.stderr if file is None else file)


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args, extra = parser.parse_known_args(argv)
    if extra:  # reported by the subcommand's parser, which names the command and its --help
        parser.commands[args.command].error(f"unrecognized arguments: {' '.join(extra)}")
    from .stopping import stop_on_signals

    # Ctrl-C or SIGTERM stops at once and cleanly, a second one forces (also while the first is reported)
    with warnings.catch_warnings(), stop_on_signals():
        warnings.showwarning = _one_line_warning  # restored on exit (main is also called from tests)
        try:
            return args.func(args)
        except KeyboardInterrupt as stop:
            name = getattr(stop, "name", "Ctrl-C")
            detail = getattr(stop, "detail", "") or "nothing was left half-written"
            print(f"pursuit-marl {args.command}: stopped ({name}): {detail}", file=sys.stderr)
            return getattr(stop, "exit_code", 130)
        except (ConfigError, CheckpointError) as err:
            print(f"pursuit-marl {args.command}: error: {err}", file=sys.stderr)
        except OSError as err:  # a missing file, a full disk, no permission: the system's reason and the path
            where = f": {err.filename}" if err.filename else ""
            print(f"pursuit-marl {args.command}: error: {err.strerror or err}{where}", file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(main())
