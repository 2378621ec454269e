"""Leaderboard: shifted geometric mean of the headline ``cue_nrmse`` (SPEC 12.2) with
bootstrap intervals, group scores, ranks with ties, the Friedman test, the aggregation
sensitivity, and the ranking over the pathway weights and under each built-in perception
model (Kendall's tau against the headline).

qpbenchmark's idiom: each algorithm's score over the datasets is the shifted geometric mean
``exp(mean(log(x + shift))) - shift`` (shift 0.01, SPEC section 9), normalised so the best
algorithm scores 1.0, one ranking per problem configuration (preset and problem hash). A
row that is not ``ok`` (or has no defined ``cue_nrmse``) counts with
:data:`FAILURE_PENALTY` times the worst ``cue_nrmse`` of its dataset, so failing cannot
improve a score. A dataset with nothing to cue (``nothing_to_cue``, SPEC 12.2) is left out
of the scores and listed. Reference rows (``none``, meta ``reference: true``) are shown but left out
of the normalisation, of the ranks and of the rank tests (SPEC 11.2). The success rate
counts rows that are ``ok`` and whose p99 step time is within the control period.

Statistics (:mod:`cueing_bench.scoring.stats`): a seeded 95 % percentile bootstrap over datasets of
each score; separate scores for the ``synthetic`` and ``flight`` dataset groups; mean
ranks with the Friedman test and Nemenyi post-hoc p-values; the ranking under four
averages. Scores within :data:`~cueing_bench.scoring.stats.TIE_RTOL` of each other are ties
and share a rank.

``leaderboard.json`` is derived from ``results.csv`` and records the SHA-256 of the table
it was built from (``results_hash``); :func:`load_leaderboard` refuses a stale one and
:func:`current_leaderboard` rebuilds it.
"""

from __future__ import annotations

import hashlib
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from cueing_bench.errors import ResultsError
from cueing_bench.model.perception import BUILTIN_MODELS
from cueing_bench.results.table import finite_or_none as _num
from cueing_bench.results.table import read_meta, read_results, row_label, write_json
from cueing_bench.scoring.functions import cue_nrmse
from cueing_bench.scoring.metrics import HEADLINE, QUALITY_COLUMNS
from cueing_bench.scoring.stats import (
    BOOTSTRAP_RESAMPLES,
    BOOTSTRAP_SEED,
    CONFIDENCE,
    TIE_RTOL,
    aggregation_table,
    bootstrap_sgm,
    friedman_nemenyi,
    kendall_tau,
    tied_ranks,
)
from cueing_bench.scoring.stats import shifted_geometric_mean as _sgm

__all__ = [
    "FAILURE_PENALTY",
    "FORMAT",
    "GROUPS",
    "SHIFT",
    "WEIGHTS",
    "build_leaderboard",
    "current_leaderboard",
    "dataset_groups",
    "leaderboard",
    "load_leaderboard",
    "nothing_to_cue",
    "results_hash",
    "score_matrix",
    "sensitivity",
    "shifted_geometric_mean",
]

#: Shift of the geometric mean (SPEC section 9).
SHIFT = 0.01
#: A failed row counts as this multiple of the worst cue_nrmse of its dataset.
FAILURE_PENALTY = 10.0
#: Version of the ``leaderboard.json`` layout (3: ranked by cue_nrmse, sensitivity).
FORMAT = 3
#: Weights w of the sustained pathway in the sensitivity ranking (SPEC 12.2).
WEIGHTS: tuple[float, ...] = (0.0, 0.25, 1.0, 4.0, math.inf)
#: Dataset groups, in display order.
GROUPS = ("synthetic", "flight")
_FILE = "leaderboard.json"


def shifted_geometric_mean(values: Any, shift: float = SHIFT) -> float:
    """``exp(mean(log(x + shift))) - shift`` of non-negative values."""
    return _sgm(values, shift)


def results_hash(directory: Path) -> str:
    """SHA-256 (hex) of a results directory's ``results.csv`` bytes."""
    p = Path(directory) / "results.csv"
    try:
        return hashlib.sha256(p.read_bytes()).hexdigest()
    except OSError as exc:
        raise ResultsError(f"{p}: cannot read ({exc.strerror})") from None


