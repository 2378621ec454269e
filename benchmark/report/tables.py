"""The report's tables as DataFrames, and their LaTeX (booktabs) form via pandas' Styler.

The same frames feed ``report.md``, ``report.html`` and ``tables/*.tex``, so the three
never disagree. Cells are display strings (numbers to 4 significant digits, ``-`` for
empty); user text (dataset and algorithm names) is escaped by each renderer, LaTeX
included (``Styler.format(escape="latex")``).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import pandas as pd
from cueing_bench.report.manifest import SuiteFiles
from cueing_bench.results.table import atomic_write, row_label
from cueing_bench.scoring.metrics import METRICS, QUALITY_COLUMNS

__all__ = ["aggregation_frame", "compact_leaderboard_frame", "fmt", "interval",
           "leaderboard_frame", "metric_frame", "pathway_frame", "sensitivity_frame",
           "write_latex_tables"]


def fmt(v: Any, digits: int = 4) -> str:
    """A number to ``digits`` significant digits (``-`` for None or NaN)."""
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "-"
    if isinstance(v, bool):
        return str(v)
    if isinstance(v, (int, float)):
        return f"{float(v):.{digits}g}" if isinstance(v, float) else str(v)
    return str(v)


def interval(pair: Any, digits: int = 3) -> str:
    """``[lo, hi]`` of a ``[lo, hi]`` pair (``-`` when undefined; brackets, not a hyphen,
    which would read as a minus sign)."""
    if not pair or pair[0] is None or pair[1] is None:
        return "-"
    return f"[{float(pair[0]):.{digits}g}, {float(pair[1]):.{digits}g}]"


def compact_leaderboard_frame(lb: dict[str, Any], problem_hash: str, *,
                              max_groups: int = 3) -> pd.DataFrame:
    """The leaderboard of one problem configuration narrow enough for one column of a
    two-column article: the algorithm, its headline score with the 95 % interval as
    ``x [lo, hi]``, and at most ``max_groups`` group scores without intervals."""
    entries = [e for e in lb.get("ranking", []) if e.get("problem_hash") == problem_hash]
    groups = [g for g in ("synthetic", "flight")
              if any(g in e.get("groups", {}) for e in entries)]
    groups += sorted({g for e in entries for g in e.get("groups", {})} - set(groups))
    rows = []
    for e in entries:
        row = {"algorithm": e["label"],
               "score [95 % CI]": f"{fmt(e.get('score'), 3)} {interval(e.get('score_ci95'))}"}
        for g in groups[:max_groups]:
            row[g] = fmt(e.get("groups", {}).get(g, {}).get("score"), 3)
        rows.append(row)
    return pd.DataFrame(rows)


def _rank_text(e: dict[str, Any]) -> str:
    if e.get("reference"):
        return "ref."
    if e.get("rank") is None:
        return "-"
    return f"{e['rank']}{' (tie)' if e.get('tied') else ''}"


def leaderboard_frame(lb: dict[str, Any], problem_hash: str, *, full: bool = True
                      ) -> pd.DataFrame:
    """The leaderboard of one problem configuration (display strings).

    ``full=False`` gives the narrower LaTeX version (no timing columns).
    """
    groups = [g for g in ("synthetic", "flight")
              if any(g in e.get("groups", {}) for e in lb.get("ranking", [])
                     if e.get("problem_hash") == problem_hash)]
    rows = []
    for e in lb.get("ranking", []):
        if e.get("problem_hash") != problem_hash:
            continue
        row = {"rank": _rank_text(e), "algorithm": e["label"],
               "score": fmt(e.get("score")), "score 95 % CI": interval(e.get("score_ci95")),
               "SGM cue_nrmse": fmt(e.get("sgm_cue_nrmse")),
               "SGM 95 % CI": interval(e.get("sgm_ci95"))}
        for g in groups:
            ge = e.get("groups", {}).get(g, {})
            row[f"{g} SGM"] = fmt(ge.get("sgm"))
            row[f"{g} 95 % CI"] = interval(ge.get("sgm_ci95"))
        row["mean rank"] = fmt(e.get("mean_rank"), 3)
        row["median sensed_corr"] = fmt(e.get("median_sensed_corr"), 3)
        row["median lag_s"] = fmt(e.get("median_lag_s"), 3)
        row["success rate"] = f"{100 * e['success_rate']:.0f} %"
        if full:
            row["ok rows"] = f"{e['ok']}/{e['rows']}"
            row["median step [us]"] = fmt(e.get("step_time_median_us"))
            row["worst p99 [us]"] = fmt(e.get("step_time_p99_us"))
        rows.append(row)
    return pd.DataFrame(rows)


def class_frame(lb: dict[str, Any], problem_hash: str) -> pd.DataFrame:
    """Per manoeuvre class (SPEC 12.6): each label's SGM of cue_nrmse with its 95 %
    interval, one column per class (``synthetic`` last), labels in headline order."""
    entries = [e for e in lb.get("ranking", []) if e.get("problem_hash") == problem_hash]
    classes = sorted({c for e in entries for c in e.get("classes", {})},
                     key=lambda c: (c == "synthetic", c))
    if not classes:
        return pd.DataFrame()
    info: dict[str, Any] = next(
        (p for p in lb.get("problems", []) if p.get("problem_hash") == problem_hash), {})
    sizes = {c: len(v) for c, v in (info.get("classes") or {}).items()}
    rows = []
    for e in entries:
        row = {"algorithm": e["label"]}
        for c in classes:
            ce = e.get("classes", {}).get(c, {})
            row[f"{c} ({sizes.get(c, 0)})"] = (f"{fmt(ce.get('sgm'), 3)} "
                                               f"{interval(ce.get('sgm_ci95'))}")
        rows.append(row)
    return pd.DataFrame(rows)


def aggregation_frame(lb: dict[str, Any], problem_hash: str) -> pd.DataFrame:
    """How the ranking of one problem configuration depends on the average: each ranked
    label's shifted geometric mean, arithmetic mean, median and mean rank of the scored
    ``cue_nrmse`` values, each with the label's rank under it (ties shared)."""
    info: dict[str, Any] = next(
        (p for p in lb.get("problems", []) if p.get("problem_hash") == problem_hash), {})
    rows = []
    for a in sorted(info.get("aggregation", []),
                    key=lambda a: (a.get("rank_sgm") or math.inf, a["label"])):
        rows.append({
            "algorithm": a["label"],
            "SGM": fmt(a.get("sgm")), "rank (SGM)": fmt(_int(a.get("rank_sgm"))),
            "mean": fmt(a.get("mean")), "rank (mean)": fmt(_int(a.get("rank_mean"))),
            "median": fmt(a.get("median")), "rank (median)": fmt(_int(a.get("rank_median"))),
            "mean rank": fmt(a.get("mean_rank"), 3),
            "rank (mean rank)": fmt(_int(a.get("rank_mean_rank"))),
        })
    return pd.DataFrame(rows)


