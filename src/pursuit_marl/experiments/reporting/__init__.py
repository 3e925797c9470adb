"""The reproduction report (report.py assembles it): its first screen (findings.py), each figure's section
(figure_runs.py: what was run; figure_verdicts.py: what it shows), the sections on the whole results tree
(whole_tree.py: shared prey, deviations, budgets), the project's recipe beyond the paper (recipe_results.py),
the machine-readable record (verdicts_record.py), the plots (plots.py), the sweep summaries
(sweep_summaries.py) and the Markdown cells they share (markdown.py)."""
