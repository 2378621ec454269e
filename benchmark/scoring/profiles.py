"""Dolan-More performance profiles (Dolan and More 2002, as qpbenchmark draws them).

For a cost table ``t[d, a]`` (datasets by algorithms, lower is better, a failure as
``inf``), the performance ratio of algorithm ``a`` on dataset ``d`` is
``r[d, a] = t[d, a] / min_b t[d, b]`` and its profile ``rho_a(tau)`` is the fraction of
datasets on which ``r[d, a] <= tau``: ``rho_a(1)`` is the fraction it wins (ties count
for every tied algorithm), ``rho_a(tau)`` for large ``tau`` the fraction it finishes at
all.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

__all__ = ["performance_profile", "performance_ratios"]


def performance_ratios(costs: pd.DataFrame) -> pd.DataFrame:
    """``t[d, a] / min_b t[d, b]`` per dataset (rows) and algorithm (columns).

    A dataset on which no algorithm has a finite positive cost is dropped (nothing to
    compare); a non-finite cost is an ``inf`` ratio.

    Raises
    ------
    ValueError
        A negative cost.
    """
    t = costs.astype(float).where(np.isfinite(costs.astype(float)), np.inf)
    if (t < 0).to_numpy().any():
        raise ValueError("performance_ratios: costs must be non-negative")
    best = t.min(axis=1)
    keep = np.isfinite(best) & (best > 0)
    return t[keep].div(best[keep], axis=0)


def performance_profile(costs: pd.DataFrame, taus: np.ndarray | None = None
                        ) -> tuple[np.ndarray, pd.DataFrame]:
    """The profile ``rho_a(tau)`` of every algorithm.

    Parameters
    ----------
    costs : DataFrame
        Datasets by algorithms, lower is better, a failure as ``inf`` or NaN.
    taus : ndarray, optional
        The ratios to evaluate at; default every distinct finite ratio (and 1), where
        the step function changes.

    Returns
    -------
    taus : ndarray
        Sorted ratios (>= 1).
    rho : DataFrame
        One row per tau, one column per algorithm: the fraction of the datasets with
        ``r <= tau``.
    """
    r = performance_ratios(costs)
    if taus is None:
        finite = r.to_numpy()[np.isfinite(r.to_numpy())]
        taus = np.unique(np.concatenate([[1.0], finite]))
    taus = np.asarray(taus, dtype=float)
    n = max(len(r), 1)
    vals = r.to_numpy()
    rho = (vals[None, :, :] <= taus[:, None, None]).sum(axis=1) / n
    return taus, pd.DataFrame(rho, index=taus, columns=r.columns)
