"""The statistics module: its verdicts' error rate on identical variants, their power on a large effect, its tests."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

from sb3_trmrl.statistics import (
    compare_pairs,
    holm,
    interval_estimates,
    permutation_p_value,
    seeds_for_power,
    smallest_p_value,
    trend_test,
    verdict,
)

#: the variants of a simulated study (the size of the T-Fixup study)
VARIANTS = 4


def _verdicts(p_values: np.ndarray, differences: np.ndarray, n: int) -> list[str]:
    """One simulated study's verdicts on every pair claimed "first above second", as compare_pairs gives them."""
    return [verdict(p, d, True, n, n) for p, d in zip(holm(list(p_values)), differences, strict=True)]


def _simulate(seeds: int, shift: float, studies: int, rng: np.random.Generator) -> tuple[float, float]:
    """
    Over ``studies`` simulated studies (variant k scores N(shift * (VARIANTS - 1 - k), 1)), every pair claimed "the
    earlier variant above the later": the share of studies with any claim called supported, and the share of claims.
    """
    any_supported = supported = total = 0
    for _ in range(studies):
        scores = rng.normal(size=(VARIANTS, seeds)) + shift * np.arange(VARIANTS)[::-1, None]
        pairs = [(i, j) for i in range(VARIANTS) for j in range(i + 1, VARIANTS)]
        p_values = np.array([permutation_p_value(scores[i], scores[j]) for i, j in pairs])
        differences = np.array([scores[i].mean() - scores[j].mean() for i, j in pairs])
        outcomes = _verdicts(p_values, differences, seeds)
        supported += outcomes.count("supported")
        any_supported += "supported" in outcomes
        total += len(outcomes)
    return any_supported / studies, supported / total


@pytest.mark.parametrize("seeds", [2, 3, 5])
def test_identical_variants_are_rarely_called_supported(seeds):
    """
    Identical variants: at most 5 % of thousands of studies call any of their six claims supported (Holm keeps the
    family's error rate: without it, 5 seeds a side give about 11 %).
    """
    studies, _ = _simulate(seeds, 0.0, 2000 if seeds == 2 else 1000, np.random.default_rng(seeds))
    assert studies <= 0.05, studies


def test_a_large_effect_is_found_with_ten_seeds():
    """Variants 2 standard deviations apart, 10 seeds each: most claimed pairs are supported."""
    _, claims = _simulate(10, 2.0, 50, np.random.default_rng(0))
    assert claims >= 0.8, claims


def test_the_permutation_test_is_exact_and_two_sided():
    a, b = [1.0, 2.0, 3.0], [4.0, 5.0, 6.0]
    assert permutation_p_value(a, b) == pytest.approx(0.1) == smallest_p_value(3, 3)  # 2 of 20 relabellings
    assert permutation_p_value(a, b) == permutation_p_value(b, a)
    assert permutation_p_value([1.0, 1.0], [1.0, 1.0]) == 1.0
    assert permutation_p_value([1.0], [2.0, 3.0, 4.0]) == 0.5 == smallest_p_value(1, 3)  # one seed: enumerated here
    assert permutation_p_value([1.0], [2.0]) == 1.0
    assert smallest_p_value(2, 2) == pytest.approx(1 / 3)  # two seeds a side can never reach 0.05
    with pytest.raises(ValueError, match="needs a seed on each side, got 0 and 2"):
        permutation_p_value([], [1.0, 2.0])


def test_holm_matches_its_definition():
    p = [0.04, 0.001, 0.02, 0.5]
    assert holm(p) == pytest.approx([0.08, 0.004, 0.06, 0.5])
    assert holm([0.3, 0.3]) == [0.6, 0.6]


