"""CueingProblem presets, timing and the LTI design model of SPEC section 4."""

from __future__ import annotations

import control as ct
import numpy as np
import pytest
from cueing_bench import ConfigError, CueingProblem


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


def test_problem_is_immutable() -> None:
    import dataclasses

    prob = CueingProblem.from_preset("default")
    with pytest.raises(dataclasses.FrozenInstanceError):
        prob.dt_s = 0.02  # type: ignore[misc]
    with pytest.raises(dataclasses.FrozenInstanceError):
        prob.plant.cushion.stiffness_Npm = 1.0  # type: ignore[misc]
    with pytest.raises(TypeError, match="read-only"):
        prob.overrides["dt_s"] = 0.02  # type: ignore[index]
    with pytest.raises(ValueError, match="read-only"):
        prob.plant.cam.disk_deg[0] = 1.0


def test_design_overrides_change_the_design_view_only() -> None:
    prob = CueingProblem.from_preset("default", **{"design.stiffness_Npm": 2.4e4,
                                                   "damping_Nspm": 1500.0})
    assert prob.plant.cushion.stiffness_Npm == 2.4e4  # what algorithms see
    assert prob.simulated_plant.cushion.stiffness_Npm == 2.0e4  # what the harness moves
    assert prob.plant.cushion.damping_Nspm == prob.simulated_plant.cushion.damping_Nspm == 1500
    view = prob.design_view()
    assert view.true_plant is None and view.plant.cushion.stiffness_Npm == 2.4e4
    plain = CueingProblem.from_preset("default", stiffness_Npm=2.4e4)
    assert plain.true_plant is None and plain.plant.cushion.stiffness_Npm == 2.4e4


def test_quantum_at_motor_is_finer_by_the_gear_ratio() -> None:
    from cueing_bench.model.plant import MOTOR_PER_DISK
    from cueing_bench.units import DEG

    disk = CueingProblem.from_preset("default").plant
    motor = CueingProblem.from_preset("default", quantum_at="motor").plant
    off = CueingProblem.from_preset("default", quantum_at="off").plant
    assert pytest.approx(26.9, abs=0.05) == MOTOR_PER_DISK
    theta = 3.21234 * DEG
    assert off.quantise_rad(theta) == theta
    # the error is at most half a quantum through the cam's steepest slope
    slope = (1 + 0.15 * np.pi) * 16.5 / 136.5
    assert abs(disk.quantise_rad(theta) - theta) <= 0.5 * 0.1 * slope * DEG
    assert abs(motor.quantise_rad(theta) - theta) <= 0.5 * 0.1 / MOTOR_PER_DISK * slope * DEG
    d_motor = motor.cam.flap_to_disk_deg(motor.quantise_rad(theta) / DEG) * MOTOR_PER_DISK
    assert d_motor / 0.1 == pytest.approx(round(d_motor / 0.1), abs=1e-6)
    assert not CueingProblem.from_preset("default", quantize=False).plant.quantize
    with pytest.raises(ConfigError, match="contradict"):
        CueingProblem.from_preset("default", quantize=False, quantum_at="motor")


def test_problem_hash_normalises_aliases_and_preset_values() -> None:
    h = lambda **kw: CueingProblem.from_preset("default", **kw).problem_hash  # noqa: E731
    assert h() == h(dt_s=0.01, quantize=True, cushion="default", perception="modified_borah")
    assert h(quantize=False) == h(quantum_at="off")
    assert h(cushion="soft_cushion") == h(damping_Nspm=500.0)
    assert h(stiffness_Npm=2.0e4) == h(stiffness_Npm=20000)
    assert h(**{"design.stiffness_Npm": 2.0e4}) == h()  # equal to the true value
    hashes = {h(), h(quantize=False), h(dt_s=0.005), h(**{"design.stiffness_Npm": 2.4e4}),
              CueingProblem.from_preset("realtime").problem_hash}
    assert len(hashes) == 5


@pytest.mark.parametrize("key, value, pattern", [
    ("dt_s", 1e300, "dt_s must be"),
    ("sim_dt_s", 1e-9, "sim_dt_s must be"),
    ("pade_order", 100, "pade_order must be"),
    ("pade_order", 1.5, "pade_order must be an integer"),
    ("quantize", "no", "quantize must be true or false"),
    ("quantize", 1, "quantize must be true or false"),
    ("dt_s", True, "dt_s must be a number"),
    ("mass_kg", -70.0, "mass_kg must be"),
    ("theta_ddot_max", float("inf"), "theta_ddot_max must be"),
    ("quantum_at", "shaft", "quantum_at must be one of"),
    ("perception", "borah", "unknown perception model"),
])
def test_override_values_are_validated_strictly(key, value, pattern) -> None:
    with pytest.raises(ConfigError, match=pattern):
        CueingProblem.from_preset("default", **{key: value})
