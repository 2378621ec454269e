"""Measured feedback through the harness (SPEC 11.1) and the baselines of SPEC 11.2."""

from __future__ import annotations

import numpy as np
import pytest
from cueing_bench import CueingAlgorithm, CueingProblem, simulate
from cueing_bench.algorithms.lqr import LQRWashout
from cueing_bench.algorithms.mpc_osqp import MPCOsqp
from cueing_bench.algorithms.mpc_unconstrained import MPCUnconstrained
from cueing_bench.algorithms.none import NoCue
from cueing_bench.scoring.functions import sensed_nrmse
from helpers import make_step


class Recorder(CueingAlgorithm):
    """Records every feedback sample and replays a fixed ramp of commands."""

    def reset(self) -> None:
        self.samples: list[tuple[float, float, float]] = []
        self._k = 0

    def observe(self, theta_rad, velocity_radps, age_periods) -> None:
        self.samples.append((theta_rad, velocity_radps, age_periods))

    def step(self, demand, future=None):
        self._k += 1
        return 0.002 * self._k  # slow enough that no limit acts


@pytest.mark.parametrize("preset, overrides, age", [
    ("default", {"quantize": False, "theta_ddot_max": None}, 0),
    ("thesis", {}, 1),
    ("default", {"quantize": False, "theta_ddot_max": None, "feedback_delay_periods": 2}, 2),
    ("realtime", {"quantize": False, "theta_ddot_max": None, "delay_s": 0.002}, 0),
])
def test_sample_is_the_last_completed_segment(preset, overrides, age) -> None:
    prob = CueingProblem.from_preset(preset, **overrides)
    algo = Recorder(prob)
    df = simulate(prob, algo, make_step(1.0, duration_s=0.5), settle_s=0.0)
    theta = df["theta_rad"].to_numpy()
    r = prob.steps_per_control
    h = prob.sim_dt_s
    assert algo.samples[0] == (0.0, 0.0, 0.0)  # nothing completed yet: the rest state
    for k, (th, v, a) in enumerate(algo.samples):
        i = k * r - round(a * r)  # the sample's time on the simulation grid
        if k * r - round(age * r) - round(prob.command_lead_s / h) < 0:
            continue  # before the first segment ended
        assert a == pytest.approx(age)
        assert th == pytest.approx(theta[i], abs=1e-15)
        # the segment's constant velocity is the flap's over the period that ended there
        if i - r >= 0:
            assert v == pytest.approx((theta[i] - theta[i - r]) / prob.dt_s, rel=1e-9,
                                      abs=1e-12)


def test_plugin_without_observe_still_runs(thesis_problem) -> None:
    class StepOnly(CueingAlgorithm):
        def step(self, demand, future=None):
            return 0.01

    df = simulate(thesis_problem, StepOnly(thesis_problem), make_step(1.0, duration_s=0.1))
    assert df["theta_rad"].iloc[-1] == pytest.approx(0.01)


def test_none_scores_one_exactly(default_problem) -> None:
    df = simulate(default_problem, NoCue(default_problem), make_step(2.0))
    assert np.all(df["theta_rad"] == 0.0)
    assert sensed_nrmse(df["sensed_error"], df["sensed_vehicle"]) == 1.0


@pytest.mark.parametrize("feedback", [False, True])
def test_lqr_thesis_figures_with_and_without_feedback(thesis_problem, thesis_step,
                                                      feedback) -> None:
    df = simulate(thesis_problem, LQRWashout(thesis_problem, feedback=feedback), thesis_step)
    rms = float(np.sqrt(np.mean(df["sensed_error"] ** 2)))
    assert rms == pytest.approx(2.192e-4, rel=0.02)
    assert np.degrees(df["theta_rad"].max()) == pytest.approx(3.964, rel=0.01)


def test_feedback_changes_nothing_where_no_limit_or_quantum_acts(thesis_problem,
                                                                 thesis_step) -> None:
    """With the ideal servo and no limit acting the measured flap is the filter's own
    angle; only the measured segment velocity replaces the model's instantaneous rate."""
    a = simulate(thesis_problem, LQRWashout(thesis_problem, feedback=False), thesis_step)
    b = simulate(thesis_problem, LQRWashout(thesis_problem, feedback=True), thesis_step)
    assert a["limit_rate"].sum() == 0 and a["limit_angle"].sum() == 0
    ea, eb = (np.sqrt(np.mean(d["sensed_error"] ** 2)) for d in (a, b))
    assert eb == pytest.approx(ea, rel=2e-3)


def test_lqr_feedback_clips_and_tracks_the_quantised_flap(default_problem) -> None:
    ds = make_step(2.0)
    open_loop = simulate(default_problem, LQRWashout(default_problem, feedback=False), ds)
    closed = simulate(default_problem, LQRWashout(default_problem), ds)
    neg = simulate(default_problem, LQRWashout(default_problem), make_step(-2.0))
    assert neg.attrs["command_violation_count"] == 0  # the command is clipped
    e_open = sensed_nrmse(open_loop["sensed_error"], open_loop["sensed_vehicle"])
    e_closed = sensed_nrmse(closed["sensed_error"], closed["sensed_vehicle"])
    assert e_closed < 0.5 * e_open  # measured 0.013 vs 0.048


def test_unconstrained_twin_equals_the_mpc_when_no_limit_binds() -> None:
    prob = CueingProblem.from_preset("default", theta_ddot_max=None)
    ds = make_step(0.2)
    mpc = simulate(prob, MPCOsqp(prob, eps_abs=1e-9, eps_rel=1e-9, max_iter=100000), ds)
    twin = simulate(prob, MPCUnconstrained(prob), ds)
    a, b = mpc["theta_cmd_rad"].to_numpy(), twin["theta_cmd_rad"].to_numpy()
    assert np.max(np.abs(a - b)) / np.max(np.abs(a)) < 1e-6


def test_twin_gain_is_the_mpc_terminal_gain(default_problem) -> None:
    mpc = MPCOsqp(default_problem)
    twin = MPCUnconstrained(default_problem)
    assert np.allclose(twin.mpc.K, mpc.mpc.K, rtol=1e-12)


def test_classical_anti_windup_follows_the_clipped_flap(default_problem) -> None:
    from cueing_bench.algorithms.classical import ClassicalWashout

    ds = make_step(12.0)  # the static cue exceeds the angle limit: the command is clipped
    plain = ClassicalWashout(default_problem, feedback=False)
    aw = ClassicalWashout(default_problem)
    for algo in (plain, aw):
        simulate(default_problem, algo, ds)
    # without anti-windup the filter's angle stays far above the limit; with it, the
    # state follows the measured (clipped) flap
    theta_max = default_problem.plant.limits.theta_max_rad
    assert float(plain._filter.C @ plain._filter.x) > 1.2 * theta_max
    assert float(aw._filter.C @ aw._filter.x) == pytest.approx(theta_max, rel=0.02)
