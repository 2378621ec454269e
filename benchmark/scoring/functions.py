"""Metric functions (SPEC sections 6 and 11.5): pure functions of arrays.

``y_a``, ``y_s`` are the sensed pressure of the vehicle and the seat force (perception
model units), ``e = y_s - y_a``, all on the ``sim_dt_s`` grid. Each function's docstring
gives its formula and unit; :mod:`cueing_bench.scoring.metrics` holds the one record per
results column that says which function computes it.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.signal
from cueing_bench.units import G0_MPS2
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "AT_LIMIT_RAD",
    "CUE_THRESHOLD_FRAC",
    "CUE_WINDOW_S",
    "LATERAL_ON_RAD",
    "LP_CUTOFF_HZ",
    "WEBER_FRAC",
    "as_array",
    "cue_step_response",
    "false_cue_frac",
    "lag_s",
    "limit_active_frac",
    "low_pass",
    "peak_frac",
    "perceptible_force_error_frac",
    "pooled_sensed_nrmse",
    "sensed_corr",
    "sensed_nrmse",
    "sensed_peak_error",
    "sensed_rmse",
    "shared_flap_limit_frac",
    "spurious_cue_frac",
    "step_response",
    "step_timing",
    "sustained_force_nrmse",
]


#: Cut-off [Hz] of the sustained-force low-pass LP (SPEC 11.5).
LP_CUTOFF_HZ = 0.5
#: Threshold of false and spurious cues: this fraction of ``max |y_a|`` (SPEC section 6).
CUE_THRESHOLD_FRAC = 0.05
#: Perceptible force difference: this fraction of the static seat load ``m g0`` (SPEC 11.5).
WEBER_FRAC = 0.10
#: Window [s] after the step time of the cue step metrics (SPEC 11.5).
CUE_WINDOW_S = 5.0


def as_array(x: ArrayLike) -> NDArray[np.float64]:
    """``x`` as a float array (no copy when it already is one)."""
    return np.asarray(x, dtype=float)


# ---------------------------------------------------------------------- sensed pressure
def sensed_rmse(e: ArrayLike) -> float:
    """RMS of the sensed error, ``sqrt(mean(e^2))`` (perception model units)."""
    e = as_array(e)
    return float(np.sqrt(np.mean(e * e)))


def sensed_nrmse(e: ArrayLike, y_a: ArrayLike) -> float:
    """``RMS(e) / RMS(y_a)`` (dimensionless); NaN when the vehicle signal is zero."""
    ya = as_array(y_a)
    denom = float(np.sqrt(np.mean(ya * ya)))
    return sensed_rmse(e) / denom if denom > 0 else math.nan


def pooled_sensed_nrmse(errors: list[ArrayLike], vehicles: list[ArrayLike]) -> float:
    """Pooled score of several channels (SPEC 11.6, dimensionless):
    ``sqrt(sum_c RMS(e_c)^2 / sum_c RMS(y_a,c)^2)``.

    A channel whose vehicle signal is zero still adds its error, so cues on an idle
    channel are penalised. NaN when every vehicle signal is zero.
    """
    num = sum(float(np.mean(as_array(e) ** 2)) for e in errors)
    den = sum(float(np.mean(as_array(y) ** 2)) for y in vehicles)
    return math.sqrt(num / den) if den > 0 else math.nan


def sensed_peak_error(e: ArrayLike) -> float:
    """``max |e|`` (perception model units)."""
    return float(np.max(np.abs(as_array(e))))


def sensed_corr(y_s: ArrayLike, y_a: ArrayLike) -> float:
    """Pearson correlation of ``y_s`` and ``y_a`` (NaN when either is constant)."""
    ys, ya = as_array(y_s), as_array(y_a)
    if np.std(ys) == 0 or np.std(ya) == 0:
        return math.nan
    return float(np.corrcoef(ys, ya)[0, 1])


def lag_s(y_s: ArrayLike, y_a: ArrayLike, dt_s: float, *, min_lag_s: float = -0.5,
          max_lag_s: float = 1.5) -> float:
    """Lag [s] maximising the cross-correlation ``sum_n y_s[n + k] y_a[n]`` over
    ``k dt_s`` in ``[min_lag_s, max_lag_s]``; positive means the seat is late.
    NaN when either signal is identically zero."""
    ys, ya = as_array(y_s), as_array(y_a)
    if not np.any(ys) or not np.any(ya):
        return math.nan
    xc = scipy.signal.correlate(ys, ya, mode="full", method="fft")
    lags = scipy.signal.correlation_lags(ys.size, ya.size, mode="full")
    lo = math.ceil(min_lag_s / dt_s - 1e-9)
    hi = math.floor(max_lag_s / dt_s + 1e-9)
    sel = (lags >= lo) & (lags <= hi)
    return float(lags[sel][np.argmax(xc[sel])] * dt_s)


def false_cue_frac(y_s: ArrayLike, y_a: ArrayLike, *,
                   threshold_frac: float = CUE_THRESHOLD_FRAC) -> float:
    """Fraction of all samples where ``y_s`` and ``y_a`` have opposite signs while both
    exceed ``threshold_frac * max|y_a|`` in magnitude (dimensionless)."""
    ys, ya = as_array(y_s), as_array(y_a)
    thr = threshold_frac * float(np.max(np.abs(ya))) if ya.size else 0.0
    if thr == 0.0:
        return 0.0
    bad = (np.sign(ys) * np.sign(ya) < 0) & (np.abs(ys) > thr) & (np.abs(ya) > thr)
    return float(np.mean(bad))


def spurious_cue_frac(y_s: ArrayLike, y_a: ArrayLike, *,
                      threshold_frac: float = CUE_THRESHOLD_FRAC) -> float:
    """Fraction of all samples where ``|y_s|`` exceeds ``threshold_frac * max|y_a|`` while
    ``|y_a|`` does not: a cue the vehicle never made (SPEC 11.5; dimensionless).

    NaN when ``max |y_a| = 0``.
    """
    ys, ya = as_array(y_s), as_array(y_a)
    peak = float(np.max(np.abs(ya))) if ya.size else 0.0
    if peak == 0.0:
        return math.nan
    thr = threshold_frac * peak
    return float(np.mean((np.abs(ys) > thr) & (np.abs(ya) <= thr)))


# ---------------------------------------------------------------------- sustained force
def low_pass(x: ArrayLike, sim_dt_s: float, *, cutoff_hz: float = LP_CUTOFF_HZ
             ) -> NDArray[np.float64]:
    """LP of SPEC 11.5: ``scipy.signal.sosfiltfilt`` of a 2nd-order Butterworth low-pass at
    ``cutoff_hz`` (zero phase, odd padding), sampled every ``sim_dt_s`` seconds.

    Parameters
    ----------
    x : array_like
        Signal (any unit; the result has the same unit).
    sim_dt_s : float
        Sample period [s].
    cutoff_hz : float
        Cut-off frequency [Hz] of each pass (the forward-backward magnitude is
        ``1 / (1 + (f / cutoff_hz)^4)``).
    """
    xv = as_array(x)
    sos = scipy.signal.butter(2, cutoff_hz, btype="low", output="sos", fs=1.0 / sim_dt_s)
    padlen = min(3 * (2 * len(sos) + 1), max(xv.size - 1, 0))
    if xv.size < 2:
        return xv.copy()
    return np.asarray(scipy.signal.sosfiltfilt(sos, xv, padtype="odd", padlen=padlen))


def _relative(x: ArrayLike) -> NDArray[np.float64]:
    xv = as_array(x)
    return xv - xv[0] if xv.size else xv


def sustained_force_nrmse(force_seat_N: ArrayLike, force_vehicle_N: ArrayLike,
                          sim_dt_s: float) -> float:
    """``RMS(LP(F_seat) - LP(F_vehicle)) / RMS(LP(F_vehicle))`` (dimensionless, SPEC 11.5).

    Forces are taken relative to their value at t = 0; LP is :func:`low_pass`. How well the
    seat reproduces the sustained force, independent of the perception model.

    Returns
    -------
    float
        NaN when ``RMS(F_vehicle) = 0`` or ``RMS(LP(F_vehicle)) < 0.1 RMS(F_vehicle)`` (a
        signal without sustained content).
    """
    fs, fv = _relative(force_seat_N), _relative(force_vehicle_N)
    rms_v = float(np.sqrt(np.mean(fv * fv))) if fv.size else 0.0
    if rms_v == 0.0:
        return math.nan
    lp_v = low_pass(fv, sim_dt_s)
    rms_lp_v = float(np.sqrt(np.mean(lp_v * lp_v)))
    if rms_lp_v < 0.1 * rms_v:
        return math.nan
    d = low_pass(fs, sim_dt_s) - lp_v
    return float(np.sqrt(np.mean(d * d)) / rms_lp_v)


def perceptible_force_error_frac(force_seat_N: ArrayLike, force_vehicle_N: ArrayLike,
                                 sim_dt_s: float, mass_kg: float, *,
                                 weber_frac: float = WEBER_FRAC) -> float:
    """Fraction of samples where ``|LP(F_seat) - LP(F_vehicle)|`` exceeds ``weber_frac``
    of the static seat load ``m g0`` (dimensionless, SPEC 11.5).

    The pressure difference threshold under the ischial tuberosities is a 10-14 % Weber
    fraction (Goossens et al., Ergonomics 2005). Forces relative to t = 0.
    """
    d = low_pass(_relative(force_seat_N), sim_dt_s) - low_pass(_relative(force_vehicle_N),
                                                                sim_dt_s)
    if d.size == 0:
        return math.nan
    return float(np.mean(np.abs(d) > weber_frac * mass_kg * G0_MPS2))


def cue_step_response(t_s: ArrayLike, force_seat_N: ArrayLike, force_vehicle_N: ArrayLike,
                      sim_dt_s: float, step_time_s: float, *,
                      window_s: float = CUE_WINDOW_S) -> dict[str, float]:
    """Rise-time difference and overshoot of the low-passed force step (SPEC 11.5).

    In the window ``[step_time_s, step_time_s + window_s]``, with ``dF = LP(F) - F_pre``
    (``F_pre`` the force at the last sample before the step; forces relative to t = 0)
    and ``s`` the sign of the vehicle's force step ``m du``:

    - ``cue_rise_time_s`` [s]: the first time ``s dF_seat`` reaches 90 % of ``|m du|``
      minus the first time ``s dF_vehicle`` does (0 for an ideal seat; NaN when the seat
      never reaches it in the window);
    - ``cue_overshoot_frac``: ``max(0, max(s dF_seat) / max(s dF_vehicle) - 1)``.

    Both NaN without a step (``du = 0`` or no sample before or after ``step_time_s``).
    """
    nan = {"cue_rise_time_s": math.nan, "cue_overshoot_frac": math.nan}
    t = as_array(t_s)
    fs, fv = _relative(force_seat_N), _relative(force_vehicle_N)
    before = np.flatnonzero(t < step_time_s - 1e-12)
    after = np.flatnonzero(t >= step_time_s - 1e-12)
    if before.size == 0 or after.size == 0:
        return nan
    i_pre, i_step = int(before[-1]), int(after[0])
    jump = float(fv[i_step] - fv[i_pre])  # m du: the vehicle force is m u exactly
    if jump == 0.0:
        return nan
    sign = math.copysign(1.0, jump)
    win = (t >= step_time_s - 1e-12) & (t <= step_time_s + window_s + 1e-12)
    tw = t[win]
    d_seat = sign * (low_pass(fs, sim_dt_s) - fs[i_pre])[win]
    d_veh = sign * (low_pass(fv, sim_dt_s) - fv[i_pre])[win]
    target = 0.9 * abs(jump)
    hit_s, hit_v = np.flatnonzero(d_seat >= target), np.flatnonzero(d_veh >= target)
    rise = (float(tw[hit_s[0]] - tw[hit_v[0]]) if hit_s.size and hit_v.size else math.nan)
    peak_v = float(np.max(d_veh))
    overshoot = max(0.0, float(np.max(d_seat)) / peak_v - 1.0) if peak_v > 0 else math.nan
    return {"cue_rise_time_s": rise, "cue_overshoot_frac": overshoot}


# ---------------------------------------------------------------------- actuator
def peak_frac(x: ArrayLike, limit: float | None) -> float:
    """``max |x| / limit`` (dimensionless); NaN when there is no limit."""
    if limit is None or limit <= 0:
        return math.nan
    x = as_array(x)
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
    t, th = as_array(t_s), as_array(theta_rad)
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
    ns = as_array(step_time_ns)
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


#: A flap within this distance [rad] of an angle limit is at it (shared_flap_limit_frac).
AT_LIMIT_RAD = 1e-6
#: Pan flaps differing by more than this [rad] (0.05 deg) carry a lateral cue.
LATERAL_ON_RAD = 0.05 * math.pi / 180.0


def shared_flap_limit_frac(theta_left_rad: ArrayLike, theta_right_rad: ArrayLike,
                           theta_max_rad: float) -> float:
    """Fraction of samples where a pan flap is at an angle limit (within
    :data:`AT_LIMIT_RAD` of 0 or ``theta_max_rad``) while the two pan flaps differ by more
    than :data:`LATERAL_ON_RAD` (dimensionless): the heave and lateral channels then
    compete for one flap's range (SPEC 11.6)."""
    left, right = as_array(theta_left_rad), as_array(theta_right_rad)
    if left.size == 0:
        return math.nan

    def at(x: NDArray[np.float64]) -> NDArray[np.bool_]:
        return (x <= AT_LIMIT_RAD) | (x >= theta_max_rad - AT_LIMIT_RAD)

    shared = (at(left) | at(right)) & (np.abs(left - right) > LATERAL_ON_RAD)
    return float(np.mean(shared))
