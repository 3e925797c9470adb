"""What a checkpoint costs at the quick budget: its time beside the episodes it covers, and its size.

Trains the first episodes of quick-budget runs (one run each, as `reproduce` configures them, against
scripted fleeing prey so that no prey artifact is needed) with a checkpoint every
``--every`` episodes, and times each checkpoint write (the network state and the replay files that
make a resume exact) beside the training time of the episodes since the last one, in the same process.
Prints one row per checkpoint and a JSON line.

    OMP_NUM_THREADS=1 python benchmarks/checkpoint_cost.py --episodes 24 --every 4

``--set FIELD=VALUE`` changes a training setting or world field of every run (``--smoke``: two episodes of
one run in 2 worlds of 10-step games).
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))  # benchmarks/ is not a package: its helpers by path
from _smoke import parse_args  # noqa: E402
from pursuit_marl.experiments.specs.figures import BUDGETS, run_config, spec_for  # noqa: E402
from pursuit_marl.training import run as run_module  # noqa: E402
from pursuit_marl.training.checkpoint import CHECKPOINTS_DIR, REPLAY_DIR  # noqa: E402
from pursuit_marl.training.config_options import apply_settings  # noqa: E402

SMOKE = ["--episodes", "2", "--every", "1", "--runs", "fig4/graded", "--set", "max_steps=10", "--set", "num_envs=2",
         "--set", "updates_per_episode=1"]


def _size(path: Path) -> int:
    return sum(p.stat().st_size for p in path.rglob("*") if p.is_file())


def measure(figure: str, variant: str, episodes: int, every: int, settings: list[str] = ()) -> list[dict]:
    fig = spec_for(figure)
    var = next(v for v in fig.variants if v.name == variant)
    config = run_config(fig, var, BUDGETS["quick"], 0).replace(episodes=episodes, checkpoint_every=every,
                                                               eval_points=0, prey="flee", prey_checkpoint=None,
                                                               eval_prey=None, progress=False)
    config = apply_settings(config, list(settings))
    rows, marks = [], {"t": time.perf_counter()}
    original = run_module._Recorder.checkpoint

    def timed(self, episodes_done: int) -> None:
        t0 = time.perf_counter()
        original(self, episodes_done)
        t1 = time.perf_counter()
        ckpt = self.run.out / CHECKPOINTS_DIR
        latest = ckpt / (ckpt / "latest").read_text().strip()
        replay = sorted((ckpt / REPLAY_DIR).glob(f"*-ep-{episodes_done:06d}-*.safetensors"))
        rows.append({"figure": f"{figure}/{variant}", "episode": episodes_done, "checkpoint_s": t1 - t0,
                     "episodes_s": t0 - marks["t"], "state_bytes": _size(latest),
                     "replay_file_bytes": sum(p.stat().st_size for p in replay),
                     "replay_kind": ",".join(p.stem.rsplit("-", 1)[1] for p in replay),
                     "replay_dir_bytes": _size(ckpt / REPLAY_DIR)})
        marks["t"] = time.perf_counter()

    run_module._Recorder.checkpoint = timed
    try:
        with tempfile.TemporaryDirectory() as tmp:
            marks["t"] = time.perf_counter()
            run_module.train(config, Path(tmp) / "run")
    finally:
        run_module._Recorder.checkpoint = original
    return rows


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--episodes", type=int, default=24)
    p.add_argument("--every", type=int, default=4)
    p.add_argument("--runs", default="fig4/graded,fig11/drqn,ctde/mappo",
                   help="figure/variant pairs, comma-separated")
    p.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE",
                   help="a training setting or world field of every run (repeatable)")
    args = parse_args(p, SMOKE, argv)
    out = []
    print(f"{'run':<18} {'ep':>4} {'ckpt s':>7} {'episodes s':>10} {'share':>6} {'state MB':>8} "
          f"{'replay file MB':>14} {'kind':>6} {'replay dir MB':>13}")
    for pair in args.runs.split(","):
        figure, variant = pair.split("/")
        for r in measure(figure, variant, args.episodes, args.every, args.set):
            share = r["checkpoint_s"] / (r["checkpoint_s"] + r["episodes_s"])
            print(f"{r['figure']:<18} {r['episode']:>4} {r['checkpoint_s']:>7.3f} {r['episodes_s']:>10.1f} "
                  f"{share:>6.1%} {r['state_bytes'] / 1e6:>8.2f} {r['replay_file_bytes'] / 1e6:>14.2f} "
                  f"{r['replay_kind'] or '-':>6} {r['replay_dir_bytes'] / 1e6:>13.2f}", flush=True)
            out.append(r)
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