def sensitivity_frame(lb: dict[str, Any], problem_hash: str, kind: str) -> pd.DataFrame:
    """The ranking of one problem configuration over the pathway weights (``kind =
    "weights"``: one column per ``w`` of ``cue_nrmse_w``) or under each built-in perception
    model (``"models"``): each ranked label's SGM and rank, and a last row with Kendall's
    tau of each ranking against the headline (SPEC 12.2, 12.3)."""
    info: dict[str, Any] = next(
        (p for p in lb.get("problems", []) if p.get("problem_hash") == problem_hash), {})
    entries = (info.get("sensitivity") or {}).get(kind) or []
    if not entries:
        return pd.DataFrame()
    head = "w = " if kind == "weights" else ""
    weights = (info.get("sensitivity") or {}).get("weights", [])
    order: dict[str, int] = next((e["rank"] for e in weights if e["name"] == "1"), {})
    labels = sorted(entries[0]["sgm"], key=lambda lb_: (order.get(lb_) or math.inf, lb_))
    rows = []
    for lb_ in labels:
        row = {"algorithm": lb_}
        for e in entries:
            rank = e["rank"].get(lb_)
            row[f"{head}{e['name']}"] = (f"{fmt(e['sgm'].get(lb_), 3)}"
                                         + (f" ({rank})" if rank is not None else " (ref.)"))
        rows.append(row)
    tau = {"algorithm": "Kendall's tau vs headline"}
    for e in entries:
        tau[f"{head}{e['name']}"] = fmt(e.get("kendall_tau"), 3)
    rows.append(tau)
    return pd.DataFrame(rows)


def pathway_frame(results: pd.DataFrame, problem_hash: str) -> pd.DataFrame:
    """Both pathways side by side for one problem configuration: each label's shifted
    geometric mean (shift 0.01) of ``sensed_nrmse`` (onset), ``sustained_force_nrmse``
    (sustained) and ``cue_nrmse`` over the ok rows of datasets with something to cue."""
    from cueing_bench.report.leaderboard import SHIFT, nothing_to_cue, shifted_geometric_mean

    rows = results[(results["problem_hash"] == problem_hash) & (results["status"] == "ok")]
    rows = rows[~rows["dataset"].astype(str).isin(set(nothing_to_cue(rows)))]
    if rows.empty:
        return pd.DataFrame()
    out = []
    for label, grp in rows.groupby("label", sort=True):
        out.append({"algorithm": str(label), **{
            name: fmt(shifted_geometric_mean(grp[col].dropna().to_numpy(), SHIFT), 4)
            for name, col in (("onset (sensed_nrmse)", "sensed_nrmse"),
                              ("sustained (sustained_force_nrmse)", "sustained_force_nrmse"),
                              ("headline (cue_nrmse)", "cue_nrmse"))},
            "datasets": int(grp["cue_nrmse"].notna().sum())})
    return pd.DataFrame(out).sort_values("headline (cue_nrmse)", key=lambda c: c.map(
        lambda v: float(v) if v != "-" else math.inf))


