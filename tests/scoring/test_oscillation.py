"""The limit-cycle detector on signals whose spectrum is known."""

from __future__ import annotations

import numpy as np
import pytest
from cueing_bench.scoring.oscillation import flap_oscillation

DT_S = 0.001
T = np.arange(0.0, 20.0, DT_S)


def test_a_9hz_cycle_on_a_slow_cue_is_sustained() -> None:
    rng = np.random.default_rng(3)
    cue = 0.05 * np.sin(2 * np.pi * 0.3 * T)
    v = cue + 0.2 * np.sin(2 * np.pi * 9.0 * T) + 0.01 * rng.standard_normal(T.size)
    o = flap_oscillation(v, DT_S)
    assert o.peak_hz == pytest.approx(9.0, abs=1.0)
    # a sine of amplitude 0.2 holds 0.02 of power, the cue 0.00125, the noise 1e-4
    assert o.share == pytest.approx(0.02 / (0.02 + 0.00125 + 1e-4), abs=0.03)
    assert o.amplitude_rad == pytest.approx(0.2 / (2 * np.pi * 9.0), rel=0.05)
    assert o.sustained


def test_a_quantum_dither_is_not_a_cycle() -> None:
    """The drive toggling between two levels 0.1 mrad apart every 2 ms (a 250 Hz line
    holding all the power, as classical shows at flight_realtime on the runway roll)."""
    theta = 1e-4 * (np.arange(T.size) // 2 % 2)
    v = np.diff(theta, prepend=0.0) / DT_S
    o = flap_oscillation(v, DT_S)
    assert o.peak_hz == pytest.approx(250.0, abs=1.0) and o.share > 0.5
    assert o.amplitude_rad < 1e-4 and not o.sustained


def test_slow_cues_and_broadband_motion_are_not() -> None:
    rng = np.random.default_rng(4)
    slow = np.sin(2 * np.pi * 0.5 * T) + 0.3 * np.sin(2 * np.pi * 2.0 * T)
    assert not flap_oscillation(slow, DT_S).sustained
    noise = rng.standard_normal(T.size)  # white: about 2 Hz of 500 in any line
    o = flap_oscillation(noise, DT_S)
    assert o.share < 0.02 and not o.sustained


def test_a_burst_is_not_a_sustained_cycle() -> None:
    v = np.where(T < 1.0, np.sin(2 * np.pi * 9.0 * T), 0.0) + np.sin(2 * np.pi * 0.2 * T)
    assert not flap_oscillation(v, DT_S).sustained


def test_bad_inputs() -> None:
    with pytest.raises(ValueError, match="at least 2 s"):
        flap_oscillation(np.zeros(100), DT_S)
    with pytest.raises(ValueError, match="Nyquist"):
        flap_oscillation(np.zeros(1000), 0.1)
    assert flap_oscillation(np.zeros(5000), DT_S).share == 0.0


def test_a_line_the_demand_holds_is_a_cue() -> None:
    demand = 3.0 * np.sin(2 * np.pi * 6.0 * T)
    v = 0.1 * np.sin(2 * np.pi * 6.0 * T)  # the flap follows it: 2.7 mrad of 6 Hz motion
    with_demand = flap_oscillation(v, DT_S, demand=demand)
    assert with_demand.demand_share == pytest.approx(1.0, abs=0.02)
    assert not with_demand.sustained
    assert flap_oscillation(v, DT_S).sustained  # without the demand it looks like one
    # a 9 Hz cycle on a slow demand stays a cycle
    slow = np.sin(2 * np.pi * 0.2 * T)
    assert flap_oscillation(0.2 * np.sin(2 * np.pi * 9.0 * T), DT_S, demand=slow).sustained
    with pytest.raises(ValueError, match="samples"):
        flap_oscillation(v, DT_S, demand=demand[:-1])


def test_a_fast_component_of_a_slow_demand_is_a_cue() -> None:
    """sin(0.2 Hz) + 0.3 sin(9 Hz) holds 8 % of its variance at 9 Hz but 99 % of its rate
    of change: a flap that follows the 9 Hz part is cueing it (the review's case)."""
    demand = np.sin(2 * np.pi * 0.2 * T) + 0.3 * np.sin(2 * np.pi * 9.0 * T)
    v = 0.02 * 2 * np.pi * 0.2 * np.cos(2 * np.pi * 0.2 * T) + 0.15 * np.sin(
        2 * np.pi * 9.0 * T)
    o = flap_oscillation(v, DT_S, demand=demand)
    assert o.share > 0.5 and o.demand_share > 0.9 and not o.sustained
    with pytest.raises(ValueError, match="non-finite"):
        flap_oscillation(np.full(3000, np.nan), DT_S)


def test_a_cycle_on_a_square_wave_demand_stays_a_cycle() -> None:
    square = np.sign(np.sin(2 * np.pi * 0.2 * T))  # its rate: impulses, spread over all
    o = flap_oscillation(0.2 * np.sin(2 * np.pi * 8.0 * T), DT_S, demand=square)
    assert o.demand_share < 0.05 and o.sustained
