"""The reports' statistics: Student's t, intervals over few seeds that cover, scene-paired
tests over a seeds x scenes table that hold their level where the pooled McNemar does not."""

import numpy as np
import pytest

from usv_mujoco.experiments.statistics import (
    crossed_difference,
    leave_one_seed_out,
    mcnemar_exact,
    scene_clustered,
    student_t_quantile,
    student_t_two_sided_p,
    t_interval,
)


def test_student_t_matches_its_tables():
    """Quantiles and tails of Student's t (scipy.stats.t's figures), whole and fractional
    degrees of freedom, far tails included."""
    assert student_t_quantile(0.95, 7) == pytest.approx(2.364624251592785, rel=1e-12)
    assert student_t_quantile(0.95, 1) == pytest.approx(12.706204736174694, rel=1e-12)
    assert student_t_quantile(0.95, 1e6) == pytest.approx(1.959966356814107, rel=1e-9)
    assert student_t_two_sided_p(2.364624251592785, 7) == pytest.approx(0.05, rel=1e-10)
    assert student_t_two_sided_p(1.0, 2.5) == pytest.approx(0.40406102727827364, rel=1e-12)
    assert student_t_two_sided_p(0.0, 7) == 1.0
    assert 0 < student_t_two_sided_p(40.0, 999) < 1e-200
    with pytest.raises(ValueError, match="degrees of freedom"):
        student_t_two_sided_p(1.0, 0)


def _coverage(x: np.ndarray, mean: float, rng: np.random.Generator) -> tuple[float, float]:
    """How often the t interval (the seed summaries' now) and the percentile bootstrap (theirs
    before: percentiles 2.5 and 97.5 of resampled means) of each row of ``x`` cover ``mean``;
    the first row's t interval is `t_interval`'s."""
    n = x.shape[1]
    half = student_t_quantile(0.95, n - 1) * x.std(axis=1, ddof=1) / np.sqrt(n)
    assert t_interval(x[0]) == pytest.approx((x[0].mean() - half[0], x[0].mean() + half[0]))
    t_covers = np.abs(x.mean(axis=1) - mean) <= half
    means = np.take_along_axis(x[:, None, :], rng.integers(0, n, (len(x), 1000, n)),
                               axis=2).mean(axis=2)
    low, high = np.quantile(means, [0.025, 0.975], axis=1)
    return float(t_covers.mean()), float(((low <= mean) & (mean <= high)).mean())


def test_t_interval_covers_at_eight_seeds_where_the_percentile_bootstrap_does_not():
    """At n = 8 (the training seeds), 95% intervals: the t interval covers the true mean 95%
    of the time for normal values and 93% for success rates skewed against 1 as the seeds'
    are (Beta(20, 2): mean 0.91, spread 6 points); the percentile bootstrap covers 88% for
    either."""
    rng = np.random.default_rng(8)
    t_normal, boot_normal = _coverage(rng.normal(0.9, 0.05, (2000, 8)), 0.9, rng)
    assert 0.935 <= t_normal <= 0.965 and boot_normal <= 0.9
    t_skewed, boot_skewed = _coverage(rng.beta(20.0, 2.0, (2000, 8)), 20 / 22, rng)
    assert t_skewed >= 0.915 and boot_skewed <= 0.9 and t_skewed - boot_skewed >= 0.03
    assert t_interval([0.5]) is None


def _tables(rng, seeds, scenes, seed_luck, scene_taste):
    """Two methods' outcomes, equally good on average: a scene's difficulty shared by both
    and by every seed, each (method, seed) its training luck, each (method, scene) a taste
    every seed shares."""
    difficulty = rng.normal(0.0, 1.0, scenes)
    out = []
    for _ in range(2):
        luck = rng.normal(0.0, seed_luck, (seeds, 1))
        taste = rng.normal(0.0, scene_taste, (1, scenes))
        noise = rng.normal(0.0, 0.5, (seeds, scenes))
        out.append((difficulty + luck + taste + noise + 0.8 > 0).astype(int))
    return out


def _rejections(rng, test, seed_luck, scene_taste, trials=300):
    hits = 0
    for _ in range(trials):
        a, b = _tables(rng, 8, 200, seed_luck, scene_taste)
        hits += test(a, b) < 0.05
    return hits / trials


def test_scene_paired_tests_hold_their_level_where_the_pooled_mcnemar_does_not():
    """With no difference between the methods, at 5%: where scenes suit one method for every
    seed, the scene-clustered test rejects about 5% of the time and the McNemar test pooled
    over the 8 x 200 pairs far more; where the seeds' training luck varies too, so does the
    two-way test over seeds and scenes, and the scene-clustered test (which takes these
    seeds as given) no longer holds for new seeds."""
    rng = np.random.default_rng(34)

    def pooled(a, b):
        return mcnemar_exact(a.ravel().tolist(), b.ravel().tolist())[2]

    def clustered(a, b):
        return scene_clustered(a, b).p

    def crossed(a, b):
        return crossed_difference(a, b).p

    assert _rejections(rng, clustered, 0.0, 0.5) <= 0.09
    assert _rejections(rng, pooled, 0.0, 0.5) >= 0.2
    assert _rejections(rng, crossed, 0.0, 0.5) <= 0.09
    assert _rejections(rng, crossed, 0.3, 0.5) <= 0.09
    assert _rejections(rng, clustered, 0.3, 0.5) >= 0.3


def test_scene_paired_figures_of_a_known_table():
    """The mean difference, and the clustered test's t over the scenes' mean differences."""
    a = np.array([[1, 1, 1, 0], [1, 1, 0, 0]])
    b = np.array([[0, 1, 1, 0], [1, 0, 0, 0]])
    clustered = scene_clustered(a, b)
    per_scene = (a - b).mean(axis=0)
    t = per_scene.mean() / (per_scene.std(ddof=1) / 2)
    assert clustered.mean_difference == crossed_difference(a, b).mean_difference == 0.25
    assert clustered.p == pytest.approx(student_t_two_sided_p(t, 3))
    assert clustered.df == 3
    assert scene_clustered(a, a).p == 1.0
    with pytest.raises(ValueError, match="one shape"):
        scene_clustered(a, b[:, :3])


def test_leave_one_seed_out_finds_the_seed_a_difference_rests_on():
    """The issue's case: PER-DDQN ahead over 8 seeds only through seed 3."""
    by_seed = dict(zip("01234567", [-17, 15, -56, -358, -40, 53, 123, -18], strict=True))
    ours = {s: 0.9 + d / 1000 for s, d in by_seed.items()}
    theirs = dict.fromkeys(by_seed, 0.9)
    left = {x.seed: x for x in leave_one_seed_out(ours, theirs)}
    assert left["3"].mean_difference == pytest.approx(60 / 7 / 1000)
    assert all(x.mean_difference < 0 for s, x in left.items() if s != "3")
    assert all(x.seed_paired_p >= 2 / 128 - 1e-12 for x in left.values())
