"""Leaderboard: shifted geometric mean of ``sensed_nrmse`` and success rate per algorithm.

qpbenchmark's idiom: each algorithm's score over the datasets is the shifted geometric mean
``exp(mean(log(x + shift))) - shift`` (shift 0.01, SPEC section 9), normalised so the best
algorithm scores 1.0, one ranking per problem configuration (preset and problem hash). A
row that is not ``ok`` (or has no defined ``sensed_nrmse``) counts with
:data:`FAILURE_PENALTY` times the worst ``sensed_nrmse`` of its dataset, so failing cannot
improve a score. Reference rows (``none``) are shown but left out of the normalisation.
The success rate counts rows that are ``ok`` and whose p99 step time is within the control
period (SPEC 11.2; the deadline part is reported, never gated by ``cuebench compare``).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pandas as pd

from benchmark.metrics import QUALITY_COLUMNS
from benchmark.results import row_label

__all__ = ["FAILURE_PENALTY", "SHIFT", "leaderboard", "shifted_geometric_mean"]

#: Shift of the geometric mean (SPEC section 9).
SHIFT = 0.01
#: A failed row counts as this multiple of the worst sensed_nrmse of its dataset.
FAILURE_PENALTY = 10.0


def shifted_geometric_mean(values: Any, shift: float = SHIFT) -> float:
    """``exp(mean(log(x + shift))) - shift`` of non-negative values."""
    x = np.asarray(values, dtype=float)
    if x.size == 0:
        return math.nan
    return float(np.exp(np.mean(np.log(x + shift))) - shift)


def leaderboard(results: pd.DataFrame, dt_s_by_problem: dict[str, float],
                references: set[str] | None = None) -> dict[str, Any]:
    """Leaderboard of a results table (JSON-ready), one ranking per problem configuration.

    Parameters
    ----------
    results : DataFrame
        ``results.csv`` rows.
    dt_s_by_problem : dict
        Control period [s] of each problem hash in the table (the step-time deadline).
    references : set of str, optional
        Row labels of reference algorithms (``none``): ranked for reading, but left out
        of the best = 1.0 normalisation and of the failure penalty's worst case.

    Returns
    -------
    dict
        ``{"metric", "shift", "failure_penalty", "ranking": [...], "rows": [...]}`` with
        ``ranking`` sorted best first within each ``(preset, problem_hash)`` (``score``
        1.0 for the best non-reference row label of each).
    """
    refs = references or set()
    labels = [row_label(a, v) for a, v in zip(results["algorithm"], results["variant"],
                                                 strict=True)]
    results = results.assign(label=labels)
    ranking: list[dict[str, Any]] = []
    for (preset, p_hash), table in results.groupby(["preset", "problem_hash"], sort=True):
        dt_us = dt_s_by_problem.get(str(p_hash), math.nan) * 1e6
        worst: dict[str, float] = {}
        for ds, grp in table.groupby("dataset"):
            ok = grp[(grp["status"] == "ok") & grp["sensed_nrmse"].notna()
                     & ~grp["label"].isin(refs)]
            worst[str(ds)] = float(ok["sensed_nrmse"].max()) if len(ok) else 1.0
        entries: list[dict[str, Any]] = []
        for label, grp in table.groupby("label", sort=True):
            vals = []
            for rec in grp.to_dict("records"):
                nrmse: Any = rec["sensed_nrmse"]
                good = rec["status"] == "ok" and not pd.isna(nrmse)
                vals.append(float(nrmse) if good
                            else FAILURE_PENALTY * worst[str(rec["dataset"])])
            success = (grp["status"] == "ok") & (grp["step_time_p99_us"] <= dt_us)
            entries.append({
                "preset": str(preset), "problem_hash": str(p_hash), "label": str(label),
                "algorithm": str(grp["algorithm"].iloc[0]),
                "variant": str(grp["variant"].iloc[0]), "reference": label in refs,
                "sgm_sensed_nrmse": shifted_geometric_mean(vals),
                "rows": len(grp), "ok": int((grp["status"] == "ok").sum()),
                "success_rate": float(success.mean()),
                "step_time_median_us": float(grp["step_time_median_us"].median()),
                "step_time_p99_us": float(grp["step_time_p99_us"].max()),
            })
        ranked = [e for e in entries if not e["reference"]] or entries
        best = min(e["sgm_sensed_nrmse"] for e in ranked)
        for e in entries:
            e["score"] = e["sgm_sensed_nrmse"] / best if best > 0 else math.nan
        ranking.extend(sorted(entries, key=lambda e: (e["score"], e["label"])))
    keep = ["dataset", "algorithm", "variant", "preset", "problem_hash", "status",
            "params_hash", "dataset_hash", "code_version", "code_hash", *QUALITY_COLUMNS,
            "step_time_median_us", "step_time_p99_us"]
    rows = [{k: _clean(v) for k, v in rec.items()}
            for rec in results[keep].to_dict("records")]
    return {"metric": "sensed_nrmse", "shift": SHIFT, "failure_penalty": FAILURE_PENALTY,
            "ranking": ranking, "rows": rows}


def _clean(v: Any) -> Any:
    if isinstance(v, float) and math.isnan(v):
        return None
    if isinstance(v, np.generic):
        return v.item()
    return v
