"""Each metric against an analytic case."""

from __future__ import annotations

import math

import numpy as np
import pytest
from cueing_bench.scoring import functions as fn
from cueing_bench.scoring import metrics as m
from cueing_bench.units import G0_MPS2


def test_rms_of_a_sine() -> None:
    t = np.arange(100000) / 1000.0
    e = 3.0 * np.sin(2 * np.pi * 1.0 * t)
    assert fn.sensed_rmse(e) == pytest.approx(3.0 / math.sqrt(2), rel=1e-6)
    assert fn.sensed_nrmse(e, 2 * e) == pytest.approx(0.5, rel=1e-12)
    assert math.isnan(fn.sensed_nrmse(e, np.zeros_like(e)))
    assert fn.sensed_peak_error(-e) == pytest.approx(3.0, rel=1e-6)


def test_correlation_of_scaled_and_negated_signals() -> None:
    x = np.sin(np.linspace(0, 20, 5000))
    assert fn.sensed_corr(3 * x + 1, x) == pytest.approx(1.0)
    assert fn.sensed_corr(-x, x) == pytest.approx(-1.0)
    assert math.isnan(fn.sensed_corr(np.ones(10), np.arange(10.0)))


@pytest.mark.parametrize("delay_s", [0.0, 0.137, 0.9, -0.25])
def test_lag_of_a_pure_delay(delay_s: float) -> None:
    dt = 0.001
    rng = np.random.default_rng(0)
    base = np.convolve(rng.standard_normal(30000), np.ones(50) / 50, mode="same")
    k = round(delay_s / dt)
    delayed = np.roll(base, k)
    assert fn.lag_s(delayed, base, dt) == pytest.approx(delay_s, abs=1e-9)


def test_lag_search_window_is_respected() -> None:
    dt = 0.01
    x = np.zeros(2000)
    x[100] = 1.0
    y = np.roll(x, 190)  # 1.9 s late: outside [-0.5, 1.5]
    assert fn.lag_s(y, x, dt) != pytest.approx(1.9)


def test_false_cue_fraction_of_known_intervals() -> None:
    t = np.arange(1000) / 1000.0
    ya = np.sin(2 * np.pi * t)            # max 1, threshold 0.05
    ys = ya.copy()
    ys[100:200] = -ys[100:200]            # 100 samples of opposite sign, all above threshold
    assert fn.false_cue_frac(ys, ya) == pytest.approx(0.1)
    ys2 = ya.copy()
    ys2[0:10] = -ys2[0:10]                # tiny near-zero values: below 5 % threshold
    assert fn.false_cue_frac(ys2, ya) == pytest.approx(np.sum(np.abs(ya[:10]) > 0.05) / ya.size)


def test_peak_fraction_and_limit_activity() -> None:
    assert fn.peak_frac([0.1, -0.3, 0.2], 0.6) == pytest.approx(0.5)
    assert math.isnan(fn.peak_frac([1.0], None))
    assert fn.peak_frac([0.6 * (1 + 1e-12)], 0.6) == 1.0  # round-off at the limit
    assert fn.peak_frac([0.6 * 1.01], 0.6) == pytest.approx(1.01)  # a real excess shows
    a = np.array([True, False, False, False])
    b = np.array([False, True, False, False])
    assert fn.limit_active_frac(a, b) == pytest.approx(0.5)


