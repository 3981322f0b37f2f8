"""ddmr_env.stats: bootstrap CIs, paired comparisons and the aggregate metrics of
Agarwal et al. (2021) state the facts they are documented to."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats as sps

from ddmr_env import stats

# Fewer resamples than the default keeps the file fast; the facts tested do not depend on it.
B = 1000


# --- mean_ci -------------------------------------------------------------------------------


def test_mean_ci_covers_known_mean_and_contains_sample_mean():
    x = np.random.default_rng(123).normal(loc=3.0, scale=2.0, size=2000)
    r = stats.mean_ci(x, n_resamples=B, seed=0)
    assert r["n"] == 2000
    assert r["mean"] == pytest.approx(float(np.mean(x)))
    assert r["lo"] < r["mean"] < r["hi"], r
    assert r["lo"] < 3.0 < r["hi"], f"95 % CI {r} misses the true mean 3.0"
    # width ~ 2 * 1.96 * sigma / sqrt(n) = 0.175
    assert 0.12 < r["hi"] - r["lo"] < 0.24, r


def test_mean_ci_narrows_as_n_grows():
    rng = np.random.default_rng(7)
    widths = []
    for n in (20, 200, 2000):
        r = stats.mean_ci(rng.normal(size=n), n_resamples=B, seed=0)
        widths.append(r["hi"] - r["lo"])
    assert widths[0] > widths[1] > widths[2], widths


def test_mean_ci_is_deterministic_by_seed():
    x = np.random.default_rng(1).exponential(size=50)
    assert stats.mean_ci(x, n_resamples=B, seed=5) == stats.mean_ci(x, n_resamples=B, seed=5)
    assert stats.mean_ci(x, n_resamples=B, seed=5) != stats.mean_ci(x, n_resamples=B, seed=6)


def test_mean_ci_drops_nan():
    x = np.array([1.0, np.nan, 2.0, 3.0, np.nan, 4.0])
    r = stats.mean_ci(x, n_resamples=B, seed=0)
    assert r["n"] == 4
    assert r["mean"] == pytest.approx(2.5)
    assert not math.isnan(r["lo"]) and not math.isnan(r["hi"])
    assert r == stats.mean_ci([1.0, 2.0, 3.0, 4.0], n_resamples=B, seed=0)


def test_mean_ci_degenerate_inputs():
    empty = stats.mean_ci([np.nan, np.nan])
    assert empty["n"] == 0 and all(math.isnan(empty[k]) for k in ("mean", "lo", "hi"))
    one = stats.mean_ci([np.nan, 2.5])
    assert one == {"mean": 2.5, "lo": 2.5, "hi": 2.5, "n": 1}
    const = stats.mean_ci([0.7] * 10)
    assert const["n"] == 10 and const["lo"] == const["hi"] == const["mean"]
    assert const["mean"] == pytest.approx(0.7)


# --- paired_difference ---------------------------------------------------------------------


def test_paired_difference_detects_constant_shift():
    b = np.random.default_rng(3).uniform(0.5, 2.0, size=30)
    a = b - 0.1
    r = stats.paired_difference(a, b, n_resamples=B, seed=0)
    assert r["n"] == 30
    assert r["mean"] == pytest.approx(-0.1)
    assert r["hi"] < 0.0, f"CI {r} should exclude 0"
    assert r["wins"] == 30 and r["losses"] == 0 and r["ties"] == 0
    assert r["p_value"] < 1e-3


def test_paired_difference_ci_contains_zero_without_real_difference():
    rng = np.random.default_rng(11)
    entry_difficulty = rng.uniform(0.0, 10.0, size=60)  # shared per-entry effect
    a = entry_difficulty + rng.normal(0.0, 0.2, size=60)
    b = entry_difficulty + rng.normal(0.0, 0.2, size=60)
    r = stats.paired_difference(a, b, n_resamples=B, seed=0)
    assert r["lo"] < 0.0 < r["hi"], r
    # pairing removes the entry effect: the CI is on the 0.2-noise scale, not the 10 scale
    assert r["hi"] - r["lo"] < 0.3, r
    assert r["wins"] + r["losses"] + r["ties"] == r["n"] == 60
    assert r["p_value"] > 0.05


def test_paired_difference_drops_nan_pairs_and_counts_ties():
    a = [1.0, 2.0, np.nan, 4.0, 5.0]
    b = [1.0, 3.0, 3.0, np.nan, 4.0]
    r = stats.paired_difference(a, b, n_resamples=B, seed=0)
    assert r["n"] == 3
    assert (r["wins"], r["losses"], r["ties"]) == (1, 1, 1)
    assert r["mean"] == pytest.approx(0.0)


def test_paired_difference_p_value_nan_when_all_zero_or_empty():
    assert math.isnan(stats.paired_difference([1.0, 2.0], [1.0, 2.0])["p_value"])
    assert math.isnan(stats.paired_difference([np.nan], [1.0])["p_value"])


def test_paired_difference_length_mismatch_names_both_lengths():
    with pytest.raises(ValueError) as exc:
        stats.paired_difference([1.0, 2.0, 3.0, 4.0, 5.0], [1.0, 2.0, 3.0])
    assert "5" in str(exc.value) and "3" in str(exc.value), str(exc.value)


# --- iqm -----------------------------------------------------------------------------------


def test_iqm_of_1_to_100_is_mean_of_26_to_75():
    # scipy.stats.trim_mean(x, 0.25) cuts int(0.25 * 100) = 25 values from each end.
    x = np.arange(1, 101, dtype=float)
    assert stats.iqm(x) == pytest.approx(np.mean(np.arange(26, 76)))
    assert stats.iqm(x) == pytest.approx(50.5)
    # order does not matter, and a 2-D (runs x tasks) matrix is flattened
    shuffled = np.random.default_rng(0).permutation(x)
    assert stats.iqm(shuffled.reshape(10, 10)) == pytest.approx(50.5)


def test_iqm_is_robust_to_an_outlier():
    x = np.random.default_rng(2).normal(1.0, 0.1, size=40)
    y = x.copy()
    y[0] = 1e6
    assert abs(stats.iqm(y) - stats.iqm(x)) < 0.05
    assert np.mean(y) > 1e4  # the plain mean is not


# --- stratified bootstrap ------------------------------------------------------------------


def _scores(seed=0, n_runs=5, n_tasks=12):
    rng = np.random.default_rng(seed)
    task_effect = rng.uniform(0.0, 5.0, size=n_tasks)
    return task_effect[None, :] + rng.normal(0.0, 1.0, size=(n_runs, n_tasks))


def test_stratified_bootstrap_ci_contains_point_and_is_deterministic():
    s = _scores()
    r = stats.stratified_bootstrap_ci(s, n_resamples=B, seed=0)
    assert r["point"] == pytest.approx(stats.iqm(s))
    assert r["lo"] < r["point"] < r["hi"], r
    assert r == stats.stratified_bootstrap_ci(s, n_resamples=B, seed=0)
    assert r != stats.stratified_bootstrap_ci(s, n_resamples=B, seed=1)


def test_stratified_bootstrap_resamples_within_tasks_independently():
    n_runs, n_tasks = 3, 8
    s = np.arange(n_tasks, dtype=float)[None, :] * 10.0 + np.arange(n_runs)[:, None]
    # every resampled entry of column j comes from column j ...
    off_task = stats.stratified_bootstrap_ci(
        s,
        statistic=lambda m: float(np.max(np.abs(m // 10 - np.arange(n_tasks)))),
        n_resamples=200,
        seed=0,
    )
    assert off_task["lo"] == off_task["hi"] == 0.0
    # ... and runs are drawn per task: resampled rows mix different original runs
    mixed = stats.stratified_bootstrap_ci(
        s,
        statistic=lambda m: float(np.mean(np.ptp(m % 10, axis=1) > 0)),
        n_resamples=200,
        seed=0,
    )
    assert mixed["point"] == 0.0 and mixed["lo"] > 0.5, mixed


def test_stratified_bootstrap_rejects_1d():
    with pytest.raises(ValueError, match="2-D"):
        stats.stratified_bootstrap_ci([1.0, 2.0, 3.0])


# --- probability of improvement ------------------------------------------------------------


def test_probability_of_improvement_extremes_and_direction():
    y = _scores(seed=4)
    x = y - 100.0  # strictly lower on every task
    assert stats.probability_of_improvement(x, y) == 1.0
    assert stats.probability_of_improvement(y, x) == 0.0
    assert stats.probability_of_improvement(y, y) == 0.5
    # higher is better: the same data, the opposite verdict
    assert stats.probability_of_improvement(x, y, lower_is_better=False) == 0.0
    assert stats.probability_of_improvement(y, x, lower_is_better=False) == 1.0


def test_probability_of_improvement_is_mann_whitney_u_over_nx_ny():
    rng = np.random.default_rng(9)
    x = rng.integers(0, 5, size=(4, 6)).astype(float)  # ties on purpose
    y = rng.integers(0, 5, size=(7, 6)).astype(float)
    # scipy's U1 for (y, x) counts pairs with y > x, i.e. x lower, ties 1/2
    u = sps.mannwhitneyu(y, x, axis=0, method="asymptotic").statistic
    expected = float(np.mean(u / (4 * 7)))
    assert stats.probability_of_improvement(x, y) == pytest.approx(expected)
    assert stats.probability_of_improvement(x, y) + stats.probability_of_improvement(y, x) == pytest.approx(1.0)


def test_probability_of_improvement_ci():
    y = _scores(seed=5)
    x = y - 0.5
    r = stats.probability_of_improvement_ci(x, y, n_resamples=B, seed=0)
    assert 0.5 < r["point"] < 1.0
    assert r["lo"] <= r["point"] <= r["hi"], r
    assert r["lo"] > 0.5, r
    assert r == stats.probability_of_improvement_ci(x, y, n_resamples=B, seed=0)


def test_probability_of_improvement_task_mismatch_raises():
    with pytest.raises(ValueError, match="tasks"):
        stats.probability_of_improvement(np.zeros((3, 4)), np.zeros((3, 5)))


# --- performance profiles ------------------------------------------------------------------


def test_performance_profile_monotone_with_0_and_1_at_extremes():
    s = _scores(seed=6)
    taus = np.linspace(s.min() - 1.0, s.max() + 1.0, 50)
    p = stats.performance_profile(s, taus)
    assert np.all(np.diff(p) >= 0.0)
    assert p[0] == 0.0 and p[-1] == 1.0
    assert stats.performance_profile(s, [np.median(s)])[0] == pytest.approx(0.5, abs=1 / s.size)
    q = stats.performance_profile(s, taus, lower_is_better=False)
    assert np.all(np.diff(q) <= 0.0)
    assert q[0] == 1.0 and q[-1] == 0.0


def test_performance_profile_ci_band_contains_point():
    s = _scores(seed=8)
    taus = np.linspace(s.min(), s.max(), 15)
    point, lo, hi = stats.performance_profile_ci(s, taus, n_resamples=B, seed=0)
    assert point.shape == lo.shape == hi.shape == (15,)
    np.testing.assert_allclose(point, stats.performance_profile(s, taus))
    assert np.all(lo <= point) and np.all(point <= hi)
    assert np.any(hi > lo)


def test_headroom_closed_is_the_share_of_the_paired_gap_and_resamples_entries():
    rng = np.random.default_rng(3)
    best = 1.0 + rng.random(200)
    bound = best - 0.5 - 0.1 * rng.random(200)
    half = best - 0.5 * (best - bound)  # closes exactly half on every entry
    r = stats.headroom_closed(best, half, bound, n_resamples=500)
    assert r["point"] == pytest.approx(0.5) and r["lo"] == pytest.approx(0.5) and r["hi"] == pytest.approx(0.5)
    assert stats.headroom_closed(best, bound, bound)["point"] == pytest.approx(1.0)
    assert stats.headroom_closed(best, best, bound)["point"] == 0.0
    worse = best + 0.2
    assert stats.headroom_closed(best, worse, bound)["point"] < 0
    noisy = half + 0.3 * rng.standard_normal(200)
    r = stats.headroom_closed(best, noisy, bound, n_resamples=500)
    assert r["lo"] < r["point"] < r["hi"] and r["lo"] < 0.5 < r["hi"] and r["n"] == 200
    # NaN triples are dropped; no headroom gives NaN; lengths must agree.
    best[0] = np.nan
    assert stats.headroom_closed(best, half, bound)["n"] == 199
    assert math.isnan(stats.headroom_closed(bound, bound, best)["point"])
    with pytest.raises(ValueError, match="same length"):
        stats.headroom_closed(best, half[:5], bound)
