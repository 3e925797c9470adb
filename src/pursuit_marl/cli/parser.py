"""The parser of `pursuit-marl`: every command and its options, in the order `pursuit-marl --help` lists them.

Each command is one ``_add_<command>`` function below; the function that runs it is ``COMMANDS[name]`` in
cli/__init__.py (train.py: train, evaluate; experiments.py: reproduce, plot, report; play.py: render, demo).
``train``'s hyper-parameters are not listed here: one option per TrainConfig field is generated from the
fields themselves (training/config_options.py, ``add_train_options``), so a new field is a new option by itself.
"""

from __future__ import annotations

import argparse
import os
import textwrap

from ..experiments.specs.figures import BUDGETS, FIGURE_NAMES
from ..training.capture_team import SCRIPTED_PREDATORS
from ..deprecations import RenamedOption
from ..training.hybrids import HYBRIDS
from ..training.config_options import add_train_options, parse_seeds
from .demo import DEMO_CONFIG, describe_demo
from .options import HelpFormatter, add_world_args, int_in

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


class _Parser(argparse.ArgumentParser):
    """An argument parser whose errors are the one line that matters, not the whole usage before it (train's
    usage alone is 40 lines); subcommands' parsers are of this class too (argparse makes them alike)."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (all options: {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    """The whole command line; ``parser.commands`` maps each command's name to its own parser (whose errors
    name the command)."""
    from .. import __version__

    parser = _Parser(prog="pursuit-marl", description=textwrap.fill(DESCRIPTION, 79), epilog=EPILOG,
                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--version", action="version", version=f"pursuit-marl {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND", title="commands")
    parser.commands = sub.choices
    for add in (_add_render, _add_demo, _add_train, _add_evaluate, _add_judge, _add_reproduce, _add_plot, _add_report):
        add(sub)
    return parser


def _add_render(sub) -> None:
    p = sub.add_parser("render", formatter_class=HelpFormatter, help="play one episode and save it as a GIF or PNG",
                       description="Play one episode and save it as an animated GIF or PNG: scripted teams in any "
                                   "world, or a trained team (--run) in its own world or another one where its "
                                   "networks fit (--preset, --set).")
    add_world_args(p, with_run=True)
    p.add_argument("--run", help="a training run directory: render its trained team")
    p.add_argument("--predators", default=None, choices=list(SCRIPTED_PREDATORS),
                   help="scripted predators (default: greedy; capture: the scripted capture team; with --run: the "
                        "run's trained predators, which this replaces)")
    p.add_argument("--prey", default=None, choices=["flee", "random"],
                   help="scripted prey (default: flee; with --run: the run's own prey, which this replaces)")
    p.add_argument("--seed", type=int, default=0, help="seed of the episode's world")
    p.add_argument("--out", default="episode.gif", help="the file to write: .gif, or .png (an animated PNG)")
    p.add_argument("--views", action="store_true", help="shade each predator's visible cells")
    p.add_argument("--cell", type=int_in(4, 100), default=20, help="pixels per grid cell, 4..100")
    p.add_argument("--fps", type=int_in(1, 50), default=8, help="frames per second, 1..50")
    p.add_argument("--device", default="cpu", help="torch device the episode (and a --run's networks) plays on: "
                                                   "cpu or cuda[:i]")


def _add_demo(sub) -> None:
    p = sub.add_parser("demo", formatter_class=HelpFormatter,
                       help="a team trains for a few minutes, then plays the scripted teams: table, plot, GIFs",
                       description=describe_demo())
    p.add_argument("--seed", type=int, default=0, help="seed of the training run and of the rendered episodes")
    p.add_argument("--out", default="demo", help="output directory")
    p.add_argument("--episodes", type=int_in(1, 100_000), default=DEMO_CONFIG.episodes,
                   help="training episodes of the demo team")
    p.add_argument("--no-train", action="store_true", help="only the scripted teams (seconds)")


def _add_train(sub) -> None:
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
    add_train_options(p)  # one option per TrainConfig field: --seed, --algo, --episodes, --lr, ...


def _add_judge(sub) -> None:
    p = sub.add_parser("judge", formatter_class=HelpFormatter,
                       help="judge runs' final checkpoints as the committed recipe runs are: against fleeing, trained "
                            "and held-out prey, beside greedy, capture and random, on the return and on captures",
                       description="Judge each run's final checkpoint as a user would (training/judge.py): it plays as "
                                   "it ships on --games fixed games beside the scripted greedy, capture and random "
                                   "teams, against fleeing prey, its world's committed trained prey of its seed and a "
                                   "held-out one (seed + 5), and is compared game by game with greedy and the capture "
                                   "team on the world's return and on captures per game.")
    p.add_argument("runs", nargs="+", metavar="RUN", help="training run directories (one per seed)")
    p.add_argument("--games", type=int, default=1000, help="games per opponent (parallel worlds), >= 2")
    p.add_argument("--seed", type=int, default=None, help="world e plays seed + e (default: 500000000, the judged "
                                                        "games of results/recipe)")
    p.add_argument("--opponents", default="flee,trained,held_out",
                   help="comma-separated, of flee, trained, held_out (default: all three)")
    p.add_argument("--walls-count", action="store_true",
                   help="judge under the walls-count capture rule (beyond the paper: walls and obstacles count toward "
                        "a capture) instead of the run's own")
    p.add_argument("--json", default=None, metavar="PATH", help="also write the judged rows as JSON to PATH")


def _add_evaluate(sub) -> None:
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
    p.add_argument("--predators", choices=list(SCRIPTED_PREDATORS), default=None,
                   help="without --run: scripted predators to evaluate, beside the other scripted teams")
    p.add_argument("--games", type=int, default=100, help="games played (parallel worlds), >= 2")
    p.add_argument("--episodes", dest="games", type=int, action=RenamedOption, new="--games")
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
    p.add_argument("--out", action=RenamedOption, new="--json PATH", default=None)


def _add_reproduce(sub) -> None:
    p = sub.add_parser("reproduce", help="run a paper figure's experiments (skips finished runs, resumes others)",
                       description="Run a figure's experiments: every variant's seeds train together as run "
                                   "groups (one process per group), skipping finished runs and resuming "
                                   "interrupted ones; then draw the plots.")
    p.add_argument("figure", choices=list(FIGURE_NAMES) + ["all"], help="which figure (fig6 covers Figs. 6-8)")
    p.add_argument("--budget", default="quick", choices=list(BUDGETS),
                   help="scale: paper (the paper's), quick (the shared prey, then 10-60 minutes per figure on 2 CPUs), "
                        "smoke (seconds) (default: quick)")
    p.add_argument("--num-seeds", dest="seeds", type=int_in(1, 1000), default=None, metavar="N",
                   help="seeds per variant: seeds 0..N-1 (default: the figure's own where it has one, else the "
                        "budget's)")
    p.add_argument("--seeds", dest="seed_list", default=None, help=argparse.SUPPRESS)  # train's option, not this
    p.add_argument("--variants", default=None, type=lambda s: [x.strip() for x in s.split(",") if x.strip()],
                   metavar="NAME[,NAME...]",
                   help="run only these variants of the figure (e.g. more seeds of some; the report's tables and "
                        "tests read each variant's first Budget.seeds only, fixed in advance) (default: all)")
    p.add_argument("--workers", type=int, default=os.cpu_count() or 1,
                   help="run groups trained at once, one process each (default: CPU count)")
    p.add_argument("--device", default="cpu", help="torch device of every run: cpu or cuda[:i] (default: cpu)")
    p.add_argument("--out", default="results", help="results directory (default results/)")
    p.add_argument("--backend", default="local", choices=["local", "ray"],
                   help="local process pool (default) or Ray tasks (pip install 'pursuit-marl[ray]')")
    p.add_argument("--ray-address", default=None,
                   help="with --backend ray: address of an existing Ray cluster (default: start a local one)")
    p.add_argument("--no-plots", action="store_true", help="do not draw the plots after the runs")
    p.add_argument("--report", default=None, metavar="PATH", help="also write the report to PATH")
    p.add_argument("--references-only", action="store_true",
                   help="train nothing: only play the scripted greedy and random predators against the shared prey "
                        "of the figure's runs in --out, on their evaluation games (each prey seed's "
                        "references.json, which the report reads); resumable")


def _add_plot(sub) -> None:
    p = sub.add_parser("plot", help="redraw the figures' plots from existing results (no training)")
    p.add_argument("results", nargs="?", default="results", help="results directory (default results/)")
    p.add_argument("--figure", default=None, choices=list(FIGURE_NAMES) + ["all"], help="only this figure")


def _add_report(sub) -> None:
    p = sub.add_parser("report", help="write the reproduction report from existing results",
                       description="Write the reproduction report of a results tree: every figure's claims tested "
                                   "on its runs' ε=0 evaluations, the reference teams, the shared prey's check, the deviations from the "
                                   "paper; its plots are drawn from the same data. It reads only the logged files, so "
                                   "the committed report is regenerated from the committed data with "
                                   "`pursuit-marl report results/quick --out docs/reproduction.md --figures-dir "
                                   "docs/figures`.")
    p.add_argument("results", nargs="?", default="results", help="results directory (default results/)")
    p.add_argument("--out", default=None, help="where to write it (default RESULTS/reproduction.md)")
    p.add_argument("--figures-dir", default=None, metavar="DIR",
                   help="copy the PNG plots into DIR and link them from there (e.g. docs/figures, beside a report "
                        "in docs/); default: link into the results")
