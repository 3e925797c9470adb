"""Training settings against each other at the same CPU budget, judged as a user judges a run: its end.

Each ``--arm NAME:SETTINGS`` (SETTINGS: space-separated FIELD=VALUE, read as ``train``'s options read
them; an arm without settings is the world's quick schedule) trains the seeds of ``--seeds`` as one run
group for ``--cpu-minutes`` each (benchmarks/final_vs_greedy.py), one arm after the other in this
process, and judges every final checkpoint greedily on the same fixed games against each opponent,
beside the scripted greedy predators. Then, per opponent, one row per arm: the episodes its runs played,
the learned team's mean return per game over seeds with the 95% CI *across seeds* (seeds differ far more
than games do), greedy's, the seeds whose final checkpoint beats greedy, and the arm's mean against the
first arm's with its CI across seeds (paired by seed: the same games and prey seeds), and the arm's
teams again with greedy's random walk wherever a predator sees no prey (final_vs_greedy's WalkWhenBlind).

    OMP_NUM_THREADS=1 python benchmarks/schedule_ab.py --world paper-20x20-8v2 --cpu-minutes 5 --seeds 0,1 \\
        --arm "quick:" --arm "small:hidden=64,64 episodes=150"

With ``--workers N`` up to N arms train at once, one process each (both sides of the comparison timed
in the same run on a 2-core machine); each arm's printout is held and printed in the arms' order.
Runs are written to ``--out/<arm>`` and resumed or judged again when there. The LAST line is JSON:
{opponent: {arm: {"settings", "episodes", "learned", "learned_ci95", "greedy", "beat_greedy",
"against_first", "against_first_ci95", "walk_when_blind", "walk_when_blind_ci95"}}}.
``--smoke`` compares two arms of one tiny episode of one seed on 4 games (seconds).
"""

from __future__ import annotations

import argparse
import contextlib
import importlib.util
import io
import json
import multiprocessing
import sys
import tempfile
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).parent))  # benchmarks/ is not a package: its helpers by path
from _smoke import parse_args  # noqa: E402
from pursuit_marl.training.metrics import mean_ci95, paired_difference  # noqa: E402

_TINY = "max_steps=10 num_envs=2 updates_per_episode=1 episodes=1"
SMOKE = ["--world", "paper-15x15-4v1", "--seeds", "0", "--games", "4", "--prey", "flee", "--arm", f"base:{_TINY}",
         "--arm", f"small:{_TINY} hidden=16"]


def _final_vs_greedy():
    spec = importlib.util.spec_from_file_location("final_vs_greedy", Path(__file__).with_name("final_vs_greedy.py"))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def parse_arm(text: str) -> tuple[str, list[str]]:
    name, sep, settings = text.partition(":")
    if not sep or not name.strip() or "/" in name:
        raise SystemExit(f"schedule_ab: error: --arm takes NAME:FIELD=VALUE ..., got {text!r}")
    return name.strip(), settings.split()


def run_arms(fvg, argvs: dict[str, list[str]], workers: int) -> dict[str, dict | None]:
    """``fvg.run`` on every arm's argv, up to ``workers`` at once (forked processes: this file is loaded by path,
    not imported, so nothing of it can be pickled); each arm's printout is printed whole, in the arms' order."""
    def one(argv: list[str], conn) -> None:
        out = io.StringIO()
        with contextlib.redirect_stdout(out):
            result = fvg.run(argv)
        conn.send((result, out.getvalue()))
        conn.close()

    names, results, running = list(argvs), {}, {}
    pending = list(names)
    context = multiprocessing.get_context("fork")
    while pending or running:
        while pending and len(running) < max(1, workers):
            name = pending.pop(0)
            receive, send = context.Pipe(duplex=False)
            process = context.Process(target=one, args=(argvs[name], send))
            process.start()
            send.close()
            running[name] = (process, receive)
        name = next(n for n in names if n in running)  # the first unfinished arm, so printouts keep their order
        process, receive = running.pop(name)
        try:
            results[name], text = receive.recv()
        except EOFError:  # the process died before it could answer (killed, out of memory)
            results[name], text = None, ""
            print(f"schedule_ab: error: arm {name!r} ended without a result (exit code {process.exitcode})",
                  file=sys.stderr)
        process.join()
        print(text, end="")
    return {name: results[name] for name in names}


