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
}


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
