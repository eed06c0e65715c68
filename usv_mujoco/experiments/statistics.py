"""Statistics of the reports: binomial intervals, paired tests, intervals of means."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence

import numpy as np

Z95 = 1.959963984540054
"""The two-sided 95% quantile of the standard normal."""
Interval = tuple[float, float]
"""A (low, high) interval; JSON holds it as a two-number list."""


def wilson_interval(successes: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval for a binomial proportion (95% by default)."""
    if n <= 0:
        raise ValueError(f"need at least one trial, got n={n}")
    if not 0 <= successes <= n:
        raise ValueError(f"successes must be in [0, {n}], got {successes}")
    p = successes / n
    denominator = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denominator
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denominator
    low = 0.0 if successes == 0 else max(0.0, centre - half)
    high = 1.0 if successes == n else min(1.0, centre + half)
    return low, high


def mcnemar_exact(first: Sequence[bool], second: Sequence[bool]) -> tuple[int, int, float]:
    """Exact two-sided McNemar test of paired outcomes on the same episodes.

    Returns (b, c, p): b episodes only ``first`` succeeded in, c only ``second``, and the
    probability of a split at least as uneven if both methods were equally good.
    """
    if len(first) != len(second):
        raise ValueError(f"paired outcomes differ in length: {len(first)} vs {len(second)}")
    b = sum(1 for x, y in zip(first, second, strict=True) if x and not y)
    c = sum(1 for x, y in zip(first, second, strict=True) if y and not x)
    n = b + c
    if n == 0:
        return b, c, 1.0
    tail = sum(math.comb(n, k) for k in range(min(b, c) + 1)) / 2**n  # exact integers
    return b, c, min(1.0, 2.0 * tail)


def mean_interval(values: Sequence[float]) -> Interval | None:
    """Normal 95% interval of a mean (None below two values)."""
    if len(values) < 2:
        return None
    x = np.asarray(values, dtype=float)
    half = Z95 * float(x.std(ddof=1)) / math.sqrt(len(x))
    return float(x.mean()) - half, float(x.mean()) + half


def bootstrap_mean_interval(values: Sequence[float], resamples: int = 10_000,
                            seed: int = 0) -> list[float] | None:
    """Percentile bootstrap 95% interval of a mean (None below two values); resampling is
    seeded, so the interval is reproducible."""
    if len(values) < 2:
        return None
    x = np.asarray(values, dtype=float)
    draws = np.random.default_rng(seed).integers(0, len(x), size=(resamples, len(x)))
    means = x[draws].mean(axis=1)
    return [float(np.quantile(means, 0.025)), float(np.quantile(means, 0.975))]


def interval_json(interval: Interval | None) -> list[float] | None:
    """``interval`` as JSON data (a list, or null)."""
    return None if interval is None else [interval[0], interval[1]]


def interval_from_json(data: Sequence[float] | None) -> Interval | None:
    """An interval from its JSON list (or null)."""
    return None if data is None else (float(data[0]), float(data[1]))


@dataclasses.dataclass(frozen=True)
class SeedSummary:
    """A metric over training seeds: each seed's value and, over the seeds that have one (None:
    no value, e.g. a path with no successful episode), their mean, standard deviation, range and
    95% bootstrap interval of the mean (None where too few have one)."""

    by_seed: dict[str, float | None]
    """Each training seed's value, by seed (as text, the JSON key)."""
    mean: float | None
    std: float | None
    min: float | None
    max: float | None
    ci95: Interval | None

    def to_json(self) -> dict[str, object]:
        """The summary as JSON data."""
        return {"by_seed": dict(self.by_seed), "mean": self.mean, "std": self.std,
                "min": self.min, "max": self.max, "ci95": interval_json(self.ci95)}

    @classmethod
    def from_json(cls, data: Mapping) -> SeedSummary:
        """The summary `to_json` wrote."""
        return cls(dict(data["by_seed"]), data["mean"], data["std"], data["min"], data["max"],
                   interval_from_json(data["ci95"]))


def seed_summary(by_seed: Mapping[str, float | None]) -> SeedSummary:
    """`SeedSummary` of a metric's value by training seed."""
    values = [float(v) for v in by_seed.values() if v is not None]
    ci95 = bootstrap_mean_interval(values)
    return SeedSummary(by_seed=dict(by_seed),
                       mean=float(np.mean(values)) if values else None,
                       std=float(np.std(values, ddof=1)) if len(values) > 1 else None,
                       min=min(values) if values else None, max=max(values) if values else None,
                       ci95=None if ci95 is None else (ci95[0], ci95[1]))


def paired_sign_flip(first: Sequence[float], second: Sequence[float]) -> float:
    """Exact two-sided sign-flip (permutation) test of paired differences, e.g. two methods'
    success over the same training seeds: the share of the 2^n sign patterns whose mean
    difference is at least as far from 0 as the observed one."""
    if len(first) != len(second) or not len(first):
        raise ValueError(f"need paired values of equal, non-zero length, got {len(first)} and "
                         f"{len(second)}")
    d = np.asarray(first, dtype=float) - np.asarray(second, dtype=float)
    n = len(d)
    signs = 1.0 - 2.0 * ((np.arange(2**n)[:, None] >> np.arange(n)) & 1)
    observed = abs(d.sum())
    return float(np.mean(np.abs(signs @ d) >= observed - 1e-12))


def pooled_mcnemar(first: Mapping[str, Sequence[bool]],
                   second: Mapping[str, Sequence[bool]]) -> tuple[int, int, float]:
    """`mcnemar_exact` over every (training seed, scene) pair: ``first[seed][i]`` and
    ``second[seed][i]`` are two methods' outcomes of seed ``seed`` on scene i. Paired by
    scene, pooled over the seeds (it tests these trained policies; the seed-paired
    `paired_sign_flip` tests the training method)."""
    if set(first) != set(second):
        raise ValueError(f"the seeds differ: {sorted(first)} vs {sorted(second)}")
    seeds = sorted(first)
    return mcnemar_exact([x for s in seeds for x in first[s]],
                         [x for s in seeds for x in second[s]])