def test_step_response_of_first_and_second_order() -> None:
    dt = 1e-4
    t = np.arange(0, 10, dt)
    tau = 0.5
    y = np.where(t >= 1.0, 1 - np.exp(-(t - 1.0) / tau), 0.0)
    s = fn.step_response(t, y, 1.0)
    assert s["rise_time_s"] == pytest.approx(tau * math.log(9), abs=2 * dt)
    assert s["overshoot_frac"] == pytest.approx(0.0, abs=1e-12)
    # 2 % band of final value y(10) (not exactly 1)
    # enters the band for good when exp(-(t - 1)/tau) = 0.02 final + (1 - final)
    final = y[-1]
    assert s["settling_time_s"] == pytest.approx(-tau * math.log(0.02 * final + (1 - final)),
                                                 abs=2 * dt)
    # underdamped second order: overshoot exp(-pi zeta / sqrt(1 - zeta^2))
    zeta, wn = 0.3, 6.0
    wd = wn * math.sqrt(1 - zeta**2)
    tt = np.clip(t - 1.0, 0, None)
    y2 = np.where(t >= 1.0, 1 - np.exp(-zeta * wn * tt) * (np.cos(wd * tt) + zeta * wn / wd
                                                          * np.sin(wd * tt)), 0.0)
    s2 = fn.step_response(t, y2, 1.0)
    assert s2["overshoot_frac"] == pytest.approx(math.exp(-math.pi * zeta / math.sqrt(1 - zeta**2)),
                                                 rel=1e-3)
    # a negative step is measured on the change (SPEC 12.2: either sign), the same figures
    neg = fn.step_response(t, -y, 1.0)
    assert neg["rise_time_s"] == pytest.approx(s["rise_time_s"], abs=1e-12)
    assert neg["overshoot_frac"] == pytest.approx(0.0, abs=1e-12)
    # from a preload: the change, not the absolute angle
    pre = fn.step_response(t, 0.07 + 0.01 * y, 1.0)
    assert pre["rise_time_s"] == pytest.approx(s["rise_time_s"], abs=1e-12)
    # a flap that settles against the step's direction: empty (the MPC's 9.41 on
    # step_neg_2mps2 without a preload was such a ratio)
    assert all(math.isnan(v) for v in fn.step_response(t, y, 1.0, direction=-1.0).values())
    assert fn.step_response(t, -y, 1.0, direction=-1.0) == neg
    # a flap that does not respond (final change below 0.1 deg): empty, not a ratio of noise
    assert all(math.isnan(v) for v in fn.step_response(t, 1e-4 * y, 1.0).values())


def test_step_timing_percentiles_and_deadline() -> None:
    ns = np.array([1000] * 98 + [20_000_000, 5000])
    out = fn.step_timing(ns, 0.01)
    assert out["step_time_median_us"] == pytest.approx(1.0)
    assert out["step_time_max_us"] == pytest.approx(20000.0)
    assert out["deadline_miss_frac"] == pytest.approx(0.01)
    assert out["step_time_p99_us"] == pytest.approx(np.percentile(ns / 1e3, 99))


# ---------------------------------------------------------------------- SPEC 11.5
FS_HZ = 1000.0
DT = 1.0 / FS_HZ


def _t(duration_s: float = 40.0) -> np.ndarray:
    return np.arange(round(duration_s * FS_HZ) + 1) * DT


