"""``--smoke``, the smallest setting of a benchmark script: seconds instead of minutes, nothing left behind.

Each script names its smoke setting as options (its ``SMOKE`` list); ``--smoke`` puts them before
the options given, so that an option given beside ``--smoke`` still wins. The figures a smoke run
prints mean nothing: it shows that the script runs on a fresh clone with its defaults (the paths
it reads exist, its options parse, its code runs), and tests/test_benchmarks_smoke.py runs every
script this way.
"""

from __future__ import annotations

import argparse
import sys


def parse_args(parser: argparse.ArgumentParser, smoke: list[str], argv: list[str] | None = None) -> argparse.Namespace:
    """``parser``'s arguments, with a ``--smoke`` option that stands for the options ``smoke``."""
    parser.add_argument("--smoke", action="store_true", help="the smallest setting, for a test that the script "
                                                             "runs (seconds): " + " ".join(smoke))
    argv = sys.argv[1:] if argv is None else list(argv)
    if "--smoke" in argv:
        argv = list(smoke) + argv
    return parser.parse_args(argv)
