"""What ``precision="bfloat16"`` costs on this CPU: torch's autocast kernels against the learners' own
emulation (learners/precision.py, ``Bfloat16Products``) and float32, timed in one run, alternating.

    OMP_NUM_THREADS=1 python benchmarks/bfloat16_arithmetic.py [--rounds 5] [--batch 256]

One DQN update of N=8 agents (the quick budget's batch of 256, the default MLP torso and duelling
head) on a pre-sampled batch, in three arms: ``float32``, ``autocast`` (``torch.autocast`` in
bfloat16: AMX or AVX512-BF16 kernels where the CPU has them, oneDNN's emulation where it does not)
and ``emulated`` (bfloat16 operands and results, float32 kernels). Prints updates per CPU-second of
each arm (the median over rounds) and the ratios of the per-round rates, and whether this CPU has
bfloat16 units: on one without, ``emulated / autocast`` is what the learners' choice buys.
"""

from __future__ import annotations

import argparse
import statistics
import sys
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).parent))  # benchmarks/ is not a package: its helpers by path
from _learner_bench import _CPU_RATES, _fill, _learner, _median_ratio, _timeit  # noqa: E402
from _smoke import parse_args  # noqa: E402
from pursuit_marl.learners import precision  # noqa: E402

SMOKE = ["--rounds", "1", "--batch", "32", "--min-time", "0.05"]


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--batch", type=int, default=256)
    ap.add_argument("--min-time", type=float, default=2.0, help="seconds each arm is timed for, per round")
    args = parse_args(ap, SMOKE, argv)
    units = precision.cpu_has_native_bfloat16()
    print(f"CPU bfloat16 units (amx_bf16 or avx512_bf16): {units}; learners use: "
          f"{precision.bfloat16_arithmetic(torch.device('cpu'))}; torch {torch.__version__}, "
          f"{torch.get_num_threads()} thread(s)")
    arms = {}
    for name, prec, units_claimed in (("float32", "float32", None), ("autocast", "bfloat16", True),
                                      ("emulated", "bfloat16", False)):
        learner = _learner(8, 16, args.batch, precision=prec)
        _fill(learner, 200)
        arms[name] = (learner, learner.memory.sample(args.batch), units_claimed)
    rates: dict[str, list[float]] = {name: [] for name in arms}
    real = precision._cpu_bfloat16_units
    try:
        for _ in range(args.rounds):
            for name, (learner, batch, claimed) in arms.items():
                # the learner asks for its arithmetic on every update: claim the units this arm is about
                precision._cpu_bfloat16_units = (lambda c=claimed: c) if claimed is not None else real
                _timeit(lambda: learner.update(batch), args.min_time)
                rates[name].append(_CPU_RATES[-1])
    finally:
        precision._cpu_bfloat16_units = real
    for name, r in rates.items():
        print(f"{name:>9}: {statistics.median(r):8.1f} updates per CPU-second")
    print(f"emulated / autocast: {_median_ratio(rates['emulated'], rates['autocast']):.2f}x   "
          f"emulated / float32: {_median_ratio(rates['emulated'], rates['float32']):.2f}x   "
          f"autocast / float32: {_median_ratio(rates['autocast'], rates['float32']):.2f}x")


if __name__ == "__main__":
    main()
