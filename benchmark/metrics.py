"""Scoring metrics (SPEC section 6): pure functions of arrays, no I/O, no globals.

``y_a``, ``y_s`` are the sensed pressure of the vehicle and the seat force (perception
model units), ``e = y_s - y_a``, all on the ``sim_dt_s`` grid. Column names of the results
table are the function names (:data:`QUALITY_COLUMNS`, :data:`TIMING_COLUMNS`).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import scipy.signal
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "QUALITY_COLUMNS",
    "TIMING_COLUMNS",
    "false_cue_frac",
    "lag_s",
    "limit_active_frac",
    "peak_frac",
    "sensed_corr",
    "sensed_nrmse",
    "sensed_peak_error",
    "sensed_rmse",
    "step_response",
    "step_timing",
]

#: Result columns that measure cueing quality (gated by ``cuebench compare``).
QUALITY_COLUMNS: tuple[str, ...] = (
    "sensed_rmse", "sensed_nrmse", "sensed_peak_error", "sensed_corr", "lag_s",
    "false_cue_frac", "theta_peak_frac", "rate_peak_frac", "accel_peak_frac",
    "limit_active_frac", "command_violation_count", "solver_failure_count",
    "rise_time_s", "overshoot_frac", "settling_time_s",
)
#: Result columns that measure compute time (reported, not gated).
TIMING_COLUMNS: tuple[str, ...] = (
    "setup_time_s", "step_time_median_us", "step_time_p99_us", "step_time_max_us",
    "deadline_miss_frac",
)


def _f(x: ArrayLike) -> NDArray[np.float64]:
    return np.asarray(x, dtype=float)


def sensed_rmse(e: ArrayLike) -> float:
    """RMS of the sensed error, ``sqrt(mean(e^2))`` (model units)."""
    e = _f(e)
    return float(np.sqrt(np.mean(e * e)))


def sensed_nrmse(e: ArrayLike, y_a: ArrayLike) -> float:
    """``RMS(e) / RMS(y_a)`` (dimensionless); NaN when the vehicle signal is zero."""
    ya = _f(y_a)
    denom = float(np.sqrt(np.mean(ya * ya)))
    return sensed_rmse(e) / denom if denom > 0 else math.nan


def sensed_peak_error(e: ArrayLike) -> float:
    """``max |e|`` (model units)."""
    return float(np.max(np.abs(_f(e))))


def sensed_corr(y_s: ArrayLike, y_a: ArrayLike) -> float:
    """Pearson correlation of ``y_s`` and ``y_a`` (NaN when either is constant)."""
    ys, ya = _f(y_s), _f(y_a)
    if np.std(ys) == 0 or np.std(ya) == 0:
        return math.nan
    return float(np.corrcoef(ys, ya)[0, 1])


def lag_s(y_s: ArrayLike, y_a: ArrayLike, dt_s: float, *, min_lag_s: float = -0.5,
          max_lag_s: float = 1.5) -> float:
    """Lag [s] maximising the cross-correlation ``sum_n y_s[n + k] y_a[n]`` over
    ``k dt_s`` in ``[min_lag_s, max_lag_s]``; positive means the seat is late.
    NaN when either signal is identically zero."""
    ys, ya = _f(y_s), _f(y_a)
    if not np.any(ys) or not np.any(ya):
        return math.nan
    xc = scipy.signal.correlate(ys, ya, mode="full", method="fft")
    lags = scipy.signal.correlation_lags(ys.size, ya.size, mode="full")
    lo = math.ceil(min_lag_s / dt_s - 1e-9)
    hi = math.floor(max_lag_s / dt_s + 1e-9)
    sel = (lags >= lo) & (lags <= hi)
    return float(lags[sel][np.argmax(xc[sel])] * dt_s)


def false_cue_frac(y_s: ArrayLike, y_a: ArrayLike, *, threshold_frac: float = 0.05) -> float:
    """Fraction of all samples where ``y_s`` and ``y_a`` have opposite signs while both
    exceed ``threshold_frac * max|y_a|`` in magnitude."""
    ys, ya = _f(y_s), _f(y_a)
    thr = threshold_frac * float(np.max(np.abs(ya))) if ya.size else 0.0
    if thr == 0.0:
        return 0.0
    bad = (np.sign(ys) * np.sign(ya) < 0) & (np.abs(ys) > thr) & (np.abs(ya) > thr)
    return float(np.mean(bad))


def peak_frac(x: ArrayLike, limit: float | None) -> float:
    """``max |x| / limit`` (dimensionless); NaN when there is no limit."""
    if limit is None or limit <= 0:
        return math.nan
    x = _f(x)
    return float(np.max(np.abs(x)) / limit) if x.size else 0.0


def limit_active_frac(*flags: ArrayLike) -> float:
    """Fraction of samples where any of the given boolean limit flags is set."""
    any_flag = np.zeros(np.asarray(flags[0]).shape, dtype=bool)
    for f in flags:
        any_flag |= np.asarray(f, dtype=bool)
    return float(np.mean(any_flag)) if any_flag.size else 0.0


def step_response(t_s: ArrayLike, theta_rad: ArrayLike, step_time_s: float, *,
                  band_frac: float = 0.02) -> dict[str, float]:
    """Rise, overshoot and settling of ``theta`` after a step at ``step_time_s``.

    With ``final = theta(t_end)``: ``rise_time_s`` is the time from the first sample at or
    above 10 % of ``final`` to the first at or above 90 % (after the step);
    ``overshoot_frac = max(0, (max theta - final) / final)``; ``settling_time_s`` is the
    time after the step at which theta enters the ``band_frac`` band around ``final`` for
    the last time (0 when it never leaves). All NaN when ``final`` is not positive.
    """
    t, th = _f(t_s), _f(theta_rad)
    nan = {"rise_time_s": math.nan, "overshoot_frac": math.nan, "settling_time_s": math.nan}
    after = t >= step_time_s - 1e-12
    if not np.any(after):
        return nan
    ta, tha = t[after], th[after]
    final = float(th[-1])
    if not final > 0:
        return nan
    i10 = np.flatnonzero(tha >= 0.1 * final)
    i90 = np.flatnonzero(tha >= 0.9 * final)
    rise = float(ta[i90[0]] - ta[i10[0]]) if i10.size and i90.size else math.nan
    overshoot = max(0.0, (float(np.max(tha)) - final) / final)
    outside = np.flatnonzero(np.abs(tha - final) > band_frac * abs(final))
    if outside.size == 0:
        settling = 0.0
    elif outside[-1] + 1 < ta.size:
        settling = float(ta[outside[-1] + 1] - step_time_s)
    else:
        settling = math.nan
    return {"rise_time_s": rise, "overshoot_frac": overshoot, "settling_time_s": settling}


def step_timing(step_time_ns: ArrayLike, dt_s: float) -> dict[str, float]:
    """Median, 99th percentile and maximum wall time of ``step()`` [us], and the fraction
    of steps slower than the control period ``dt_s`` (``deadline_miss_frac``)."""
    ns = _f(step_time_ns)
    if ns.size == 0:
        return {"step_time_median_us": math.nan, "step_time_p99_us": math.nan,
                "step_time_max_us": math.nan, "deadline_miss_frac": math.nan}
    us = ns / 1e3
    return {
        "step_time_median_us": float(np.median(us)),
        "step_time_p99_us": float(np.percentile(us, 99)),
        "step_time_max_us": float(np.max(us)),
        "deadline_miss_frac": float(np.mean(ns > dt_s * 1e9)),
    }


def score(frame: Any, *, dt_s: float, sim_dt_s: float, theta_max_rad: float,
          rate_max_radps: float, accel_max_radps2: float | None, kind: str,
          step_time_s: float | None, step_time_ns: ArrayLike) -> dict[str, float]:
    """All metrics of one closed-loop run (columns of a ``simulate`` frame as arrays).

    ``frame`` is any mapping of column name to array (a pandas DataFrame works).
    """
    ys = _f(frame["sensed_seat"])
    ya = _f(frame["sensed_vehicle"])
    e = _f(frame["sensed_error"])
    row: dict[str, float] = {
        "sensed_rmse": sensed_rmse(e),
        "sensed_nrmse": sensed_nrmse(e, ya),
        "sensed_peak_error": sensed_peak_error(e),
        "sensed_corr": sensed_corr(ys, ya),
        "lag_s": lag_s(ys, ya, sim_dt_s),
        "false_cue_frac": false_cue_frac(ys, ya),
        "theta_peak_frac": peak_frac(frame["theta_rad"], theta_max_rad),
        "rate_peak_frac": peak_frac(frame["theta_dot_radps"], rate_max_radps),
        "accel_peak_frac": peak_frac(frame["theta_ddot_radps2"], accel_max_radps2),
        "limit_active_frac": limit_active_frac(frame["limit_angle"], frame["limit_rate"],
                                               frame["limit_accel"]),
    }
    if kind == "step" and step_time_s is not None:
        row.update(step_response(frame["t_s"], frame["theta_rad"], step_time_s))
    else:
        row.update({"rise_time_s": math.nan, "overshoot_frac": math.nan,
                    "settling_time_s": math.nan})
    row.update(step_timing(step_time_ns, dt_s))
    return row
