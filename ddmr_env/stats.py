"""``ddmr_env.stats``: uncertainty-aware comparison of controllers / policies over a suite.

Pure Python on numpy and scipy. Every resampling function is deterministic given
``seed`` (an int, ``None`` or a `numpy.random.Generator`, passed to
`numpy.random.default_rng`).

Two kinds of data appear here:

* **per-entry values** (1-D): one number per suite entry, e.g. the RMSE of one method on
  each scenario of a frozen suite -> [`mean_ci`][ddmr_env.stats.mean_ci], [`paired_difference`][ddmr_env.stats.paired_difference];
* **score matrices** (2-D, ``n_runs x n_tasks``): runs are independent training seeds,
  tasks are suite entries -> [`iqm`][ddmr_env.stats.iqm], [`stratified_bootstrap_ci`][ddmr_env.stats.stratified_bootstrap_ci],
  [`probability_of_improvement`][ddmr_env.stats.probability_of_improvement], [`performance_profile`][ddmr_env.stats.performance_profile].

The interquartile mean, the stratified bootstrap, the probability of improvement and
performance profiles follow

    R. Agarwal, M. Schwarzer, P. S. Castro, A. Courville, M. G. Bellemare,
    "Deep Reinforcement Learning at the Edge of the Statistical Precipice",
    NeurIPS 2021 (arXiv:2108.13264).

The implementations below are written directly on numpy / scipy (no rliable code).
"""

from __future__ import annotations

import inspect
import math
import warnings
from typing import Any, Callable, Dict, Sequence, Tuple, Union

import numpy as np
from scipy import stats as _sps

__all__ = [
    "headroom_closed",
    "mean_ci",
    "paired_difference",
    "iqm",
    "stratified_bootstrap_ci",
    "probability_of_improvement",
    "probability_of_improvement_ci",
    "performance_profile",
    "performance_profile_ci",
]

SeedLike = Union[None, int, np.random.Generator]

#: scipy >= 1.15 calls the bootstrap's randomness ``rng``; older versions ``random_state``.
_BOOTSTRAP_RNG_KW = "rng" if "rng" in inspect.signature(_sps.bootstrap).parameters else "random_state"

#: Upper bound on the floats one vectorised ``scipy.stats.bootstrap`` batch materialises.
_BOOTSTRAP_BATCH_FLOATS = 4_000_000


# --- helpers -------------------------------------------------------------------------------


def _check_confidence(confidence: float) -> float:
    confidence = float(confidence)
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence must be in (0, 1), got {confidence}")
    return confidence


def _check_n_resamples(n_resamples: int) -> int:
    n = int(n_resamples)
    if n < 1:
        raise ValueError(f"n_resamples must be >= 1, got {n_resamples}")
    return n


def _as_matrix(scores: Any, name: str = "scores") -> np.ndarray:
    arr = np.asarray(scores, dtype=float)
    if arr.ndim != 2:
        raise ValueError(f"{name} must be a 2-D array (n_runs x n_tasks), got shape {arr.shape}")
    if arr.shape[0] < 1 or arr.shape[1] < 1:
        raise ValueError(f"{name} must have at least one run and one task, got shape {arr.shape}")
    return arr


def _percentile_interval(samples: np.ndarray, confidence: float) -> Tuple[np.ndarray, np.ndarray]:
    """Percentile interval over axis 0 of the bootstrap distribution ``samples``."""
    alpha = 1.0 - confidence
    lo, hi = np.percentile(samples, [100.0 * alpha / 2.0, 100.0 * (1.0 - alpha / 2.0)], axis=0)
    return lo, hi


