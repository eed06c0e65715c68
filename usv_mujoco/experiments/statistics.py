"""Statistics of the reports: binomial intervals, paired tests, intervals of means.

Over training seeds there are few values (8): a mean's interval is Student's t interval
(`t_interval`), not a percentile bootstrap. At n = 8 the bootstrap's resampled means spread by
``sqrt((n-1)/n)`` of the standard error and are cut near the normal's 1.96 where t with 7
degrees of freedom needs 2.36, so a nominal 95% covers about 88%; the t interval covers 95%
for normal values and 93% for rates skewed against 1 like the seeds'
(``tests/test_statistics.py`` simulates both). Two methods evaluated per seed on the same
scenes give a seeds x scenes table of paired outcomes whose scenes are shared by every seed:
`crossed_difference` takes both seeds and scenes as drawn at random (a two-way random-effects
analysis, the subjects x items analysis of psycholinguistics), `scene_clustered` the seeds as
given and each scene's row of outcomes as one draw. A McNemar test pooled over the seeds x
scenes pairs counts a scene once per seed as if the seeds met different scenes, so its
p-values come out far too small wherever a scene suits one method for every seed, or one
seed's training luck decides; a McNemar test per seed combined over seeds (Fisher, Stouffer)
would assume the same independence of the seeds' tests, so neither is used.
"""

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


def _beta_fraction(a: float, b: float, x: float) -> float:
    """The continued fraction of the regularized incomplete beta function (modified Lentz)."""
    tiny, c, d = 1e-300, 1.0, 1.0 - (a + b) * x / (a + 1.0)
    d = 1.0 / (d if abs(d) > tiny else tiny)
    h = d
    for m in range(1, 10_000):
        for numerator in (m * (b - m) * x / ((a + 2 * m - 1) * (a + 2 * m)),
                          -(a + m) * (a + b + m) * x / ((a + 2 * m) * (a + 2 * m + 1))):
            d = 1.0 + numerator * d
            d = 1.0 / (d if abs(d) > tiny else tiny)
            c = 1.0 + numerator / c
            c = c if abs(c) > tiny else tiny
            h *= d * c
        if abs(d * c - 1.0) < 1e-15:
            return h
    raise ArithmeticError(f"incomplete beta fraction did not converge (a={a}, b={b}, x={x})")


def _incomplete_beta(a: float, b: float, x: float) -> float:
    """The regularized incomplete beta function I_x(a, b), 0 <= x <= 1."""
    if x <= 0.0 or x >= 1.0:
        return 0.0 if x <= 0.0 else 1.0
    front = math.exp(math.lgamma(a + b) - math.lgamma(a) - math.lgamma(b)
                     + a * math.log(x) + b * math.log1p(-x))
    if x < (a + 1.0) / (a + b + 2.0):
        return front * _beta_fraction(a, b, x) / a
    return 1.0 - front * _beta_fraction(b, a, 1.0 - x) / b


def student_t_two_sided_p(t: float, df: float) -> float:
    """P(|T| >= |t|) for Student's t with ``df`` (> 0, not necessarily whole) degrees of
    freedom."""
    if not df > 0:
        raise ValueError(f"degrees of freedom must be > 0, got {df}")
    return _incomplete_beta(df / 2.0, 0.5, df / (df + t * t))


def student_t_quantile(level: float, df: float) -> float:
    """The t with P(|T| <= t) = ``level`` (two-sided, e.g. 0.95), by bisection."""
    if not 0.0 < level < 1.0:
        raise ValueError(f"level must be in (0, 1), got {level}")
    low, high = 0.0, 1.0
    while student_t_two_sided_p(high, df) > 1.0 - level:
        high *= 2.0
    while high - low > 1e-14 * high:
        middle = (low + high) / 2.0
        low, high = (middle, high) if student_t_two_sided_p(middle, df) > 1.0 - level else (
            low, middle)
    return (low + high) / 2.0


def t_interval(values: Sequence[float], level: float = 0.95) -> Interval | None:
    """Student's t interval of a mean (None below two values): what 8 training seeds'
    values support (see the module's docstring for the bootstrap it replaces)."""
    if len(values) < 2:
        return None
    x = np.asarray(values, dtype=float)
    half = (student_t_quantile(level, len(x) - 1) * float(x.std(ddof=1))
            / math.sqrt(len(x)))
    return float(x.mean()) - half, float(x.mean()) + half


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
    95% t interval of the mean (None where too few have one). The figures besides ``by_seed``
    are `seed_summary`'s of it: reading a record recomputes them, so an older record's
    intervals read as this module makes them."""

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
        """The summary of the ``by_seed`` values `to_json` wrote (the rest recomputed)."""
        return seed_summary(dict(data["by_seed"]))


def seed_summary(by_seed: Mapping[str, float | None]) -> SeedSummary:
    """`SeedSummary` of a metric's value by training seed."""
    values = [float(v) for v in by_seed.values() if v is not None]
    return SeedSummary(by_seed=dict(by_seed),
                       mean=float(np.mean(values)) if values else None,
                       std=float(np.std(values, ddof=1)) if len(values) > 1 else None,
                       min=min(values) if values else None, max=max(values) if values else None,
                       ci95=t_interval(values))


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


