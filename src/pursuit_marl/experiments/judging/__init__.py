"""The claims judged from the logged data: runs read back and their statistics (run_statistics.py), t and
bootstrap intervals, p-values and Holm (inference.py), whether a run has stopped rising (plateau.py), the
verdicts (verdicts.py), every figure's outcomes computed once (outcomes.py), and how the runs' settings
deviate from the paper's (deviations.py)."""
