"""Figures of a results directory (matplotlib; PNG, optionally also SVG and PDF).

Everything is drawn from files (``results.csv``, ``results.meta.json``,
``timeseries/*``, and the leaderboard derived from them), never from live objects, so
``cuebench report DIR`` redraws the same figures. Per problem configuration: a heat map of
``cue_nrmse``, the scores with their bootstrap intervals per dataset group, the
critical-difference diagram of the mean ranks, and the per-step compute time against the
deadline. Per run: the Bode plot of every stored linear filter design. Per dataset:
vehicle vs seat sensed pressure (thesis Fig. 3.2), sensed error (Fig. 3.4), flap angle and
rate with their limits shaded (Fig. 3.3), and the flap response to the demand (step:
Fig. 3.5, trajectory: Fig. 3.6); on the four-flap seat also each channel's sensed
pressure and each flap's angle with its limits.

Importing this module changes no matplotlib state: figures are explicit
:class:`matplotlib.figure.Figure` objects on an Agg canvas (no pyplot, no backend
switch), styled inside :func:`matplotlib.rc_context`. Curves that are identical within
0.1 % of the plotted range are drawn once and labelled with every algorithm they belong to
(``mpc_osqp = mpc_qp``), and the vehicle target is drawn on top, so nothing hides.
"""

from __future__ import annotations

import math
import re
import sys
import warnings
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any, cast

import cueing_bench.report.analysis_figures as af
import matplotlib
import numpy as np
import pandas as pd
import scipy.signal
from cueing_bench.report.cd_diagram import critical_difference_figure
from cueing_bench.report.manifest import SuiteFiles
from cueing_bench.report.palette import algorithm_style
from cueing_bench.report.selection import figure_datasets
from cueing_bench.report.trace_figures import SAME_CURVE_FRAC, dataset_figures
from cueing_bench.results.table import row_label, safe_slug, timeseries_file
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.ticker import NullFormatter

__all__ = ["FIGURE_FORMATS", "SAME_CURVE_FRAC", "STYLE", "FigureItem", "draw_all",
           "heatmap_order", "iter_figures", "timeseries_path"]

#: Formats a figure can be saved in (PNG is always written: the HTML report embeds it).
FIGURE_FORMATS = ("png", "svg", "pdf")
#: The figures' style, applied with ``matplotlib.rc_context`` (never globally).
STYLE: dict[str, Any] = {
    "figure.dpi": 110, "savefig.dpi": 110, "axes.grid": True, "grid.alpha": 0.3,
    "font.size": 9, "legend.fontsize": 8, "axes.titlesize": 10,
    "svg.hashsalt": "cueing-bench",
}
_MAX_POINTS = 3000


@dataclass
class FigureItem:
    """One figure: its file stem, caption, where it belongs and the figure itself.

    Attributes
    ----------
    name : str
        File name without extension (a safe slug).
    caption : str
        One line (contains user text such as dataset names: escape it when rendering).
    section : str
        ``run`` (whole run), ``problem`` (one problem configuration) or ``dataset``.
    problem_hash : str
        The problem configuration ("" for ``run`` figures).
    dataset : str
        Dataset name of a ``dataset`` figure ("" otherwise).
    figure : matplotlib.figure.Figure
        The drawn figure.
    """

    name: str
    caption: str
    section: str
    problem_hash: str
    dataset: str
    figure: Figure


def timeseries_path(out: Path, dataset: str, algorithm: str, variant: str = "default",
                    problem_hash: str = "") -> Path | None:
    """The time-series file of a row, if it was written."""
    for ext in ("parquet", "csv"):
        p = timeseries_file(out, dataset, algorithm, ext, variant=variant,
                            problem_hash=problem_hash)
        if p.exists():
            return p
    return None


def _read_ts(path: Path) -> pd.DataFrame:
    """A row's time series; a damaged file is a one-line :class:`ResultsError`."""
    from cueing_bench.errors import ResultsError

    try:
        frame = pd.read_parquet(path) if path.suffix == ".parquet" else pd.read_csv(path)
    except Exception as exc:  # pyarrow, pandas and OS errors of a damaged file
        first = (str(exc).strip().splitlines() or [""])[0][:160]
        raise ResultsError(f"{path}: unreadable time series ({type(exc).__name__}: "
                           f"{first}); rerun the row with --rerun or delete the file") from None
    if "t_s" not in frame.columns:
        raise ResultsError(f"{path}: not a time series of the suite (no column t_s)")
    return frame