@dataclasses.dataclass(frozen=True)
class PairedDifference:
    """The mean difference of two methods' paired outcomes over a seeds x scenes table, with
    its 95% interval and two-sided p (Student's t with ``df`` degrees of freedom)."""

    mean_difference: float
    ci95: Interval
    p: float
    df: float

    def to_json(self) -> dict[str, object]:
        """The figures as JSON data (the interval as a list)."""
        return {"mean_difference": self.mean_difference, "ci95": interval_json(self.ci95),
                "p": self.p, "df": self.df}

    @classmethod
    def from_json(cls, data: Mapping) -> PairedDifference:
        """The figures `to_json` wrote."""
        return cls(data["mean_difference"], interval_from_json(data["ci95"]), data["p"],
                   data["df"])


def _outcome_differences(first: Sequence[Sequence[float]],
                         second: Sequence[Sequence[float]]) -> np.ndarray:
    """``first - second`` as a seeds x scenes array (row s: seed s's outcome on each scene)."""
    a, b = np.asarray(first, dtype=float), np.asarray(second, dtype=float)
    if a.shape != b.shape or a.ndim != 2 or min(a.shape) < 2:
        raise ValueError(f"need two seeds x scenes tables of one shape, at least 2 x 2; got "
                         f"{a.shape} and {b.shape}")
    return a - b


def _t_difference(mean: float, variance: float, df: float) -> PairedDifference:
    if variance <= 0.0:  # every difference alike: no spread to test against
        return PairedDifference(mean, (mean, mean), 1.0 if mean == 0 else 0.0, df)
    half = student_t_quantile(0.95, df) * math.sqrt(variance)
    return PairedDifference(mean, (mean - half, mean + half),
                            student_t_two_sided_p(mean / math.sqrt(variance), df), df)


def _mean_squares(d: np.ndarray) -> tuple[float, float, float]:
    """The two-way table's mean squares: between seeds, between scenes, residual."""
    seeds, scenes = d.shape
    grand, by_seed, by_scene = d.mean(), d.mean(axis=1), d.mean(axis=0)
    residual = d - by_seed[:, None] - by_scene[None, :] + grand
    return (scenes * float(((by_seed - grand) ** 2).sum()) / (seeds - 1),
            seeds * float(((by_scene - grand) ** 2).sum()) / (scenes - 1),
            float((residual ** 2).sum()) / ((seeds - 1) * (scenes - 1)))


def crossed_difference(first: Sequence[Sequence[float]],
                       second: Sequence[Sequence[float]]) -> PairedDifference:
    """Is the training method better, on scenes at large: ``first[s][i]`` and
    ``second[s][i]`` are two methods' outcomes (1 solved, 0 not) of training seed s on scene
    i, every seed on the same scenes. Seeds and scenes are both random draws (two-way random
    effects, no interaction replicate): the mean difference's variance is
    (MS_seeds + MS_scenes - MS_residual) / (seeds x scenes), not less than either mean square
    alone over the same count (each of those leaves one source out, so the larger is a floor),
    with Satterthwaite's degrees of freedom for the combination used. Dominated by the spread
    over seeds when seeds are few, as it should be."""
    d = _outcome_differences(first, second)
    seeds, scenes = d.shape
    a, b, e = _mean_squares(d)
    dfs = (seeds - 1, scenes - 1, (seeds - 1) * (scenes - 1))
    terms = max(((a, b, -e), (a, 0.0, 0.0), (0.0, b, 0.0)), key=sum)
    combined = sum(terms)
    df = (combined ** 2 / sum(t * t / f for t, f in zip(terms, dfs, strict=True) if t)
          if combined > 0 else 1.0)
    return _t_difference(float(d.mean()), combined / (seeds * scenes), df)


def scene_clustered(first: Sequence[Sequence[float]],
                    second: Sequence[Sequence[float]]) -> PairedDifference:
    """Are these trained policies better, on scenes at large: the seeds as given (these
    policies), each scene's mean difference over the seeds one draw (t over the scenes). The
    seeds' outcomes on a scene stay together, so a scene that every seed finds hard counts
    once, not once per seed as in a McNemar test pooled over seeds x scenes."""
    d = _outcome_differences(first, second)
    per_scene = d.mean(axis=0)
    return _t_difference(float(per_scene.mean()),
                         float(per_scene.var(ddof=1)) / len(per_scene), len(per_scene) - 1)


@dataclasses.dataclass(frozen=True)
class LeftOut:
    """A seed-paired comparison without one training seed."""

    seed: str
    mean_difference: float
    """Mean over the other seeds of the first method's value minus the second's."""
    seed_paired_p: float
    """Exact sign-flip p over the other seeds."""


def leave_one_seed_out(first: Mapping[str, float],
                       second: Mapping[str, float]) -> list[LeftOut]:
    """The seed-paired comparison of two methods' values by seed, once without each seed:
    whether a difference rests on one seed. With 7 seeds the smallest p is 2/128."""
    if set(first) != set(second) or len(first) < 3:
        raise ValueError(f"need the same 3 or more seeds, got {sorted(first)} and "
                         f"{sorted(second)}")
    out = []
    for left in first:
        kept = [s for s in first if s != left]
        a, b = [first[s] for s in kept], [second[s] for s in kept]
        out.append(LeftOut(left, float(np.mean(np.subtract(a, b))), paired_sign_flip(a, b)))
    return out
