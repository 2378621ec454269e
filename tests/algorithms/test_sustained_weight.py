"""The sustained-force objective Q_sus of lqr and the MPCs (SPEC 12.4)."""

from __future__ import annotations

import math

import control as ct
import numpy as np
import pytest
from cueing_bench import CueingProblem, get_algorithm, load_dataset, simulate
from cueing_bench.scoring.metrics import score


def test_the_sustained_state_is_a_half_hertz_low_pass_of_the_force_error() -> None:
    p = CueingProblem.from_preset("default")
    dm = p.design_model(sustained_hz=0.5)
    base = p.design_model()
    assert dm.A.shape[0] == base.A.shape[0] + 1 and dm.i_sustained == dm.n_perception - 1
    # from the flap acceleration u: z_sus = w / (s + w) r (k + c_s s) theta, theta = u / s^2
    c = p.plant.cushion
    w = 2 * math.pi * 0.5
    sys = ct.ss(dm.A, dm.B_u, np.asarray(dm.continuous.C)[[3]], 0.0)
    f = np.array([0.05, 0.5, 3.0])
    s = 2j * np.pi * f
    want = w / (s + w) * c.lever_m_per_rad * (c.stiffness_Npm + c.damping_Nspm * s) / s**2
    got = np.array([complex(np.squeeze(sys(si))) for si in s])
    np.testing.assert_allclose(got, want, rtol=1e-9)
    # the rest of the model is section 4's
    np.testing.assert_array_equal(dm.C_z[:, dm.n_perception:], base.C_z[:, base.n_perception:])


@pytest.mark.parametrize("name", ["lqr", "mpc_daqp"])
def test_q_sus_zero_is_the_old_design_and_a_weight_cuts_the_sustained_error(name) -> None:
    p = CueingProblem.from_preset("default")
    ds = load_dataset("sine_0p5hz")
    algo = get_algorithm(name)
    plain = simulate(p, algo(p.design_view()), ds)
    zero = simulate(p, algo(p.design_view(), Q_sus=0.0), ds)
    np.testing.assert_array_equal(plain["theta_cmd_rad"], zero["theta_cmd_rad"])
    heavy = simulate(p, algo(p.design_view(), Q_sus=1.0), ds)

    def sus(f) -> float:
        return score(f, p.describe(), kind="trajectory", step_time_s=None,
                     step_time_ns=f.attrs["step_time_ns"])["sustained_force_nrmse"]

    assert sus(heavy) < 0.9 * sus(plain)
