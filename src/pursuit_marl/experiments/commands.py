"""`pursuit-marl reproduce | plot | report`: the paper's experiments from the command line.

    pursuit-marl reproduce fig5 --budget quick --num-seeds 3 --workers 2 --out results/
    pursuit-marl reproduce fig11 --num-seeds 20 --variants dueling_dqn,dqn,double_dqn --out results/
    pursuit-marl reproduce all --budget smoke --backend ray
    pursuit-marl reproduce all --references-only --out results/quick
    pursuit-marl plot results/
    pursuit-marl report results/ --out docs/reproduction.md [--figures-dir docs/figures]
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from ..errors import ConfigError
from ..options import int_in
from .specs import BUDGETS, FIGURE_NAMES


def cmd_reproduce(args) -> int:
    from .plots import plot_all
    from .references import write_references
    from .report import write_report
    from .ray_backend import BackendUnavailable
    from .runner import reproduce
    from .specs import figures_for

    names = [f.name for f in figures_for(args.figure)]
    if args.references_only:  # the reference teams of the runs there are: no training
        written = write_references(args.out, names)
        print(f"references: {len(written)} prey seed(s) gained references under {args.out}")
        return 0
    if args.seed_list is not None:
        raise ConfigError(f"reproduce takes --num-seeds N (it runs seeds 0..N-1 of every variant), not --seeds "
                          f"{args.seed_list} (train's list of seeds)")
    try:
        results = reproduce(args.figure, args.budget, args.out, seeds=args.seeds, workers=args.workers,
                            backend=args.backend, ray_address=args.ray_address, device=args.device,
                            variants=args.variants)
    except BackendUnavailable as err:
        print(f"pursuit-marl reproduce: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as stop:  # Ctrl-C or SIGTERM: every worker has stopped and released its runs
        stop.detail = (f"every worker stopped; finished runs are kept in {args.out} and stopped ones go on from "
                       f"their last checkpoint: run the same command again ({command_line()})")
        raise
    failed = [r for r in results if r.status == "failed"]
    write_references(args.out, names)  # what greedy and random predators score on the runs' evaluation games
    if not args.no_plots:
        for name, paths in plot_all(args.out, names).items():
            if paths:
                print(f"{name}: wrote {', '.join(str(p) for p in paths if p.suffix != '.svg')}")
    if args.report:
        print(f"wrote {write_report(args.out, args.report)}")
    if failed:
        print(f"pursuit-marl reproduce: {len(failed)} run(s) failed: {', '.join(r.spec.label for r in failed)}",
              file=sys.stderr)
        return 1
    return 0


def command_line() -> str:
    """The command this process was started with, as a user would type it again."""
    import shlex

    return "pursuit-marl " + shlex.join(sys.argv[1:])


def cmd_plot(args) -> int:
    from .data import load_figure
    from .plots import plot_all

    results = Path(args.results)
    if not results.is_dir():
        print(f"pursuit-marl plot: error: {results} does not exist; run the experiments first, e.g. "
              f"pursuit-marl reproduce fig5 --out {results}", file=sys.stderr)
        return 2
    held = [name for name in FIGURE_NAMES if load_figure(results, name)]
    wanted = list(FIGURE_NAMES) if args.figure in (None, "all") else [args.figure]
    missing = [name for name in wanted if name not in held]
    if args.figure not in (None, "all") and missing:
        holds = f"it holds runs of {', '.join(held)} (plot them with --figure NAME, or all without --figure)" if held \
            else "it holds no runs of any figure"
        print(f"pursuit-marl plot: error: {results} holds no runs of {args.figure}; {holds}. Run it with: "
              f"pursuit-marl reproduce {args.figure} --out {results}", file=sys.stderr)
        return 2
    if not held:
        print(f"pursuit-marl plot: error: no runs found under {results} (a run is "
              f"{results}/FIGURE/VARIANT/seedK/metrics.csv); run the experiments first, e.g. "
              f"pursuit-marl reproduce fig5 --out {results}", file=sys.stderr)
        return 2
    for name, paths in plot_all(results, [n for n in wanted if n in held]).items():
        print(f"{name}: wrote {', '.join(str(p) for p in paths)}")
    return 0


def cmd_report(args) -> int:
    from .report import write_report

    out = args.out if args.out is not None else Path(args.results) / "reproduction.md"
    print(f"wrote {write_report(args.results, out, args.figures_dir)}")
    return 0


def register(sub) -> None:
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
    p.set_defaults(func=cmd_reproduce)

    p = sub.add_parser("plot", help="redraw the figures' plots from existing results (no training)")
    p.add_argument("results", nargs="?", default="results", help="results directory (default results/)")
    p.add_argument("--figure", default=None, choices=list(FIGURE_NAMES) + ["all"], help="only this figure")
    p.set_defaults(func=cmd_plot)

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
    p.set_defaults(func=cmd_report)