def dataset_groups(meta: dict[str, Any], datasets: Any) -> dict[str, str]:
    """Group (``synthetic`` or ``flight``) of each dataset: the meta's ``datasets`` entry,
    else the built-in manifest (manifest entries with a ``file`` are flight, with a
    ``generator`` synthetic), else ``flight`` (a user's dataset file)."""
    known: dict[str, str] = {}
    try:
        from cueing_bench.data.catalog import builtin_datasets

        known = {info.name: info.group for info in builtin_datasets()}
    except Exception:  # a broken manifest must not break a report  # pragma: no cover
        known = {}
    entries = meta.get("datasets", {}) or {}
    out = {}
    for ds in datasets:
        entry = entries.get(str(ds), {})
        group = entry.get("group") if isinstance(entry, dict) else None
        out[str(ds)] = str(group) if group in GROUPS else known.get(str(ds), "flight")
    return out


def _classes(table: pd.DataFrame) -> dict[str, str]:
    """The manoeuvre class of each dataset of a table (its ``dataset_class`` column, else
    the built-in manifest; empty when unknown)."""
    out: dict[str, str] = {}
    if "dataset_class" in table:
        for ds, klass in zip(table["dataset"], table["dataset_class"], strict=True):
            if isinstance(klass, str) and klass:
                out[str(ds)] = klass
    missing = set(map(str, table["dataset"])) - set(out)
    if missing:
        try:
            from cueing_bench.data.catalog import builtin_datasets

            known = {info.name: info.klass for info in builtin_datasets()}
        except Exception:  # a broken manifest must not break a report  # pragma: no cover
            known = {}
        out.update({d: known[d] for d in missing if d in known})
    return out


def _labelled(results: pd.DataFrame) -> pd.DataFrame:
    if "label" in results.columns:
        return results
    return results.assign(label=[row_label(a, v) for a, v in
                                 zip(results["algorithm"], results["variant"], strict=True)])


def nothing_to_cue(table: pd.DataFrame) -> list[str]:
    """Datasets whose rows are marked ``nothing_to_cue`` (SPEC 12.2), sorted."""
    if "nothing_to_cue" not in table.columns:
        return []
    flagged = table[pd.to_numeric(table["nothing_to_cue"], errors="coerce") == 1.0]
    return sorted({str(d) for d in flagged["dataset"]})


def score_matrix(table: pd.DataFrame, references: set[str], metric: str = HEADLINE
                 ) -> pd.DataFrame:
    """Labels x datasets matrix of the values each label is scored with (one problem
    configuration): ``metric`` (default the headline) of an ok row, else
    :data:`FAILURE_PENALTY` times the worst ok non-reference value of that dataset (1.0
    when there is none). Datasets with nothing to cue are left out."""
    table = _labelled(table)
    idle = set(nothing_to_cue(table))
    table = table[~table["dataset"].astype(str).isin(idle)]
    worst: dict[str, float] = {}
    for ds, grp in table.groupby("dataset"):
        ok = grp[(grp["status"] == "ok") & grp[metric].notna()
                 & ~grp["label"].isin(references)]
        worst[str(ds)] = float(ok[metric].max()) if len(ok) else 1.0
    cells: dict[str, dict[str, float]] = {}
    for rec in table.to_dict("records"):
        value: Any = rec[metric]
        good = rec["status"] == "ok" and not pd.isna(value)
        cells.setdefault(str(rec["label"]), {})[str(rec["dataset"])] = (
            float(value) if good else FAILURE_PENALTY * worst[str(rec["dataset"])])
    labels = sorted(cells)
    datasets = sorted({d for row in cells.values() for d in row})
    return pd.DataFrame([[cells[lb].get(d, math.nan) for d in datasets] for lb in labels],
                        index=labels, columns=datasets, dtype=float)


def _weighted(table: pd.DataFrame, w: float) -> pd.Series:
    """``cue_nrmse_w`` of every row (SPEC 12.2) from its two pathway columns."""
    return pd.Series([cue_nrmse(float(a), float(b), w) if pd.notna(a) and pd.notna(b)
                      else math.nan for a, b in zip(table["sensed_nrmse"],
                                                    table["sustained_force_nrmse"],
                                                    strict=True)],
                     index=table.index, dtype=float)


