"""What several commands' options share: the world (--preset, --set), the help page's defaults, integer
ranges (an option's deprecated old name: renamed.RenamedOption). The parser (parser.py) and the commands import
them."""

from __future__ import annotations

import argparse

from ..training.config_options import parse_overrides

DEFAULT_PRESET = "paper-20x20-8v2"


class HelpFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """Shows each option's default, except where there is nothing to show (a flag, no default) or the help says it."""

    def _get_help_string(self, action):
        text = action.help or ""
        nothing = action.default is None or action.default is False or action.default == [] \
            or action.default == argparse.SUPPRESS
        if "default" in text or nothing:
            return text
        return super()._get_help_string(action)


def int_in(lo: int, hi: int):
    """An argparse type: an integer from lo to hi, else a one-line usage error."""
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected an integer from {lo} to {hi}, got {text!r}") from None
        if not lo <= value <= hi:
            raise argparse.ArgumentTypeError(f"must be from {lo} to {hi}, got {value}")
        return value
    return parse


def add_world_args(p: argparse.ArgumentParser, with_run: bool = False) -> None:
    """--preset and --set; with a --run, they change the run's world (where its networks fit)."""
    from ..env import PRESETS

    tail = "; with --run: the run's own world" if with_run else ""
    p.add_argument("--preset", default=None, metavar="NAME",
                   help=f"world preset: {', '.join(PRESETS)} (default: {DEFAULT_PRESET}{tail})")
    p.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE",
                   help="override a world (PursuitConfig) field, e.g. --set num_obstacles=40 (repeatable)"
                        + ("; with --run, the trained team plays in the changed world" if with_run else ""))


def world_from_args(args, base=None):
    """The world of --preset and --set: the preset (or else ``base``, or the default preset), fields changed by --set."""
    from ..env import PursuitConfig

    overrides = parse_overrides(args.set)
    if args.preset or base is None:
        return PursuitConfig.preset(args.preset or DEFAULT_PRESET, **overrides)
    return PursuitConfig.from_dict({**base.to_dict(), **overrides})


def run_world_from_args(args):
    """What --preset and --set make of a trained run's world: --preset replaces it (a whole world), --set alone
    changes it (a dict of the fields changed), neither leaves it as it is (None)."""
    return world_from_args(args) if args.preset else (parse_overrides(args.set) or None)
