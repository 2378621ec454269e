"""Perception models against the SPEC's reference magnitudes and the Pade design model."""

from __future__ import annotations

import numpy as np
import pytest
from cueing_bench import ConfigError, get_perception
from cueing_bench.model.perception import available_perception_models

# SPEC section 2 reference table |P(j 2 pi f)|
REFERENCE = {
    "modified_borah": {0.1: 1.3602e-4, 1.0: 1.4620e-3, 10.0: 1.4583e-3},
    "thesis_reduced": {0.1: 1.3577e-4, 1.0: 1.4394e-3, 10.0: 8.1608e-4},
    # SPEC 12.3 (exact delay)
    "gum_1s": {0.1: 1.1518e-2, 1.0: 2.3025e-2, 10.0: 2.7407e-3},
}

# SPEC 12.2: E = ||P(s)/s||^2 [model units^2 s / N^2]
STEP_ENERGY = {"modified_borah": 8.490e-7, "thesis_reduced": 7.310e-7, "gum_1s": 2.464e-4}


@pytest.mark.parametrize("name", sorted(STEP_ENERGY))
def test_step_energy_and_alternatives_match_spec_12(name: str) -> None:
    model = get_perception(name)
    assert model.step_energy == pytest.approx(STEP_ENERGY[name], rel=1e-3)
    # independently: the energy of the simulated response to a unit step
    from cueing_bench.model.exact import hold_segments

    h = 1e-4
    y = model.sensed(hold_segments(np.ones(200_000), h))  # 20 s: decayed (the 1 s mode
    assert float(np.sum(y * y) * h) == pytest.approx(STEP_ENERGY[name], rel=2e-3)  # too)
    assert model.alternative == {"modified_borah": "gum_1s", "thesis_reduced": "gum_1s",
                                 "gum_1s": "modified_borah"}[name]
    assert model.dc_gain == 0.0


def test_sensed_from_steady_state_has_no_step() -> None:
    from cueing_bench.model.exact import hold_segments

    model = get_perception("modified_borah")
    f = np.full(1000, 140.0)
    assert np.max(np.abs(model.sensed_from_steady(hold_segments(f, 1e-3), 140.0))) == 0.0
    assert np.max(np.abs(model.sensed(hold_segments(f, 1e-3)))) > 1e-3  # from rest: a step


@pytest.mark.parametrize("name", sorted(REFERENCE))
def test_magnitudes_match_spec_table(name: str) -> None:
    model = get_perception(name)
    for f_hz, expected in REFERENCE[name].items():
        got = abs(model.freqresp(f_hz))
        assert got == pytest.approx(expected, rel=1e-3), (name, f_hz)


def test_exact_delay_is_a_phase_shift_only() -> None:
    m = get_perception("modified_borah")
    f = np.array([0.3, 3.0])
    g = np.polyval(m.num, 2j * np.pi * f) / np.polyval(m.den, 2j * np.pi * f)
    assert np.allclose(np.abs(m.freqresp(f)), np.abs(g), rtol=1e-12)
    phase_lag = np.angle(g) - np.angle(m.freqresp(f))
    assert np.allclose(np.mod(phase_lag, 2 * np.pi), np.mod(2 * np.pi * f * 0.05, 2 * np.pi))


def test_pade_design_tf_within_one_percent_to_2hz() -> None:
    m = get_perception("modified_borah")
    design = m.design_tf(3)
    f = np.linspace(0.01, 2.0, 400)
    exact = m.freqresp(f)
    approx = design(2j * np.pi * f)
    assert np.max(np.abs(approx - exact) / np.abs(exact)) < 0.01


def test_pade_order_changes_the_design_model() -> None:
    m = get_perception("modified_borah")
    assert len(m.design_tf(1).poles()) == 4
    assert len(m.design_tf(5).poles()) == 8


def test_entry_points_and_errors() -> None:
    assert {"modified_borah", "thesis_reduced"} <= set(available_perception_models())
    with pytest.raises(ConfigError, match="unknown perception model 'nope'"):
        get_perception("nope")
    with pytest.raises(ConfigError, match="unknown parameter"):
        get_perception("modified_borah", gain=2.0)
    assert get_perception("modified_borah", delay_s=0.0).delay_s == 0.0
