"""
The statistics behind every ranking the project states: interval estimates over seeds, the probability of
improvement, exact permutation tests, Holm's correction, trend tests over an ordered factor, the verdict rules and
the seeds a verdict needs.

Interval estimates and the probability of improvement are rliable's (Agarwal et al., "Deep Reinforcement Learning at
the Edge of the Statistical Precipice", NeurIPS 2021): the mean and the interquartile mean (IQM) over seeds with 95 %
stratified-bootstrap confidence intervals, and P(a > b) with its interval. Tests are scipy's permutation tests:
exact (every relabelling of the seeds) while there are at most :data:`EXACT_LIMIT` of them, Monte Carlo with
:data:`MONTE_CARLO_RESAMPLES` relabellings and a fixed seed beyond. The power analysis follows Colas et al.
("How Many Random Seeds?", 2018): a two-sample t-test at the measured effect size.

The verdict rules (:func:`verdict`): a claim "a above b" is *supported* when its test's Holm-adjusted p-value is
below :data:`ALPHA` and a's mean is above b's, *contradicted* when it is below :data:`ALPHA` the other way, and
*inconclusive at n seeds* otherwise. A pair the claim does not rank is *different* or *inconclusive at n seeds*.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np
from scipy import stats

__all__ = [
    "ALPHA",
    "EXACT_LIMIT",
    "MONTE_CARLO_RESAMPLES",
    "compare_pairs",
    "holm",
    "interval_estimates",
    "permutation_p_value",
    "probability_of_improvement",
    "seeds_for_power",
    "smallest_p_value",
    "trend_test",
    "verdict",
]

#: one score per seed
Scores = Sequence[float] | np.ndarray
#: the level below which a (Holm-adjusted) p-value carries a verdict
ALPHA = 0.05
#: bootstrap resamples of every interval estimate
BOOTSTRAP_REPS = 2000
#: permutation tests enumerate every relabelling up to this many of them
EXACT_LIMIT = 100_000
#: relabellings of a Monte-Carlo permutation test (beyond :data:`EXACT_LIMIT`)
MONTE_CARLO_RESAMPLES = 9999
#: the power a seed count is sized for
POWER = 0.8
#: the largest seed count per variant :func:`seeds_for_power` looks at
MAX_SEEDS = 1000


def _scores(values: Scores) -> np.ndarray:
    """``values`` as rliable's (runs, tasks) matrix of one task."""
    return np.asarray(values, dtype=float).reshape(-1, 1)


def _bootstrap(func: Callable[..., np.ndarray], samples: Sequence[np.ndarray], reps: int, seed: int) -> np.ndarray:
    """
    rliable's stratified bootstrap of ``func`` over one sample (runs resampled within each task) or over several
    (each resampled on its own), seeded so that a report rebuilds to the same digits: rliable draws its resamples
    from NumPy's global generator (whatever ``seed`` or ``random_state`` it is given), so that generator is seeded
    here and restored afterwards.

    :return: the 95 % percentile interval, shape (2, outputs of ``func``)
    """
    from rliable import library

    state = np.random.get_state()
    np.random.seed(seed)
    try:
        if len(samples) == 1:
            bootstrap = library.StratifiedBootstrap(samples[0])
        else:
            bootstrap = library.StratifiedIndependentBootstrap(*samples)
        return np.asarray(bootstrap.conf_int(func, reps=reps, size=0.95, method="percentile"))
    finally:
        np.random.set_state(state)


def _rounded(value: float | np.floating[Any]) -> float:
    return round(float(value), 6)


