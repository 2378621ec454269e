"""The critical-difference diagram of a leaderboard (Demsar 2006), drawn from the
Friedman/Nemenyi results of :func:`cueing_bench.scoring.stats.friedman_nemenyi`."""

from __future__ import annotations

from typing import Any

from cueing_bench.report.palette import algorithm_style
from cueing_bench.scoring.stats import nemenyi_cliques
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

__all__ = ["critical_difference_figure"]


def critical_difference_figure(tests: dict[str, Any], title_suffix: str = ""
                               ) -> Figure | None:
    """Critical-difference diagram (Demsar 2006): mean ranks on a top axis, each label
    joined to its rank by an elbow (the better half on the left), and one bar per group
    of labels the Nemenyi test does not separate (:func:`nemenyi_cliques`), bars stacked
    so that none overlaps another on its level."""
    if not tests or tests.get("nemenyi_p") is None:
        return None
    labels = list(tests["labels"])
    rank = {lb: float(tests["mean_rank"][lb]) for lb in labels}
    cliques = [c for c in nemenyi_cliques(labels, tests["nemenyi_p"], tests["alpha"])
               if len(c) > 1]
    bars = sorted((min(rank[x] for x in c), max(rank[x] for x in c)) for c in cliques)
    levels: list[list[tuple[float, float]]] = []
    placed: list[tuple[float, float, int]] = []
    for lo, hi in bars:
        for i, taken in enumerate(levels):
            if not any(lo <= b and a <= hi for a, b in taken):
                taken.append((lo, hi))
                placed.append((lo, hi, i))
                break
        else:
            levels.append([(lo, hi)])
            placed.append((lo, hi, len(levels) - 1))
    ordered = sorted(labels, key=lambda lb: rank[lb])
    split = (len(ordered) + 1) // 2
    left, right = ordered[:split], ordered[split:][::-1]
    lo_r, hi_r = rank[ordered[0]], rank[ordered[-1]]
    span = max(hi_r - lo_r, 1.0)
    margin = 0.1 * span
    fig = Figure(figsize=(7.5, 1.9 + 0.22 * len(labels)), layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.subplots()
    for spine in ("right", "left", "bottom"):
        ax.spines[spine].set_visible(False)
    ax.yaxis.set_visible(False)
    ax.xaxis.set_ticks_position("top")
    ax.spines["top"].set_position("zero")
    for lo, hi, level in placed:
        ax.plot([lo, hi], [-level - 1, -level - 1], color="k", lw=2, zorder=3)
    y = -len(levels) - 1
    for side, members, x_text, ha in (("left", left, lo_r - margin, "right"),
                                      ("right", right, hi_r + margin, "left")):
        for k, lb in enumerate(members):
            yk = y - k
            color = algorithm_style(lb)["color"]
            ax.plot([x_text, rank[lb], rank[lb]], [yk, yk, 0], color=color, lw=1)
            ax.scatter([rank[lb]], [0], color=color, zorder=3, s=14)
            text = (f"{lb} ({rank[lb]:.3g})" if side == "left" else f"({rank[lb]:.3g}) {lb}")
            ax.text(x_text, yk, text, ha=ha, va="center", fontsize=8, color=color)
    ax.set_ylim(y - max(len(left), len(right)), 0.8)
    ax.set_xlim(lo_r - 0.35 * span, hi_r + 0.35 * span)  # room for the labels
    p = tests.get("p_value")
    cd = tests.get("critical_difference")
    cd_text = f", critical difference {cd:.3g} ranks" if cd is not None else ""
    ax.set_title(f"mean rank over {tests['n_datasets']} datasets{title_suffix} (lower is "
                 f"better); Friedman p = {p:.2g}\nbars join algorithms the Nemenyi test does "
                 f"not separate (alpha {tests['alpha']:g}{cd_text})", fontsize=8, pad=14)
    return fig
