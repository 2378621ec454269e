"""CueingProblem presets, timing and the LTI design model of SPEC section 4."""

from __future__ import annotations

import control as ct
import numpy as np
import pytest

from benchmark import ConfigError, CueingProblem


def _sorted(p: np.ndarray) -> np.ndarray:
    return np.array(sorted(np.asarray(p), key=lambda z: (round(z.real, 6), z.imag)))


@pytest.mark.parametrize("preset", ["thesis", "default", "realtime"])
def test_design_model_poles(preset: str) -> None:
    prob = CueingProblem.from_preset(preset)
    model = prob.design_model()
    P = prob.perception.design_tf(prob.pade_order)
    expected = np.concatenate([P.poles(), [0.0, 0.0, -prob.gamma_radps]])
    got = np.linalg.eigvals(model.A)
    assert np.allclose(_sorted(got), _sorted(expected), rtol=1e-7, atol=1e-7)
    assert model.continuous.state_labels[-3:] == ["theta", "theta_dot", "x_n"]


@pytest.mark.parametrize("preset", ["thesis", "default"])
def test_theta_to_error_is_P_times_cushion(preset: str) -> None:
    prob = CueingProblem.from_preset(preset)
    model = prob.design_model()
    c = prob.plant.cushion
    P = prob.perception.design_tf(prob.pade_order)
    # input u = theta_ddot, so theta = u / s^2: e/u = P r (k + c_s s) / s^2
    sys_ue = model.continuous[0, 0]
    for f_hz in (0.05, 0.4, 2.0, 9.0):
        s = 2j * np.pi * f_hz
        expected = P(s) * c.lever_m_per_rad * (c.stiffness_Npm + c.damping_Nspm * s) / s**2
        assert sys_ue(s) == pytest.approx(expected, rel=1e-8)
    # the demand path: e / w = -P m gamma / (s + gamma)
    sys_we = model.continuous[0, 1]
    s = 2j * np.pi * 0.7
    assert sys_we(s) == pytest.approx(-P(s) * c.mass_kg * 1.0 / (s + 1.0), rel=1e-8)


def test_discrete_model_is_exact_zoh() -> None:
    prob = CueingProblem.from_preset("default")
    d = prob.design_model().discrete(prob.dt_s)
    ref = ct.sample_system(prob.design_model().continuous, prob.dt_s, "zoh")
    assert np.allclose(d.A, ref.A) and d.dt == prob.dt_s


def test_presets_timing() -> None:
    th = CueingProblem.from_preset("thesis")
    assert (th.dt_s, th.sim_dt_s, th.command_lead_s) == (0.001, 0.001, 0.0)
    assert th.plant.limits.accel_max_radps2 is None and not th.plant.quantize
    de = CueingProblem.from_preset("default")
    assert (de.dt_s, de.command_lead_s, de.plant.limits.accel_max_radps2) == (0.01, 0.01, 100.0)
    assert de.perception.name == "modified_borah" and de.plant.quantize
    rt = CueingProblem.from_preset("realtime", delay_s=0.002)
    assert rt.dt_s == 0.001 and rt.command_lead_s == pytest.approx(0.003)
    soft = CueingProblem.from_preset("thesis", cushion="soft_cushion")
    assert soft.plant.cushion.damping_Nspm == 500.0
    assert CueingProblem.from_preset("default", theta_ddot_max=None).plant.limits \
        .accel_max_radps2 is None


def test_bad_presets_and_overrides() -> None:
    with pytest.raises(ConfigError, match="unknown preset 'fast'"):
        CueingProblem.from_preset("fast")
    with pytest.raises(ConfigError, match="unknown problem override.*colour"):
        CueingProblem.from_preset("default", colour="red")
    with pytest.raises(ConfigError, match="whole multiple of sim_dt_s"):
        CueingProblem.from_preset("default", dt_s=0.0015)
    with pytest.raises(ConfigError, match="cushion"):
        CueingProblem.from_preset("default", cushion="hard")
    with pytest.raises(ConfigError, match="delay_s"):
        CueingProblem.from_preset("default", delay_s=0.0005)