def interval_estimates(values: Scores, reps: int = BOOTSTRAP_REPS, seed: int = 0) -> dict[str, Any]:
    """
    The mean and the IQM over seeds, each with its 95 % stratified-bootstrap interval (rliable).

    >>> estimates = interval_estimates([1.0, 2.0, 3.0, 4.0])
    >>> estimates["n"], estimates["mean"], estimates["iqm"]
    (4, 2.5, 2.5)
    >>> interval_estimates([3.0])["mean_ci95"] is None
    True

    :param values: one score per seed
    :param reps: bootstrap resamples
    :param seed: the bootstrap's seed (the estimates are reproducible)
    :return: ``n``, ``mean``, ``mean_ci95``, ``iqm``, ``iqm_ci95`` (the intervals ``None`` below two seeds: one seed
        has no spread to resample; everything ``None`` without a seed)
    """
    from rliable import metrics

    scores = _scores(values)
    empty = {"n": len(scores), "mean": None, "mean_ci95": None, "iqm": None, "iqm_ci95": None}
    if len(scores) == 0:
        return empty
    mean, iqm = _rounded(metrics.aggregate_mean(scores)), _rounded(metrics.aggregate_iqm(scores))
    if len(scores) < 2:
        return {**empty, "mean": mean, "iqm": iqm}

    low, high = _bootstrap(_mean_and_iqm, [scores], reps, seed)
    return {
        "n": len(scores),
        "mean": mean,
        "mean_ci95": [_rounded(low[0]), _rounded(high[0])],
        "iqm": iqm,
        "iqm_ci95": [_rounded(low[1]), _rounded(high[1])],
    }


def probability_of_improvement(
    a: Scores, b: Scores, reps: int = BOOTSTRAP_REPS, seed: int = 0
) -> tuple[float, list[float] | None]:
    """
    P(a > b): the chance that a random seed of ``a`` scores above a random seed of ``b`` (ties count half), with
    its 95 % stratified-bootstrap interval (rliable).

    >>> probability_of_improvement([3.0, 4.0], [1.0, 2.0])[0]
    1.0

    :param a: one score per seed of a
    :param b: one score per seed of b
    :param reps: bootstrap resamples
    :param seed: the bootstrap's seed
    :return: the probability and its interval (``None`` below two seeds a side)
    """
    from rliable import metrics

    x, y = _scores(a), _scores(b)
    point = _rounded(metrics.probability_of_improvement(x, y))
    if min(len(x), len(y)) < 2:
        return point, None
    low, high = _bootstrap(_improvement, [x, y], reps, seed)
    return point, [_rounded(low[0]), _rounded(high[0])]


def _mean_and_iqm(x: np.ndarray) -> np.ndarray:
    """
    rliable's ``aggregate_mean`` and ``aggregate_iqm`` (scipy's 25 % trimmed mean) of one task, in NumPy alone:
    the bootstrap calls it thousands of times.
    """
    values = np.sort(x.ravel())
    cut = int(0.25 * len(values))
    return np.array([values.mean(), values[cut : len(values) - cut].mean()])


