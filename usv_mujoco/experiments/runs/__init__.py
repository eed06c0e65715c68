"""Running methods: scene seeds and the episode loop (``rollout``), ``evaluation``, ``training``
a method and keeping its best-validated policy, ``seeds`` (a method over training seeds),
``backends`` (local pool or Ray), ``pieces`` (resumable units of work), ``replays``, and
``records`` (the results as frozen records, JSON only at the file boundary)."""
