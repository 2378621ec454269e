"""The comparison figures' numbers against independent computations: the performance
profile by hand, the frequency response against a known linear system, the heat map's
order against the leaderboard, the event window around the largest error."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
import scipy.signal
from cueing_bench.report.analysis_figures import (
    EVENT_WINDOW_S,
    event_windows,
    frequency_points,
    periodic_datasets,
)
from cueing_bench.report.figures import heatmap_order
from cueing_bench.scoring.profiles import performance_profile, performance_ratios


def test_performance_profile_by_hand() -> None:
    costs = pd.DataFrame({"a": [1.0, 4.0, 2.0, np.inf], "b": [2.0, 2.0, 2.0, 3.0],
                          "c": [np.nan, 1.0, 8.0, 6.0]}, index=["d1", "d2", "d3", "d4"])
    r = performance_ratios(costs)
    # d1 best 1 (a), d2 best 1 (c), d3 best 2 (a, b tie), d4 best 3 (b)
    assert r.loc["d1"].tolist() == [1.0, 2.0, math.inf]
    assert r.loc["d2"].tolist() == [4.0, 2.0, 1.0]
    assert r.loc["d3"].tolist() == [1.0, 1.0, 4.0]
    assert r.loc["d4"].tolist() == [math.inf, 1.0, 2.0]
    taus, rho = performance_profile(costs)
    assert taus.tolist() == [1.0, 2.0, 4.0]
    assert rho["a"].tolist() == [0.5, 0.5, 0.75]  # wins d1 and d3; d2 at 4; fails d4
    assert rho["b"].tolist() == [0.5, 1.0, 1.0]
    assert rho["c"].tolist() == [0.25, 0.5, 0.75]  # its NaN on d1 is a failure
    _, at = performance_profile(costs, taus=np.array([1.5, 100.0]))
    assert at["b"].tolist() == [0.5, 1.0] and at["a"].tolist() == [0.5, 0.75]
    with pytest.raises(ValueError, match="non-negative"):
        performance_ratios(costs - 5.0)


def _through_lag(t: np.ndarray, x: np.ndarray, tau_s: float) -> np.ndarray:
    """x through 1 / (tau s + 1), exactly discretised (zero-order hold)."""
    sys = scipy.signal.cont2discrete(([1.0], [tau_s, 1.0]), t[1] - t[0], method="zoh")
    return scipy.signal.lfilter(np.ravel(sys[0]), sys[1], x)


@pytest.mark.parametrize("generator", ["sine", "chirp", "multisine"])
def test_frequency_response_matches_a_known_first_order_lag(generator) -> None:
    fs, duration, tau = 1000.0, 40.0, 0.05
    t = np.arange(0.0, duration, 1.0 / fs)
    if generator == "sine":
        x = np.sin(2 * np.pi * 1.5 * t)
    elif generator == "chirp":
        x = scipy.signal.chirp(t, f0=0.1, t1=duration, f1=8.0)
    else:
        x = sum(np.sin(2 * np.pi * f * t + k) for k, f in enumerate((0.5, 1.25, 3.0, 6.0)))
    y = _through_lag(t, x, tau)
    pts = frequency_points(pd.DataFrame({"t_s": t, "sensed_vehicle": x, "sensed_seat": y}),
                           generator)
    assert len(pts) >= (1 if generator == "sine" else 4)
    w = 2 * np.pi * pts["f_hz"].to_numpy()
    h = 1.0 / (1j * w * tau + 1.0)
    # Welch's leakage and the chirp's sweep cost a little accuracy; 5 % and 4 deg
    assert np.allclose(pts["gain"], np.abs(h), rtol=0.05), (pts, np.abs(h))
    assert np.allclose(pts["phase_deg"], np.degrees(np.angle(h)), atol=4.0)
    if generator == "sine":
        assert pts["f_hz"].iloc[0] == pytest.approx(1.5, abs=0.05)


def test_a_seat_that_does_not_move_has_no_frequency_response() -> None:
    t = np.arange(0.0, 10.0, 1e-3)
    pts = frequency_points(pd.DataFrame({"t_s": t, "sensed_vehicle": np.sin(t),
                                         "sensed_seat": 0.0 * t}), "sine")
    assert pts.empty


def test_periodic_datasets_are_the_sines_chirp_and_multisine() -> None:
    names = ["sine_2hz", "chirp_0p05_10hz", "multisine", "thesis_step", "random_bl_2hz",
             "jsbsim_c172_elevator_doublet", "not_a_dataset"]
    assert periodic_datasets(names) == {"sine_2hz": "sine", "chirp_0p05_10hz": "chirp",
                                        "multisine": "multisine"}


def test_heatmap_columns_by_rank_and_rows_by_group() -> None:
    table = pd.DataFrame(1.0, index=["z_flight", "b_sine", "a_flight", "c_step"],
                         columns=["none", "lqr", "mpc", "classical", "plugin"])
    entries = [{"label": "mpc", "rank": 2, "sgm_cue_nrmse": 0.2},
               {"label": "lqr", "rank": 1, "sgm_cue_nrmse": 0.1},
               {"label": "classical", "rank": 3, "sgm_cue_nrmse": 0.5},
               {"label": "none", "reference": True, "sgm_cue_nrmse": 1.0}]
    groups = {"flight": ["z_flight", "a_flight"], "synthetic": ["b_sine", "c_step"]}
    classes = {"z_flight": "landing", "a_flight": "turn"}
    cols, rows = heatmap_order(table, entries, groups, classes)
    assert cols == ["lqr", "mpc", "classical", "none", "plugin"]
    assert rows == [("synthetic", ["b_sine", "c_step"]),
                    ("flight", ["z_flight", "a_flight"])]  # by class: landing < turn


def test_event_window_is_centred_on_the_largest_error() -> None:
    t = np.arange(0.0, 10.0, 1e-3)
    vehicle = np.sin(t)
    seat = vehicle.copy()
    seat += 0.5 * np.clip(1.0 - np.abs(t - 7.0) / 0.1, 0.0, None)  # largest error at 7 s
    frame = pd.DataFrame({"t_s": t, "sensed_vehicle": vehicle, "sensed_seat": seat,
                          "sensed_error": seat - vehicle})
    fig = event_windows("ds", {"lqr": frame})
    (ax,) = [a for a in fig.axes if a.get_visible()]
    seat_line = next(ln for ln in ax.get_lines() if ln.get_label() == "seat")
    x = seat_line.get_xdata()
    assert x[0] == pytest.approx(7.0 - EVENT_WINDOW_S / 2, abs=2e-3)
    assert x[-1] - x[0] == pytest.approx(EVENT_WINDOW_S, abs=2e-3)
    assert "max |e| = 0.5 at 7.00 s" in ax.get_title(loc="left")
