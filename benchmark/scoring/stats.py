"""Statistics of a leaderboard: shifted geometric means with bootstrap intervals, ranks
with ties, the Friedman test with Nemenyi post-hoc comparisons, and how the ranking
depends on the average chosen.

All functions take a *score matrix*: a DataFrame with one row per algorithm label and one
column per dataset, each cell the value that algorithm is scored with on that dataset
(lower is better; NaN where it was not run). Nothing here reads files or live objects.
The Friedman test is ``scipy.stats.friedmanchisquare``; the Nemenyi post-hoc p-values
(:func:`nemenyi_friedman_pvalues`) are Demsar's statistic on scipy's studentized range
distribution (the tests compare them with scikit-posthocs 0.19, which the suite used
before, to 1e-9).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pandas as pd
import scipy.stats

__all__ = [
    "BOOTSTRAP_RESAMPLES",
    "BOOTSTRAP_SEED",
    "CONFIDENCE",
    "TIE_RTOL",
    "aggregation_table",
    "bootstrap_sgm",
    "complete_block",
    "friedman_nemenyi",
    "kendall_tau",
    "nemenyi_cliques",
    "nemenyi_critical_difference",
    "nemenyi_friedman_pvalues",
    "paired_sgm_ratio",
    "resample_indices",
    "shifted_geometric_mean",
    "tie_groups",
    "tied_ranks",
]

#: Bootstrap resamples of the datasets.
BOOTSTRAP_RESAMPLES = 2000
#: Seed of the bootstrap (fixed: the same table always gives the same interval).
BOOTSTRAP_SEED = 20251214
#: Level of the intervals.
CONFIDENCE = 0.95
#: Two values within this relative difference are a tie (rank and display). Well below
#: every gate tolerance, well above the disagreement of one QP solved by different
#: backends (tests/algorithms/test_mpc_qp.py).
TIE_RTOL = 1e-4


def shifted_geometric_mean(values: Any, shift: float) -> float:
    """``exp(mean(log(x + shift))) - shift`` of non-negative values (NaN when empty)."""
    x = np.asarray(values, dtype=float)
    x = x[~np.isnan(x)]
    if x.size == 0:
        return math.nan
    return float(np.exp(np.mean(np.log(x + shift))) - shift)


def paired_sgm_ratio(a: Any, b: Any, *, shift: float, resamples: int, seed: int,
                     strata: list[str] | None = None) -> tuple[float, float, float]:
    """``SGM(a) / SGM(b)`` of paired scores (one pair per dataset) and its paired
    bootstrap interval at :data:`CONFIDENCE`.

    ``SGM(x) = exp(mean(log(x + shift))) - shift``; the bootstrap draws the datasets with
    replacement (``resamples`` draws from ``numpy.random.default_rng(seed)``), the same
    draw for both, so the interval is that of the ratio, not of two independent means.
    With ``strata`` (a stratum per dataset, e.g. the manoeuvre class) it draws within
    every stratum (:func:`resample_indices`).

    Raises
    ------
    ValueError
        ``a`` and ``b`` are not two 1-D arrays of the same, non-zero length.
    """
    x, y = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if x.ndim != 1 or x.shape != y.shape or x.size == 0:
        raise ValueError(f"paired_sgm_ratio needs two 1-D arrays of one length, got shapes "
                         f"{x.shape} and {y.shape}")
    lx, ly = np.log(x + shift), np.log(y + shift)
    ratio = (math.exp(lx.mean()) - shift) / (math.exp(ly.mean()) - shift)
    picks = resample_indices(x.size, resamples, np.random.default_rng(seed), strata)
    boot = (np.exp(lx[picks].mean(axis=1)) - shift) / (np.exp(ly[picks].mean(axis=1)) - shift)
    tail = round(50.0 * (1.0 - CONFIDENCE), 10)  # 2.5 [%] at 95 %
    lo, hi = np.percentile(boot, [tail, 100.0 - tail])
    return ratio, float(lo), float(hi)


def tie_groups(values: Any, *, rtol: float = TIE_RTOL) -> np.ndarray:
    """Group index of each value, groups numbered in ascending order of value: sorted
    values form one group while each is within ``rtol`` (relative) of the group's
    smallest. NaN values get group -1."""
    v = np.asarray(values, dtype=float)
    out = np.full(v.shape, -1, dtype=int)
    order = [i for i in np.argsort(v, kind="stable") if not math.isnan(v[i])]
    group, start = -1, math.nan
    for i in order:
        x = float(v[i])
        if group < 0 or x - start > rtol * max(abs(start), abs(x)) + 1e-300:
            group += 1
            start = x
        out[i] = group
    return out


def tied_ranks(values: Any, *, rtol: float = TIE_RTOL, method: str = "average"
               ) -> np.ndarray:
    """Ranks (1 = smallest) with values within ``rtol`` tied.

    Parameters
    ----------
    values : array_like
        Lower is better; NaN values get rank NaN.
    rtol : float
        Relative tolerance of a tie (see :func:`tie_groups`).
    method : str
        ``average`` (tied values share the mean of their positions, as the Friedman test
        ranks) or ``min`` (competition ranking, 1, 1, 3: the leaderboard's display).
    """
    if method not in ("average", "min"):
        raise ValueError(f"method must be average or min, got {method!r}")
    groups = tie_groups(values, rtol=rtol)
    ranks = np.full(groups.shape, math.nan)
    pos = 0
    for g in range(int(groups.max(initial=-1)) + 1):
        members = np.flatnonzero(groups == g)
        n = members.size
        ranks[members] = pos + 1 if method == "min" else pos + (n + 1) / 2
        pos += n
    return ranks


def _quantise_ties(matrix: pd.DataFrame, rtol: float) -> pd.DataFrame:
    """Each dataset's values with the members of a tie group set to the group's smallest
    value, so the tests' own exact tie handling sees the ties."""
    out = matrix.copy()
    for col in out.columns:
        v = out[col].to_numpy(dtype=float, copy=True)
        groups = tie_groups(v, rtol=rtol)
        for g in set(groups.tolist()) - {-1}:
            members = groups == g
            v[members] = v[members].min()
        out[col] = v
    return out


def complete_block(matrix: pd.DataFrame) -> pd.DataFrame:
    """The datasets (columns) on which every label has a value."""
    return matrix.loc[:, matrix.notna().all(axis=0)]


def bootstrap_sgm(matrix: pd.DataFrame, *, shift: float, ranked: list[str] | None = None,
                  n_resamples: int = BOOTSTRAP_RESAMPLES, seed: int = BOOTSTRAP_SEED,
                  level: float = CONFIDENCE,
                  strata: list[str] | None = None) -> pd.DataFrame:
    """Percentile bootstrap intervals of each label's shifted geometric mean over datasets.

    The datasets are resampled with replacement (the same resample for every label, so
    the normalised score ``SGM / best SGM`` of each resample is paired).

    Parameters
    ----------
    matrix : DataFrame
        Score matrix (labels x datasets).
    shift : float
        Shift of the geometric mean.
    ranked : list of str, optional
        Labels that define "best" in the normalised score (default: all).
    n_resamples, seed, level :
        Bootstrap size, seed of ``numpy.random.default_rng`` and interval level.
    strata : list of str, optional
        A stratum (e.g. the manoeuvre class, SPEC 12.6) per dataset column: each
        resample then draws, within every stratum, as many datasets as it holds, so the
        resampled set keeps the class composition. None: one stratum.

    Returns
    -------
    DataFrame
        Index the labels; columns ``sgm``, ``sgm_lo``, ``sgm_hi``, ``score_lo``,
        ``score_hi``.
    """
    labels = list(matrix.index)
    values = matrix.to_numpy(dtype=float)
    n = values.shape[1]
    sgm = np.array([shifted_geometric_mean(row, shift) for row in values])
    if n == 0:
        nan = np.full(len(labels), math.nan)
        return pd.DataFrame({"sgm": sgm, "sgm_lo": nan, "sgm_hi": nan, "score_lo": nan,
                             "score_hi": nan}, index=labels)
    rng = np.random.default_rng(seed)
    idx = resample_indices(n, n_resamples, rng, strata)
    logs = np.log(values + shift)                    # (L, n)
    picked = logs[:, idx]                            # (L, B, n)
    with np.errstate(invalid="ignore"):
        counts = np.sum(~np.isnan(picked), axis=2)
        sums = np.nansum(picked, axis=2)
        mean_log = np.where(counts > 0, sums / np.maximum(counts, 1), np.nan)
    boot = np.exp(mean_log) - shift                  # (L, B)
    chosen = [labels.index(lb) for lb in (ranked or labels)]
    best = np.nanmin(boot[chosen], axis=0) if chosen else np.full(n_resamples, np.nan)
    with np.errstate(divide="ignore", invalid="ignore"):
        score = boot / best
    q = [100 * (1 - level) / 2, 100 * (1 + level) / 2]
    with np.errstate(invalid="ignore"):
        s_lo, s_hi = np.nanpercentile(boot, q, axis=1)
        c_lo, c_hi = np.nanpercentile(score, q, axis=1)
    return pd.DataFrame({"sgm": sgm, "sgm_lo": s_lo, "sgm_hi": s_hi, "score_lo": c_lo,
                         "score_hi": c_hi}, index=labels)


def resample_indices(n: int, n_resamples: int, rng: np.random.Generator,
                     strata: list[str] | None = None) -> np.ndarray:
    """Bootstrap resamples of ``n`` datasets, one row of column indices per resample.

    Parameters
    ----------
    n : int
        Number of datasets.
    n_resamples : int
        Number of resamples (rows).
    rng : numpy.random.Generator
        The generator; its draws are taken in a fixed order (every stratum in order of
        first appearance), so a seed gives the same resamples.
    strata : list of str, optional
        A stratum per dataset: each resample draws, within every stratum, as many
        datasets as it holds (the columns are grouped by stratum). None: one stratum.

    Returns
    -------
    ndarray of int, shape (n_resamples, n)

    Raises
    ------
    ValueError
        ``strata`` of the wrong length.
    """
    if strata is None:
        return rng.integers(0, n, size=(n_resamples, n))
    if len(strata) != n:
        raise ValueError(f"strata has {len(strata)} labels for {n} datasets")
    labels_arr = np.asarray(strata, dtype=object)
    parts = []
    for s in dict.fromkeys(strata):  # first-appearance order: deterministic
        cols = np.flatnonzero(labels_arr == s)
        parts.append(cols[rng.integers(0, cols.size, size=(n_resamples, cols.size))])
    return np.concatenate(parts, axis=1)


def nemenyi_critical_difference(n_algorithms: int, n_datasets: int,
                                alpha: float = 1 - CONFIDENCE) -> float:
    """Nemenyi critical difference of mean ranks (Demsar 2006):
    ``q_alpha / sqrt(2) * sqrt(k (k + 1) / (6 N))``, ``q_alpha`` the studentized range
    quantile for ``k`` groups and infinite degrees of freedom."""
    k, n = n_algorithms, n_datasets
    if k < 2 or n < 1:
        return math.nan
    q = float(scipy.stats.studentized_range.ppf(1 - alpha, k, np.inf))
    return q / math.sqrt(2) * math.sqrt(k * (k + 1) / (6 * n))


def friedman_nemenyi(matrix: pd.DataFrame, *, rtol: float = TIE_RTOL,
                     alpha: float = 1 - CONFIDENCE) -> dict[str, Any]:
    """Mean ranks, the Friedman test and the Nemenyi post-hoc p-values.

    Computed on the complete block (datasets every label has), with values within
    ``rtol`` tied.

    Returns
    -------
    dict
        ``labels``, ``n_datasets``, ``mean_rank`` (per label), ``statistic``,
        ``p_value`` (None when the test is undefined: fewer than 3 labels or 2 datasets,
        or every dataset ties every label), ``critical_difference``, ``alpha`` and
        ``nemenyi_p`` (matrix, rows and columns in ``labels`` order; None without a test).
    """
    block = _quantise_ties(complete_block(matrix), rtol)
    labels = [str(x) for x in block.index]
    k, n = block.shape
    ranks = np.column_stack([tied_ranks(block[c].to_numpy(), rtol=0.0)
                             for c in block.columns]) if n else np.zeros((k, 0))
    mean_rank = {lb: (float(np.mean(ranks[i])) if n else math.nan)
                 for i, lb in enumerate(labels)}
    out: dict[str, Any] = {"labels": labels, "n_datasets": int(n), "mean_rank": mean_rank,
                           "statistic": None, "p_value": None, "alpha": alpha,
                           "critical_difference": nemenyi_critical_difference(k, n, alpha),
                           "nemenyi_p": None}
    if k < 3 or n < 2:
        return out
    data = block.to_numpy(dtype=float)
    if np.all(np.ptp(data, axis=0) == 0):
        return out  # no information: every dataset ties every label
    with np.errstate(divide="ignore", invalid="ignore"):
        res = scipy.stats.friedmanchisquare(*data)
    out["statistic"] = float(res.statistic)
    out["p_value"] = float(res.pvalue)
    pvals = nemenyi_friedman_pvalues(data.T)
    out["nemenyi_p"] = [[float(pvals[i, j]) for j in range(k)] for i in range(k)]
    return out


def nemenyi_friedman_pvalues(blocks: Any) -> np.ndarray:
    """Pairwise p-values of the Nemenyi post-hoc test after a Friedman test (Demsar
    2006): ranks within each block (ties averaged), the mean rank ``R_i`` of each group,
    ``q = |R_i - R_j| / sqrt(k (k + 1) / (6 N))`` and ``p = P(Q > q sqrt(2))`` for the
    studentized range with ``k`` groups and infinite degrees of freedom
    (:data:`scipy.stats.studentized_range`).

    Parameters
    ----------
    blocks : array_like, shape (N, k)
        One row per block (dataset), one column per group (algorithm).

    Returns
    -------
    ndarray, shape (k, k)
        Symmetric, 1 on the diagonal.
    """
    values = np.asarray(blocks, dtype=float)
    n, k = values.shape
    mean_ranks = scipy.stats.rankdata(values, axis=1, method="average").mean(axis=0)
    upper = np.triu_indices(k, 1)
    q = np.abs(mean_ranks[upper[0]] - mean_ranks[upper[1]]) / math.sqrt(
        k * (k + 1.0) / (6.0 * n))
    p = np.ones((k, k))
    p[upper] = scipy.stats.studentized_range.sf(q * math.sqrt(2.0), k, np.inf)
    p[(upper[1], upper[0])] = p[upper]
    return p


def nemenyi_cliques(labels: list[str], pvalues: Any, alpha: float) -> list[set[str]]:
    """The groups of labels the Nemenyi test does not separate: the maximal cliques of
    the graph that joins two labels when their p-value is not below ``alpha`` (a
    critical-difference diagram draws one bar per clique of two or more).

    Bron-Kerbosch with pivoting, in the labels' order, so the cliques come out in a
    fixed order.
    """
    p = np.asarray(pvalues, dtype=float)
    joined = {a: {b for j, b in enumerate(labels) if j != i and not p[i, j] < alpha}
              for i, a in enumerate(labels)}
    order = {lb: i for i, lb in enumerate(labels)}
    found: list[set[str]] = []

    def expand(clique: set[str], candidates: set[str], visited: set[str]) -> None:
        if not candidates and not visited:
            found.append(clique)
            return
        pivot = max(candidates | visited,
                    key=lambda v: (len(candidates & joined[v]), -order[v]))
        for v in sorted(candidates - joined[pivot], key=order.__getitem__):
            expand(clique | {v}, candidates & joined[v], visited & joined[v])
            candidates = candidates - {v}
            visited = visited | {v}

    if labels:
        expand(set(), set(labels), set())
    return found


def kendall_tau(a: Any, b: Any) -> float:
    """Kendall's tau-b of two score lists (rank agreement of two rankings; 1 = the same
    order): ``scipy.stats.kendalltau``. NaN when either list is constant."""
    res = scipy.stats.kendalltau(np.asarray(a, dtype=float), np.asarray(b, dtype=float))
    return float(res.statistic)


def aggregation_table(matrix: pd.DataFrame, *, shift: float, rtol: float = TIE_RTOL
                      ) -> pd.DataFrame:
    """Each label's average under four aggregations and its rank under each.

    Columns ``sgm`` (shifted geometric mean), ``mean`` (arithmetic), ``median`` and
    ``mean_rank`` (over the complete block, ties averaged), plus ``rank_<column>``
    (competition ranks, ties shared). A reader sees at once whether the ranking depends
    on the average chosen.
    """
    labels = list(matrix.index)
    values = matrix.to_numpy(dtype=float)
    fr = friedman_nemenyi(matrix, rtol=rtol)
    table = pd.DataFrame({
        "sgm": [shifted_geometric_mean(r, shift) for r in values],
        "mean": [float(np.nanmean(r)) if np.any(~np.isnan(r)) else math.nan for r in values],
        "median": [float(np.nanmedian(r)) if np.any(~np.isnan(r)) else math.nan
                   for r in values],
        "mean_rank": [fr["mean_rank"].get(str(lb), math.nan) for lb in labels],
    }, index=labels)
    for col in ("sgm", "mean", "median", "mean_rank"):
        # mean ranks are already coarse; tie them only when equal
        tol = 1e-9 if col == "mean_rank" else rtol
        table[f"rank_{col}"] = tied_ranks(table[col].to_numpy(), rtol=tol, method="min")
    return table