def _thin(df: pd.DataFrame) -> pd.DataFrame:
    step = max(1, len(df) // _MAX_POINTS)
    return df.iloc[::step]


def _figure(w_in: float, h_in: float, nrows: int = 1, sharex: bool = False
            ) -> tuple[Figure, Any]:
    fig = Figure(figsize=(w_in, h_in), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(nrows, 1, sharex=sharex)
    return fig, axes


def _style() -> Any:
    """``matplotlib.rc_context`` with :data:`STYLE` (the only way the style is applied)."""
    return matplotlib.rc_context(cast(Any, STYLE))


# ---------------------------------------------------------------------- per problem
def heatmap_order(table: pd.DataFrame, entries: list[dict[str, Any]],
                  groups: dict[str, list[str]], classes: dict[str, str]
                  ) -> tuple[list[str], list[tuple[str, list[str]]]]:
    """The heat map's columns by rank (the leaderboard's order, references last, then any
    label without a score) and its rows by dataset group (synthetic, then flight, then
    any other), each group ordered by manoeuvre class and name."""
    ranked = sorted((e for e in entries if e.get("label") in table.columns),
                    key=lambda e: (bool(e.get("reference")), e.get("rank") or math.inf,
                                   e.get("sgm_cue_nrmse") or math.inf, e["label"]))
    cols = list(dict.fromkeys([e["label"] for e in ranked]
                              + sorted(str(c) for c in table.columns)))
    group_of = {d: g for g, names in groups.items() for d in names}
    order = [g for g in ("synthetic", "flight") if g in groups] + sorted(
        set(group_of.values()) - {"synthetic", "flight"})
    rows: list[tuple[str, list[str]]] = []
    for g in [*order, "other"]:
        names = [str(d) for d in table.index if group_of.get(str(d), "other") == g]
        if names:
            rows.append((g, sorted(names, key=lambda d: (classes.get(d, ""), d))))
    return cols, rows


def _heatmap(table: pd.DataFrame, entries: list[dict[str, Any]],
             groups: dict[str, list[str]], classes: dict[str, str], title_suffix: str
             ) -> Figure:
    cols, row_groups = heatmap_order(table, entries, groups, classes)
    index = [d for _, names in row_groups for d in names]
    table = table.reindex(index=index, columns=cols)
    n_rows, n_cols = table.shape
    fig, ax = _figure(max(6.5, 2.8 + 0.9 * n_cols), 1.8 + 0.3 * n_rows)
    values = table.to_numpy(dtype=float)
    data = np.log10(values + 1e-6)
    im = ax.imshow(data, cmap="viridis_r", aspect="auto")
    ax.set_xticks(range(n_cols), [str(c) for c in table.columns], rotation=30, ha="right")
    ax.set_yticks(range(n_rows), [str(i) for i in table.index])
    ax.grid(False)
    start = 0
    group_colour = {"synthetic": "0.35", "flight": "#1f4e9c"}
    for g, names in row_groups:
        for k in range(start, start + len(names)):
            ax.get_yticklabels()[k].set_color(group_colour.get(g, "k"))
        if start:
            ax.axhline(start - 0.5, color="w", lw=2.5)
        start += len(names)
    mid = float(np.nanmean(data)) if np.isfinite(data).any() else 0.0
    for i in range(n_rows):
        for j in range(n_cols):
            v = values[i, j]
            ax.text(j, i, "-" if math.isnan(v) else f"{v:.3g}", ha="center", va="center",
                    fontsize=7, color="w" if not math.isnan(v) and data[i, j] > mid else "k")
    fig.colorbar(im, ax=ax, label="log10 cue_nrmse")
    parts = ", ".join(f"{g} ({len(n)})" for g, n in row_groups)
    ax.set_title(f"cue_nrmse per algorithm and dataset{title_suffix} (lower is better)\n"
                 f"columns by rank; rows by group: {parts}", fontsize=9)
    return fig


def _intervals(entries: list[dict[str, Any]], groups: list[str], title_suffix: str
               ) -> Figure | None:
    ranked = [e for e in entries if e.get("sgm_cue_nrmse") is not None]
    if not ranked:
        return None
    ranked = sorted(ranked, key=lambda e: e["sgm_cue_nrmse"])
    panels = [("all", "all datasets")] + [(g, f"{g} datasets") for g in groups]
    fig = Figure(figsize=(7.5, 1.2 + 0.28 * len(ranked) * 1.0 + 0.4), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, len(panels), sharey=True, squeeze=False)[0]
    y = np.arange(len(ranked))
    for ax, (key, name) in zip(axes, panels, strict=True):
        drawn: list[float] = []
        for i, e in enumerate(ranked):
            if key == "all":
                point, (lo, hi) = e["sgm_cue_nrmse"], e["sgm_ci95"]
            else:
                g = e.get("groups", {}).get(key)
                if not g:
                    continue
                point, (lo, hi) = g["sgm"], g["sgm_ci95"]
            if point is None:
                continue
            color = "0.5" if e.get("reference") else algorithm_style(e["label"])["color"]
            if lo is not None and hi is not None:
                ax.plot([lo, hi], [i, i], color=color, lw=2.0, solid_capstyle="butt")
                drawn += [lo, hi]
            ax.plot([point], [i], "o", color=color, ms=4)
            drawn.append(point)
        ax.set_title(name)
        ax.set_xlabel("SGM cue_nrmse")
        if drawn and min(drawn) > 0 and max(drawn) / min(drawn) > 10:
            ax.set_xscale("log")
            ax.xaxis.set_minor_formatter(NullFormatter())
    axes[0].set_yticks(y, [e["label"] + (" (ref.)" if e.get("reference") else "")
                           for e in ranked])
    axes[0].invert_yaxis()
    fig.suptitle(f"shifted geometric mean with 95 % bootstrap interval{title_suffix}",
                 fontsize=10)
    return fig


def _pathways(sens: dict[str, Any], refs: set[str], title_suffix: str) -> Figure | None:
    """Each algorithm's SGM of the onset pathway (w = 0) against that of the sustained
    pathway (w = inf), the Pareto front of the two drawn (SPEC 12.2)."""
    weights = {e["name"]: e for e in (sens or {}).get("weights", [])}
    if "0" not in weights or "inf" not in weights:
        return None
    onset, sus = weights["0"]["sgm"], weights["inf"]["sgm"]
    labels = [lb for lb in onset if onset.get(lb) is not None and sus.get(lb) is not None]
    if not labels:
        return None
    fig = Figure(figsize=(6.0, 4.4), layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.subplots()
    xs = np.array([onset[lb] for lb in labels])
    ys = np.array([sus[lb] for lb in labels])
    order = np.argsort(xs)
    front, best = [], math.inf
    for i in order:
        if ys[i] < best:
            front.append(int(i))
            best = float(ys[i])
    ax.plot(xs[front], ys[front], "-", color="0.7", lw=1.0, zorder=1,
            label="Pareto front")
    spots: dict[tuple[float, float], list[str]] = {}  # tied algorithms share one label
    for i, lb in enumerate(labels):
        spots.setdefault((round(float(xs[i]), 4), round(float(ys[i]), 4)), []).append(lb)
    for (x, y), names in spots.items():
        ref = all(n in refs for n in names)
        style = algorithm_style(names[0])
        ax.plot([x], [y], style["marker"], color="0.5" if ref else style["color"], ms=6,
                zorder=2)
        ax.annotate(", ".join(names), (x, y), fontsize=7, xytext=(4, 3),
                    textcoords="offset points")
    ax.set_xlabel("SGM sensed_nrmse (onset pathway)")
    ax.set_ylabel("SGM sustained_force_nrmse (sustained pathway)")
    ax.set_title(f"the two pathways per algorithm{title_suffix} (lower is better)",
                 fontsize=10)
    ax.legend(fontsize=7, loc="upper right")
    return fig


def _step_times(out: Path, rows: pd.DataFrame, dt_s: float, title_suffix: str
                ) -> Figure | None:
    per_label: dict[str, list[np.ndarray]] = {}
    for rec in rows.itertuples():
        p = timeseries_path(out, str(rec.dataset), str(rec.algorithm), str(rec.variant),
                            str(rec.problem_hash))
        if p is None:
            continue
        frame = _read_ts(p)
        if "step_time_us" not in frame.columns:
            continue
        st = frame["step_time_us"].to_numpy(dtype=float)
        per_label.setdefault(str(rec.label), []).append(st[np.isfinite(st)])
    if not per_label:
        return None
    names = sorted(per_label)
    data = [np.concatenate(per_label[n]) for n in names]
    fig, ax = _figure(7.5, 3.6)
    boxes = ax.boxplot(data, whis=(1, 99), showfliers=False, patch_artist=True)
    for patch, name in zip(boxes["boxes"], names, strict=True):
        patch.set(facecolor=algorithm_style(name)["color"], alpha=0.55)
    ax.set_xticks(range(1, len(names) + 1), names, rotation=20, ha="right")
    ax.set_yscale("log")
    if math.isfinite(dt_s):
        ax.axhline(dt_s * 1e6, color="red", ls="--", label=f"deadline dt = {dt_s * 1e3:g} ms")
        ax.legend(loc="best")
    ax.set(ylabel="step() wall time [us]",
           title=f"per-step compute time{title_suffix} (box: quartiles, whiskers: 1-99 %)")
    return fig


def _bode(meta: dict[str, Any]) -> Figure | None:
    designs: dict[tuple[tuple[float, ...], tuple[float, ...]], list[str]] = {}
    for label, entry in sorted((meta.get("algorithms", {}) or {}).items()):
        if not isinstance(entry, dict):
            continue
        for p_hash, v in sorted((entry.get("problems", {}) or {}).items()):
            d = (v or {}).get("design", {}) or {}
            if d.get("num") and d.get("den"):
                try:
                    key = (tuple(float(x) for x in np.ravel(d["num"])),
                           tuple(float(x) for x in np.ravel(d["den"])))
                except (TypeError, ValueError):
                    continue
                designs.setdefault(key, []).append(f"{label} ({p_hash[:8]})")
    if not designs:
        return None
    fig, (a1, a2) = _figure(7.5, 4.6, nrows=2, sharex=True)
    w = np.logspace(-2, 3, 600)
    for (num, den), names in designs.items():
        _, h = scipy.signal.freqs(num, den, worN=w)
        a1.semilogx(w / (2 * np.pi), 20 * np.log10(np.abs(h)), label=" = ".join(names))
        a2.semilogx(w / (2 * np.pi), np.degrees(np.unwrap(np.angle(h))))
    a1.set(ylabel="|theta/u_a| [dB rad/(m/s^2)]",
           title="linear washout filters from demand to flap angle (stored designs)")
    a2.set(xlabel="frequency [Hz]", ylabel="phase [deg]")
    a1.legend(loc="best")
    return fig


# ---------------------------------------------------------------------- all
def iter_figures(out: Path, results: pd.DataFrame, meta: dict[str, Any],
                 lb: dict[str, Any]) -> Iterator[FigureItem]:
    """Every figure of a results directory, drawn one at a time.

    Parameters
    ----------
    out : Path
        The results directory (time series are read from ``out/timeseries``).
    results : DataFrame
        ``results.csv`` rows.
    meta : dict
        ``results.meta.json``.
    lb : dict
        The leaderboard built from the same rows (intervals and rank tests).
    """
    out = Path(out)
    results = results.assign(label=[row_label(a, v) for a, v in
                                    zip(results["algorithm"], results["variant"], strict=True)])
    problems = sorted(results["problem_hash"].unique())
    multi = len(problems) > 1
    ts_dir = out / "timeseries"
    has_ts = ts_dir.is_dir() and any(ts_dir.iterdir())
    for p_hash in problems:
        yield from _problem_items(out, results, meta, lb, p_hash, multi, has_ts)
    with _style():
        fig = _bode(meta)
    if fig is not None:
        yield FigureItem("bode_lqr", "Bode plot of the linear washout filters", "run", "", "",
                         fig)
    if not has_ts:
        return
    for p_hash in problems:
        yield from _dataset_items(out, results, meta, p_hash, multi)


def _problem_items(out: Path, results: pd.DataFrame, meta: dict[str, Any],
                   lb: dict[str, Any], p_hash: str, multi: bool, has_ts: bool
                   ) -> Iterator[FigureItem]:
    """The figures of one problem configuration."""
    rows = results[results["problem_hash"] == p_hash]
    suffix = f"__{p_hash[:8]}" if multi else ""
    title_suffix = f" (problem {p_hash[:8]})" if multi else ""
    prob = (meta.get("problems", {}) or {}).get(p_hash, {}) or {}
    dt = prob.get("dt_s")
    dt_s = float(dt) if dt is not None else math.nan
    entries = [e for e in lb.get("ranking", []) if e.get("problem_hash") == p_hash]
    pinfo: dict[str, Any] = next(
        (p for p in lb.get("problems", []) if p.get("problem_hash") == p_hash), {})
    ds_groups = pinfo.get("datasets") or {}
    classes = ({str(d): str(c) for d, c in zip(rows["dataset"], rows["dataset_class"],
                                                 strict=True)}
               if "dataset_class" in rows.columns else {})
    table = rows.pivot_table(index="dataset", columns="label", values="cue_nrmse",
                             aggfunc="first", dropna=False)
    refs = set(pinfo.get("references") or ())

    def item(stem: str, caption: str, fig: Figure | None) -> Iterator[FigureItem]:
        if fig is not None:
            yield FigureItem(f"{stem}{suffix}", f"{caption}{title_suffix}", "problem", p_hash,
                             "", fig)

    with _style():
        yield from item("heatmap_cue_nrmse", "cue_nrmse heat map (columns by rank, rows by "
                        "dataset group)", _heatmap(table, entries, ds_groups, classes,
                                                   title_suffix))
    groups = [g for g in ("synthetic", "flight") if g in ds_groups]
    with _style():
        yield from item("scores_cue_nrmse", "scores with 95 % bootstrap intervals per "
                        "dataset group", _intervals(entries, groups, title_suffix))
    with _style():
        yield from item("pathways", "onset against sustained pathway per algorithm",
                        _pathways(pinfo.get("sensitivity") or {}, refs, title_suffix))
    with _style():
        yield from item("critical_difference", "critical-difference diagram of the mean "
                        "ranks", critical_difference_figure(pinfo.get("friedman") or {},
                                                            title_suffix))
    with _style():
        yield from item("accuracy_compute", "accuracy against compute: headline score vs "
                        "median step time", af.accuracy_vs_compute(entries, rows, dt_s,
                                                                   title_suffix))
    ranked = [str(x) for x in pinfo.get("ranked") or []]
    with _style():
        yield from item("performance_profile", "performance profile (Dolan-More) of "
                        "cue_nrmse over the datasets", af.profile_figure(rows, ranked,
                                                                         title_suffix))
    if has_ts:
        with _style():
            yield from item("step_time", "per-step compute time vs deadline",
                            _step_times(out, rows, dt_s, title_suffix))
        with _style():
            yield from item("frequency_response", "closed-loop frequency response from the "
                            "periodic datasets", _frequency_response(out, rows, p_hash,
                                                                     title_suffix))


def _frequency_response(out: Path, rows: pd.DataFrame, p_hash: str, title_suffix: str
                        ) -> Figure | None:
    periodic = af.periodic_datasets(sorted(rows["dataset"].unique()))
    points: dict[str, list[tuple[str, pd.DataFrame]]] = {}
    for rec in rows[rows["dataset"].isin(periodic) & (rows["status"] == "ok")].itertuples():
        p = timeseries_path(out, str(rec.dataset), str(rec.algorithm), str(rec.variant),
                            p_hash)
        if p is not None:
            frame = _read_ts(p)
            gen = periodic[str(rec.dataset)]
            points.setdefault(str(rec.label), []).append((gen, af.frequency_points(frame, gen)))
    return af.frequency_response(points, title_suffix) if points else None


def _dataset_items(out: Path, results: pd.DataFrame, meta: dict[str, Any], p_hash: str,
                   multi: bool) -> Iterator[FigureItem]:
    """The time-history figures of the datasets :func:`figure_datasets` picks."""
    rows = results[results["problem_hash"] == p_hash]
    suffix = f"__{p_hash[:8]}" if multi else ""
    prob = (meta.get("problems", {}) or {}).get(p_hash, {}) or {}
    true = prob.get("true_plant")
    plant: dict[str, Any] = true if isinstance(true, dict) else prob
    for ds in figure_datasets(rows):
        full: dict[str, pd.DataFrame] = {}
        for rec in rows[rows["dataset"] == ds].sort_values("label").itertuples():
            p = timeseries_path(out, ds, str(rec.algorithm), str(rec.variant), p_hash)
            if p is not None:
                full[str(rec.label)] = _read_ts(p)
        if not full:
            continue
        kind = str((meta.get("datasets", {}) or {}).get(ds, {}).get("kind", "trajectory"))
        with _style():
            figs = dataset_figures(ds, {k: _thin(v) for k, v in full.items()}, plant, kind)
            events = af.event_windows(ds, full)
        if events is not None:
            figs.append(("events", f"{ds}: the {af.EVENT_WINDOW_S:g} s around each "
                         "algorithm's largest sensed error", events))
        for stem, caption, fig in figs:
            yield FigureItem(f"{stem}_{safe_slug(ds)}{suffix}", caption, "dataset", p_hash,
                             ds, fig)


def draw_all(out: Path, results: pd.DataFrame, meta: dict[str, Any], lb: dict[str, Any], *,
             formats: tuple[str, ...] = ("png",)) -> dict[str, Any]:
    """Draw every figure into ``out/figures`` in each format (PNG always).

    Only the files the previous build listed in ``figures/.cuebench-manifest.json`` are
    deleted first; a user's own files in ``figures/`` are left alone.

    Returns
    -------
    dict
        ``{"problems": {problem_hash: [(png name, caption), ...]}, "run": [...],
        "datasets": {(problem_hash, dataset): [...]}, "timeseries": bool}``.
    """
    bad = sorted(set(formats) - set(FIGURE_FORMATS))
    if bad:
        from cueing_bench.errors import ConfigError

        raise ConfigError(f"--figure-format {', '.join(bad)} unknown; allowed: "
                          f"{', '.join(FIGURE_FORMATS)}")
    exts = ["png", *[f for f in FIGURE_FORMATS if f in formats and f != "png"]]
    files = SuiteFiles(Path(out) / "figures")
    files.clear_previous()
    listing: dict[str, Any] = {"problems": {}, "run": [], "datasets": {}, "timeseries": False}
    ts_dir = Path(out) / "timeseries"
    listing["timeseries"] = ts_dir.is_dir() and any(ts_dir.iterdir())
    missing: set[str] = set()  # characters the figure font has no glyph for
    try:
        for item in iter_figures(out, results, meta, lb):
            with _style():
                for ext in exts:
                    path = files.path(f"{item.name}.{ext}")
                    kwargs: dict[str, Any] = {"format": ext}
                    if ext == "png":
                        kwargs["pil_kwargs"] = {"compress_level": 3}
                    elif ext == "svg":
                        kwargs["metadata"] = {"Date": None}
                    elif ext == "pdf":
                        kwargs["metadata"] = {"CreationDate": None, "ModDate": None}
                    _save_quietly(item.figure, path, kwargs, missing)
            entry = (f"{item.name}.png", item.caption)
            if item.section == "problem":
                listing["problems"].setdefault(item.problem_hash, []).append(entry)
            elif item.section == "run":
                listing["run"].append(entry)
            else:
                listing["datasets"].setdefault((item.problem_hash, item.dataset),
                                               []).append(entry)
            item.figure.clear()
    finally:
        files.commit()
    if missing:  # one line, not one warning per character and figure
        shown = "".join(sorted(missing)[:12])
        print(f"figures: {len(missing)} character(s) of the names ({shown}) have no glyph "
              "in the figure font and show as boxes; the Markdown and HTML reports have "
              "them", file=sys.stderr)
    return listing


_GLYPH = re.compile(r"Glyph \d+ \((.*)\) missing from font")


def _save_quietly(fig: Figure, path: Path, kwargs: dict[str, Any], missing: set[str]) -> None:
    """``fig.savefig(path, **kwargs)``; matplotlib's warning per character the font
    cannot draw is collected in ``missing`` instead (other warnings pass through)."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        fig.savefig(path, **kwargs)
    for w in caught:
        m = _GLYPH.search(str(w.message))
        if m:
            name = m.group(1)
            try:  # '\\N{CJK UNIFIED IDEOGRAPH-98DE}' -> the character
                missing.add(name.encode().decode("unicode_escape") if name.startswith("\\N")
                            else name)
            except UnicodeDecodeError:
                missing.add(name)
            continue
        warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
