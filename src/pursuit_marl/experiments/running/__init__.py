"""``reproduce``: a figure's runs planned into run groups (plan.py) and trained, copied or skipped
(runner.py), one group in a process (execute.py), on local workers (local_pool.py) or on Ray
(ray_backend.py); the results tree's runs and their state (results_tree.py), each figure's experiment.json
(manifest.py), the progress lines (progress.py), the shared prey's training (prey_runs.py) and the
scripted reference teams on each run's evaluation games (reference_teams.py)."""
