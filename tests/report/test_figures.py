"""Figures: every one rendered with no text off the canvas, the reviewer's defects fixed,
no matplotlib global state changed, and only the suite's own files replaced."""

from __future__ import annotations

import math
import subprocess
import sys
import warnings
from pathlib import Path

import matplotlib.colors
import matplotlib.text
import numpy as np
import pytest
from cueing_bench.report.figures import iter_figures, timeseries_path
from cueing_bench.report.leaderboard import build_leaderboard
from cueing_bench.results.table import read_meta, read_results
from cueing_bench.runs.runner import RunConfig, run


@pytest.fixture(scope="module")
def fig_run(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("figures")
    # mpc_osqp and mpc_qp solve the same QP: their curves coincide; none is a reference
    run(RunConfig(out=out, algorithms=["lqr", "classical", "mpc_osqp", "mpc_qp", "none"],
                  datasets=["thesis_step", "step_8mps2", "sine_2hz",
                            "jsbsim_c172_elevator_doublet"], progress=False, report=False))
    return out


def _small_copy(src: Path, dst: Path, keep: str | None = "thesis_step") -> Path:
    """A copy of the run with the time series of one dataset only (or none): fewer
    figures to draw where a test rebuilds the report."""
    import shutil

    shutil.copytree(src, dst)
    for f in (dst / "timeseries").iterdir():
        if keep is None or not f.name.startswith(keep + "__"):
            f.unlink()
    if keep is None:
        (dst / "timeseries").rmdir()
    return dst


_ITEMS: dict[Path, list] = {}


def _items(out: Path) -> list:
    """Every figure of a run, drawn once per run and process (the tests only read them)."""
    if out not in _ITEMS:
        meta = read_meta(out)
        _ITEMS[out] = list(iter_figures(out, read_results(out, meta), meta,
                                        build_leaderboard(out, write=False)))
    return _ITEMS[out]


def _drawn_texts(fig) -> list[matplotlib.text.Text]:
    texts = list(fig.texts)
    if getattr(fig, "_suptitle", None) is not None:
        texts.append(fig._suptitle)
    for ax in fig.axes:
        texts += list(ax.texts)
        texts += [ax.title, ax._left_title, ax._right_title, ax.xaxis.label, ax.yaxis.label]
        for axis in (ax.xaxis, ax.yaxis):
            if not (ax.get_visible() and axis.get_visible()):
                continue
            for tick in axis._update_ticks():  # the ticks actually drawn (in view)
                texts += [tick.label1, tick.label2]
        leg = ax.get_legend()
        if leg is not None:
            texts += list(leg.get_texts())
    return [t for t in texts if t.get_visible() and t.get_text().strip()]


def test_every_figure_renders_with_all_text_on_the_canvas(fig_run) -> None:
    items = _items(fig_run)
    names = {i.name for i in items}
    for expected in ("heatmap_cue_nrmse", "scores_cue_nrmse", "critical_difference",
                     "step_time", "bode_lqr", "sensed_thesis_step", "error_thesis_step",
                     "flap_step_8mps2", "response_jsbsim_c172_elevator_doublet",
                     "accuracy_compute", "performance_profile", "frequency_response",
                     "events_thesis_step", "events_jsbsim_c172_elevator_doublet"):
        assert expected in names, sorted(names)
    for item in items:
        fig = item.figure
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # e.g. "constrained layout not applied"
            fig.canvas.draw()
        renderer = fig.canvas.get_renderer()
        width, height = fig.bbox.width, fig.bbox.height
        texts = _drawn_texts(fig)
        assert texts, item.name
        for t in texts:
            bb = t.get_window_extent(renderer)
            assert bb.x0 >= -1 and bb.y0 >= -1 and bb.x1 <= width + 1 and \
                bb.y1 <= height + 1, f"{item.name}: {t.get_text()!r} leaves the canvas ({bb})"
        tight = fig.get_tightbbox(renderer)  # inches; everything that is drawn
        w_in, h_in = fig.get_size_inches()
        assert tight.x0 >= -0.02 and tight.y0 >= -0.02 and tight.x1 <= w_in + 0.02 and \
            tight.y1 <= h_in + 0.02, f"{item.name}: drawn content leaves the canvas {tight}"
        assert not any("model units" in t.get_text() for t in texts), item.name


def test_identical_curves_are_drawn_once_and_the_target_stays_visible(fig_run) -> None:
    """Four distinct curves (mpc_osqp = mpc_qp count once): small multiples, one panel
    per algorithm with the same axes, the target on top in each, the palette's colour."""
    from cueing_bench.report.palette import algorithm_style

    item = next(i for i in _items(fig_run) if i.name == "sensed_thesis_step")
    axes = [ax for ax in item.figure.axes if ax.get_visible()]
    assert len(axes) == 4  # classical, lqr, mpc_osqp = mpc_qp, none
    labels = []
    for ax in axes:
        lines = {ln.get_label(): ln for ln in ax.get_lines()}
        target = lines.pop("vehicle (target)")
        (label, curve), = lines.items()  # one algorithm per panel
        labels.append(label)
        assert target.get_zorder() > curve.get_zorder()
        assert target.get_linestyle() in ("--", "-.", ":")
        assert ax.get_title(loc="left") == label
        first = label.split(" = ")[0]
        assert matplotlib.colors.same_color(curve.get_color(),
                                            algorithm_style(first)["color"])
        assert ax.get_ylim() == axes[0].get_ylim() and ax.get_xlim() == axes[0].get_xlim()
    assert sorted(labels) == ["classical", "lqr", "mpc_osqp = mpc_qp", "none"]


def test_three_curves_or_fewer_share_one_axis(fig_run, tmp_path) -> None:
    import pandas as pd
    from cueing_bench.report.trace_figures import dataset_figures

    series = {}
    for algo in ("lqr", "classical", "none"):
        path = timeseries_path(fig_run, "thesis_step", algo, "default",
                               read_results(fig_run)["problem_hash"].iloc[0])
        series[algo] = pd.read_parquet(path)
    figs = dict((stem, fig) for stem, _, fig in dataset_figures("thesis_step", series, {},
                                                                "step"))
    (ax,) = figs["sensed"].axes
    assert {ln.get_label() for ln in ax.get_lines()} == {"lqr", "classical", "none",
                                                         "vehicle (target)"}


def test_one_colour_per_algorithm_in_every_figure(fig_run) -> None:
    """lqr has the palette's colour in the traces, the score intervals, the step-time
    boxes, the critical-difference diagram and the new figures."""
    from cueing_bench.report.palette import algorithm_style

    want = algorithm_style("lqr")["color"]
    items = {i.name: i.figure for i in _items(fig_run)}

    def colours(fig) -> list:
        out = []
        for ax in fig.axes:
            panel = ax.get_title(loc="left").split(":")[0].split(" = ")[0]  # small multiples
            out += [ln.get_color() for ln in ax.get_lines() if ln.get_label() == "lqr"
                    or (panel == "lqr" and not str(ln.get_label()).startswith("vehicle"))]
            out += [t.get_color() for t in ax.texts if t.get_text().startswith("lqr")]
        return out

    for name in ("sensed_thesis_step", "flap_step_8mps2", "critical_difference",
                 "accuracy_compute", "performance_profile", "frequency_response",
                 "events_thesis_step"):
        got = colours(items[name])
        assert got, name
        assert any(matplotlib.colors.same_color(c, want) for c in got), (name, got)
    fig = items["scores_cue_nrmse"]
    ax = fig.axes[0]
    labels = [t.get_text() for t in ax.get_yticklabels()]
    i = labels.index("lqr")
    dots = [ln for ln in ax.get_lines() if len(ln.get_ydata()) == 1
            and ln.get_ydata()[0] == i]
    assert dots and all(matplotlib.colors.same_color(d.get_color(), want) for d in dots)


def test_flap_rate_is_in_degrees_per_second_like_the_angle(fig_run) -> None:
    import pandas as pd
    from cueing_bench.report.figures import timeseries_path

    item = next(i for i in _items(fig_run) if i.name == "flap_step_8mps2")
    panels = {ax.get_title(loc="left"): ax for ax in item.figure.axes}
    a1, a2 = panels["lqr: flap angle [deg]"], panels["lqr: flap rate [deg/s]"]
    assert "[deg]" in a1.get_ylabel() and "[deg/s]" in a2.get_ylabel()
    path = timeseries_path(fig_run, "step_8mps2", "lqr", "default",
                           read_results(fig_run)["problem_hash"].iloc[0])
    frame = pd.read_parquet(path)
    peak_degps = math.degrees(frame["theta_dot_radps"].abs().max())
    line_peaks = [float(np.max(np.abs(ln.get_ydata()))) for ln in a2.get_lines()]
    assert any(abs(p - peak_degps) < 0.02 * peak_degps for p in line_peaks), \
        (line_peaks, peak_degps)


def test_heatmap_colour_bar_label_is_inside(fig_run) -> None:
    item = next(i for i in _items(fig_run) if i.name == "heatmap_cue_nrmse")
    fig = item.figure
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    cbar_ax = fig.axes[-1]
    bb = cbar_ax.yaxis.label.get_window_extent(renderer)
    assert cbar_ax.yaxis.label.get_text() == "log10 cue_nrmse"
    assert bb.x1 <= fig.bbox.width + 1


def test_figure_formats_svg_and_pdf(fig_run, tmp_path) -> None:
    out = _small_copy(fig_run, tmp_path / "run", keep=None)
    proc = subprocess.run([sys.executable, "-m", "cueing_bench", "report", str(out),
                           "--figure-format", "png,svg,pdf"], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    for stem in ("heatmap_cue_nrmse", "bode_lqr", "critical_difference"):
        assert (out / "figures" / f"{stem}.png").read_bytes()[:4] == b"\x89PNG"
        assert (out / "figures" / f"{stem}.pdf").read_bytes()[:5] == b"%PDF-"
        assert b"<svg" in (out / "figures" / f"{stem}.svg").read_bytes()[:2000]
    svg1 = (out / "figures" / "heatmap_cue_nrmse.svg").read_bytes()
    assert subprocess.run([sys.executable, "-m", "cueing_bench", "report", str(out),
                           "--figure-format", "svg"], capture_output=True).returncode == 0
    assert (out / "figures" / "heatmap_cue_nrmse.svg").read_bytes() == svg1  # no dates
    assert not (out / "figures" / "heatmap_cue_nrmse.pdf").exists()  # not asked again
    bad = subprocess.run([sys.executable, "-m", "cueing_bench", "report", str(out),
                          "--figure-format", "gif"], capture_output=True, text=True)
    assert bad.returncode == 2 and "gif" in bad.stderr and "Traceback" not in bad.stderr
