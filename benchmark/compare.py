"""``cuebench compare BASELINE CURRENT``: the CI regression gate (SPEC section 9).

Quality metrics are gated with the per-metric tolerances of :data:`TOLERANCES` (stated
here and nowhere else); compute times are shown, never gated. Exit 1 when any quality
metric of a row is worse than the baseline beyond its tolerance, a row went from ``ok`` to
not ok (or disappeared), or a new command violation appeared; 0 otherwise. A Markdown
table of every change is printed on stdout.
"""

from __future__ import annotations

import math
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd

from benchmark.results import row_label

__all__ = ["TOLERANCES", "Tolerance", "compare_dirs", "compare_rows", "update_baseline"]


@dataclass(frozen=True)
class Tolerance:
    """How a metric may change before it counts as a regression.

    ``better`` is ``lower``, ``higher`` or ``abs_lower`` (smaller magnitude is better); a
    change is a regression when it is worse by more than ``max(rel * |baseline|, abs)``.
    """

    better: str
    rel: float
    abs: float


#: Per-metric tolerances of the gate (the one place they are stated).
TOLERANCES: dict[str, Tolerance] = {
    "sensed_rmse": Tolerance("lower", 0.01, 1e-12),
    "sensed_nrmse": Tolerance("lower", 0.01, 1e-9),
    "sensed_peak_error": Tolerance("lower", 0.02, 1e-12),
    "sensed_corr": Tolerance("higher", 0.0, 0.005),
    "lag_s": Tolerance("abs_lower", 0.0, 0.005),
    "false_cue_frac": Tolerance("lower", 0.05, 0.002),
    "command_violation_count": Tolerance("lower", 0.0, 0.0),
    "solver_failure_count": Tolerance("lower", 0.0, 0.0),
    "overshoot_frac": Tolerance("lower", 0.05, 0.005),
    "rise_time_s": Tolerance("lower", 0.05, 0.005),
    "settling_time_s": Tolerance("lower", 0.05, 0.01),
}
#: Shown, never gated.
TIMING = ("step_time_median_us", "step_time_p99_us")
KEY = ("dataset", "algorithm", "variant", "preset", "problem_hash")


def _load(directory: Path) -> pd.DataFrame:
    """The rows of a results directory: ``results.csv`` is the source of record
    (``leaderboard.json`` is derived and never read here)."""
    from benchmark.results import read_results

    return read_results(Path(directory))


def _worse(metric: str, base: float | None, cur: float | None) -> tuple[bool, float]:
    """(is a regression, signed change where positive = worse)."""
    tol = TOLERANCES[metric]
    if base is None:
        return False, 0.0
    if cur is None:
        return True, math.inf  # a metric that became undefined
    if tol.better == "lower":
        change = cur - base
    elif tol.better == "higher":
        change = base - cur
    else:
        change = abs(cur) - abs(base)
    return change > max(tol.rel * abs(base), tol.abs), change


def compare_rows(baseline: pd.DataFrame, current: pd.DataFrame) -> tuple[list[dict[str, Any]],
                                                                         bool]:
    """Compare two row tables; return (changes, any regression)."""
    base = {tuple(r[k] for k in KEY): r for r in baseline.to_dict("records")}
    cur = {tuple(r[k] for k in KEY): r for r in current.to_dict("records")}
    changes: list[dict[str, Any]] = []
    regression = False
    for key in sorted(set(base) | set(cur)):
        b, c = base.get(key), cur.get(key)
        label = {"dataset": key[0], "algorithm": row_label(key[1], key[2]), "preset": key[3],
                 "problem_hash": key[4]}
        if c is None:
            assert b is not None
            changes.append({**label, "metric": "row", "baseline": b["status"],
                            "current": "missing", "verdict": "REGRESSION"})
            regression = True
            continue
        if b is None:
            changes.append({**label, "metric": "row", "baseline": "missing",
                            "current": c["status"], "verdict": "new"})
            continue
        if b["status"] == "ok" and c["status"] != "ok":
            changes.append({**label, "metric": "status", "baseline": "ok",
                            "current": c["status"], "verdict": "REGRESSION"})
            regression = True
        elif b["status"] != c["status"]:
            changes.append({**label, "metric": "status", "baseline": b["status"],
                            "current": c["status"], "verdict": "improved"})
        for metric in TOLERANCES:
            bv, cv = _num(b.get(metric)), _num(c.get(metric))
            if bv is None and cv is None:
                continue
            worse, delta = _worse(metric, bv, cv)
            if worse:
                regression = True
            if worse or (bv is not None and cv is not None and bv != cv):
                changes.append({**label, "metric": metric, "baseline": bv, "current": cv,
                                "verdict": "REGRESSION" if worse else (
                                    "worse (within tolerance)" if delta > 0 else "better")})
        for metric in TIMING:
            bv, cv = _num(b.get(metric)), _num(c.get(metric))
            if bv is not None and cv is not None and bv != cv:
                changes.append({**label, "metric": metric, "baseline": bv, "current": cv,
                                "verdict": "timing (not gated)"})
    return changes, regression


def _num(v: Any) -> float | None:
    if v is None:
        return None
    try:
        x = float(v)
    except (TypeError, ValueError):
        return None
    return None if math.isnan(x) else x


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:.6g}"
    return str(v)


def compare_dirs(baseline: Path, current: Path) -> int:
    """Print the Markdown diff of two results directories; return the exit code."""
    base, cur = _load(baseline), _load(current)
    changes, regression = compare_rows(base, cur)
    gated = [c for c in changes if c["verdict"] != "timing (not gated)"]
    timing = [c for c in changes if c["verdict"] == "timing (not gated)"]
    print(f"## cuebench compare: {baseline} -> {current}\n")
    print("Tolerances: " + ", ".join(f"{m} {t.better} (rel {t.rel:g}, abs {t.abs:g})"
                                     for m, t in TOLERANCES.items()) + "\n")
    if gated:
        print("| dataset | algorithm | preset | metric | baseline | current | verdict |")
        print("|---|---|---|---|---|---|---|")
        for c in gated:
            print(f"| {c['dataset']} | {c['algorithm']} | {c['preset']} | {c['metric']} | "
                  f"{_fmt(c['baseline'])} | {_fmt(c['current'])} | {c['verdict']} |")
    else:
        print("No quality metric changed.")
    if timing:
        print(f"\n{len(timing)} timing values changed (shown, not gated):\n")
        print("| dataset | algorithm | metric | baseline | current |")
        print("|---|---|---|---|---|")
        for c in timing:
            print(f"| {c['dataset']} | {c['algorithm']} | {c['metric']} | "
                  f"{_fmt(c['baseline'])} | {_fmt(c['current'])} |")
    n_reg = sum(c["verdict"] == "REGRESSION" for c in changes)
    print(f"\n{'REGRESSION' if regression else 'OK'}: {n_reg} regressions in "
          f"{len(cur)} rows")
    return 1 if regression else 0


def update_baseline(source: Path, target: Path) -> None:
    """Copy ``leaderboard.json``, ``results.csv`` and ``results.meta.json`` of a results
    directory into the baseline directory (the explicit baseline update)."""
    src = Path(source)
    _load(src)  # refuses a missing or unreadable results table
    tgt = Path(target)
    tgt.mkdir(parents=True, exist_ok=True)
    for name in ("leaderboard.json", "results.csv", "results.meta.json"):
        if (src / name).exists():
            shutil.copy2(src / name, tgt / name)
