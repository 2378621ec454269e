"""The trend of every label over the history (``cuebench history plot``): one panel per
problem configuration, x the entries in date order labelled with their version and commit,
y the headline value with its 95 % interval as a band and error bars, releases marked
with vertical lines and their tags. Each label keeps its colour and marker
(:func:`cueing_bench.report.palette.algorithm_style`)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, cast

import matplotlib
from cueing_bench.errors import ConfigError
from cueing_bench.report.figures import STYLE
from cueing_bench.report.history_table import METRICS
from cueing_bench.report.palette import algorithm_style
from cueing_bench.results.history import History
from cueing_bench.results.table import atomic_write
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

__all__ = ["PLOT_FORMATS", "history_figure", "write_history_plot"]

#: File formats of the history plot (from the file's suffix).
PLOT_FORMATS = ("png", "svg", "pdf")
_NAN = math.nan


def _f(x: float | None) -> float:
    return _NAN if x is None else float(x)


def history_figure(history: History, *, metric: str = "sgm") -> Figure:
    """Draw the history (an explicit Agg figure; no pyplot state)."""
    if metric not in METRICS:
        raise ConfigError(f"--metric {metric!r}: allowed {', '.join(METRICS)}")
    series = history.series(metric) or {"(no entries)": {}}
    entries = history.entries
    n = max(len(entries), 1)
    fig = Figure(figsize=(max(6.0, min(16.0, 2.5 + 0.7 * n)), 3.2 * len(series)),
                 layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(len(series), 1, sharex=True)
    axes = list(axes) if len(series) > 1 else [axes]
    ticks = [e.index for e in entries]
    names = [f"{e.suite_version}\n{e.short_commit}" for e in entries]
    for ax, (config, labels) in zip(axes, series.items(), strict=True):
        positive = True
        width = 0.25 if len(labels) > 1 else 0.0  # spread of the labels' points
        for k, (label, values) in enumerate(sorted(labels.items())):
            style = algorithm_style(label)
            dx = (k / (len(labels) - 1) - 0.5) * width if len(labels) > 1 else 0.0
            xs = [i + dx for i in values]
            v = [_f(t[0]) for t in values.values()]
            lo = [_f(t[1]) if t[1] is not None else _f(t[0]) for t in values.values()]
            hi = [_f(t[2]) if t[2] is not None else _f(t[0]) for t in values.values()]
            positive &= all(x > 0 for x in lo + v if not math.isnan(x))
            if len(xs) > 1:
                ax.fill_between(xs, lo, hi, color=style["color"], alpha=0.15, lw=0)
            ax.errorbar(xs, v, yerr=[[max(0.0, a - b) for a, b in zip(v, lo, strict=True)],
                                     [max(0.0, b - a) for a, b in zip(v, hi, strict=True)]],
                        color=style["color"], marker=style["marker"], ms=5, lw=1.4,
                        capsize=3, label=label)
        for e in entries:
            if e.release:
                ax.axvline(e.index, color="0.35", ls="--", lw=0.9, zorder=0)
                ax.annotate(e.release, (e.index, 1.0), xycoords=("data", "axes fraction"),
                            xytext=(3, -3), textcoords="offset points", va="top",
                            fontsize=7, color="0.25", rotation=90)
        if positive and labels:
            ax.set_yscale("log")
        ax.set_title(f"{config}: {METRICS[metric]}")
        ax.set_ylabel("SGM cue_nrmse" if metric == "sgm" else "score")
        if labels:
            ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)
    axes[-1].set_xticks(ticks, names, fontsize=7)
    axes[-1].set_xlim(0.5, n + 0.5)
    axes[-1].set_xlabel("history entry (date order): suite version, commit")
    return fig


def write_history_plot(history: History, out: Path, *, metric: str = "sgm") -> Path:
    """Draw the history into ``out`` (PNG, SVG or PDF from its suffix), atomically."""
    out = Path(out)
    ext = out.suffix.lower().lstrip(".")
    if ext not in PLOT_FORMATS:
        raise ConfigError(f"--out {out}: the file name must end in "
                          f"{', '.join('.' + f for f in PLOT_FORMATS)}")
    kwargs: dict[str, Any] = {"format": ext}
    if ext == "svg":
        kwargs["metadata"] = {"Date": None}
    elif ext == "pdf":
        kwargs["metadata"] = {"CreationDate": None, "ModDate": None}
    with matplotlib.rc_context(cast(Any, STYLE)):
        fig = history_figure(history, metric=metric)
        atomic_write(out, lambda p: fig.savefig(p, dpi=STYLE["savefig.dpi"], **kwargs))
    fig.clear()
    return out
