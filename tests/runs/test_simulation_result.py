"""simulate_result(): a run's frame, its score without extra arguments, its plot and its
counters (issue 26, item 3). The score is the one `cuebench run` records for the row."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
from cueing_bench import (
    CueingProblem,
    SimulationResult,
    get_algorithm,
    load_dataset,
    simulate,
    simulate_result,
)
from cueing_bench.results.table import read_results
from cueing_bench.runs.runner import RunConfig, run
from cueing_bench.scoring.metrics import QUALITY_COLUMNS


@pytest.fixture(scope="module")
def lqr_result() -> SimulationResult:
    problem = CueingProblem.from_preset("default")
    return simulate_result(problem, get_algorithm("lqr")(problem), load_dataset("thesis_step"))


def test_score_takes_no_argument_and_is_the_row_cuebench_run_records(lqr_result,
                                                                      tmp_path) -> None:
    run(RunConfig(out=tmp_path, algorithms=["lqr"], datasets=["thesis_step"],
                  preset="default", timeseries="none", progress=False, report=False))
    row = read_results(tmp_path).iloc[0]
    mine = lqr_result.score()
    compared = 0
    for col in QUALITY_COLUMNS:
        if col not in mine:
            continue
        a, b = float(mine[col]), float(row[col])
        assert (math.isnan(a) and math.isnan(b)) or a == b, (col, a, b)
        compared += not math.isnan(a)
    assert compared >= 10
    assert mine["command_violation_count"] == row["command_violation_count"]
    # a step dataset: the step metrics are there (kind and step time came from the run)
    assert math.isfinite(mine["rise_time_s"])


def test_the_frame_is_simulates_and_the_counters_are_the_runs(lqr_result) -> None:
    problem = CueingProblem.from_preset("default")
    frame = simulate(problem, get_algorithm("lqr")(problem), load_dataset("thesis_step"))
    cols = [c for c in frame.columns if c != "step_time_us"]  # wall times differ
    pd.testing.assert_frame_equal(lqr_result.frame[cols], frame[cols])
    assert lqr_result.n_steps == frame.attrs["n_steps"] == lqr_result.step_time_ns.size
    assert lqr_result.counters == {"n_steps": lqr_result.n_steps,
                                   "command_violation_count": 0, "solver_failure_count": 0}
    assert lqr_result.algorithm == "lqr" and lqr_result.kind == "step"
    assert lqr_result.step_time_median_us > 0


def test_plot_draws_the_run_and_saves_it(lqr_result, tmp_path) -> None:
    fig = lqr_result.plot(tmp_path / "run.png")
    assert len(fig.axes) == 3
    seat = fig.axes[1].lines[1].get_ydata()
    peak = np.max(np.abs(lqr_result.frame["sensed_vehicle"]))
    np.testing.assert_allclose(seat, lqr_result.frame["sensed_seat"] / peak)
    from PIL import Image

    pixels = np.asarray(Image.open(tmp_path / "run.png").convert("L"), dtype=float)
    assert pixels.std() > 10
