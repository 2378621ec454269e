"""Statistics of the leaderboard against independent computations and analytic cases."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
import scipy.stats
from cueing_bench.scoring import stats


def test_tied_ranks_share_places_within_the_tolerance() -> None:
    v = [0.30, 0.1, 0.1 * (1 + 1e-6), 0.2, math.nan]
    assert stats.tied_ranks(v, method="min").tolist()[:4] == [4.0, 1.0, 1.0, 3.0]
    assert stats.tied_ranks(v, method="average").tolist()[:4] == [4.0, 1.5, 1.5, 3.0]
    assert math.isnan(stats.tied_ranks(v)[4])
    # a real difference (0.1 %) is not a tie
    assert stats.tied_ranks([0.1, 0.1001], method="min").tolist() == [1.0, 2.0]
    with pytest.raises(ValueError):
        stats.tied_ranks([1.0], method="dense")


def test_bootstrap_is_seeded_and_matches_a_direct_resample() -> None:
    m = pd.DataFrame([[0.1, 0.2, 0.4, 0.8], [0.2, 0.2, 0.2, 0.2]], index=["a", "b"],
                     columns=list("wxyz"))
    b1 = stats.bootstrap_sgm(m, shift=0.01, n_resamples=500, seed=7)
    b2 = stats.bootstrap_sgm(m, shift=0.01, n_resamples=500, seed=7)
    pd.testing.assert_frame_equal(b1, b2)
    # the constant row has a degenerate interval at its value
    assert b1.loc["b", "sgm_lo"] == pytest.approx(0.2) and b1.loc["b", "sgm_hi"] == \
        pytest.approx(0.2)
    # independent computation of the same resamples
    rng = np.random.default_rng(7)
    idx = rng.integers(0, 4, size=(500, 4))
    row = m.loc["a"].to_numpy()
    sgms = np.exp(np.log(row[idx] + 0.01).mean(axis=1)) - 0.01
    lo, hi = np.percentile(sgms, [2.5, 97.5])
    assert b1.loc["a", "sgm_lo"] == pytest.approx(lo) and b1.loc["a", "sgm_hi"] == \
        pytest.approx(hi)
    assert b1.loc["a", "sgm"] == pytest.approx(stats.shifted_geometric_mean(row, 0.01))
    assert lo <= b1.loc["a", "sgm"] <= hi
    # paired score: in every resample the best of (a, b) scores 1
    best = np.minimum(sgms, 0.2)
    s_lo, s_hi = np.percentile(sgms / best, [2.5, 97.5])
    assert b1.loc["a", "score_lo"] == pytest.approx(s_lo)
    assert b1.loc["a", "score_hi"] == pytest.approx(s_hi)


def test_nemenyi_critical_difference_of_demsar() -> None:
    # Demsar (2006), Table 5(a): q_0.05 = 2.728 for k = 5; CD = q sqrt(k (k + 1) / (6 N))
    assert stats.nemenyi_critical_difference(5, 1) / math.sqrt(5 * 6 / 6) == \
        pytest.approx(2.728, abs=5e-4)
    assert stats.nemenyi_critical_difference(3, 10) == pytest.approx(
        2.343 * math.sqrt(3 * 4 / 60), abs=1e-3)


def test_friedman_statistic_and_mean_ranks_of_a_hand_example() -> None:
    # 3 algorithms on 4 datasets, "a" always best, "b" and "c" swap
    m = pd.DataFrame([[0.1, 0.1, 0.1, 0.1], [0.2, 0.3, 0.2, 0.3], [0.3, 0.2, 0.3, 0.2]],
                     index=["a", "b", "c"], columns=list("wxyz"))
    out = stats.friedman_nemenyi(m)
    assert out["mean_rank"] == {"a": 1.0, "b": 2.5, "c": 2.5}
    # chi2_F = 12 N / (k (k + 1)) * (sum R_j^2 - k (k + 1)^2 / 4)
    n, k = 4, 3
    chi2 = 12 * n / (k * (k + 1)) * (1.0 + 2.5**2 + 2.5**2 - k * (k + 1) ** 2 / 4)
    assert out["statistic"] == pytest.approx(chi2)
    assert out["p_value"] == pytest.approx(scipy.stats.chi2.sf(chi2, k - 1))
    p = np.array(out["nemenyi_p"])
    assert p.shape == (3, 3) and p[1, 2] == pytest.approx(1.0)
    assert p[0, 1] == p[1, 0]


def test_friedman_sees_near_identical_values_as_ties() -> None:
    m = pd.DataFrame([[0.1, 0.2, 0.3], [0.1 * (1 + 1e-7), 0.2 * (1 - 1e-7), 0.3],
                      [0.5, 0.6, 0.7]], index=["osqp", "qp", "classical"],
                     columns=["d1", "d2", "d3"])
    out = stats.friedman_nemenyi(m)
    assert out["mean_rank"]["osqp"] == out["mean_rank"]["qp"] == 1.5
    assert out["mean_rank"]["classical"] == 3.0


def test_friedman_is_undefined_for_two_algorithms_or_no_differences() -> None:
    two = pd.DataFrame([[0.1, 0.2], [0.2, 0.1]], index=["a", "b"], columns=["x", "y"])
    assert stats.friedman_nemenyi(two)["p_value"] is None
    same = pd.DataFrame([[0.1, 0.2]] * 3, index=["a", "b", "c"], columns=["x", "y"])
    assert stats.friedman_nemenyi(same)["p_value"] is None


def test_aggregation_table_shows_a_ranking_that_depends_on_the_average() -> None:
    # "a" is excellent on one dataset and poor on two; "b" is middling everywhere
    m = pd.DataFrame([[0.001, 0.5, 0.5], [0.2, 0.2, 0.2], [0.9, 0.9, 0.9]],
                     index=["a", "b", "c"], columns=["x", "y", "z"])
    t = stats.aggregation_table(m, shift=0.01)
    assert t.loc["a", "mean"] == pytest.approx((0.001 + 0.5 + 0.5) / 3)
    assert t.loc["a", "median"] == pytest.approx(0.5)
    assert t.loc["a", "sgm"] == pytest.approx(
        math.exp(np.mean(np.log([0.011, 0.51, 0.51]))) - 0.01)
    # the geometric mean rewards the one excellent dataset; the other averages do not
    assert t.loc["a", "rank_sgm"] == 1 and t.loc["b", "rank_sgm"] == 2
    assert t.loc["b", "rank_mean"] == 1 and t.loc["a", "rank_mean"] == 2
    assert t.loc["b", "rank_median"] == 1
    assert t.loc["a", "mean_rank"] == pytest.approx(5 / 3)  # ranks 1, 2, 2
    assert t.loc["b", "mean_rank"] == pytest.approx(4 / 3)  # ranks 2, 1, 1
    assert t.loc["b", "rank_mean_rank"] == 1 and t.loc["c", "rank_mean_rank"] == 3


def test_paired_sgm_ratio_of_proportional_scores_is_the_factor_exactly() -> None:
    b = np.array([0.2, 0.5, 1.0, 3.0, 0.05])
    ratio, lo, hi = stats.paired_sgm_ratio(1.7 * b, b, shift=0.0, resamples=500, seed=1)
    assert ratio == pytest.approx(1.7, rel=1e-12)
    assert lo == pytest.approx(1.7, rel=1e-12) and hi == pytest.approx(1.7, rel=1e-12)


def test_paired_sgm_ratio_agrees_with_scipy_and_is_antisymmetric() -> None:
    from scipy.stats import gmean

    rng = np.random.default_rng(3)
    a, b = rng.uniform(0.1, 2.0, 12), rng.uniform(0.1, 2.0, 12)
    shift = 0.1
    ratio, lo, hi = stats.paired_sgm_ratio(a, b, shift=shift, resamples=2000, seed=5)
    expect = (gmean(a + shift) - shift) / (gmean(b + shift) - shift)
    assert ratio == pytest.approx(expect, rel=1e-12)
    assert lo < ratio < hi
    inv, ilo, ihi = stats.paired_sgm_ratio(b, a, shift=shift, resamples=2000, seed=5)
    assert inv == pytest.approx(1.0 / ratio, rel=1e-12)
    # the same draws: the interval of b/a is that of a/b inverted (up to the percentile's
    # interpolation between neighbouring draws)
    assert ilo == pytest.approx(1.0 / hi, rel=1e-3) and ihi == pytest.approx(1.0 / lo, rel=1e-3)


def test_paired_sgm_ratio_needs_paired_vectors() -> None:
    with pytest.raises(ValueError, match="one length"):
        stats.paired_sgm_ratio([1.0, 2.0], [1.0], shift=0.0, resamples=10, seed=0)


def test_stratified_bootstrap_keeps_the_class_composition() -> None:
    """SPEC 12.6: resampling within classes. A label whose only large value is the one
    dataset of class b has a degenerate interval (every resample holds exactly one b
    dataset and two of class a, all equal); the unstratified bootstrap does not."""
    m = pd.DataFrame([[0.0, 0.0, 100.0], [0.2, 0.2, 0.2]], index=["x", "ref"],
                     columns=["a1", "a2", "b1"])
    strat = stats.bootstrap_sgm(m, shift=0.01, n_resamples=400, seed=3,
                                strata=["a", "a", "b"])
    expected = math.exp((2 * math.log(0.01) + math.log(100.01)) / 3) - 0.01
    assert strat.loc["x", "sgm"] == pytest.approx(expected)
    assert strat.loc["x", "sgm_lo"] == pytest.approx(expected)
    assert strat.loc["x", "sgm_hi"] == pytest.approx(expected)
    plain = stats.bootstrap_sgm(m, shift=0.01, n_resamples=400, seed=3)
    assert plain.loc["x", "sgm_hi"] > 10 * plain.loc["x", "sgm_lo"]
    # an independent draw of the same resamples for an uneven class
    m2 = pd.DataFrame([[0.1, 0.3, 0.5, 0.9]], index=["y"], columns=list("pqrs"))
    got = stats.bootstrap_sgm(m2, shift=0.01, n_resamples=300, seed=5,
                              strata=["c", "d", "c", "c"])
    rng = np.random.default_rng(5)
    c = np.array([0, 2, 3])[rng.integers(0, 3, size=(300, 3))]
    d = np.array([1])[rng.integers(0, 1, size=(300, 1))]
    idx = np.concatenate([c, d], axis=1)
    row = m2.loc["y"].to_numpy()
    sgms = np.exp(np.log(row[idx] + 0.01).mean(axis=1)) - 0.01
    lo, hi = np.percentile(sgms, [2.5, 97.5])
    assert got.loc["y", "sgm_lo"] == pytest.approx(lo)
    assert got.loc["y", "sgm_hi"] == pytest.approx(hi)
    with pytest.raises(ValueError, match="strata"):
        stats.bootstrap_sgm(m2, shift=0.01, strata=["c"])
