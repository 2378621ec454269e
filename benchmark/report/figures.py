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
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any, cast

import matplotlib
import numpy as np
import pandas as pd
import scipy.signal
from cueing_bench.model.seat import FLAP_NAMES, SCORE_CHANNELS, channel_column, flap_column
from cueing_bench.report.cd_diagram import critical_difference_figure
from cueing_bench.report.manifest import SuiteFiles
from cueing_bench.report.selection import figure_datasets
from cueing_bench.results.table import row_label, safe_slug, timeseries_file
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.ticker import NullFormatter

__all__ = ["FIGURE_FORMATS", "STYLE", "FigureItem", "draw_all", "iter_figures",
           "timeseries_path"]

#: Formats a figure can be saved in (PNG is always written: the HTML report embeds it).
FIGURE_FORMATS = ("png", "svg", "pdf")
#: The figures' style, applied with ``matplotlib.rc_context`` (never globally).
STYLE: dict[str, Any] = {
    "figure.dpi": 110, "savefig.dpi": 110, "axes.grid": True, "grid.alpha": 0.3,
    "font.size": 9, "legend.fontsize": 8, "axes.titlesize": 10,
    "svg.hashsalt": "cueing-bench",
}
_MAX_POINTS = 3000
#: Curves closer than this fraction of the plotted range are drawn as one.
SAME_CURVE_FRAC = 1e-3
_DEG = 180.0 / math.pi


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
    return pd.read_parquet(path) if path.suffix == ".parquet" else pd.read_csv(path)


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


# ---------------------------------------------------------------------- per dataset
def _groups_of_identical(series: dict[str, pd.DataFrame], columns: list[str],
                         scale: float) -> list[list[str]]:
    """Labels grouped where every column agrees within SAME_CURVE_FRAC * scale."""
    groups: list[list[str]] = []
    tol = SAME_CURVE_FRAC * scale if scale > 0 else 0.0
    for lb, df in series.items():
        for g in groups:
            ref = series[g[0]]
            if len(ref) == len(df) and all(
                    float(np.max(np.abs(ref[c].to_numpy() - df[c].to_numpy()), initial=0.0))
                    <= tol for c in columns):
                g.append(lb)
                break
        else:
            groups.append([lb])
    return groups


def _scale(series: dict[str, pd.DataFrame], columns: list[str]) -> float:
    return max((float(np.max(np.abs(df[c].to_numpy()), initial=0.0))
                for df in series.values() for c in columns), default=0.0)


def _style_of(colors: dict[str, str], group: list[str]) -> dict[str, Any]:
    return {"color": colors[group[0]], "label": " = ".join(group)}


