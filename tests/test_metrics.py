"""Each metric against an analytic case."""

from __future__ import annotations

import math

import numpy as np
import pytest

from benchmark import metrics as m


def test_rms_of_a_sine() -> None:
    t = np.arange(100000) / 1000.0
    e = 3.0 * np.sin(2 * np.pi * 1.0 * t)
    assert m.sensed_rmse(e) == pytest.approx(3.0 / math.sqrt(2), rel=1e-6)
    assert m.sensed_nrmse(e, 2 * e) == pytest.approx(0.5, rel=1e-12)
    assert math.isnan(m.sensed_nrmse(e, np.zeros_like(e)))
    assert m.sensed_peak_error(-e) == pytest.approx(3.0, rel=1e-6)


def test_correlation_of_scaled_and_negated_signals() -> None:
    x = np.sin(np.linspace(0, 20, 5000))
    assert m.sensed_corr(3 * x + 1, x) == pytest.approx(1.0)
    assert m.sensed_corr(-x, x) == pytest.approx(-1.0)
    assert math.isnan(m.sensed_corr(np.ones(10), np.arange(10.0)))


@pytest.mark.parametrize("delay_s", [0.0, 0.137, 0.9, -0.25])
def test_lag_of_a_pure_delay(delay_s: float) -> None:
    dt = 0.001
    rng = np.random.default_rng(0)
    base = np.convolve(rng.standard_normal(30000), np.ones(50) / 50, mode="same")
    k = round(delay_s / dt)
    delayed = np.roll(base, k)
    assert m.lag_s(delayed, base, dt) == pytest.approx(delay_s, abs=1e-9)


def test_lag_search_window_is_respected() -> None:
    dt = 0.01
    x = np.zeros(2000)
    x[100] = 1.0
    y = np.roll(x, 190)  # 1.9 s late: outside [-0.5, 1.5]
    assert m.lag_s(y, x, dt) != pytest.approx(1.9)


def test_false_cue_fraction_of_known_intervals() -> None:
    t = np.arange(1000) / 1000.0
    ya = np.sin(2 * np.pi * t)            # max 1, threshold 0.05
    ys = ya.copy()
    ys[100:200] = -ys[100:200]            # 100 samples of opposite sign, all above threshold
    assert m.false_cue_frac(ys, ya) == pytest.approx(0.1)
    ys2 = ya.copy()
    ys2[0:10] = -ys2[0:10]                # tiny near-zero values: below 5 % threshold
    assert m.false_cue_frac(ys2, ya) == pytest.approx(np.sum(np.abs(ya[:10]) > 0.05) / ya.size)


def test_peak_fraction_and_limit_activity() -> None:
    assert m.peak_frac([0.1, -0.3, 0.2], 0.6) == pytest.approx(0.5)
    assert math.isnan(m.peak_frac([1.0], None))
    a = np.array([True, False, False, False])
    b = np.array([False, True, False, False])
    assert m.limit_active_frac(a, b) == pytest.approx(0.5)


def test_step_response_of_first_and_second_order() -> None:
    dt = 1e-4
    t = np.arange(0, 10, dt)
    tau = 0.5
    y = np.where(t >= 1.0, 1 - np.exp(-(t - 1.0) / tau), 0.0)
    s = m.step_response(t, y, 1.0)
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
    s2 = m.step_response(t, y2, 1.0)
    assert s2["overshoot_frac"] == pytest.approx(math.exp(-math.pi * zeta / math.sqrt(1 - zeta**2)),
                                                 rel=1e-3)
    assert all(math.isnan(v) for v in m.step_response(t, -y, 1.0).values())


def test_step_timing_percentiles_and_deadline() -> None:
    ns = np.array([1000] * 98 + [20_000_000, 5000])
    out = m.step_timing(ns, 0.01)
    assert out["step_time_median_us"] == pytest.approx(1.0)
    assert out["step_time_max_us"] == pytest.approx(20000.0)
    assert out["deadline_miss_frac"] == pytest.approx(0.01)
    assert out["step_time_p99_us"] == pytest.approx(np.percentile(ns / 1e3, 99))