def _sensitivity_entry(name: str, matrix: pd.DataFrame, ranked: list[str],
                       headline: dict[str, float]) -> dict[str, Any]:
    """One ranking of the sensitivity tables: each label's SGM (references included), the
    ranked labels' ranks, and Kendall's tau of the ranking against the headline's."""
    sgm = {str(lb): _sgm(matrix.loc[lb].dropna().to_numpy(), SHIFT) for lb in matrix.index}
    ranks = dict(zip(ranked, tied_ranks([sgm[lb] for lb in ranked], method="min"),
                     strict=True))
    both = [lb for lb in ranked if math.isfinite(sgm[lb]) and lb in headline]
    tau = (kendall_tau([sgm[lb] for lb in both], [headline[lb] for lb in both])
           if len(both) >= 2 else None)
    return {"name": name, "sgm": {lb: _num(v) for lb, v in sgm.items()},
            "rank": {lb: int(r) for lb, r in ranks.items()}, "kendall_tau": _num(tau)}


def sensitivity(table: pd.DataFrame, references: set[str]) -> dict[str, list[dict[str, Any]]]:
    """The ranking of one problem configuration over the pathway weights ``w`` of
    :data:`WEIGHTS` and under each built-in perception model (SPEC 12.2, 12.3), each with
    Kendall's tau against the headline (w = 1 on the problem's model)."""
    table = _labelled(table)
    head = score_matrix(table, references)
    ranked = [lb for lb in head.index if lb not in references]
    if not ranked:
        return {"weights": [], "models": []}
    headline = {lb: _sgm(head.loc[lb].dropna().to_numpy(), SHIFT) for lb in ranked}
    weights = []
    for w in WEIGHTS:
        m = score_matrix(table.assign(_w=_weighted(table, w)), references, "_w")
        weights.append(_sensitivity_entry("inf" if math.isinf(w) else f"{w:g}", m, ranked,
                                          headline))
    models = []
    for model in BUILTIN_MODELS:
        col = f"cue_nrmse_{model}"
        if col in table.columns and table[col].notna().any():
            models.append(_sensitivity_entry(model, score_matrix(table, references, col),
                                             ranked, headline))
    return {"weights": weights, "models": models}


def _pair(lo: Any, hi: Any) -> list[float | None]:
    return [_num(lo), _num(hi)]


def _scores(matrix: pd.DataFrame, ranked: list[str],
            strata: list[str] | None = None) -> dict[str, dict[str, Any]]:
    """SGM, interval, normalised score and competition rank of each label of a matrix
    (``strata``: a bootstrap stratum per dataset column, SPEC 12.6)."""
    if matrix.shape[1] == 0:
        return {}
    boot: dict[Any, dict[Any, Any]] = bootstrap_sgm(matrix, shift=SHIFT,
                                                    ranked=ranked or None,
                                                    strata=strata).to_dict("index")
    sgm = {str(lb): float(row["sgm"]) for lb, row in boot.items()}
    best_pool = [sgm[lb] for lb in ranked] or list(sgm.values())
    best = float(np.nanmin(best_pool)) if len(best_pool) else math.nan
    ranks = dict(zip(ranked, tied_ranks([sgm[lb] for lb in ranked], method="min"),
                     strict=True)) if ranked else {}
    out: dict[str, dict[str, Any]] = {}
    for lb, row in boot.items():
        rank = ranks.get(str(lb))
        tied = rank is not None and sum(r == rank for r in ranks.values()) > 1
        out[str(lb)] = {
            "n_datasets": int(matrix.loc[lb].notna().sum()),
            "sgm": _num(row["sgm"]), "sgm_ci95": _pair(row["sgm_lo"], row["sgm_hi"]),
            "score": _num(sgm[str(lb)] / best) if best > 0 else None,
            "score_ci95": _pair(row["score_lo"], row["score_hi"]),
            "rank": None if rank is None else int(rank), "tied": bool(tied),
        }
    return out


