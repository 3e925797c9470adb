"""`pursuit-marl` command line: render | demo (and the training commands registered below).

Each subcommand is a small function over parsed arguments; errors users can fix
(bad config values, missing files) are printed as one clear line, exit code 2.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .errors import CheckpointError, ConfigError
from .overrides import parse_overrides


def _add_world_args(p: argparse.ArgumentParser) -> None:
    from .env import PRESETS

    p.add_argument("--preset", default="paper-20x20-8v2", help=f"world preset: {', '.join(PRESETS)}")
    p.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE",
                   help="override a PursuitConfig field, e.g. --set num_obstacles=40 (repeatable)")


def _world_config(args):
    from .env.pettingzoo_env import resolve_config

    return resolve_config(args.preset, **parse_overrides(args.set))


def cmd_render(args) -> int:
    from .env.render import save_gif
    from .play import play_episode, scripted_team

    if args.run:
        from .training.policies import load_team_policies

        config, predators, prey = load_team_policies(args.run, prey_override=args.prey if args.prey_given else None)
    else:
        config = _world_config(args)
        predators, prey = scripted_team(args.predators, "predator"), scripted_team(args.prey, "prey")
    summary = play_episode(config, predators, prey, seed=args.seed, render=True, show_views=args.views, cell=args.cell)
    path = save_gif(summary.frames, args.out, fps=args.fps)
    print(summary.describe())
    print(f"wrote {path} ({len(summary.frames)} frames)")
    return 0


def cmd_demo(args) -> int:
    from .demo import run_demo
    from .env.render import save_gif
    from .play import play_episode, scripted_team

    out = Path(args.out)
    config = _world_config(args)
    greedy = play_episode(config, scripted_team("greedy", "predator"), scripted_team("flee", "prey"),
                          seed=args.seed, render=True, show_views=True)
    rand = play_episode(config, scripted_team("random", "predator"), scripted_team("flee", "prey"), seed=args.seed)
    print(f"world {args.preset}: greedy predators vs fleeing prey: {greedy.describe()}")
    print(f"world {args.preset}: random predators vs fleeing prey: {rand.describe()}")
    print(f"wrote {save_gif(greedy.frames, out / 'greedy_vs_flee.gif')}")
    if not args.no_train:
        run_demo(out, seed=args.seed, episodes=args.episodes)
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="pursuit-marl", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("render", help="play one episode and save it as a GIF")
    _add_world_args(p)
    p.add_argument("--run", help="a training run directory: render its learned team (world from its config)")
    p.add_argument("--predators", default="greedy", choices=["greedy", "random"], help="scripted predators")
    p.add_argument("--prey", default=None, choices=["flee", "random"], help="scripted prey (default flee)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default="episode.gif")
    p.add_argument("--views", action="store_true", help="shade each predator's visible cells")
    p.add_argument("--cell", type=int, default=20, help="pixels per grid cell")
    p.add_argument("--fps", type=int, default=8)
    p.set_defaults(func=cmd_render)

    p = sub.add_parser("demo", help="scripted teams play; then a small team trains, is evaluated, plotted and rendered")
    _add_world_args(p)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default="demo")
    p.add_argument("--episodes", type=int, default=None, help="training episodes of the demo team (default 60)")
    p.add_argument("--no-train", action="store_true", help="only the scripted teams")
    p.set_defaults(func=cmd_demo)

    for register in _EXTRA_COMMANDS:
        register(sub)
    return parser


def _register_training_commands(sub) -> None:
    try:
        from .training.commands import register
    except ImportError:  # the training package is optional for the env-only commands
        return
    register(sub)


_EXTRA_COMMANDS = [_register_training_commands]
_EXTRA_COMMANDS.append(lambda sub: __import__("pursuit_marl.experiments.commands", fromlist=["register"]).register(sub))  # reproduce | plot | report


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if getattr(args, "command", None) == "render":
        args.prey_given = args.prey is not None
        args.prey = args.prey or "flee"
    try:
        return args.func(args)
    except (ConfigError, CheckpointError, FileNotFoundError) as err:
        print(f"pursuit-marl {args.command}: error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