def _improvement(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """
    rliable's ``probability_of_improvement`` of one task (the Mann-Whitney U over the pairs, ties counting half),
    vectorised: the bootstrap calls it thousands of times.
    """
    greater = (x[:, 0, None] > y[None, :, 0]).mean() + 0.5 * (x[:, 0, None] == y[None, :, 0]).mean()
    return np.array([greater])


def _difference_interval(a: np.ndarray, b: np.ndarray, reps: int, seed: int) -> list[float]:
    """The 95 % stratified-bootstrap interval of mean(a) - mean(b) (each variant's seeds resampled on their own)."""

    def difference(x: np.ndarray, y: np.ndarray) -> np.ndarray:
        return np.array([x.mean() - y.mean()])

    low, high = _bootstrap(difference, [_scores(a), _scores(b)], reps, seed)
    return [_rounded(low[0]), _rounded(high[0])]


def _mean_difference(x: np.ndarray, y: np.ndarray, axis: int = -1) -> np.ndarray:
    return np.mean(x, axis=axis) - np.mean(y, axis=axis)


def permutation_p_value(a: Scores, b: Scores, seed: int = 0) -> float:
    """
    The two-sided permutation test of mean(a) = mean(b): exact up to :data:`EXACT_LIMIT` relabellings of the seeds.

    With 2 seeds each the test cannot go below 1/3, whatever the data:

    >>> round(permutation_p_value([10.0, 11.0], [0.0, 1.0]), 4)
    0.3333

    :param a: one score per seed of a (at least one)
    :param b: one score per seed of b (at least one)
    :param seed: the Monte-Carlo test's seed (unused when exact)
    :return: the p-value
    """
    x, y = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if len(x) == 0 or len(y) == 0:
        raise ValueError(f"a permutation test needs a seed on each side, got {len(x)} and {len(y)}")
    if np.ptp(np.concatenate([x, y])) == 0:
        return 1.0
    exact = math.comb(len(x) + len(y), len(x)) <= EXACT_LIMIT
    if min(len(x), len(y)) < 2:  # scipy wants two seeds a side: the few relabellings, enumerated here the same way
        pooled = np.concatenate([x, y])
        picks = np.array(list(itertools.combinations(range(len(pooled)), len(x))))
        mask = np.zeros((len(picks), len(pooled)), dtype=bool)
        np.put_along_axis(mask, picks, True, axis=1)
        null = pooled @ mask.T / len(x) - pooled @ ~mask.T / len(y)
        observed, tolerance = x.mean() - y.mean(), 1e-12 * max(1.0, np.abs(null).max())
        one_sided = min(np.mean(null <= observed + tolerance), np.mean(null >= observed - tolerance))
        return float(min(1.0, 2 * one_sided))
    result = stats.permutation_test(
        (x, y),
        _mean_difference,
        permutation_type="independent",
        vectorized=True,
        n_resamples=np.inf if exact else MONTE_CARLO_RESAMPLES,
        alternative="two-sided",
        rng=np.random.default_rng(seed),
    )
    return float(min(1.0, result.pvalue))


def smallest_p_value(n_a: int, n_b: int) -> float:
    """
    The smallest two-sided p-value :func:`permutation_p_value` can return with these seed counts.

    >>> round(smallest_p_value(2, 2), 4), round(smallest_p_value(3, 3), 4), round(smallest_p_value(5, 5), 4)
    (0.3333, 0.1, 0.0079)

    :param n_a: seeds of a
    :param n_b: seeds of b
    """
    partitions = math.comb(n_a + n_b, n_a)
    if partitions > EXACT_LIMIT:
        return 2 / (MONTE_CARLO_RESAMPLES + 1)
    return min(1.0, 2 / partitions)


def holm(p_values: Scores) -> list[float]:
    """
    Holm's step-down adjustment of a family of p-values (in their order).

    >>> holm([0.01, 0.04, 0.03])
    [0.03, 0.06, 0.06]

    :param p_values: the family's p-values
    """
    order = np.argsort(p_values, kind="stable")
    adjusted = [0.0] * len(p_values)
    running = 0.0
    for rank, index in enumerate(order):
        running = max(running, min(1.0, (len(p_values) - rank) * p_values[index]))
        adjusted[index] = _rounded(running)
    return adjusted


def seeds_for_power(a: Scores, b: Scores, alpha: float = ALPHA, power: float = POWER) -> int | None:
    """
    Seeds per variant that a test at level ``alpha`` needs for ``power`` at the effect size these seeds show
    (Cohen's d, pooled standard deviation): the two-sided two-sample t-test's power (noncentral t), and enough seeds
    for the exact permutation test to reach ``alpha`` at all.

    >>> seeds_for_power([0.0, 1.0, 2.0], [1.0, 2.0, 3.0])  # d = 1
    17

    :param a: one score per seed of a (at least two)
    :param b: one score per seed of b (at least two)
    :param alpha: the test's level (for a Holm family of m tests, alpha / m bounds what its first step needs)
    :param power: the power to reach
    :return: the seed count, or ``None`` when it cannot be sized (under two seeds a side, no spread, no effect) or
        lies above :data:`MAX_SEEDS`
    """
    x, y = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if len(x) < 2 or len(y) < 2:
        return None
    pooled = math.sqrt(((len(x) - 1) * x.var(ddof=1) + (len(y) - 1) * y.var(ddof=1)) / (len(x) + len(y) - 2))
    difference = abs(x.mean() - y.mean())
    if pooled == 0 or difference == 0:
        return None
    effect = difference / pooled
    seeds = np.arange(2, MAX_SEEDS + 1)
    reachable = np.array([smallest_p_value(int(n), int(n)) < alpha for n in seeds[:20]] + [True] * (len(seeds) - 20))
    df = 2 * seeds - 2
    critical = stats.t.ppf(1 - alpha / 2, df)
    shift = effect * np.sqrt(seeds / 2)
    reached = stats.nct.sf(critical, df, shift) + stats.nct.cdf(-critical, df, shift)
    # scipy's noncentral t gives nan far in its tail (a large effect): the normal approximation is exact enough there
    approximate = stats.norm.sf(critical - shift) + stats.norm.cdf(-critical - shift)
    reached = np.where(np.isnan(reached), approximate, reached)
    enough = np.flatnonzero(reachable & (reached >= power))
    return int(seeds[enough[0]]) if len(enough) else None


def _seed_counts(n_a: int, n_b: int) -> str:
    return f"{n_a} seed{'s' * (n_a != 1)}" if n_a == n_b else f"{n_a} and {n_b} seeds"


def verdict(p_adjusted: float | None, difference: float, claimed: bool, n_a: int, n_b: int) -> str:
    """
    The verdict on "a above b" (or on "a and b differ" when no claim ranks them).

    >>> verdict(0.01, 3.0, True, 5, 5), verdict(0.01, -3.0, True, 5, 5), verdict(0.33, 3.0, True, 2, 2)
    ('supported', 'contradicted', 'inconclusive at 2 seeds')
    >>> verdict(0.01, -3.0, False, 5, 6)
    'different'

    :param p_adjusted: the test's Holm-adjusted p-value (``None``: no test)
    :param difference: mean(a) - mean(b)
    :param claimed: whether a claim ranks a above b
    :param n_a: seeds of a
    :param n_b: seeds of b
    """
    if p_adjusted is None or p_adjusted >= ALPHA:
        return f"inconclusive at {_seed_counts(n_a, n_b)}"
    if not claimed:
        return "different"
    return "supported" if difference > 0 else "contradicted"


def compare_pairs(
    variants: Mapping[str, Scores],
    measure: str,
    claims: Sequence[tuple[str, str]] = (),
    reps: int = BOOTSTRAP_REPS,
    seed: int = 0,
    claimed_only: bool = False,
) -> list[dict[str, Any]]:
    """
    Every pair of variants on one measure, Holm-corrected as one family.

    A pair that a claim ranks is oriented as the claim (``a`` the variant claimed above); any other pair keeps the
    variants' order. Variants without a seed are left out.

    :param variants: label -> one score per seed, in the study's order
    :param measure: the measure's name, recorded in each comparison
    :param claims: the pairs ``(a, b)`` that the claim ranks a above b
    :param reps: bootstrap resamples of the intervals
    :param seed: the bootstraps' and Monte-Carlo tests' seed
    :param claimed_only: compare only the pairs a claim ranks (the family Holm corrects over is then the claims)
    :return: per pair ``a``, ``b``, ``measure``, ``claim`` (``"a > b"`` or ``None``), ``n_a``, ``n_b``,
        ``mean_difference`` (a - b), ``ci95``, ``probability_of_improvement``, ``poi_ci95``, ``p_value``, ``p_holm``,
        ``smallest_p`` (what these seed counts can reach), ``seeds_for_80_power`` (per variant, at alpha / family
        size, the bound of Holm's first step) and ``verdict``
    """
    ranked = set(claims)
    labels = [label for label, values in variants.items() if len(values)]
    rows: list[dict[str, Any]] = []
    for first, second in itertools.combinations(labels, 2):
        claimed = (second, first) in ranked or (first, second) in ranked
        if claimed_only and not claimed:
            continue
        a, b = (second, first) if (second, first) in ranked else (first, second)
        x, y = np.asarray(variants[a], dtype=float), np.asarray(variants[b], dtype=float)
        poi, poi_interval = probability_of_improvement(x, y, reps, seed)
        rows.append(
            {
                "a": a,
                "b": b,
                "measure": measure,
                "claim": f"{a} > {b}" if claimed else None,
                "n_a": len(x),
                "n_b": len(y),
                "mean_difference": _rounded(x.mean() - y.mean()),
                "ci95": _difference_interval(x, y, reps, seed) if min(len(x), len(y)) > 1 else None,
                "probability_of_improvement": poi,
                "poi_ci95": poi_interval,
                "p_value": _rounded(permutation_p_value(x, y, seed)),
                "smallest_p": _rounded(smallest_p_value(len(x), len(y))),
            }
        )
    for row, adjusted in zip(rows, holm([row["p_value"] for row in rows]), strict=True):
        row["p_holm"] = adjusted
        row["seeds_for_80_power"] = seeds_for_power(variants[row["a"]], variants[row["b"]], ALPHA / len(rows))
        row["verdict"] = verdict(adjusted, row["mean_difference"], row["claim"] is not None, row["n_a"], row["n_b"])
    return rows


def _kendall_tau(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """
    Kendall's tau-b of ``x`` against each row of ``y`` (scipy's ``kendalltau``, vectorised over the permutation
    test's resamples; 0 where either side is all ties).
    """
    first, second = np.triu_indices(len(x), k=1)
    sx = np.sign(x[first] - x[second])
    sy = np.sign(y[..., first] - y[..., second])
    norm = np.sqrt(np.abs(sx).sum() * np.abs(sy).sum(axis=-1))
    return np.divide((sx * sy).sum(axis=-1), norm, out=np.zeros_like(norm, dtype=float), where=norm > 0)


def trend_test(ranks: Scores, values: Scores, measure: str, seed: int = 0) -> dict[str, Any]:
    """
    Kendall's tau-b between each point's claimed rank and its score, over every (variant, seed) point at once, with
    a two-sided permutation p-value (the scores shuffled over the points; exact up to :data:`EXACT_LIMIT`
    orderings). A monotone claim ranks the variants by their value; an "up, then down" claim ranks the peak highest.

    >>> result = trend_test([1, 1, 2, 2, 3, 3], [0.1, 0.2, 0.3, 0.4, 0.5, 0.6], "final")
    >>> result["statistic"], result["p_value"], result["verdict"]
    (0.894427, 0.022222, 'supported')

    :param ranks: the claimed rank of each point's variant (higher: claimed better)
    :param values: each point's score
    :param measure: the measure's name
    :param seed: the Monte-Carlo test's seed
    :return: ``measure``, ``statistic`` (tau-b), ``p_value``, ``n_points``, ``verdict``
    """
    x, y = np.asarray(ranks, dtype=float), np.asarray(values, dtype=float)
    tau = float(_kendall_tau(x, y))
    if len(x) < 3 or np.ptp(x) == 0 or np.ptp(y) == 0:
        p_value = 1.0
    else:
        result = stats.permutation_test(
            (y,),
            lambda shuffled, axis: _kendall_tau(x, np.moveaxis(shuffled, axis, -1)),
            permutation_type="pairings",
            vectorized=True,
            n_resamples=np.inf if math.factorial(len(y)) <= EXACT_LIMIT else MONTE_CARLO_RESAMPLES,
            alternative="two-sided",
            rng=np.random.default_rng(seed),
        )
        p_value = float(min(1.0, result.pvalue))
    if p_value < ALPHA:
        outcome = "supported" if tau > 0 else "contradicted"
    else:
        outcome = f"inconclusive at {len(y)} points"
    return {
        "measure": measure,
        "statistic": _rounded(tau),
        "p_value": _rounded(p_value),
        "n_points": len(y),
        "verdict": outcome,
    }
