"""`pursuit-marl`: the command line of pursuit-marl.

Start at parser.py: every command and its options. Each command is one function over the parsed options,
named in ``COMMANDS`` below: train.py (train, evaluate), experiments.py (reproduce, plot, report), play.py
(render, demo). options.py holds what several commands' options share, demo.py the demo's settings, description and plot.
Errors users can fix (bad config values, missing files, a full disk) are printed as one clear line, exit
code 2. The library never imports this package (tests/test_imports.py): what a command needs lives there.
"""

from __future__ import annotations

import sys
import warnings

from ..errors import CheckpointError, ConfigError
from .experiments import cmd_plot, cmd_reproduce, cmd_report
from .parser import build_parser
from .play import cmd_demo, cmd_render
from .train import cmd_evaluate, cmd_judge, cmd_train

__all__ = ["COMMANDS", "build_parser", "main"]

#: The function that runs each command of :func:`build_parser` (it returns the exit code).
COMMANDS = {"render": cmd_render, "demo": cmd_demo, "train": cmd_train, "evaluate": cmd_evaluate, "judge": cmd_judge,
            "reproduce": cmd_reproduce, "plot": cmd_plot, "report": cmd_report}


def _one_line_warning(message, category, filename, lineno, file=None, line=None):
    print(f"pursuit-marl: warning: {message}", file=sys.stderr if file is None else file)


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args, extra = parser.parse_known_args(argv)
    if extra:  # reported by the subcommand's parser, which names the command and its --help
        parser.commands[args.command].error(f"unrecognized arguments: {' '.join(extra)}")
    from ..stopping import stop_on_signals

    # Ctrl-C or SIGTERM stops at once and cleanly, a second one forces (also while the first is reported)
    with warnings.catch_warnings(), stop_on_signals():
        warnings.showwarning = _one_line_warning  # restored on exit (main is also called from tests)
        try:
            return COMMANDS[args.command](args)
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