def _dataset_figures(dataset: str, series: dict[str, pd.DataFrame], colors: dict[str, str],
                     prob: dict[str, Any], kind: str) -> list[tuple[str, str, Figure]]:
    first = next(iter(series.values()))
    theta_max = float(prob.get("theta_max_rad", 16.5 / _DEG) or 16.5 / _DEG)
    rate_max = prob.get("rate_max_radps")
    rate_max = float(rate_max) if rate_max is not None else math.nan
    peak = float(np.max(np.abs(first["sensed_vehicle"].to_numpy()), initial=0.0)) or 1.0
    out: list[tuple[str, str, Figure]] = []
    kind_word = "step" if kind == "step" else "trajectory"

    # sensed pressure, normalised to the vehicle's peak (the perception model's output is
    # dimensionless; its scale means nothing to a reader)
    scale = max(_scale(series, ["sensed_seat"]), peak)
    fig, ax = _figure(7.5, 3.4)
    for g in _groups_of_identical(series, ["sensed_seat"], scale):
        df = series[g[0]]
        ax.plot(df["t_s"], df["sensed_seat"] / peak, lw=1.1, **_style_of(colors, g))
    ax.plot(first["t_s"], first["sensed_vehicle"] / peak, "k--", lw=1.3, zorder=5,
            label="vehicle (target)")
    ax.set(xlabel="time [s]", ylabel="sensed pressure / max |vehicle| [-]",
           title=f"{dataset}: sensed pressure, vehicle vs seat")
    ax.legend(ncol=2, loc="best")
    out.append(("sensed", f"{dataset}: vehicle vs seat sensed pressure (normalised to the "
                "vehicle's peak)", fig))

    fig, ax = _figure(7.5, 3.0)
    scale = _scale(series, ["sensed_error"])
    for g in _groups_of_identical(series, ["sensed_error"], scale):
        df = series[g[0]]
        ax.plot(df["t_s"], df["sensed_error"] / peak, lw=1.0, **_style_of(colors, g))
    ax.axhline(0.0, color="k", lw=0.8, zorder=5)
    ax.set(xlabel="time [s]", ylabel="sensed error / max |vehicle| [-]",
           title=f"{dataset}: sensed pressure error e = y_s - y_a")
    ax.legend(ncol=2, loc="best")
    out.append(("error", f"{dataset}: sensed error (normalised to the vehicle's peak)", fig))

    fig, (a1, a2) = _figure(7.5, 4.6, nrows=2, sharex=True)
    cols = ["theta_rad", "theta_dot_radps"]
    for g in _groups_of_identical(series, cols, _scale(series, cols)):
        df = series[g[0]]
        style = _style_of(colors, g)
        a1.plot(df["t_s"], df["theta_rad"] * _DEG, lw=1.0, **style)
        a2.plot(df["t_s"], df["theta_dot_radps"] * _DEG, lw=0.9, color=style["color"])
    th = theta_max * _DEG
    a1.axhspan(th, th * 1.15, color="red", alpha=0.12, label="angle limit")
    a1.axhspan(-th * 0.1, 0.0, color="red", alpha=0.12)
    a1.set(ylabel="flap angle [deg]", title=f"{dataset}: flap angle and rate with limits")
    if math.isfinite(rate_max):
        r = rate_max * _DEG
        a2.axhspan(r, r * 1.2, color="red", alpha=0.12, label="rate limit")
        a2.axhspan(-r * 1.2, -r, color="red", alpha=0.12)
        a2.legend(loc="upper right")
    a2.set(xlabel="time [s]", ylabel="flap rate [deg/s]")
    a1.legend(ncol=2, loc="best")
    out.append(("flap", f"{dataset}: flap angle and rate (limits shaded)", fig))

    if "sensed_seat_lateral" in first.columns:
        out += _seat_figures(dataset, series, colors, prob)

    fig, (a1, a2) = _figure(7.5, 4.4, nrows=2, sharex=True)
    a1.plot(first["t_s"], first["demand_mps2"], "k", lw=1.2)
    a1.set(ylabel="heave demand [m/s^2]", title=f"{dataset}: {kind_word} response")
    for g in _groups_of_identical(series, ["theta_rad"], _scale(series, ["theta_rad"])):
        df = series[g[0]]
        a2.plot(df["t_s"], df["theta_rad"] * _DEG, lw=1.0, **_style_of(colors, g))
    a2.set(xlabel="time [s]", ylabel="flap angle [deg]")
    a2.legend(ncol=2, loc="best")
    out.append(("response", f"{dataset}: flap {kind_word} response", fig))
    return out