def compare(arms: dict[str, dict]) -> dict[str, dict]:
    """Per opponent and arm: the across-seed summary, and the arm against the first one, paired by seed."""
    first = next(iter(arms.values()))
    out: dict[str, dict] = {}
    for opponent in first["result"]["opponents"]:
        out[opponent] = {}
        base = {r["seed"]: r["learned"] for r in first["result"]["opponents"][opponent]["seeds"]}
        for name, arm in arms.items():
            rows = arm["result"]["opponents"][opponent]["seeds"]
            learned = mean_ci95([r["learned"] for r in rows])
            paired = paired_difference([r["learned"] for r in rows], [base[r["seed"]] for r in rows])
            walk = mean_ci95([r["walk_when_blind"] for r in rows])
            out[opponent][name] = {
                "settings": arm["settings"], "episodes": [r["episodes"] for r in rows], "learned": learned[0],
                "learned_ci95": [learned[1], learned[2]], "greedy": sum(r["greedy"] for r in rows) / len(rows),
                "beat_greedy": f"{sum(r['beats_greedy'] for r in rows)} of {len(rows)}",
                "against_first": paired.mean, "against_first_ci95": list(paired.ci95),
                "walk_when_blind": walk[0], "walk_when_blind_ci95": [walk[1], walk[2]]}
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--world", default="paper-20x20-8v2")
    p.add_argument("--cpu-minutes", type=float, default=5.0)
    p.add_argument("--seeds", default="0,1")
    p.add_argument("--games", type=int, default=500)
    p.add_argument("--prey", default="flee,trained")
    p.add_argument("--prey-dir", default=None)
    p.add_argument("--out", default=None, help="where each arm's runs are written (default runs/schedule_ab; with "
                                               "--smoke a temporary folder)")
    p.add_argument("--arm", action="append", default=[], help="NAME:FIELD=VALUE ... (repeat; the first is the base)")
    p.add_argument("--workers", type=int, default=1, help="arms trained at once, one process each (default 1)")
    args = parse_args(p, SMOKE, argv)
    if not args.arm:
        raise SystemExit("schedule_ab: error: give the arms to compare: --arm NAME:FIELD=VALUE ... (repeat; the "
                         "first is the base), or --smoke")
    if args.workers < 1:
        raise SystemExit(f"schedule_ab: error: --workers must be >= 1, got {args.workers}")
    with tempfile.TemporaryDirectory() as scratch:
        out = Path(args.out or (scratch if args.smoke else "runs/schedule_ab"))
        return run(args, out)


def run(args, out: Path) -> int:
    fvg = _final_vs_greedy()
    settings_of = dict(parse_arm(text) for text in args.arm)
    if len(settings_of) < len(args.arm):
        raise SystemExit("schedule_ab: error: two arms have the same NAME; give each --arm its own")
    argvs = {name: ["--world", args.world, "--cpu-minutes", str(args.cpu_minutes), "--seeds", args.seeds,
                    "--games", str(args.games), "--prey", args.prey, "--out", str(out / name),
                    *(["--prey-dir", args.prey_dir] if args.prey_dir else []),
                    *[x for s in settings for x in ("--set", s)]]
             for name, settings in settings_of.items()}
    if args.workers == 1:
        results = {}
        for name, argv_arm in argvs.items():
            results[name] = fvg.run(argv_arm)
            if results[name] is None:
                return 2
    else:
        results = run_arms(fvg, argvs, args.workers)
    if any(r is None for r in results.values()):
        return 2
    arms = {name: {"settings": " ".join(settings_of[name]), "result": results[name]} for name in argvs}
    table = compare(arms)
    first = next(iter(arms))
    for opponent, rows in table.items():
        print(f"\n{args.world}, {args.cpu_minutes:g} CPU-minutes per seed, seeds {args.seeds}, {args.games} games "
              f"against {fvg.PREY_NAMES[opponent]}; CIs across seeds")
        print(f"{'arm':<14} {'episodes':<14} {'learned [95% CI]':<24} {'greedy':>7}  beat greedy  "
              f"against {first} [95% CI]   with greedy's walk when blind [95% CI]")
        for name, r in rows.items():
            lo, hi = r["learned_ci95"]
            dlo, dhi = r["against_first_ci95"]
            print(f"{name:<14} {','.join(map(str, r['episodes'])):<14} {r['learned']:7.1f} [{lo:7.1f}, {hi:7.1f}] "
                  f"{r['greedy']:7.1f}  {r['beat_greedy']:<11}  {r['against_first']:+7.1f} [{dlo:+.1f}, {dhi:+.1f}]   "
                  f"{r['walk_when_blind']:7.1f} [{r['walk_when_blind_ci95'][0]:.1f}, {r['walk_when_blind_ci95'][1]:.1f}]")
        print("settings: " + "; ".join(f"{n}: {r['settings'] or 'the quick schedule'}" for n, r in rows.items()))
    print(json.dumps(table))
    return 0


if __name__ == "__main__":
    torch.set_num_threads(1)
    sys.exit(main())
