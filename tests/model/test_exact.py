"""Exact sensed pressure: analytic cases and the 20x finer-grid check of SPEC section 6."""

from __future__ import annotations

import numpy as np
import pytest
from cueing_bench import CueingProblem
from cueing_bench.model.exact import AffineSegments, affine_response, hold_segments
from cueing_bench.sim.loop import sensed_seat_from_theta


def test_first_order_hold_step_is_analytic() -> None:
    # x' = -a x + a u, u = 1 held: y = 1 - exp(-a t)
    a, h = 3.0, 0.01
    t = np.arange(200) * h
    y = affine_response(np.array([[-a]]), np.array([[a]]), np.array([[1.0]]), 0.0,
                        hold_segments(np.ones(200), h))
    assert np.allclose(y, 1 - np.exp(-a * t), atol=1e-13)


def test_ramp_response_is_analytic() -> None:
    # integrator driven by a ramp u = t: y = t^2 / 2
    h = 0.05
    t = np.arange(100) * h
    seg = AffineSegments(t, t + h, h)
    y = affine_response(np.array([[0.0]]), np.array([[1.0]]), np.array([[1.0]]), 0.0, seg)
    assert np.allclose(y, t**2 / 2, atol=1e-12)


def test_floor_at_zero_split_at_crossing_is_exact() -> None:
    # integrator of max(0, 1 - t) over one period h = 2: area 0.5 (not the chord's 1.0/2)
    seg = AffineSegments(np.array([1.0, 0.0]), np.array([-1.0, 0.0]), 2.0)
    y = affine_response(np.array([[0.0]]), np.array([[1.0]]), np.array([[1.0]]), 0.0, seg,
                        floor_zero=True)
    assert y[1] == pytest.approx(0.5, rel=1e-12)
    seg = AffineSegments(np.array([-1.0, 0.0]), np.array([1.0, 0.0]), 2.0)
    y = affine_response(np.array([[0.0]]), np.array([[1.0]]), np.array([[1.0]]), 0.0, seg,
                        floor_zero=True)
    assert y[1] == pytest.approx(0.5, rel=1e-12)


@pytest.mark.parametrize("preset", ["thesis", "default"])
def test_sensed_seat_matches_20x_finer_grid(preset: str) -> None:
    coarse = CueingProblem.from_preset(preset)
    h = coarse.sim_dt_s
    fine = CueingProblem.from_preset(preset, sim_dt_s=h / 20, dt_s=h / 20 * round(
        coarse.dt_s / h * 20))
    rng = np.random.default_rng(3)
    n = 3000
    # piecewise-linear flap trajectory with fast retractions (contact loss inside periods)
    knots = np.cumsum(rng.normal(0, 0.004, n))
    theta = np.clip(np.abs(knots) + 0.02 * np.sin(np.arange(n) * h * 9.0), 0, 0.28)
    y_coarse = sensed_seat_from_theta(coarse, theta)
    t_fine = np.arange((n - 1) * 20 + 1) * (h / 20)
    theta_fine = np.interp(t_fine, np.arange(n) * h, theta)
    y_fine = sensed_seat_from_theta(fine, theta_fine)[::20]
    scale = np.max(np.abs(y_coarse))
    assert scale > 0
    assert np.max(np.abs(y_fine - y_coarse)) / scale < 1e-4


def test_fractional_delay_matches_whole_sample_shift() -> None:
    # delay of 2.5 samples evaluated exactly equals the response sampled half-way
    from cueing_bench.model.perception import PerceptionModel

    h = 0.01
    base = PerceptionModel("p", (1.0, 0.0), (1.0, 5.0, 40.0), 0.0)
    delayed = PerceptionModel("p", (1.0, 0.0), (1.0, 5.0, 40.0), 2.5 * h)
    t = np.arange(400) * h
    u = np.sin(3 * t) + 0.5
    fine = PerceptionModel("p", (1.0, 0.0), (1.0, 5.0, 40.0), 0.0)
    from cueing_bench.model.exact import linear_segments

    y_del = delayed.sensed(linear_segments(u, h))
    # reference: undelayed response on a 2x grid, shifted by 5 half-samples
    t2 = np.arange(800) * (h / 2)
    u2 = np.interp(t2, t, u)
    u2[t2 > t[-1]] = u[-1]
    y2 = fine.sensed(linear_segments(u2, h / 2))
    ref = np.zeros(400)
    ref[3:] = y2[1:800 - 5:2][:397]
    assert np.allclose(y_del[3:], ref[3:], atol=1e-9 * np.max(np.abs(ref)) + 1e-15)
    assert base.delay_s == 0.0