def leaderboard(results: pd.DataFrame, meta: dict[str, Any], *,
                results_sha256: str = "") -> dict[str, Any]:
    """Leaderboard of a results table (JSON-ready), one ranking per problem configuration.

    Parameters
    ----------
    results : DataFrame
        ``results.csv`` rows (as :func:`cueing_bench.results.table.read_results` returns them).
    meta : dict
        ``results.meta.json``: the control period of each problem (the step-time
        deadline), which labels are references, each dataset's group.
    results_sha256 : str
        SHA-256 of the ``results.csv`` the rows were read from (stored as
        ``results_hash``).

    Returns
    -------
    dict
        ``format``, ``results_hash``, ``metric``, ``shift``, ``failure_penalty``,
        ``bootstrap``, ``tie_rtol``, ``ranking`` (one entry per label and problem
        configuration, sorted by score within each), ``problems`` (per configuration:
        dataset groups, Friedman/Nemenyi, aggregation sensitivity) and ``rows``.
    """
    results = _labelled(results)
    # a row skipped because the algorithm declares it cannot cue the problem's channels
    # is neither a score nor a failure: it is left out
    results = results[results["status"] != "skipped"]
    refs = {lb for lb, e in (meta.get("algorithms", {}) or {}).items()
            if isinstance(e, dict) and e.get("reference")}
    dt_by_problem = {p: _num(v.get("dt_s")) for p, v in (meta.get("problems", {}) or {}).items()
                     if isinstance(v, dict)}
    groups = dataset_groups(meta, results["dataset"].unique())
    ranking: list[dict[str, Any]] = []
    problems: list[dict[str, Any]] = []
    for (preset, p_hash), table in results.groupby(["preset", "problem_hash"], sort=True):
        full = score_matrix(table, refs)
        idle = nothing_to_cue(table)
        ranked = [lb for lb in full.index if lb not in refs]
        classes = _classes(table)
        # SPEC 12.6: a v2 suite run's headline is over its flights (each once), its
        # interval from a bootstrap within each class; the synthetic sets are apart
        v2_sets = (set(table.loc[table["suite"] == "v2", "dataset"].astype(str))
                   if "suite" in table else set())
        v2 = bool(v2_sets)
        head_cols = ([d for d in full.columns if groups.get(d) == "flight" and d in v2_sets]
                     if v2 else list(full.columns))
        matrix = full[head_cols]
        strata = [classes.get(d, "") for d in head_cols] if v2 else None
        overall = _scores(matrix, ranked, strata)
        by_class: dict[str, dict[str, dict[str, Any]]] = {}
        class_members: dict[str, list[str]] = {}
        for klass in sorted({classes.get(d, "") for d in full.columns} - {""}):
            cols = [d for d in full.columns if classes.get(d) == klass]
            class_members[klass] = cols
            by_class[klass] = _scores(full[cols], ranked)
        by_group: dict[str, dict[str, dict[str, Any]]] = {}
        members: dict[str, list[str]] = {}
        for g in GROUPS:
            cols = [d for d in full.columns if groups.get(d) == g]
            if cols:
                members[g] = cols
                by_group[g] = _scores(full[cols], ranked)
        tests = friedman_nemenyi(matrix.loc[ranked]) if ranked else None
        agg = aggregation_table(matrix.loc[ranked], shift=SHIFT) if ranked else None
        # a version-1 meta keyed its problems by preset name
        dt = dt_by_problem.get(str(p_hash), dt_by_problem.get(str(preset)))
        dt_us = (dt if dt is not None else math.nan) * 1e6
        entries: list[dict[str, Any]] = []
        for label, grp in table.groupby("label", sort=True):
            lb = str(label)
            ov = overall.get(lb, {})
            ok = grp[grp["status"] == "ok"]
            success = (grp["status"] == "ok") & (grp["step_time_p99_us"] <= dt_us)
            entries.append({
                "preset": str(preset), "problem_hash": str(p_hash), "label": lb,
                "algorithm": str(grp["algorithm"].iloc[0]),
                "variant": str(grp["variant"].iloc[0]), "reference": lb in refs,
                "rank": ov.get("rank"), "tied": ov.get("tied", False),
                "score": ov.get("score"), "score_ci95": ov.get("score_ci95", [None, None]),
                "sgm_cue_nrmse": ov.get("sgm"),
                "sgm_ci95": ov.get("sgm_ci95", [None, None]),
                "groups": {g: by_group[g][lb] for g in by_group if lb in by_group[g]},
                "classes": {c: by_class[c][lb] for c in by_class if lb in by_class[c]},
                "mean_rank": (_num(tests["mean_rank"].get(lb)) if tests else None),
                "median_sensed_corr": _num(ok["sensed_corr"].median()),
                "median_lag_s": _num(ok["lag_s"].median()),
                "rows": len(grp), "ok": len(ok),
                "success_rate": float(success.mean()),
                "step_time_median_us": _num(grp["step_time_median_us"].median()),
                "step_time_p99_us": _num(grp["step_time_p99_us"].max()),
            })
        entries.sort(key=lambda e: (math.inf if e["score"] is None else e["score"],
                                    e["label"]))
        ranking.extend(entries)
        problems.append({
            "preset": str(preset), "problem_hash": str(p_hash), "dt_s": dt,
            "datasets": members, "n_datasets": int(matrix.shape[1]),
            "headline": {"suite": "v2" if v2 else "", "datasets": head_cols,
                         "strata": "class" if v2 else "none"},
            "classes": class_members,
            "ranked": ranked, "references": sorted(set(matrix.index) & refs),
            "nothing_to_cue": idle,
            "sensitivity": sensitivity(table[table["dataset"].isin(head_cols)], refs),
            "friedman": _clean_tests(tests),
            "aggregation": [] if agg is None else [
                {"label": str(lb), **{k: _num(v) for k, v in row.items()}}
                for lb, row in agg.iterrows()],
        })
    keep = ["dataset", "algorithm", "variant", "preset", "problem_hash", "status",
            "params_hash", "dataset_hash", "code_version", "code_hash", "suite",
            "dataset_class", *QUALITY_COLUMNS,
            "step_time_median_us", "step_time_p99_us"]
    rows = [{k: _clean(v) for k, v in rec.items()}
            for rec in results[keep].to_dict("records")]
    return {"format": FORMAT, "results_hash": results_sha256, "metric": HEADLINE,
            "shift": SHIFT, "failure_penalty": FAILURE_PENALTY,
            "bootstrap": {"resamples": BOOTSTRAP_RESAMPLES, "seed": BOOTSTRAP_SEED,
                          "level": CONFIDENCE, "over": "datasets", "method": "percentile"},
            "tie_rtol": TIE_RTOL, "ranking": ranking, "problems": problems, "rows": rows}


