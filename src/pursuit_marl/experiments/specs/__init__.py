"""The experiments as data: one spec per figure of the paper (figures.py) and its shape (spec_types.py), the
claims' vocabulary (claims.py), the budgets (budgets.py), and the shared prey every figure run plays
(shared_prey.py). Nothing here trains or reads a run."""
