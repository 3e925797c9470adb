"""The paper's experiments: what they are, running them, judging their claims, and writing the report.

Four packages, each importing only the ones before it:

- ``specs``: the experiments as data: the figures and their claims, the budgets, the shared prey's settings;
- ``running``: ``reproduce``: planning a figure's runs into run groups, training them here or on Ray, the
  results tree (which runs are finished), the shared prey and the scripted reference teams;
- ``judging``: the logged data read back, its statistics and intervals, plateaus, and every figure's verdicts;
- ``reporting``: the reproduction report, its record (verdicts.json), the plots and the sweep summaries.
"""
