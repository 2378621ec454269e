"""LQR optimal washout and classical washout against the SPEC's reference figures."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from cueing_bench import ConfigError, CueingProblem, get_algorithm, simulate
from cueing_bench.algorithms.classical import ClassicalWashout
from cueing_bench.algorithms.lqr import LQRWashout
from cueing_bench.scoring.functions import step_response
from helpers import make_step

POLES = {
    "default": [-3162.36, complex(-191.110, 191.432), complex(-191.110, -191.432), -6.66931,
                -0.110341],
    "soft_cushion": [-3162.278, complex(-76.2096, 80.2637), complex(-76.2096, -80.2637),
                     -39.8415, -0.110326],
}
DC_GAIN = {"default": 0.031349, "soft_cushion": 0.030390}


def _match_poles(got: np.ndarray, expected: list[complex]) -> None:
    got = list(got)
    for p in expected:
        best = min(got, key=lambda g: abs(g - p))
        assert abs(best - p) <= 1e-4 * abs(p), (p, best)
        got.remove(best)


@pytest.mark.parametrize("cushion", ["default", "soft_cushion"])
def test_thesis_poles_and_dc_gain(cushion: str) -> None:
    lqr = LQRWashout(CueingProblem.from_preset("thesis", cushion=cushion))
    assert len(lqr.poles) == 5
    _match_poles(lqr.poles, POLES[cushion])
    assert lqr.dc_gain == pytest.approx(DC_GAIN[cushion], rel=1e-4)


def test_care_residual_is_tiny() -> None:
    for preset in ("thesis", "default"):
        lqr = LQRWashout(CueingProblem.from_preset(preset))
        assert lqr.care_residual < 1e-9


def test_thesis_step_figures(thesis_problem, thesis_step) -> None:
    lqr = simulate(thesis_problem, LQRWashout(thesis_problem), thesis_step)
    cla = simulate(thesis_problem, ClassicalWashout(thesis_problem), thesis_step)
    rms_lqr = float(np.sqrt(np.mean(lqr["sensed_error"] ** 2)))
    rms_cla = float(np.sqrt(np.mean(cla["sensed_error"] ** 2)))
    assert rms_lqr == pytest.approx(2.192e-4, rel=0.02)
    assert rms_cla == pytest.approx(3.651e-2, rel=0.02)
    assert rms_cla / rms_lqr >= 10
    step = step_response(lqr["t_s"], lqr["theta_rad"], 1.0)
    assert 0.2 <= step["rise_time_s"] <= 0.35
    assert np.degrees(lqr["theta_rad"].max()) == pytest.approx(3.964, rel=0.01)


def test_lqr_honours_the_command_lead() -> None:
    # at 100 Hz ignoring the lead costs the LQR a lot (SPEC section 3, Timing)
    import dataclasses

    prob = CueingProblem.from_preset("default", theta_ddot_max=None, quantize=False)
    ds = make_step(0.2)
    lead = simulate(prob, LQRWashout(prob, feedback=False), ds)
    # the filter then predicts nothing ahead ...
    lagging = dataclasses.replace(prob, servo="ideal")
    algo = LQRWashout(lagging, feedback=False)
    late = simulate(prob, algo, ds)  # ... but runs on the interpolating servo
    e_lead = np.sqrt(np.mean(lead["sensed_error"] ** 2))
    e_late = np.sqrt(np.mean(late["sensed_error"] ** 2))
    assert e_late > 5 * e_lead


def test_params_hash_changes_with_weights_and_is_stable() -> None:
    prob = CueingProblem.from_preset("thesis")
    h1 = LQRWashout(prob).params_hash
    assert LQRWashout(prob, Q=1e6).params_hash != h1
    assert LQRWashout(prob).params_hash == h1
    code = ("from cueing_bench import CueingProblem; "
            "from cueing_bench.algorithms.lqr import LQRWashout; "
            "print(LQRWashout(CueingProblem.from_preset('thesis')).params_hash)")
    other = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                           check=True).stdout.strip()
    assert other == h1


def test_config_errors_name_the_parameter() -> None:
    prob = CueingProblem.from_preset("thesis")
    with pytest.raises(ConfigError, match="unknown parameter.*q_err"):
        LQRWashout(prob, q_err=1.0)
    with pytest.raises(ConfigError, match="parameter Q must be >= 0"):
        LQRWashout(prob, Q=-1.0)
    with pytest.raises(ConfigError, match="parameter R must be > 0"):
        LQRWashout(prob, R=0.0)
    with pytest.raises(ConfigError, match="unstable or marginal design.*r1"):
        LQRWashout(prob, r1=0.0, r2=0.0)
    with pytest.raises(ConfigError, match="parameter omega_radps must be > 0"):
        ClassicalWashout(prob, omega_radps=-4.0)


def test_registry_gives_the_builtins() -> None:
    assert get_algorithm("lqr").name == "lqr"
    assert issubclass(get_algorithm("classical"), ClassicalWashout)


def test_classical_onset_branch_and_limiter(thesis_problem) -> None:
    ds = make_step(2.0)
    plain = simulate(thesis_problem, ClassicalWashout(thesis_problem), ds)
    onset = simulate(thesis_problem, ClassicalWashout(thesis_problem, onset=True), ds)
    # the high-pass onset adds an early transient that washes out to the same final value
    i = int(np.searchsorted(ds.t_s, 1.2))
    assert onset["theta_rad"].iloc[i] > plain["theta_rad"].iloc[i]
    assert onset["theta_rad"].iloc[-1] == pytest.approx(plain["theta_rad"].iloc[-1], rel=1e-3)
    big = simulate(thesis_problem, ClassicalWashout(thesis_problem), make_step(20.0))
    assert big.attrs["command_violation_count"] == 0
    assert big["theta_cmd_rad"].max() == pytest.approx(thesis_problem.plant.limits.theta_max_rad)


def test_thesis_figures_through_cuebench_run(tmp_path) -> None:
    import pandas as pd

    proc = subprocess.run([sys.executable, "-m", "cueing_bench", "run", "--preset", "thesis",
                           "--algorithms", "lqr,classical", "--datasets", "thesis_step",
                           "--out", str(tmp_path), "--no-report"], capture_output=True,
                          text=True)
    assert proc.returncode == 0, proc.stderr
    res = pd.read_csv(tmp_path / "results.csv").set_index("algorithm")
    assert res.loc["lqr", "sensed_rmse"] == pytest.approx(2.192e-4, rel=0.02)
    assert res.loc["classical", "sensed_rmse"] == pytest.approx(3.651e-2, rel=0.02)
    assert 0.2 <= res.loc["lqr", "rise_time_s"] <= 0.35
    assert np.degrees(res.loc["lqr", "theta_peak_frac"] * 16.5 * np.pi / 180) == \
        pytest.approx(3.964, rel=0.01)


def test_design_json_of_the_cli() -> None:
    import json

    out = subprocess.run([sys.executable, "-m", "cueing_bench", "design", "lqr", "--preset",
                          "thesis", "--json"], capture_output=True, text=True, check=True)
    design = json.loads(out.stdout)
    assert len(design["poles"]) == 5 and len(design["K"][0:6]) == 6
    assert design["dc_gain"] == pytest.approx(0.031349, rel=1e-4)
    got = [complex(re, im) for re, im in design["poles"]]
    _match_poles(np.array(got), POLES["default"])
    assert design["num"] and design["den"]