def test_interval_estimates_cover_the_mean_and_the_iqm():
    values = [0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 100.0]
    estimates = interval_estimates(values)
    assert estimates["mean"] == pytest.approx(np.mean(values))
    assert estimates["iqm"] == pytest.approx(stats.trim_mean(values, 0.25))  # rliable's IQM ignores the outlier
    for key in ("mean", "iqm"):
        low, high = estimates[f"{key}_ci95"]
        assert low <= estimates[key] <= high
    assert interval_estimates(values) == estimates, "a fixed bootstrap seed"
    assert interval_estimates([])["mean"] is None


def test_comparisons_orient_claimed_pairs_and_size_the_seeds():
    variants = {"low": [0.0, 0.1, 0.2, 0.1, 0.0], "high": [1.0, 1.1, 0.9, 1.0, 1.2], "other": [0.5, 0.4, 0.6, 0.5, 0.5]}
    rows = compare_pairs(variants, "final", claims=[("high", "low")])
    by_pair = {(row["a"], row["b"]): row for row in rows}
    assert set(by_pair) == {("high", "low"), ("low", "other"), ("high", "other")}
    claimed = by_pair["high", "low"]
    assert claimed["claim"] == "high > low" and claimed["verdict"] == "supported"
    assert claimed["probability_of_improvement"] == 1.0 and claimed["mean_difference"] > 0
    assert claimed["p_holm"] == pytest.approx(min(1.0, 3 * claimed["p_value"]))  # the smallest of 3 p-values
    assert by_pair["low", "other"]["claim"] is None and by_pair["low", "other"]["verdict"] == "different"
    low, high = claimed["ci95"]
    assert low <= claimed["mean_difference"] <= high
    contradicted = compare_pairs(variants, "final", claims=[("low", "high")])
    assert {(r["a"], r["b"]): r["verdict"] for r in contradicted}["low", "high"] == "contradicted"


def test_the_power_analysis_matches_the_t_test():
    """d = 1 needs 17 seeds a side at alpha 0.05 for 80 % power (the textbook number), more at a stricter level."""
    a, b = [0.0, 1.0, 2.0], [1.0, 2.0, 3.0]
    assert seeds_for_power(a, b) == 17
    assert seeds_for_power(a, b, alpha=0.05 / 6) > 17
    assert seeds_for_power([0.0, 10.0], [0.1, 10.1]) is None  # d = 0.01: beyond MAX_SEEDS
    assert seeds_for_power([1.0], [2.0, 3.0]) is None
    assert seeds_for_power([0.0, 0.0, 0.0], [5.0, 5.0, 5.0]) is None  # no spread to size from
    # a huge effect still needs the seeds an exact test needs to reach 0.05 at all (4; 5 at 0.05 / 3)
    assert seeds_for_power([0.0, 0.1], [100.0, 100.1]) == 4
    assert seeds_for_power([0.0, 1.0, 2.0], [10.0, 11.0, 12.0], alpha=0.05 / 3) == 5  # d = 10: scipy's nct gives nan


def test_the_trend_test():
    n = [1, 1, 5, 5, 10, 10, 25, 25, 50, 50]
    rising = [0.15, 0.15, 0.25, 0.15, 0.25, 0.15, 0.45, 0.30, 0.60, 0.35]  # the committed Reach-Fresh window study
    result = trend_test(n, rising, "final")
    assert result["statistic"] == pytest.approx(stats.kendalltau(n, rising).statistic, abs=1e-6)
    assert result["p_value"] < 0.01 and result["verdict"] == "supported"
    assert trend_test(n, rising[::-1], "final")["verdict"] == "contradicted"
    for ranks, values in ((n, rising), ([1, 2, 2, 3], [0.5, 0.1, 0.1, 0.2]), ([1, 1, 1, 2], [3.0, 1.0, 2.0, 2.0])):
        assert trend_test(ranks, values, "final")["statistic"] == pytest.approx(stats.kendalltau(ranks, values).statistic)
    flat = trend_test(n, [0.2] * 10, "final")
    assert flat["p_value"] == 1.0 and flat["verdict"] == "inconclusive at 10 points"