def _stratified_resample(scores: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """One stratified bootstrap resample: within each task (column), ``n_runs`` runs
    drawn with replacement, independently of the other tasks."""
    n_runs, n_tasks = scores.shape
    idx = rng.integers(0, n_runs, size=(n_runs, n_tasks))
    return scores[idx, np.arange(n_tasks)]


# --- 1-D: per-entry values -----------------------------------------------------------------


def mean_ci(
    values: Any,
    confidence: float = 0.95,
    n_resamples: int = 2000,
    seed: SeedLike = 0,
) -> Dict[str, float]:
    """Mean of ``values`` with a bootstrap confidence interval.

    NaN values are dropped first. The interval is `scipy.stats.bootstrap`'s
    bias-corrected and accelerated (``"BCa"``) interval of the mean; when BCa is
    undefined (NaN, e.g. for degenerate data) the ``"percentile"`` interval is used.

    Edge cases: ``n == 0`` -> ``mean``, ``lo``, ``hi`` all NaN; ``n == 1`` or all values
    equal -> ``lo == hi == mean``.

    Returns ``{"mean", "lo", "hi", "n"}`` (floats, ``n`` an int).
    """
    confidence = _check_confidence(confidence)
    n_resamples = _check_n_resamples(n_resamples)
    x = np.asarray(values, dtype=float).ravel()
    x = x[~np.isnan(x)]
    n = int(x.size)
    if n == 0:
        return {"mean": math.nan, "lo": math.nan, "hi": math.nan, "n": 0}
    mean = float(np.mean(x))
    if n == 1 or np.all(x == x[0]):
        return {"mean": mean, "lo": mean, "hi": mean, "n": n}

    rng = np.random.default_rng(seed)
    batch = max(1, min(n_resamples, _BOOTSTRAP_BATCH_FLOATS // n))
    lo = hi = math.nan
    for method in ("BCa", "percentile"):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", _sps.DegenerateDataWarning)
            warnings.simplefilter("ignore", RuntimeWarning)
            res = _sps.bootstrap(
                (x,),
                np.mean,
                n_resamples=n_resamples,
                batch=batch,
                vectorized=True,
                axis=-1,
                confidence_level=confidence,
                method=method,
                **{_BOOTSTRAP_RNG_KW: rng},
            )
        lo = float(res.confidence_interval.low)
        hi = float(res.confidence_interval.high)
        if not (math.isnan(lo) or math.isnan(hi)):
            break
    if math.isnan(lo) or math.isnan(hi):
        lo = hi = mean
    return {"mean": mean, "lo": lo, "hi": hi, "n": n}


def paired_difference(
    a: Any,
    b: Any,
    confidence: float = 0.95,
    n_resamples: int = 2000,
    seed: SeedLike = 0,
) -> Dict[str, float]:
    """Paired comparison of two methods evaluated on the SAME suite entries.

    ``a[i]`` and ``b[i]`` are the values of methods A and B on entry ``i`` (equal
    lengths, else `ValueError`). Pairs where either value is NaN are dropped.
    Lower is taken to be better: a *win* of A is ``a < b``.

    Returns a dict with

    * ``mean``, ``lo``, ``hi``: mean of ``a - b`` and its bootstrap CI (as [`mean_ci`][ddmr_env.stats.mean_ci]);
    * ``n``: number of complete pairs;
    * ``wins`` (``a < b``), ``losses`` (``a > b``), ``ties`` (``a == b``);
    * ``p_value``: two-sided Wilcoxon signed-rank test of ``a - b``
      (`scipy.stats.wilcoxon`); NaN when ``n < 1`` or every difference is zero.
    """
    a_arr = np.asarray(a, dtype=float).ravel()
    b_arr = np.asarray(b, dtype=float).ravel()
    if a_arr.size != b_arr.size:
        raise ValueError(
            f"paired_difference needs a and b of the same length (the same suite entries), "
            f"got len(a) = {a_arr.size} and len(b) = {b_arr.size}"
        )
    keep = ~(np.isnan(a_arr) | np.isnan(b_arr))
    a_arr, b_arr = a_arr[keep], b_arr[keep]
    d = a_arr - b_arr
    out: Dict[str, float] = dict(mean_ci(d, confidence=confidence, n_resamples=n_resamples, seed=seed))
    out["wins"] = int(np.sum(a_arr < b_arr))
    out["losses"] = int(np.sum(a_arr > b_arr))
    out["ties"] = int(np.sum(a_arr == b_arr))

    p_value = math.nan
    if d.size >= 1 and np.any(d != 0):
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                p_value = float(_sps.wilcoxon(d, alternative="two-sided").pvalue)
        except ValueError:
            p_value = math.nan
    out["p_value"] = p_value
    return out


def headroom_closed(
    best: Any,
    method: Any,
    bound: Any,
    confidence: float = 0.95,
    n_resamples: int = 2000,
    seed: SeedLike = 0,
) -> Dict[str, float]:
    """The fraction of the headroom a method closes, paired on the SAME suite entries:
    ``sum(best - method) / sum(best - bound)`` over entries (1: the method reaches the
    bound, 0: it ties the best classical row, negative: it is worse), with a percentile
    bootstrap CI that resamples entries (the same entries in numerator and denominator).

    ``best[i]``, ``method[i]``, ``bound[i]``: the best classical row's, the method's and
    the bound's (the oracle's) score on entry ``i``; triples with a NaN are dropped.
    Returns ``point``, ``lo``, ``hi``, ``n`` and ``headroom`` (the mean of best − bound);
    NaN when the headroom is not positive.
    """
    arrs = [np.asarray(x, dtype=float).ravel() for x in (best, method, bound)]
    if len({a.size for a in arrs}) != 1:
        raise ValueError(
            "headroom_closed needs best, method and bound of the same length (the same suite entries), "
            f"got {[a.size for a in arrs]}"
        )
    keep = ~np.any([np.isnan(a) for a in arrs], axis=0)
    b, m, o = (a[keep] for a in arrs)
    n = int(b.size)
    gain, room = b - m, b - o
    nan = {"point": math.nan, "lo": math.nan, "hi": math.nan, "n": n, "headroom": math.nan}
    if n == 0 or room.sum() <= 0:
        return dict(nan, headroom=float(room.mean()) if n else math.nan)
    confidence = _check_confidence(confidence)
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, n, size=(_check_n_resamples(n_resamples), n))
    den = room[idx].sum(axis=1)
    ok = den > 0
    samples = gain[idx].sum(axis=1)[ok] / den[ok]
    lo, hi = _percentile_interval(samples, confidence) if samples.size else (math.nan, math.nan)
    return {
        "point": float(gain.sum() / room.sum()),
        "lo": float(lo),
        "hi": float(hi),
        "n": n,
        "headroom": float(room.mean()),
    }


# --- 2-D: runs x tasks ---------------------------------------------------------------------


def iqm(x: Any) -> float:
    """Interquartile mean (IQM): the mean of the middle 50 % of the values.

    Recommended by Agarwal et al. (2021) as an aggregate that is robust to outliers yet
    more statistically efficient than the median. A 2-D ``(n_runs x n_tasks)`` array is
    flattened, i.e. the IQM is taken over all (run, task) entries, as in the paper.

    Computed as ``scipy.stats.trim_mean(x, 0.25)``, which removes ``int(0.25 * n)``
    values from each end of the sorted data (for 1..100: keeps 26..75). Empty -> NaN.
    """
    flat = np.asarray(x, dtype=float).ravel()
    if flat.size == 0:
        return math.nan
    return float(_sps.trim_mean(flat, 0.25))


def stratified_bootstrap_ci(
    scores: Any,
    statistic: Callable[[np.ndarray], Any] = iqm,
    confidence: float = 0.95,
    n_resamples: int = 2000,
    seed: SeedLike = 0,
) -> Dict[str, Any]:
    """Stratified bootstrap confidence interval of ``statistic(scores)``.

    ``scores`` is ``(n_runs x n_tasks)`` (runs = training seeds, tasks = suite entries).
    Each resample draws ``n_runs`` runs with replacement independently within each task
    (column) -- the stratified bootstrap of Agarwal et al. (2021) -- and applies
    ``statistic`` to the resampled ``(n_runs x n_tasks)`` matrix. The interval is the
    percentile interval of the bootstrap distribution.

    ``statistic`` may return a scalar or an array (then ``point``, ``lo``, ``hi`` are
    arrays of that shape). Returns ``{"point", "lo", "hi"}``.
    """
    confidence = _check_confidence(confidence)
    n_resamples = _check_n_resamples(n_resamples)
    mat = _as_matrix(scores)
    rng = np.random.default_rng(seed)
    point = np.asarray(statistic(mat), dtype=float)
    samples = np.empty((n_resamples,) + point.shape, dtype=float)
    for i in range(n_resamples):
        samples[i] = statistic(_stratified_resample(mat, rng))
    lo, hi = _percentile_interval(samples, confidence)
    if point.ndim == 0:
        return {"point": float(point), "lo": float(lo), "hi": float(hi)}
    return {"point": point, "lo": np.asarray(lo), "hi": np.asarray(hi)}


def _check_pair(x: Any, y: Any) -> Tuple[np.ndarray, np.ndarray]:
    xm, ym = _as_matrix(x, "x"), _as_matrix(y, "y")
    if xm.shape[1] != ym.shape[1]:
        raise ValueError(
            f"x and y must be scored on the same tasks, got {xm.shape[1]} and "
            f"{ym.shape[1]} tasks (shapes {xm.shape} and {ym.shape})"
        )
    if np.isnan(xm).any() or np.isnan(ym).any():
        raise ValueError("probability_of_improvement: x and y must not contain NaN")
    return xm, ym


def _poi(xm: np.ndarray, ym: np.ndarray, lower_is_better: bool) -> float:
    # (n_x, 1, T) vs (1, n_y, T): every pair of runs, task by task.
    xa, ya = xm[:, None, :], ym[None, :, :]
    better = (xa < ya) if lower_is_better else (xa > ya)
    ties = xa == ya
    per_task = better.mean(axis=(0, 1)) + 0.5 * ties.mean(axis=(0, 1))
    return float(per_task.mean())


def probability_of_improvement(x: Any, y: Any, lower_is_better: bool = True) -> float:
    """Probability of improvement P(X > Y) of Agarwal et al. (2021).

    ``x`` is ``(n_runs_x x n_tasks)``, ``y`` is ``(n_runs_y x n_tasks)`` on the same tasks.
    For each task, P(X better than Y) is the Mann-Whitney U statistic divided by
    ``n_x * n_y``: the fraction of (run of X, run of Y) pairs in which X is better, ties
    counting 1/2. "Better" is "smaller" when ``lower_is_better`` (e.g. RMSE), "larger"
    otherwise (e.g. return). The result is the average over tasks, in [0, 1]; 0.5 means
    no preference. NaN scores raise `ValueError`.
    """
    xm, ym = _check_pair(x, y)
    return _poi(xm, ym, lower_is_better)


def probability_of_improvement_ci(
    x: Any,
    y: Any,
    lower_is_better: bool = True,
    confidence: float = 0.95,
    n_resamples: int = 2000,
    seed: SeedLike = 0,
) -> Dict[str, float]:
    """[`probability_of_improvement`][ddmr_env.stats.probability_of_improvement] with a stratified bootstrap percentile CI.

    Each resample draws the runs of ``x`` and, independently, of ``y`` with replacement
    within each task (Agarwal et al., 2021). Returns ``{"point", "lo", "hi"}``.
    """
    confidence = _check_confidence(confidence)
    n_resamples = _check_n_resamples(n_resamples)
    xm, ym = _check_pair(x, y)
    rng = np.random.default_rng(seed)
    point = _poi(xm, ym, lower_is_better)
    samples = np.empty(n_resamples, dtype=float)
    for i in range(n_resamples):
        samples[i] = _poi(_stratified_resample(xm, rng), _stratified_resample(ym, rng), lower_is_better)
    lo, hi = _percentile_interval(samples, confidence)
    return {"point": point, "lo": float(lo), "hi": float(hi)}


def performance_profile(
    scores: Any,
    taus: Sequence[float],
    lower_is_better: bool = True,
) -> np.ndarray:
    """Score distribution / performance profile of Agarwal et al. (2021).

    For each threshold ``tau``, the fraction of all (run, task) entries of ``scores``
    (any shape; a ``(n_runs x n_tasks)`` matrix is flattened) with ``score <= tau``
    when ``lower_is_better`` (non-decreasing in ``tau``), or ``score >= tau`` otherwise
    (non-increasing). NaN scores never meet a threshold but stay in the denominator.
    Returns an array of ``len(taus)`` floats in [0, 1].
    """
    flat = np.asarray(scores, dtype=float).ravel()
    t = np.asarray(taus, dtype=float).ravel()
    if flat.size == 0:
        return np.full(t.shape, math.nan)
    if lower_is_better:
        hit = flat[None, :] <= t[:, None]
    else:
        hit = flat[None, :] >= t[:, None]
    out: np.ndarray = hit.mean(axis=1)
    return out


def performance_profile_ci(
    scores: Any,
    taus: Sequence[float],
    lower_is_better: bool = True,
    confidence: float = 0.95,
    n_resamples: int = 2000,
    seed: SeedLike = 0,
) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """[`performance_profile`][ddmr_env.stats.performance_profile] of a ``(n_runs x n_tasks)`` matrix with a pointwise
    stratified bootstrap percentile band (Agarwal et al., 2021).

    Returns ``(point, lo, hi)``, each an array of ``len(taus)``.
    """
    t = np.asarray(taus, dtype=float).ravel()
    res = stratified_bootstrap_ci(
        scores,
        statistic=lambda m: performance_profile(m, list(t), lower_is_better=lower_is_better),
        confidence=confidence,
        n_resamples=n_resamples,
        seed=seed,
    )
    return (
        np.atleast_1d(np.asarray(res["point"], dtype=float)),
        np.atleast_1d(np.asarray(res["lo"], dtype=float)),
        np.atleast_1d(np.asarray(res["hi"], dtype=float)),
    )
