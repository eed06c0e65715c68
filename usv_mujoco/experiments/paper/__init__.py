"""The paper's main job: ``reproduce`` (training, evaluation, report), ``report`` (the
markdown), ``ablations`` (one-switch variants and levers) and ``plots`` (its figures)."""
