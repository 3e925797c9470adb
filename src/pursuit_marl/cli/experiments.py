"""`pursuit-marl reproduce | plot | report`: the paper's experiments from the command line (their options: parser.py).

    pursuit-marl reproduce fig5 --budget quick --num-seeds 3 --workers 2 --out results/
    pursuit-marl reproduce fig11 --num-seeds 20 --variants dueling_dqn,dqn,double_dqn --out results/
    pursuit-marl reproduce all --budget smoke --backend ray
    pursuit-marl reproduce all --references-only --out results/quick
    pursuit-marl plot results/
    pursuit-marl report results/ --out docs/reproduction.md [--figures-dir docs/figures]
"""

from __future__ import annotations

import sys
from pathlib import Path

from ..errors import ConfigError
from ..experiments.specs.figures import FIGURE_NAMES


def cmd_reproduce(args) -> int:
    from ..experiments.reporting.plots import plot_all
    from ..experiments.running.reference_teams import write_references
    from ..experiments.reporting.report import write_report
    from ..experiments.running.ray_backend import BackendUnavailable
    from ..experiments.running.runner import reproduce
    from ..experiments.specs.figures import figures_for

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
    from ..experiments.judging.run_statistics import load_figure
    from ..experiments.reporting.plots import plot_all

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
    from ..experiments.reporting.report import write_report

    out = args.out if args.out is not None else Path(args.results) / "reproduction.md"
    print(f"wrote {write_report(args.results, out, args.figures_dir)}")
    return 0
