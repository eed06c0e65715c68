"""The paper's main job: ``reproduce`` (training, evaluation, report), ``report`` and
``seeds_report`` (the markdown), ``ablations`` (one-switch variants and levers), ``records``
(a training run's records, ``seeds.json``) and ``plots`` (its figures)."""