def _seat_figures(dataset: str, series: dict[str, pd.DataFrame], colors: dict[str, str],
                  prob: dict[str, Any]) -> list[tuple[str, str, Figure]]:
    """The four-flap seat's figures: each channel's sensed pressure (vehicle vs seat, each
    normalised to its vehicle peak) and each flap's angle with its limits shaded."""
    first = next(iter(series.values()))
    out: list[tuple[str, str, Figure]] = []
    fig, axes = _figure(7.5, 6.6, nrows=3, sharex=True)
    for ax, ch in zip(axes, SCORE_CHANNELS, strict=True):
        ys, ya = channel_column("sensed_seat", ch), channel_column("sensed_vehicle", ch)
        peak = float(np.max(np.abs(first[ya].to_numpy()), initial=0.0))
        norm = peak or max(_scale(series, [ys]), 1e-300)
        for g in _groups_of_identical(series, [ys], max(_scale(series, [ys]), peak)):
            df = series[g[0]]
            ax.plot(df["t_s"], df[ys] / norm, lw=1.0, **_style_of(colors, g))
        ax.plot(first["t_s"], first[ya] / norm, "k--", lw=1.2, zorder=5,
                label="vehicle (target)")
        ax.set(ylabel=f"{ch} [-]",
               title=f"{ch} channel" + ("" if peak else ": no vehicle cue (normalised to "
                                        "the largest seat signal, which is spurious)"))
        ax.legend(ncol=2, loc="best", fontsize=7)
    axes[-1].set_xlabel("time [s]")
    fig.suptitle(f"{dataset}: sensed pressure per channel, vehicle vs seat (normalised)",
                 fontsize=10)
    out.append(("sensed_channels", f"{dataset}: sensed pressure of each channel (heave, "
                "lateral, surge), vehicle vs seat, normalised to the channel's vehicle peak",
                fig))

    seat = prob.get("seat") or {}
    limits = {str(f.get("name")): float(f.get("theta_max_rad") or 16.5 / _DEG)
              for f in seat.get("flaps", [])}
    fig, axes = _figure(7.5, 7.2, nrows=len(FLAP_NAMES), sharex=True)
    for ax, flap in zip(axes, FLAP_NAMES, strict=True):
        col = flap_column("theta", flap, "rad")
        for g in _groups_of_identical(series, [col], _scale(series, [col])):
            df = series[g[0]]
            ax.plot(df["t_s"], df[col] * _DEG, lw=1.0, **_style_of(colors, g))
        th = limits.get(flap, 16.5 / _DEG) * _DEG
        ax.axhspan(th, th * 1.12, color="red", alpha=0.12, label="angle limits")
        ax.axhspan(-th * 0.12, 0.0, color="red", alpha=0.12)
        ax.set_ylim(-th * 0.12, th * 1.12)
        ax.set(ylabel=f"{flap} [deg]")
        ax.legend(ncol=3, loc="best", fontsize=7)
    axes[-1].set_xlabel("time [s]")
    fig.suptitle(f"{dataset}: angle of each flap with its limits (shaded)", fontsize=10)
    out.append(("flaps", f"{dataset}: angle of each of the four flaps (limits shaded; the "
                "pan flaps carry heave and lateral)", fig))
    return out