def _clean_tests(tests: dict[str, Any] | None) -> dict[str, Any] | None:
    if tests is None:
        return None
    return {"labels": tests["labels"], "n_datasets": tests["n_datasets"],
            "mean_rank": {k: _num(v) for k, v in tests["mean_rank"].items()},
            "statistic": _num(tests["statistic"]), "p_value": _num(tests["p_value"]),
            "alpha": tests["alpha"], "critical_difference": _num(tests["critical_difference"]),
            "nemenyi_p": tests["nemenyi_p"]}


def _clean(v: Any) -> Any:
    if isinstance(v, float) and math.isnan(v):
        return None
    if isinstance(v, np.generic):
        return v.item()
    return v


def build_leaderboard(out: Path, *, write: bool = True) -> dict[str, Any]:
    """Build (and by default write) ``leaderboard.json`` of a results directory from its
    ``results.csv`` and ``results.meta.json``.

    Raises
    ------
    ResultsError
        No readable results, or ``results.csv`` changed while it was read.
    """
    out = Path(out)
    meta = read_meta(out)
    before = results_hash(out)
    results = read_results(out, meta)
    if results_hash(out) != before:
        raise ResultsError(f"{out / 'results.csv'}: changed while it was read; retry")
    if results.empty:
        raise ResultsError(f"{out / 'results.csv'}: the results table is empty")
    lb = leaderboard(results, meta, results_sha256=before)
    if write:
        write_json(out / _FILE, lb)
    return lb


def load_leaderboard(out: Path) -> dict[str, Any]:
    """Read ``leaderboard.json`` of a results directory, refusing a stale one.

    Raises
    ------
    ResultsError
        No leaderboard, an unreadable one, or one that was not built from the current
        ``results.csv`` (its ``results_hash`` differs: rebuild it with
        ``cuebench report DIR``).
    """
    p = Path(out) / _FILE
    try:
        data = json.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ResultsError(f"{p}: no leaderboard (build it with cuebench report)") from None
    except (OSError, json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise ResultsError(f"{p}: unreadable leaderboard ({exc})") from None
    if not isinstance(data, dict) or data.get("results_hash") != results_hash(Path(out)):
        raise ResultsError(f"{p}: stale, not built from the current results.csv (rebuild it "
                           "with cuebench report)")
    return data


def current_leaderboard(out: Path) -> dict[str, Any]:
    """The leaderboard of the current ``results.csv``: the stored one when it is current,
    else rebuilt and written."""
    try:
        return load_leaderboard(out)
    except ResultsError:
        return build_leaderboard(out)
