"""Does another update schedule raise a figure's learning at the quick budget's CPU cost?

Trains one variant of a figure exactly as ``reproduce`` does at the quick budget (its world,
its prey, its sweep picks, its epsilon schedule stretched to the run), once as the budget
sets it and once with ``--alt`` overrides, each arm one run group of ``--seeds`` in its own
process, both processes side by side (so both arms are timed on the same machine at the
same time). Prints, per arm, the episodes, CPU seconds per run, the final and early team
return (the report's windows: the last 10% and the first third of the episodes) with 95%
CIs over seeds, the final captures per game, and the paired difference of the finals; the
LAST line of stdout is one JSON object (``arms``: each arm's figures, ``final_difference``).

    OMP_NUM_THREADS=1 python benchmarks/budget_ab.py --figure fig4 --variant graded --seeds 0,1,2,3,4 \\
        --alt '{"num_envs": 64, "updates_per_episode": 32, "batch_size": 512, "lr": 5e-4,
                "target_update": 400, "episodes": 41}'

An alternative that costs more per episode should be given fewer ``episodes`` so that both
arms cost about the same CPU time per run (compare the ``cpu_s_per_run`` it prints). Where
the variant's prey learn and ``--alt`` sets ``episodes`` without ``prey_train_episodes``, the
prey learn for the same share of the run as under the budget (experiments.budgets).
The runs are written under ``--out``/<figure>/{budget,alt}/seed<N> (default: a temporary directory,
removed at the end), a results tree the report's loaders read.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import fields, replace
from pathlib import Path

import numpy as np

from pursuit_marl.errors import ConfigError
from pursuit_marl.experiments.budgets import BUDGETS
from pursuit_marl.experiments.data import load_figure, statistic
from pursuit_marl.experiments.specs import FIGURES, run_config
from pursuit_marl.training.config import TrainConfig
from pursuit_marl.training.metrics import mean_ci95


def arm_configs(figure: str, variant: str, seeds: list[int], alt: dict) -> list[dict]:
    """The runs' config dicts: the quick budget's, with ``alt`` over them as the variant's own overrides
    (so run_config applies its rules to them, e.g. the learned prey's share of ``episodes``)."""
    if figure not in FIGURES:
        raise ConfigError(f"unknown figure {figure!r}; choose one of {', '.join(FIGURES)}")
    fig = FIGURES[figure]
    names = [v.name for v in fig.variants]
    if variant not in names:
        raise ConfigError(f"{figure} has no variant {variant!r}; choose one of {', '.join(names)}")
    unknown = sorted(set(alt) - {f.name for f in fields(TrainConfig)})
    if unknown:
        raise ConfigError(f"TrainConfig has no field(s) {', '.join(unknown)}; see `pursuit-marl train --help`")
    var = fig.variants[names.index(variant)]
    own = {**var.overrides, **alt}
    if "env" in alt:
        own["env"] = {**var.overrides.get("env", {}), **alt["env"]}
    var = replace(var, overrides=own)
    configs = [run_config(fig, var, BUDGETS["quick"], seed) for seed in seeds]
    for c in configs:
        c.resolved()  # a bad value stops here, before anything trains
    return [c.to_dict() for c in configs]


def train_arm(configs: list[dict], out: Path) -> subprocess.Popen:
    """Start one arm's run group in a child process (runner.execute_group, as reproduce does)."""
    code = ("import json, sys; from pursuit_marl.experiments.runner import execute_group; "
            "execute_group(json.loads(sys.argv[1]), json.loads(sys.argv[2]), resume=False)")
    outs = [str(out / f"seed{c['seed']}") for c in configs]
    return subprocess.Popen([sys.executable, "-c", code, json.dumps(configs), json.dumps(outs)])


def summarise(root: Path, figure: str, arm: str) -> dict:
    """One arm's figures, by the report's own statistics (experiments.data.statistic)."""
    by_seed = load_figure(root, figure)[arm]
    runs = [by_seed[s] for s in sorted(by_seed)]
    finals = [statistic(r, "final") for r in runs]
    return {"episodes": runs[0].planned_episodes, "cpu_s_per_run": float(np.mean([r.metrics["cpu_time"][-1] for r in runs])),
            "final": mean_ci95(finals), "early": mean_ci95([statistic(r, "early") for r in runs]),
            "captures_final": float(np.mean([statistic(r, "captures_final") for r in runs])), "finals": finals}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--figure", default="fig4")
    ap.add_argument("--variant", default="graded")
    ap.add_argument("--seeds", default="0,1,2,3,4")
    ap.add_argument("--alt", required=True, help="JSON object of TrainConfig fields over the quick budget's")
    ap.add_argument("--base", default="{}", help="JSON object of TrainConfig fields over both arms (e.g. a short "
                    "check: '{\"episodes\": 2}')")
    ap.add_argument("--out", default=None, help="keep the runs here (default: a temporary directory)")
    args = ap.parse_args()
    try:
        base, alt = json.loads(args.base), json.loads(args.alt)
        if not isinstance(alt, dict) or not isinstance(base, dict):
            raise ValueError("--alt and --base must be JSON objects")
        seeds = [int(s) for s in args.seeds.split(",")]
        arms = {"budget": arm_configs(args.figure, args.variant, seeds, base),
                "alt": arm_configs(args.figure, args.variant, seeds, {**base, **alt})}
    except ConfigError as err:
        sys.exit(f"budget_ab.py: {err}")
    except ValueError as err:
        sys.exit(f"budget_ab.py: bad argument ({err}); --alt and --base take JSON objects of TrainConfig fields, "
                 f"--seeds a comma-separated list of integers")
    tmp = None if args.out else tempfile.TemporaryDirectory()
    root = Path(args.out or tmp.name)
    if args.out and (root / args.figure).exists():
        sys.exit(f"budget_ab.py: {root / args.figure} already holds an A/B run; remove it or choose another --out")
    t0 = time.perf_counter()
    # a SIGTERM of this process ends both arms' processes too (none is left training unseen)
    signal.signal(signal.SIGTERM, lambda *_: sys.exit("budget_ab.py: terminated; both arms stopped"))
    procs = {arm: train_arm(c, root / args.figure / arm) for arm, c in arms.items()}
    try:
        failed = [arm for arm, p in procs.items() if p.wait() != 0]
    finally:
        for p in procs.values():
            if p.poll() is None:
                p.terminate()
                p.wait()
    if failed:
        sys.exit(f"budget_ab.py: the {', '.join(failed)} arm failed (its traceback is above)")
    res = {arm: summarise(root, args.figure, arm) for arm in arms}
    diff = mean_ci95([a - b for a, b in zip(res["alt"]["finals"], res["budget"]["finals"])])
    print(f"{args.figure}/{args.variant}, {len(seeds)} seeds per arm, both arms side by side "
          f"({(time.perf_counter() - t0) / 60:.1f} min); alt = {json.dumps(alt)}")
    print("| arm | episodes | CPU s per run | final team return [95% CI] | early | final captures per game |")
    print("|---|---|---|---|---|---|")
    for arm, r in res.items():
        f, e = r["final"], r["early"]
        print(f"| {arm} | {r['episodes']} | {r['cpu_s_per_run']:.0f} | {f[0]:.0f} [{f[1]:.0f}, {f[2]:.0f}] | "
              f"{e[0]:.0f} [{e[1]:.0f}, {e[2]:.0f}] | {r['captures_final']:.2f} |")
    print(f"final, alt minus budget (paired by seed): {diff[0]:.0f} [{diff[1]:.0f}, {diff[2]:.0f}]")
    print(json.dumps({"figure": args.figure, "variant": args.variant, "seeds": seeds, "base": base, "alt": alt, "arms": res,
                      "final_difference": diff}))
    if tmp is not None:
        tmp.cleanup()


if __name__ == "__main__":
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    main()