def _int(v: Any) -> int | None:
    return None if v is None else int(v)


def metric_frame(results: pd.DataFrame, metric: str, problem_hash: str) -> pd.DataFrame:
    """Datasets x algorithms table of one metric in one problem configuration (display
    strings; empty frame when the metric has no value there)."""
    rows = results[results["problem_hash"] == problem_hash]
    rows = rows.assign(label=[row_label(a, v) for a, v in
                              zip(rows["algorithm"], rows["variant"], strict=True)])
    table = rows.pivot_table(index="dataset", columns="label", values=metric,
                             aggfunc="first", dropna=False)
    if table.isna().all().all():
        return pd.DataFrame()
    out = table.map(lambda v: fmt(None if pd.isna(v) else float(v)))
    out.index.name = "dataset"
    out.columns.name = None
    return out.reset_index()


def _numeric_column(values: pd.Series) -> bool:
    """A column of numbers (``-`` for empty, an interval or a unit allowed after them):
    right-aligned in LaTeX."""
    def number(text: str) -> bool:
        head = text.split(" ", 1)[0].rstrip("%")
        try:
            float(head)
        except ValueError:
            return head == "-" or text.startswith("[")
        return True

    cells = [str(v) for v in values]
    return bool(cells) and all(number(c) for c in cells) and any(c != "-" for c in cells)


def _latex(frame: pd.DataFrame, caption: str, label: str) -> str:
    styler = frame.style.hide(axis="index")
    styler = styler.format(escape="latex").format_index(escape="latex", axis=1)
    spec = "".join("r" if _numeric_column(frame[c]) else "l" for c in frame.columns)
    return str(styler.to_latex(hrules=True, caption=caption, label=label,
                               position_float="centering", column_format=spec))


def _write_text(path: Path, text: str) -> None:
    def write(p: Path) -> None:
        p.write_text(text, encoding="utf-8")

    atomic_write(path, write)


def write_latex_tables(out: Path, results: pd.DataFrame, lb: dict[str, Any]) -> list[str]:
    """Write ``tables/*.tex`` (booktabs: ``\\toprule``, ``\\midrule``, ``\\bottomrule``;
    needs ``\\usepackage{booktabs}``): per problem configuration the compact leaderboard
    (``leaderboard.tex``: one column of a two-column article), the full one
    (``leaderboard_full.tex``), the aggregation sensitivity and one table per quality
    metric; numbers right-aligned. Only the previous build's
    files are deleted (``tables/.cuebench-manifest.json``). Returns the file names."""
    files = SuiteFiles(Path(out) / "tables")
    files.clear_previous()
    problems = sorted(results["problem_hash"].unique())
    multi = len(problems) > 1
    units = {m.name: m.unit for m in METRICS}
    try:
        for p_hash in problems:
            suffix = f"__{p_hash[:8]}" if multi else ""
            where = f" (problem {p_hash[:8]})" if multi else ""
            jobs: list[tuple[str, pd.DataFrame, str]] = [
                (f"leaderboard{suffix}", compact_leaderboard_frame(lb, p_hash),
                 f"Leaderboard{where}: normalised score (1 = the best) with its 95 \\% "
                 "bootstrap interval over datasets, and the score per dataset group"),
                (f"leaderboard_full{suffix}", leaderboard_frame(lb, p_hash, full=False),
                 f"Leaderboard{where}: scores and shifted geometric means of "
                 f"{str(lb.get('metric', 'cue_nrmse')).replace('_', chr(92) + '_')} "
                 "with 95 \\% bootstrap intervals over datasets"),
                (f"aggregation{suffix}", aggregation_frame(lb, p_hash),
                 f"Aggregation sensitivity{where}: ranks under four averages"),
            ]
            for metric in QUALITY_COLUMNS:
                frame = metric_frame(results, metric, p_hash)
                unit = units[metric]
                jobs.append((f"{metric}{suffix}", frame,
                             f"{metric.replace('_', chr(92) + '_')} [{unit}]{where}"))
            for stem, frame, caption in jobs:
                if frame.empty:
                    continue
                text = _latex(frame, caption, f"tab:{stem.replace('__', '-')}")
                _write_text(files.path(f"{stem}.tex"), text)
    finally:
        files.commit()
    return sorted(files.names)