def test_low_pass_is_the_zero_phase_butterworth_of_the_spec() -> None:
    t = _t(60.0)
    for f_hz in (0.1, 0.5, 2.0):
        x = np.sin(2 * np.pi * f_hz * t)
        y = fn.low_pass(x, DT)
        mid = slice(len(t) // 4, 3 * len(t) // 4)  # away from the edges
        # forward-backward 2nd-order Butterworth: |H|^2 = 1 / (1 + (f / fc)^4), no phase
        gain = 1.0 / (1.0 + (f_hz / 0.5) ** 4)
        assert np.max(np.abs(y[mid] - gain * x[mid])) < 2e-3 * max(gain, 1e-3) + 1e-6


JND = 0.1 * 70 * G0_MPS2  # F_jnd of a 70 kg occupant [N] (SPEC 12.2)


def test_sustained_force_nrmse_of_a_half_cue_and_of_pure_noise() -> None:
    t = _t()
    fv = 70 * 2.0 * (1 - np.cos(2 * np.pi * 0.05 * t))  # slow, sustained, well above F_jnd
    assert fn.sustained_force_nrmse(0.5 * fv, fv, DT, JND) == pytest.approx(0.5, rel=1e-12)
    assert fn.sustained_force_nrmse(fv, fv, DT, JND) == 0.0
    # a 5 Hz ripple on the seat (faded in and out, away from the filter's edges): LP keeps
    # 1/(1 + 10^4) of it
    fade = np.clip(np.minimum(t - 4.0, t[-1] - 4.0 - t) / 4.0, 0.0, 1.0)
    ripple = 30.0 * np.sin(2 * np.pi * 5.0 * t) * np.sin(0.5 * np.pi * fade) ** 2
    lp_v = fn.low_pass(fv, DT)
    expected = (math.sqrt(np.mean(ripple**2)) / (1 + 10.0**4)
                / math.sqrt(np.mean(lp_v**2)))
    assert fn.sustained_force_nrmse(fv + ripple, fv, DT, JND) == pytest.approx(expected,
                                                                               rel=0.05)
    # forces are deviations from the static load: a seat 500 N above it is 500 N wrong
    # (SPEC 12.1: no metric references the value at t = 0)
    rms_lp_v = math.sqrt(np.mean(lp_v**2))
    assert fn.sustained_force_nrmse(fv + 500.0, fv, DT, JND) == pytest.approx(
        500.0 / rms_lp_v, rel=1e-6)


def test_sustained_force_nrmse_is_floored_at_one_jnd() -> None:
    t = _t()
    # no vehicle force at all: a seat 1 N off scores 1 / F_jnd, finite
    assert fn.sustained_force_nrmse(np.ones_like(t), np.zeros_like(t), DT, JND) == \
        pytest.approx(1.0 / JND, rel=1e-6)
    # a fast vehicle force that LP removes: no cue scores RMS(LP(F_v)) / F_jnd < 1
    fast = 100.0 * np.sin(2 * np.pi * 5.0 * t)
    score = fn.sustained_force_nrmse(np.zeros_like(t), fast, DT, JND)
    assert score == pytest.approx(fn.sustained_rms_N(fast, DT) / JND, rel=1e-9)
    assert score < 0.05


def test_perceptible_force_error_fraction_of_a_long_pulse() -> None:
    # a zero-phase filter's step response is one half at the step: a pulse of twice the
    # threshold is above it for exactly its own duration
    t = _t()
    mass = 70.0
    thr = 0.1 * mass * G0_MPS2
    fv = np.zeros_like(t)
    fs = np.where((t >= 10.0) & (t < 22.0), 2.0 * thr, 0.0)
    frac = fn.perceptible_force_error_frac(fs, fv, DT, mass)
    assert frac == pytest.approx(12.0 / t[-1], abs=3 / t.size)
    assert fn.perceptible_force_error_frac(fs * 0.45, fv, DT, mass) == 0.0  # never above
    # sign-blind: a seat that is short of the vehicle counts the same
    assert fn.perceptible_force_error_frac(fv, fs, DT, mass) == pytest.approx(frac)


def test_spurious_cue_fraction_counts_cues_the_vehicle_never_made() -> None:
    n = 1000
    ya = np.zeros(n)
    ya[:100] = 1.0                     # max |y_a| = 1, threshold 0.05
    ys = np.full(n, 0.04)              # everywhere below the threshold
    ys[500:600] = -0.3                 # 100 samples felt while the vehicle is silent
    ys[:100] = 1.0                     # agreeing cue: not spurious
    assert fn.spurious_cue_frac(ys, ya) == pytest.approx(0.1)
    assert fn.false_cue_frac(ys, ya) == 0.0  # not opposite signs of two cues
    assert math.isnan(fn.spurious_cue_frac(ys, np.zeros(n)))


def _step_forces(delay_s: float = 0.0, gain: float = 1.0, amplitude_N: float = 140.0,
                 step_time_s: float = 2.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    t = _t(12.0)
    fv = np.where(t >= step_time_s, amplitude_N, 0.0)
    fs = gain * np.where(t >= step_time_s + delay_s, amplitude_N, 0.0)
    return t, fs, fv


def test_cue_rise_time_and_overshoot_of_ideal_late_and_strong_seats() -> None:
    t, fs, fv = _step_forces()
    ideal = fn.cue_step_response(t, fs, fv, DT, 2.0)
    assert ideal == {"cue_rise_time_s": 0.0, "cue_overshoot_frac": 0.0}
    t, fs, fv = _step_forces(delay_s=0.25)
    late = fn.cue_step_response(t, fs, fv, DT, 2.0)  # LP is time-invariant
    assert late["cue_rise_time_s"] == pytest.approx(0.25, abs=1.5 * DT)
    assert late["cue_overshoot_frac"] == pytest.approx(0.0, abs=1e-9)
    t, fs, fv = _step_forces(gain=1.2)
    strong = fn.cue_step_response(t, fs, fv, DT, 2.0)
    assert strong["cue_overshoot_frac"] == pytest.approx(0.2, rel=1e-9)
    assert strong["cue_rise_time_s"] < 0  # reaches 90 % of m du earlier
    t, fs, fv = _step_forces(gain=0.5)
    weak = fn.cue_step_response(t, fs, fv, DT, 2.0)
    assert math.isnan(weak["cue_rise_time_s"])  # never reaches 90 %
    assert math.isnan(weak["cue_overshoot_frac"])  # no rise: no overshoot to measure


def test_cue_step_metrics_are_sign_aware() -> None:
    t, fs, fv = _step_forces(gain=1.2, amplitude_N=-140.0)
    neg = fn.cue_step_response(t, fs, fv, DT, 2.0)
    assert neg["cue_overshoot_frac"] == pytest.approx(0.2, rel=1e-9)
    t, fs, fv = _step_forces(amplitude_N=-140.0)
    assert math.isnan(fn.cue_step_response(t, np.zeros_like(t), fv, DT, 2.0)[
        "cue_overshoot_frac"])  # no cue: no rise, no overshoot
    no_step = fn.cue_step_response(t, fs, np.zeros_like(t), DT, 2.0)
    assert all(math.isnan(v) for v in no_step.values())


def test_sensed_nrmse_alt_scores_on_the_other_perception_model(default_problem) -> None:
    from cueing_bench import CueingProblem, get_algorithm
    from cueing_bench.model.exact import hold_segments
    from cueing_bench.sim.loop import run_closed_loop, sensed_seat_from_theta
    from helpers import make_step

    ds = make_step()
    res = run_closed_loop(default_problem, get_algorithm("lqr")(default_problem.design_view()),
                          ds)
    row = m.score(res.frame, default_problem.describe(), kind="step", step_time_s=1.0,
                  step_time_ns=res.step_time_ns)
    # independent path: the same flap motion through a gum_1s problem (the step starts
    # from 0, so the warm-up of SPEC 12.1 leaves every state at rest at t = 0)
    alt = CueingProblem.from_preset("default", perception="gum_1s")
    assert default_problem.perception.alternative == "gum_1s"
    y_s = sensed_seat_from_theta(alt, res.frame["theta_rad"].to_numpy())
    y_a = alt.perception.sensed(hold_segments(res.frame["force_vehicle_N"].to_numpy(),
                                              alt.sim_dt_s))
    floor = fn.sensed_floor(alt.perception.step_energy, 0.0, JND,
                            y_a.size * alt.sim_dt_s)
    assert row["sensed_nrmse_alt"] == pytest.approx(fn.sensed_nrmse(y_s - y_a, y_a, floor),
                                                    rel=1e-9)
    assert row["sensed_nrmse_alt"] != pytest.approx(row["sensed_nrmse"], rel=0.1)
    # no cue at all scores exactly 1 under either model
    none = run_closed_loop(default_problem,
                           get_algorithm("none")(default_problem.design_view()), ds)
    row0 = m.score(none.frame, default_problem.describe(), kind="step", step_time_s=1.0,
                   step_time_ns=none.step_time_ns)
    assert row0["sensed_nrmse"] == pytest.approx(1.0, abs=1e-12)
    assert row0["sensed_nrmse_alt"] == pytest.approx(1.0, abs=1e-12)
    # a plugin perception model has no "other" built-in model
    plugin = {**default_problem.describe(), "perception": "my_model"}
    assert math.isnan(m.score(none.frame, plugin, kind="step", step_time_s=1.0,
                              step_time_ns=none.step_time_ns)["sensed_nrmse_alt"])


def test_score_fills_every_computed_metric_and_blanks_step_metrics_elsewhere(
        default_problem) -> None:
    from cueing_bench import get_algorithm
    from cueing_bench.sim.loop import run_closed_loop
    from helpers import make_step

    res = run_closed_loop(default_problem, get_algorithm("classical")(
        default_problem.design_view()), make_step())
    computed = {x.name for x in m.METRICS if x.compute is not None}
    step_row = m.score(res.frame, default_problem.describe(), kind="step", step_time_s=1.0,
                       step_time_ns=res.step_time_ns)
    assert set(step_row) == computed | {"not_applicable"}
    assert "step metrics" not in step_row["not_applicable"]
    traj_row = m.score(res.frame, default_problem.describe(), kind="trajectory",
                       step_time_s=None, step_time_ns=res.step_time_ns)
    assert "step metrics: not a step dataset" in traj_row["not_applicable"]
    for x in m.METRICS:
        if x.compute is None:
            continue
        if x.applies_to == "step":
            assert math.isnan(traj_row[x.name]), x.name
            assert math.isfinite(step_row[x.name]), x.name
        else:
            assert traj_row[x.name] == step_row[x.name] or (
                math.isnan(traj_row[x.name]) and math.isnan(step_row[x.name])), x.name


def test_metric_records_define_columns_tolerances_and_docs() -> None:
    from cueing_bench.report import compare

    names = [x.name for x in m.METRICS]
    assert tuple(names) == m.QUALITY_COLUMNS + m.TIMING_COLUMNS
    for new in ("sustained_force_nrmse", "perceptible_force_error_frac", "spurious_cue_frac",
                "sensed_nrmse_alt", "cue_rise_time_s", "cue_overshoot_frac"):
        assert new in m.QUALITY_COLUMNS
    gated = {x.name for x in m.METRICS if x.tolerance is not None}
    assert set(compare.default_tolerances()) == gated
    assert not gated & set(m.TIMING_COLUMNS)
    for x in m.METRICS:
        assert x.doc and x.unit and "\n" not in x.doc
        assert x.name in m.metrics_markdown_table()
