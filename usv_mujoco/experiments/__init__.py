"""The application layer: the only place that knows both the suite and the learners.

A folder per job, imports pointing down the list: ``paper/`` (the main job: reproduce, report,
ablations, plots) and ``sweeps/`` (sensitivity studies) above ``runs/`` (rollouts, evaluation,
training, seeds, backends, pieces, replays), above ``methods/`` (the registry of methods with
their profiles and levers, and the policy loaders), above ``statistics`` (intervals and paired
tests).
"""
