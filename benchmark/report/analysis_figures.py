"""Figures that compare algorithms across a run, drawn from the results files:

- **accuracy against compute**: each algorithm's headline score (SGM cue_nrmse with its
  95 % interval) against its median ``step()`` time, the deadline marked;
- **performance profile** (Dolan-More, :mod:`cueing_bench.scoring.profiles`): the fraction
  of datasets on which an algorithm's cue_nrmse is within a factor tau of the best;
- **closed-loop frequency response**: seat against vehicle sensed pressure, gain and
  phase, estimated from the periodic built-in datasets (sines, chirp, multisine) by
  Welch's cross-spectral estimate ``H = P_xy / P_xx`` (:func:`scipy.signal.csd`), kept
  where the vehicle signal has power and the coherence is high;
- **event windows**: the 2 s around each row's largest sensed error, seat against vehicle.

Every algorithm has its colour and marker from :mod:`.palette`.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pandas as pd
import scipy.signal
from cueing_bench.report.palette import algorithm_style
from cueing_bench.report.trace_figures import MAX_OVERLAID, groups_of_identical, new_figure
from cueing_bench.scoring.profiles import performance_profile
from matplotlib.figure import Figure
from matplotlib.ticker import NullFormatter

__all__ = ["EVENT_WINDOW_S", "MIN_COHERENCE", "PERIODIC_GENERATORS", "accuracy_vs_compute",
           "event_windows", "frequency_points", "frequency_response", "periodic_datasets",
           "profile_figure"]

#: Generators of the built-in datasets whose vehicle signal is periodic.
PERIODIC_GENERATORS = ("sine", "chirp", "multisine")
#: Frequency-response bins need at least this magnitude-squared coherence.
MIN_COHERENCE = 0.9
#: ... and vehicle power of at least this fraction of the peak.
MIN_POWER_FRAC = 1e-2
#: Width of an event window [s], centred on the largest sensed error.
EVENT_WINDOW_S = 2.0


def periodic_datasets(names: list[str]) -> dict[str, str]:
    """``{dataset: generator}`` of the names that are periodic built-in datasets."""
    from cueing_bench.data.catalog import builtin_datasets

    gens = {i.name: str(i.entry.get("generator", "")) for i in builtin_datasets()}
    return {n: gens[n] for n in names if gens.get(n) in PERIODIC_GENERATORS}


def _scored(entries: list[dict[str, Any]]) -> list[dict[str, Any]]:
    return [e for e in entries if e.get("sgm_cue_nrmse") is not None]


def accuracy_vs_compute(entries: list[dict[str, Any]], rows: pd.DataFrame, dt_s: float,
                        title_suffix: str) -> Figure | None:
    """Score against median step time, one marker per algorithm (references grey)."""
    if "step_time_median_us" not in rows.columns:
        return None
    ok = rows[rows["status"] == "ok"]
    med = ok.groupby("label")["step_time_median_us"].median()
    pts = [(e, float(med[e["label"]])) for e in _scored(entries)
           if e["label"] in med.index and math.isfinite(float(med[e["label"]]))
           and float(med[e["label"]]) > 0]
    if not pts:
        return None
    fig = new_figure(7.0, 4.4)
    ax = fig.subplots()
    for e, x in pts:
        style = algorithm_style(e["label"])
        y = float(e["sgm_cue_nrmse"])
        lo, hi = (e.get("sgm_ci95") or [None, None])[:2]
        if lo is not None and hi is not None:
            ax.plot([x, x], [lo, hi], color=style["color"], lw=1.5, alpha=0.6)
        ax.plot([x], [y], marker=style["marker"], color=style["color"], ms=7, ls="none",
                label=e["label"] + (" (ref.)" if e.get("reference") else ""))
        ax.annotate(e["label"], (x, y), fontsize=7, xytext=(5, 3), textcoords="offset points")
    ax.set_xscale("log")
    ys = [float(e["sgm_cue_nrmse"]) for e, _ in pts]
    if min(ys) > 0 and max(ys) / min(ys) > 10:
        ax.set_yscale("log")
        ax.yaxis.set_minor_formatter(NullFormatter())
    if math.isfinite(dt_s):
        ax.axvline(dt_s * 1e6, color="red", ls="--", lw=1.0,
                   label=f"deadline dt = {dt_s * 1e3:g} ms")
    ax.set(xlabel="median step() time [us] (log)", ylabel="SGM cue_nrmse, 95 % interval",
           title=f"accuracy against compute{title_suffix} (lower left is better)")
    ax.legend(fontsize=7, loc="best", ncol=2)
    return fig


def profile_figure(rows: pd.DataFrame, ranked: list[str], title_suffix: str
                   ) -> Figure | None:
    """The performance profile of the ranked algorithms over the scored datasets."""
    part = rows[rows["label"].isin(ranked)]
    if "nothing_to_cue" in part.columns:
        idle = set(part.loc[pd.to_numeric(part["nothing_to_cue"], errors="coerce") == 1.0,
                            "dataset"])
        part = part[~part["dataset"].isin(idle)]
    cost = part.assign(c=np.where(part["status"] == "ok",
                                  pd.to_numeric(part["cue_nrmse"], errors="coerce"), np.inf))
    table = cost.pivot_table(index="dataset", columns="label", values="c", aggfunc="first")
    if table.shape[1] < 2 or table.shape[0] < 1:
        return None
    taus, rho = performance_profile(table)
    if len(rho) == 0:
        return None
    tau_max = max(2.0, float(taus.max()) * 1.25)
    fig = new_figure(7.0, 4.2)
    ax = fig.subplots()
    first_rho = rho.iloc[0].to_dict()
    for lb in sorted(rho.columns, key=lambda c: -float(first_rho[c])):
        style = algorithm_style(str(lb))
        x = np.append(taus, tau_max)
        y = np.append(rho[lb].to_numpy(), rho[lb].to_numpy()[-1])
        ax.step(x, y, where="post", color=style["color"], lw=1.4, label=str(lb))
        ax.plot(x[:1], y[:1], marker=style["marker"], color=style["color"], ms=5)
    ax.set_xscale("log", base=2)
    ax.set_xlim(1.0, tau_max)
    ax.set_ylim(-0.02, 1.02)
    ax.set(xlabel="tau: cue_nrmse within a factor tau of the best (log2)",
           ylabel="fraction of datasets",
           title=f"performance profile over {table.shape[0]} datasets{title_suffix}")
    ax.legend(fontsize=7, loc="lower right")
    return fig


def frequency_points(frame: pd.DataFrame, generator: str) -> pd.DataFrame:
    """Gain and phase of seat against vehicle sensed pressure at the frequencies a
    periodic dataset excites: ``f_hz, gain, phase_deg, coherence``.

    A sine gives its peak bin; a chirp or multisine every bin with vehicle power of at
    least :data:`MIN_POWER_FRAC` of the peak and coherence of at least
    :data:`MIN_COHERENCE`.
    """
    t = frame["t_s"].to_numpy(dtype=float)
    x = frame["sensed_vehicle"].to_numpy(dtype=float)
    y = frame["sensed_seat"].to_numpy(dtype=float)
    if len(t) < 64:
        return pd.DataFrame(columns=["f_hz", "gain", "phase_deg", "coherence"])
    fs = 1.0 / float(np.median(np.diff(t)))
    # a chirp's power is spread over every bin: shorter segments average more; a sine's
    # or multisine's tones need the finest resolution
    nperseg = len(t) // (8 if generator == "chirp" else 2)
    if not np.any(y != 0.0) or not np.any(x != 0.0):  # no cue (the reference): no gain
        return pd.DataFrame(columns=["f_hz", "gain", "phase_deg", "coherence"])
    f, pxx = scipy.signal.welch(x, fs=fs, nperseg=nperseg)
    _, pxy = scipy.signal.csd(x, y, fs=fs, nperseg=nperseg)
    with np.errstate(invalid="ignore", divide="ignore"):
        _, coh = scipy.signal.coherence(x, y, fs=fs, nperseg=nperseg)
    coh = np.nan_to_num(coh)
    if generator == "sine":
        keep = np.zeros(len(f), bool)
        keep[int(np.argmax(pxx))] = True
    else:
        keep = (pxx >= MIN_POWER_FRAC * pxx.max()) & (coh >= MIN_COHERENCE) & (f > 0)
    h = pxy[keep] / pxx[keep]
    return pd.DataFrame({"f_hz": f[keep], "gain": np.abs(h),
                         "phase_deg": np.degrees(np.angle(h)), "coherence": coh[keep]})


def frequency_response(points: dict[str, list[tuple[str, pd.DataFrame]]], title_suffix: str
                       ) -> Figure | None:
    """Gain [dB] and phase [deg] per algorithm; ``points[label]`` holds
    ``(generator, frequency_points(...))`` of each periodic dataset."""
    labels = [lb for lb in sorted(points) if any(len(p) for _, p in points[lb])]
    if not labels:
        return None
    many = len(labels) > MAX_OVERLAID
    n_rows = len(labels) if many else 1
    fig = new_figure(8.0, 1.2 + (1.25 * n_rows if many else 3.4))
    axes = fig.subplots(n_rows, 2, sharex=True, sharey="col", squeeze=False)
    for i, lb in enumerate(labels):
        a_gain, a_phase = axes[i if many else 0]
        style = algorithm_style(lb)
        for gen, p in points[lb]:
            if not len(p):
                continue
            p = p.sort_values("f_hz")
            kw: dict[str, Any] = ({"marker": style["marker"], "ls": "none", "ms": 5}
                                  if gen == "sine" else {"lw": 1.0, "marker": ".", "ms": 2})
            a_gain.plot(p["f_hz"], 20 * np.log10(p["gain"].clip(lower=1e-12)),
                        color=style["color"], **kw)
            a_phase.plot(p["f_hz"], p["phase_deg"], color=style["color"], **kw)
        if many:
            a_gain.set_title(lb, loc="left", fontsize=8, color=style["color"])
        else:
            a_gain.plot([], [], color=style["color"], marker=style["marker"], label=lb)
    for a_gain, a_phase in axes:
        a_gain.axhline(0.0, color="k", lw=0.8)
        a_phase.axhline(0.0, color="k", lw=0.8)
        a_gain.set_xscale("log")
        for ax in (a_gain, a_phase):
            ax.xaxis.set_minor_formatter(NullFormatter())
        a_gain.set_ylabel("gain [dB]", fontsize=8)
        a_phase.set_ylabel("phase [deg]", fontsize=8)
    if not many:
        axes[0, 0].legend(fontsize=7, loc="best")
    axes[-1, 0].set_xlabel("frequency [Hz]")
    axes[-1, 1].set_xlabel("frequency [Hz]")
    fig.suptitle("closed-loop frequency response, seat vs vehicle sensed pressure"
                 f"{title_suffix}\n(markers: sines; lines: chirp and multisine bins with "
                 f"coherence >= {MIN_COHERENCE:g}; 0 dB and 0 deg are a perfect cue)",
                 fontsize=9)
    return fig


def event_windows(dataset: str, series: dict[str, pd.DataFrame]) -> Figure | None:
    """The :data:`EVENT_WINDOW_S` around each row's largest |sensed error|: seat against
    vehicle sensed pressure, normalised to the vehicle's peak, one panel per algorithm
    (identical rows once)."""
    if not series:
        return None
    first = next(iter(series.values()))
    peak = float(np.max(np.abs(first["sensed_vehicle"].to_numpy()), initial=0.0)) or 1.0
    groups = groups_of_identical(series, ["sensed_seat"],
                                 max(float(np.max(np.abs(df["sensed_seat"].to_numpy()),
                                                  initial=0.0)) for df in series.values()))
    n_cols = 2 if len(groups) > 1 else 1
    n_rows = math.ceil(len(groups) / n_cols)
    fig = new_figure(8.0, 1.0 + 1.7 * n_rows)
    axes = fig.subplots(n_rows, n_cols, sharey=True, squeeze=False).ravel()
    half = EVENT_WINDOW_S / 2
    for ax, g in zip(axes, groups, strict=False):
        df = series[g[0]]
        t = df["t_s"].to_numpy(dtype=float)
        err = np.abs(df["sensed_error"].to_numpy(dtype=float))
        k = int(np.nanargmax(err)) if np.isfinite(err).any() else 0
        t0 = min(max(t[k] - half, t[0]), max(t[-1] - EVENT_WINDOW_S, t[0]))
        sel = (t >= t0) & (t <= t0 + EVENT_WINDOW_S)
        style = algorithm_style(g[0])
        ax.plot(t[sel], df["sensed_seat"].to_numpy()[sel] / peak, color=style["color"],
                lw=1.2, label="seat")
        ax.plot(t[sel], df["sensed_vehicle"].to_numpy()[sel] / peak, "k--", lw=1.1,
                zorder=5, label="vehicle")
        ax.axvline(t[k], color="red", lw=0.8, alpha=0.6)
        ax.set_title(f"{' = '.join(g)}: max |e| = {err[k] / peak:.3g} at {t[k]:.2f} s",
                     loc="left", fontsize=8, color=style["color"])
        ax.set_xlabel("time [s]", fontsize=8)
    for ax in axes[len(groups):]:
        ax.set_visible(False)
    axes[0].legend(fontsize=7, loc="best")
    for ax in axes[::n_cols]:
        ax.set_ylabel("sensed / max |vehicle|", fontsize=7)
    fig.suptitle(f"{dataset}: the {EVENT_WINDOW_S:g} s around each algorithm's largest "
                 "sensed error (red line)", fontsize=10)
    return fig
