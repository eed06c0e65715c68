"""The application layer: the only place that knows both the suite and the learners.

``registry`` (the one list of methods), ``loaders`` (building their policies), ``rollout``
(scene seeds, the episode loop), ``evaluation`` and
``statistics`` (Tables 3 and 4 with intervals and paired tests), ``training`` (training a
method, keeping its best-validated policy), ``backends`` (local pool or Ray), ``reproduce`` and
``report`` (the main job), ``replays`` and ``plots`` (trajectories), ``sweeps`` (sensitivity
studies).
"""