# ---------------------------------------------------------------------- per problem
def _heatmap(table: pd.DataFrame, title_suffix: str) -> Figure:
    n_rows, n_cols = table.shape
    fig, ax = _figure(max(6.5, 2.8 + 0.9 * n_cols), 1.6 + 0.3 * n_rows)
    values = table.to_numpy(dtype=float)
    data = np.log10(values + 1e-6)
    im = ax.imshow(data, cmap="viridis_r", aspect="auto")
    ax.set_xticks(range(n_cols), [str(c) for c in table.columns], rotation=30, ha="right")
    ax.set_yticks(range(n_rows), [str(i) for i in table.index])
    ax.grid(False)
    mid = float(np.nanmean(data)) if np.isfinite(data).any() else 0.0
    for i in range(n_rows):
        for j in range(n_cols):
            v = values[i, j]
            ax.text(j, i, "-" if math.isnan(v) else f"{v:.3g}", ha="center", va="center",
                    fontsize=7, color="w" if not math.isnan(v) and data[i, j] > mid else "k")
    fig.colorbar(im, ax=ax, label="log10 cue_nrmse")
    ax.set_title(f"cue_nrmse per algorithm and dataset{title_suffix} (lower is better)")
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
            color = "0.5" if e.get("reference") else "C0"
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
        ax.plot([x], [y], "o", color="0.5" if ref else "C0", ms=5, zorder=2)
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
    ax.boxplot(data, whis=(1, 99), showfliers=False)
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
    meta_problems = meta.get("problems", {}) or {}
    ts_dir = out / "timeseries"
    has_ts = ts_dir.is_dir() and any(ts_dir.iterdir())
    for p_hash in problems:
        rows = results[results["problem_hash"] == p_hash]
        suffix = f"__{p_hash[:8]}" if multi else ""
        title_suffix = f" (problem {p_hash[:8]})" if multi else ""
        prob = meta_problems.get(p_hash, {}) or {}
        table = rows.pivot_table(index="dataset", columns="label", values="cue_nrmse",
                                 aggfunc="first", dropna=False)
        with _style():
            heat = _heatmap(table, title_suffix)
        yield FigureItem(f"heatmap_cue_nrmse{suffix}", f"cue_nrmse heat map"
                         f"{title_suffix}", "problem", p_hash, "", heat)
        entries = [e for e in lb.get("ranking", []) if e.get("problem_hash") == p_hash]
        pinfo: dict[str, Any] = next(
            (p for p in lb.get("problems", []) if p.get("problem_hash") == p_hash), {})
        groups = [g for g in ("synthetic", "flight") if g in (pinfo.get("datasets") or {})]
        with _style():
            fig = _intervals(entries, groups, title_suffix)
        if fig is not None:
            yield FigureItem(f"scores_cue_nrmse{suffix}", "scores with 95 % bootstrap "
                             f"intervals per dataset group{title_suffix}", "problem", p_hash,
                             "", fig)
        with _style():
            fig = _pathways(pinfo.get("sensitivity") or {}, set(pinfo.get("references") or ()),
                            title_suffix)
        if fig is not None:
            yield FigureItem(f"pathways{suffix}", "onset against sustained pathway per "
                             f"algorithm{title_suffix}", "problem", p_hash, "", fig)
        with _style():
            fig = critical_difference_figure(pinfo.get("friedman") or {}, title_suffix)
        if fig is not None:
            yield FigureItem(f"critical_difference{suffix}", "critical-difference diagram "
                             f"of the mean ranks{title_suffix}", "problem", p_hash, "", fig)
        if has_ts:
            dt = prob.get("dt_s")
            dt_s = float(dt) if dt is not None else math.nan
            with _style():
                fig = _step_times(out, rows, dt_s, title_suffix)
            if fig is not None:
                yield FigureItem(f"step_time{suffix}", "per-step compute time vs deadline"
                                 f"{title_suffix}", "problem", p_hash, "", fig)
    with _style():
        fig = _bode(meta)
    if fig is not None:
        yield FigureItem("bode_lqr", "Bode plot of the linear washout filters", "run", "", "",
                         fig)
    if not has_ts:
        return
    for p_hash in problems:
        rows = results[results["problem_hash"] == p_hash]
        suffix = f"__{p_hash[:8]}" if multi else ""
        prob = meta_problems.get(p_hash, {}) or {}
        true = prob.get("true_plant")
        plant: dict[str, Any] = true if isinstance(true, dict) else prob
        labels = sorted(rows["label"].unique())
        colors = {lb_: f"C{i % 10}" for i, lb_ in enumerate(labels)}
        for ds in figure_datasets(rows):
            series: dict[str, pd.DataFrame] = {}
            for rec in rows[rows["dataset"] == ds].sort_values("label").itertuples():
                p = timeseries_path(out, ds, str(rec.algorithm), str(rec.variant), p_hash)
                if p is not None:
                    series[str(rec.label)] = _thin(_read_ts(p))
            if not series:
                continue
            kind = str((meta.get("datasets", {}) or {}).get(ds, {}).get("kind", "trajectory"))
            with _style():
                figs = _dataset_figures(ds, series, colors, plant, kind)
            for stem, caption, fig in figs:
                yield FigureItem(f"{stem}_{safe_slug(ds)}{suffix}", caption, "dataset",
                                 p_hash, ds, fig)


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
                    item.figure.savefig(path, **kwargs)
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
    return listing
