"""lqr_aw: the low-gain rule against an independent CARE, and lqr where nothing saturates."""

from __future__ import annotations

import control as ct
import numpy as np
import pytest
from cueing_bench import ConfigError, CueingProblem, get_algorithm, load_dataset, simulate
from cueing_bench.algorithms.lqr_aw import LQRAntiWindup, low_gain_R


def _k_theta(problem: CueingProblem, R: float) -> float:
    """The CARE's flap-angle gain, solved here with python-control on the design model
    (the same cost as SPEC section 5, built independently of ``design_lqr``)."""
    m = problem.design_model()
    Qx = m.C_z.T @ np.diag([5.5e6, 1.25e4, 1e3]) @ m.C_z
    K, _, _ = ct.lqr(m.A, m.B_u, 0.5 * (Qx + Qx.T), np.array([[R]]))
    return abs(float(np.asarray(K)[0, m.i_theta]))


@pytest.mark.parametrize("preset", ["default", "realtime", "flight"])
def test_the_low_gain_weight_sits_on_the_braking_distance_limit(preset: str) -> None:
    problem = CueingProblem.from_preset(preset)
    lim = problem.plant.limits
    k_max = 2.0 * lim.accel_max_radps2 ** 2 / lim.rate_max_radps ** 2  # a_max / d_brake
    assert k_max == pytest.approx(2756.0, rel=1e-3)  # 100 rad/s^2, 2.694 rad/s
    # section 5's weights, given (realtime's own table would design on other weights)
    algo = LQRAntiWindup(problem, **{k: LQRAntiWindup.defaults[k]
                                     for k in ("Q", "r1", "r2", "Q_sus")})
    (R,) = algo.design()["R_design"]
    # the thesis's R = 1e-4 gives K_theta = 2.4e4: far above, so the rule raised R
    assert _k_theta(problem, 1e-4) > 8 * k_max
    assert _k_theta(problem, R) <= k_max
    assert _k_theta(problem, R * (1 - 1e-6)) > k_max  # the smallest such R
    assert 0.1 < R < 0.3


def test_a_given_weight_above_the_rule_is_kept() -> None:
    problem = CueingProblem.from_preset("default")
    algo = LQRAntiWindup(problem, R=10.0)
    assert algo.design()["R_design"] == [10.0]


def test_without_an_acceleration_limit_it_is_lqr_bit_for_bit() -> None:
    problem = CueingProblem.from_preset("thesis")  # the ideal servo: no acceleration limit
    assert problem.plant.limits.accel_max_radps2 is None
    data = load_dataset("thesis_step")
    a = simulate(problem, get_algorithm("lqr_aw")(problem), data)
    b = simulate(problem, get_algorithm("lqr")(problem), data)
    np.testing.assert_array_equal(a["theta_cmd_rad"].to_numpy(), b["theta_cmd_rad"].to_numpy())


def test_four_flap_channels_get_their_own_weight() -> None:
    algo = LQRAntiWindup(CueingProblem.from_preset("four_flap"))
    surge, lateral, heave = algo.design()["R_design"]
    views = algo._seat.views
    weights = {"Q": 5.5e6, "r1": 1.25e4, "r2": 1e3, "R": 1e-4, "Q_sus": 0.0, "gamma": None,
               "pade_order": None}
    for view, R in zip(views, (surge, lateral, heave), strict=True):
        assert abs(low_gain_R(view, weights) - R) <= 1e-12 * R
    assert lateral != heave  # a different channel view, a different design


def test_an_impossible_limit_is_one_line() -> None:
    problem = CueingProblem.from_preset("default", theta_ddot_max=1e-3)
    with pytest.raises(ConfigError, match="lqr_aw: no R up to"):
        LQRAntiWindup(problem)
