"""The per-dataset time-history figures: sensed pressure (thesis Fig. 3.2), sensed error
(Fig. 3.4), flap angle and rate with their limits (Fig. 3.3), the flap response to the
demand (Figs. 3.5/3.6) and, on the four-flap seat, each channel and each flap.

Up to :data:`MAX_OVERLAID` curves share an axis; with more, each figure becomes small
multiples: one row per algorithm (curves identical within 0.1 % of the plotted range count
once, labelled ``mpc_osqp = mpc_qp``), the same axes in every row, the vehicle target and
the limits drawn in each. Every algorithm has its colour from :mod:`.palette`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd
from cueing_bench.model.seat import FLAP_NAMES, SCORE_CHANNELS, channel_column, flap_column
from cueing_bench.report.palette import algorithm_style
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

__all__ = ["MAX_OVERLAID", "SAME_CURVE_FRAC", "dataset_figures", "groups_of_identical",
           "new_figure"]

#: More curves than this on one axis become small multiples.
MAX_OVERLAID = 3
#: Curves closer than this fraction of the plotted range are drawn as one.
SAME_CURVE_FRAC = 1e-3
_DEG = 180.0 / math.pi
_THETA_MAX_RAD = 16.5 / _DEG


def new_figure(w_in: float, h_in: float) -> Figure:
    """An explicit figure on an Agg canvas with constrained layout (no pyplot)."""
    fig = Figure(figsize=(w_in, h_in), layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def groups_of_identical(series: dict[str, pd.DataFrame], columns: list[str],
                        scale: float) -> list[list[str]]:
    """Labels grouped where every column agrees within ``SAME_CURVE_FRAC * scale``."""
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


def _style_of(group: list[str]) -> dict[str, Any]:
    return {"color": algorithm_style(group[0])["color"], "label": " = ".join(group)}


@dataclass(frozen=True)
class Panel:
    """One quantity of a trace figure.

    Attributes
    ----------
    ylabel : str
        Axis label with its unit.
    column : str
        The time-series column the curves show (used to group identical curves).
    draw : callable
        ``draw(ax, frame, style)`` draws one algorithm's curve.
    target : callable or None
        ``target(ax)`` draws the reference (the vehicle) on top, in every panel.
    decorate : callable or None
        ``decorate(ax)`` shades limits, sets limits.
    """

    ylabel: str
    column: str
    draw: Callable[[Axes, pd.DataFrame, dict[str, Any]], None]
    target: Callable[[Axes], None] | None = None
    decorate: Callable[[Axes], None] | None = None


def _trace_figure(title: str, series: dict[str, pd.DataFrame], panels: list[Panel],
                  header: Panel | None = None) -> Figure:
    """Overlaid curves (one row per panel) or small multiples (one row per algorithm
    group, one column per panel, axes shared)."""
    cols = sorted({p.column for p in panels})
    groups = groups_of_identical(series, cols, _scale(series, cols))
    first = next(iter(series.values()))
    if len(groups) <= MAX_OVERLAID:
        rows = ([header] if header else []) + panels
        fig = new_figure(7.5, 1.2 + 2.0 * len(rows) if len(rows) > 1 else 3.4)
        axes = np.atleast_1d(fig.subplots(len(rows), 1, sharex=True, squeeze=False)[:, 0])
        for ax, panel in zip(axes, rows, strict=True):
            if panel is header:
                panel.draw(ax, first, {"color": "k"})
            else:
                for g in groups:
                    panel.draw(ax, series[g[0]], _style_of(g))
                if panel.target:
                    panel.target(ax)
                ax.legend(ncol=2, loc="best", fontsize=7)
            if panel.decorate:
                panel.decorate(ax)
            ax.set_ylabel(panel.ylabel)
        axes[-1].set_xlabel("time [s]")
        fig.suptitle(title, fontsize=10)
        return fig
    n_rows = len(groups) + (1 if header else 0)
    fig = new_figure(7.5 if len(panels) <= 2 else 10.0, 0.9 + 1.15 * n_rows)
    axes = fig.subplots(n_rows, len(panels), sharex=True, sharey="col", squeeze=False)
    if header:
        for j in range(len(panels)):
            ax = axes[0, j]
            if j == 0:
                header.draw(ax, first, {"color": "k"})
                ax.set_ylabel(header.ylabel, fontsize=7)
                ax.set_title("the demand", loc="left", fontsize=8)
            else:
                ax.set_visible(False)
    for i, g in enumerate(groups):
        style = _style_of(g)
        for j, panel in enumerate(panels):
            ax = axes[i + (1 if header else 0), j]
            panel.draw(ax, series[g[0]], style)
            if panel.target:
                panel.target(ax)
            if panel.decorate:
                panel.decorate(ax)
            ax.set_title(style["label"] if len(panels) == 1 else
                         f"{style['label']}: {panel.ylabel}", loc="left", fontsize=8,
                         color=style["color"])
            ax.set_ylabel("[-]" if "[" not in panel.ylabel else
                          panel.ylabel[panel.ylabel.index("["):], fontsize=7)
        if i == 0 and panels[0].target:
            axes[1 if header else 0, 0].legend(loc="upper right", fontsize=7)
    for j in range(len(panels)):
        axes[-1, j].set_xlabel("time [s]")
    fig.suptitle(f"{title}\none row per algorithm"
                 + (f": {panels[0].ylabel}" if len(panels) == 1 else ""), fontsize=10)
    return fig


def dataset_figures(dataset: str, series: dict[str, pd.DataFrame], prob: dict[str, Any],
                    kind: str) -> list[tuple[str, str, Figure]]:
    """The figures of one dataset: ``(stem, caption, figure)`` each."""
    first = next(iter(series.values()))
    theta_max = float(prob.get("theta_max_rad", _THETA_MAX_RAD) or _THETA_MAX_RAD)
    rate_max = prob.get("rate_max_radps")
    rate_max = float(rate_max) if rate_max is not None else math.nan
    peak = float(np.max(np.abs(first["sensed_vehicle"].to_numpy()), initial=0.0)) or 1.0
    kind_word = "step" if kind == "step" else "trajectory"
    out: list[tuple[str, str, Figure]] = []

    def line(column: str, factor: float, lw: float = 1.0) -> Callable[..., None]:
        def draw(ax: Axes, df: pd.DataFrame, style: dict[str, Any]) -> None:
            ax.plot(df["t_s"], df[column] * factor, lw=lw, **style)
        return draw

    def vehicle(ax: Axes) -> None:
        ax.plot(first["t_s"], first["sensed_vehicle"] / peak, "k--", lw=1.2, zorder=5,
                label="vehicle (target)")

    def zero(ax: Axes) -> None:
        ax.axhline(0.0, color="k", lw=0.8, zorder=5)

    # sensed pressure, normalised to the vehicle's peak (the perception model's output is
    # dimensionless; its scale means nothing to a reader)
    out.append(("sensed", f"{dataset}: vehicle vs seat sensed pressure (normalised to the "
                "vehicle's peak)", _trace_figure(
                    f"{dataset}: sensed pressure, vehicle vs seat", series,
                    [Panel("sensed pressure / max |vehicle| [-]", "sensed_seat",
                           line("sensed_seat", 1.0 / peak, 1.1), vehicle)])))
    out.append(("error", f"{dataset}: sensed error (normalised to the vehicle's peak)",
                _trace_figure(f"{dataset}: sensed pressure error e = y_s - y_a", series,
                              [Panel("sensed error / max |vehicle| [-]", "sensed_error",
                                     line("sensed_error", 1.0 / peak), zero)])))
    th = theta_max * _DEG

    def angle_limits(ax: Axes) -> None:
        ax.axhspan(th, th * 1.15, color="red", alpha=0.12, label="angle limit")
        ax.axhspan(-th * 0.1, 0.0, color="red", alpha=0.12)

    def rate_limits(ax: Axes) -> None:
        if math.isfinite(rate_max):
            r = rate_max * _DEG
            ax.axhspan(r, r * 1.2, color="red", alpha=0.12, label="rate limit")
            ax.axhspan(-r * 1.2, -r, color="red", alpha=0.12)

    out.append(("flap", f"{dataset}: flap angle and rate (limits shaded)", _trace_figure(
        f"{dataset}: flap angle and rate with limits", series,
        [Panel("flap angle [deg]", "theta_rad", line("theta_rad", _DEG), None, angle_limits),
         Panel("flap rate [deg/s]", "theta_dot_radps", line("theta_dot_radps", _DEG, 0.9),
               None, rate_limits)])))
    if "sensed_seat_lateral" in first.columns:
        out += _seat_figures(dataset, series, prob)

    def demand(ax: Axes, df: pd.DataFrame, style: dict[str, Any]) -> None:
        ax.plot(df["t_s"], df["demand_mps2"], color="k", lw=1.2)

    out.append(("response", f"{dataset}: flap {kind_word} response", _trace_figure(
        f"{dataset}: {kind_word} response", series,
        [Panel("flap angle [deg]", "theta_rad", line("theta_rad", _DEG))],
        header=Panel("heave demand [m/s^2]", "demand_mps2", demand))))
    return out


def _seat_figures(dataset: str, series: dict[str, pd.DataFrame], prob: dict[str, Any]
                  ) -> list[tuple[str, str, Figure]]:
    """The four-flap seat's figures: each channel's sensed pressure (vehicle vs seat, each
    normalised to its vehicle peak) and each flap's angle with its limits shaded."""
    first = next(iter(series.values()))
    panels = []
    for ch in SCORE_CHANNELS:
        ys, ya = channel_column("sensed_seat", ch), channel_column("sensed_vehicle", ch)
        peak = float(np.max(np.abs(first[ya].to_numpy()), initial=0.0))
        norm = peak or max(_scale(series, [ys]), 1e-300)

        def draw_channel(ax: Axes, df: pd.DataFrame, style: dict[str, Any], ys: str = ys,
                         norm: float = norm) -> None:
            ax.plot(df["t_s"], df[ys] / norm, lw=1.0, **style)

        def target(ax: Axes, ya: str = ya, norm: float = norm) -> None:
            ax.plot(first["t_s"], first[ya] / norm, "k--", lw=1.2, zorder=5,
                    label="vehicle (target)")

        panels.append(Panel(f"{ch} [-]" + ("" if peak else " (no vehicle cue)"), ys,
                            draw_channel, target))
    out = [("sensed_channels", f"{dataset}: sensed pressure of each channel (heave, "
            "lateral, surge), vehicle vs seat, normalised to the channel's vehicle peak (a "
            "channel with no vehicle cue: to the largest seat signal, which is spurious)",
            _trace_figure(f"{dataset}: sensed pressure per channel, vehicle vs seat", series,
                          panels))]
    seat = prob.get("seat") or {}
    limits = {str(f.get("name")): float(f.get("theta_max_rad") or _THETA_MAX_RAD)
              for f in seat.get("flaps", [])}
    panels = []
    for flap in FLAP_NAMES:
        col = flap_column("theta", flap, "rad")
        th = limits.get(flap, _THETA_MAX_RAD) * _DEG

        def limit(ax: Axes, th: float = th) -> None:
            ax.axhspan(th, th * 1.12, color="red", alpha=0.12, label="angle limits")
            ax.axhspan(-th * 0.12, 0.0, color="red", alpha=0.12)
            ax.set_ylim(-th * 0.12, th * 1.12)

        def draw_flap(ax: Axes, df: pd.DataFrame, style: dict[str, Any], col: str = col
                      ) -> None:
            ax.plot(df["t_s"], df[col] * _DEG, lw=1.0, **style)

        panels.append(Panel(f"{flap} [deg]", col, draw_flap, None, limit))
    out.append(("flaps", f"{dataset}: angle of each of the four flaps (limits shaded; the "
                "pan flaps carry heave and lateral)", _trace_figure(
                    f"{dataset}: angle of each flap with its limits", series, panels)))
    return out
