"""The two pathways and the headline (SPEC 12.2) against values computed by hand.

Each case is a constructed frame scored by ``metrics.score``: a constant demand, a +2 and
a -2 m/s^2 step and a zero-mean sine, each for ``none`` (the seat at neutral: no force
change, no sensed pressure) and for a perfect seat (F_seat = F_vehicle, so y_s = y_a).
The expected values come from the definitions and from SPEC 12.2's published step
energies, not from the code under test.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from cueing_bench.model.exact import hold_segments
from cueing_bench.model.problem import CueingProblem
from cueing_bench.scoring import functions as fn
from cueing_bench.scoring.metrics import score

MASS_KG = 70.0
F_JND_N = 0.1 * MASS_KG * 9.80665  # 68.65 N (SPEC 12.2)
E_BORAH = 8.490e-7  # ||P(s)/s||^2 of modified_borah, SPEC 12.2
DT = 0.001
T_S = 10.0


def _frame(problem: CueingProblem, demand: np.ndarray, seat: str) -> dict[str, np.ndarray]:
    n = demand.size
    t = np.arange(n) * DT
    f_v = MASS_KG * demand
    y_a = problem.perception.sensed_from_steady(hold_segments(f_v, DT), float(f_v[0]))
    if seat == "none":
        f_s, y_s = np.zeros(n), np.zeros(n)
    else:
        f_s, y_s = f_v.copy(), y_a.copy()
    zeros = np.zeros(n)
    return {"t_s": t, "demand_mps2": demand, "theta_cmd_rad": zeros, "theta_rad": zeros,
            "theta_dot_radps": zeros, "theta_ddot_radps2": zeros,
            "force_vehicle_N": f_v, "force_seat_N": f_s, "sensed_vehicle": y_a,
            "sensed_seat": y_s, "sensed_error": y_s - y_a,
            "limit_angle": zeros.astype(bool), "limit_rate": zeros.astype(bool),
            "limit_accel": zeros.astype(bool)}


def _score(demand: np.ndarray, seat: str, *, kind: str = "trajectory",
           step_time_s: float | None = None) -> dict[str, float]:
    problem = CueingProblem.from_preset("default", sim_dt_s=DT, dt_s=0.01)
    desc = problem.describe()
    return score(_frame(problem, demand, seat), desc, kind=kind, step_time_s=step_time_s,
                 step_time_ns=np.zeros(10))


def _t() -> np.ndarray:
    return np.arange(round(T_S / DT)) * DT


def test_the_floors_are_spec_12_2s() -> None:
    problem = CueingProblem.from_preset("default")
    assert problem.perception.step_energy == pytest.approx(E_BORAH, rel=1e-3)
    assert fn.jnd_force_N(MASS_KG) == pytest.approx(68.65, abs=0.01)
    assert fn.sensed_floor(E_BORAH, 0.0, F_JND_N, T_S) == pytest.approx(
        F_JND_N * math.sqrt(E_BORAH / T_S))
    assert fn.sensed_floor(math.inf, 2.0, F_JND_N, T_S) == pytest.approx(2 * F_JND_N)


@pytest.mark.parametrize("u", [2.0, -2.0])
def test_constant_demand(u: float) -> None:
    demand = np.full(_t().size, u)
    none = _score(demand, "none")
    # y_a = 0 from steady state: the onset pathway has nothing (0 / floor = 0); the
    # sustained pathway sees 140 N against nothing: RMS(LP(-F_v)) / RMS(LP(F_v)) = 1
    assert none["sensed_nrmse"] == pytest.approx(0.0, abs=1e-9)
    assert none["sustained_force_nrmse"] == pytest.approx(1.0, rel=1e-6)
    assert none["cue_nrmse"] == pytest.approx(math.sqrt(0.5), rel=1e-6)
    assert none["nothing_to_cue"] == 0.0
    perfect = _score(demand, "perfect")
    assert perfect["cue_nrmse"] == pytest.approx(0.0, abs=1e-9)


def test_a_constant_below_the_jnd_is_nothing_to_cue() -> None:
    demand = np.full(_t().size, 0.5)  # 35 N < F_jnd
    none = _score(demand, "none")
    assert none["sustained_force_nrmse"] == pytest.approx(35.0 / F_JND_N, rel=1e-6)
    assert none["cue_nrmse"] == pytest.approx(35.0 / F_JND_N / math.sqrt(2), rel=1e-6)
    assert none["nothing_to_cue"] == 1.0


@pytest.mark.parametrize("u", [2.0, -2.0])
def test_step_either_sign(u: float) -> None:
    t = _t()
    demand = np.where(t >= 2.0, u, 0.0)
    none = _score(demand, "none", kind="step", step_time_s=2.0)
    # RMS(y_a) = 140 sqrt(E / T) (the response decays in well under 8 s) is above the
    # floor 68.65 sqrt(E / T): no cue scores 1 on both pathways
    assert none["sensed_nrmse"] == pytest.approx(1.0, rel=1e-9)
    assert none["sustained_force_nrmse"] == pytest.approx(1.0, rel=1e-9)
    assert none["cue_nrmse"] == pytest.approx(1.0, rel=1e-9)
    assert none["cue_overshoot_frac"] != none["cue_overshoot_frac"]  # NaN: no rise
    assert "cue_rise_time_s: " in none["not_applicable"]
    perfect = _score(demand, "perfect", kind="step", step_time_s=2.0)
    assert perfect["cue_nrmse"] == pytest.approx(0.0, abs=1e-12)
    assert perfect["cue_rise_time_s"] == pytest.approx(0.0, abs=1e-12)
    assert perfect["cue_overshoot_frac"] == pytest.approx(0.0, abs=1e-12)


def test_step_below_one_jnd_is_scored_against_one_jnd_step() -> None:
    t = _t()
    demand = np.where(t >= 2.0, 0.5, 0.0)  # a 35 N step: half a just-noticeable step
    none = _score(demand, "none", kind="step", step_time_s=2.0)
    assert none["sensed_nrmse"] == pytest.approx(35.0 / F_JND_N, rel=2e-3)


def test_zero_mean_sine() -> None:
    t = _t()
    demand = 2.0 * np.sin(2 * np.pi * 2.0 * t)
    none = _score(demand, "none")
    assert none["sensed_nrmse"] == pytest.approx(1.0, rel=1e-9)
    # LP passes 1 / (1 + (2 / 0.5)^4) = 1/257 of the 2 Hz amplitude, far below F_jnd (the
    # filter's edge transients add up to a fifth on 10 s)
    expected = 140.0 / math.sqrt(2) / 257.0 / F_JND_N
    assert none["sustained_force_nrmse"] == pytest.approx(expected, rel=0.25)
    assert none["cue_nrmse"] == pytest.approx(math.sqrt((1 + expected ** 2) / 2), rel=1e-2)
    perfect = _score(demand, "perfect")
    assert perfect["cue_nrmse"] == pytest.approx(0.0, abs=1e-12)


def test_a_held_preload_on_a_sine_is_seen() -> None:
    """130 N held on a zero-mean sine: invisible to the DC-blind onset pathway, 130 / 68.65
    on the sustained one."""
    problem = CueingProblem.from_preset("default", sim_dt_s=DT, dt_s=0.01)
    t = _t()
    frame = _frame(problem, 2.0 * np.sin(2 * np.pi * 2.0 * t), "perfect")
    frame["force_seat_N"] = frame["force_seat_N"] + 130.0
    row = score(frame, problem.describe(), kind="trajectory", step_time_s=None,
                step_time_ns=np.zeros(10))
    assert row["sensed_nrmse"] == pytest.approx(0.0, abs=1e-12)
    assert row["sustained_force_nrmse"] == pytest.approx(130.0 / F_JND_N, rel=1e-3)
    assert row["cue_nrmse"] > 1.0 > _score(frame["demand_mps2"], "none")["cue_nrmse"]
