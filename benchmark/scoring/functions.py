"""Metric functions (SPEC sections 6 and 11.5): pure functions of arrays.

``y_a``, ``y_s`` are the sensed pressure of the vehicle and the seat force (perception
model units), ``e = y_s - y_a``, all on the ``sim_dt_s`` grid. Each function's docstring
gives its formula and unit; :mod:`cueing_bench.scoring.metrics` holds the one record per
results column that says which function computes it.
"""

from __future__ import annotations

import functools
import math
from collections import deque

import numpy as np
import scipy.signal
from cueing_bench.units import G0_MPS2
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "AT_LIMIT_RAD",
    "AT_LIMIT_RTOL",
    "CUE_THRESHOLD_FRAC",
    "CUE_WINDOW_S",
    "LATERAL_ON_RAD",
    "LP_CUTOFF_HZ",
    "LP_PAD_CUTOFF_PERIODS",
    "MIN_STEP_RAD",
    "WEBER_FRAC",
    "as_array",
    "cue_nrmse",
    "cue_step_response",
    "false_cue_frac",
    "jnd_force_N",
    "lag_s",
    "limit_active_frac",
    "low_pass",
    "peak_frac",
    "perceptible_force_error_frac",
    "pooled_sensed_nrmse",
    "rms",
    "sensed_corr",
    "sensed_floor",
    "sensed_nrmse",
    "sensed_peak_error",
    "sensed_rmse",
    "shared_flap_limit_frac",
    "spurious_cue_frac",
    "step_response",
    "step_timing",
    "sustained_force_nrmse",
    "sustained_rms_N",
]


#: Cut-off [Hz] of the sustained-force low-pass LP (SPEC 11.5).
LP_CUTOFF_HZ = 0.5
#: Odd padding of LP at each end, in periods of the cut-off (3 s at 0.5 Hz).
LP_PAD_CUTOFF_PERIODS = 1.5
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


def rms(x: ArrayLike) -> float:
    """``sqrt(mean(x^2))`` (the unit of ``x``; 0 for an empty array)."""
    xv = as_array(x)
    return float(np.sqrt(np.mean(xv * xv))) if xv.size else 0.0


def jnd_force_N(mass_kg: float, *, weber_frac: float = WEBER_FRAC) -> float:
    """Just-noticeable force change ``F_jnd = weber_frac m g0`` [N] (SPEC 12.2: 68.65 N for
    m = 70 kg)."""
    return weber_frac * mass_kg * G0_MPS2


def sensed_floor(step_energy: float, dc_gain: float, jnd_N: float, duration_s: float
                 ) -> float:
    """Floor of the onset pathway's denominator (SPEC 12.2, perception model units):
    ``F_jnd sqrt(E / T)``, the RMS over the record of one just-noticeable step's response,
    with ``E = ||P(s)/s||^2`` (:attr:`~cueing_bench.model.perception.PerceptionModel.step_energy`);
    ``|P(0)| F_jnd`` for a model with ``P(0) != 0`` (``E`` infinite)."""
    if math.isinf(step_energy):
        return abs(dc_gain) * jnd_N
    return jnd_N * math.sqrt(step_energy / duration_s)


def sensed_nrmse(e: ArrayLike, y_a: ArrayLike, floor: float = 0.0) -> float:
    """Onset pathway ``RMS(e) / max(RMS(y_a), floor)`` (dimensionless, SPEC 12.2).

    With the floor of :func:`sensed_floor`, a record whose no-cue error is less than one
    just-noticeable event is scored against that event, so the score is finite on a
    constant demand. NaN only when both ``RMS(y_a)`` and ``floor`` are 0.
    """
    denom = max(rms(y_a), floor)
    return rms(e) / denom if denom > 0 else math.nan


def pooled_sensed_nrmse(errors: list[ArrayLike], vehicles: list[ArrayLike],
                        floors: list[float] | None = None) -> float:
    """Pooled score of several channels (SPEC 11.6, 12.2, dimensionless):
    ``sqrt(sum_c RMS(e_c)^2 / sum_c max(RMS(y_a,c), floor_c)^2)``.

    The caller leaves out the channels with nothing to cue (SPEC 12.2). NaN when every
    denominator is zero.
    """
    fl = floors if floors is not None else [0.0] * len(errors)
    num = sum(rms(e) ** 2 for e in errors)
    den = sum(max(rms(y), f) ** 2 for y, f in zip(vehicles, fl, strict=True))
    return math.sqrt(num / den) if den > 0 else math.nan


def cue_nrmse(sensed: float, sustained: float, weight: float = 1.0) -> float:
    """Headline ``sqrt((sensed^2 + w sustained^2) / (1 + w))`` (dimensionless, SPEC 12.2):
    the RMS of the two pathways at ``w = 1``; ``w = inf`` is the sustained pathway alone."""
    if math.isinf(weight):
        return sustained
    return math.sqrt((sensed * sensed + weight * sustained * sustained) / (1.0 + weight))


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
    ``cutoff_hz`` (zero phase, odd padding of :data:`LP_PAD_CUTOFF_PERIODS` periods of the
    cut-off, at most the record), sampled every ``sim_dt_s`` seconds.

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
    if xv.size < 2:
        return xv.copy()
    key = (xv.size, float(sim_dt_s), float(cutoff_hz), float(xv[0]), float(xv[-1]))
    for k, seen, out in _LOW_PASS_SEEN:  # the vehicle's force: once per run, not per metric
        if k == key and _same_bits(seen, xv):
            return out.copy()
    sos = np.array(_butter_low(float(cutoff_hz), 1.0 / sim_dt_s))  # scipy wants it writable
    # pad by LP_PAD_CUTOFF_PERIODS periods of the cut-off (odd extension): the edge
    # transient of a short pad would otherwise be larger than a 2 Hz signal's passband
    padlen = min(round(LP_PAD_CUTOFF_PERIODS / (cutoff_hz * sim_dt_s)), max(xv.size - 1, 0))
    out = np.asarray(scipy.signal.sosfiltfilt(sos, xv, padtype="odd", padlen=padlen))
    _LOW_PASS_SEEN.appendleft((key, xv.copy(), out.copy()))
    return out


#: The last few inputs of :func:`low_pass` and their results (private copies; a hit is
#: a bit-for-bit match of the whole input, so a result never depends on what ran before).
_LOW_PASS_SEEN: deque[tuple[tuple[float, ...], NDArray[np.float64], NDArray[np.float64]]] = \
    deque(maxlen=4)


def _same_bits(a: NDArray[np.float64], b: NDArray[np.float64]) -> bool:
    """Bit-for-bit equal float64 arrays (-0.0 is not 0.0, a NaN equals its own bits)."""
    return a.shape == b.shape and bool(np.array_equal(
        np.ascontiguousarray(a, dtype=np.float64).view(np.int64),
        np.ascontiguousarray(b, dtype=np.float64).view(np.int64)))


@functools.lru_cache(maxsize=16)
def _butter_low(cutoff_hz: float, fs_hz: float) -> NDArray[np.float64]:
    """The second-order sections of :func:`low_pass` (read-only)."""
    sos = np.asarray(scipy.signal.butter(2, cutoff_hz, btype="low", output="sos", fs=fs_hz))
    sos.setflags(write=False)
    return sos


def sustained_force_nrmse(force_seat_N: ArrayLike, force_vehicle_N: ArrayLike,
                          sim_dt_s: float, jnd_N: float) -> float:
    """Sustained pathway ``RMS(LP(F_seat - F_vehicle)) / max(RMS(LP(F_vehicle)), F_jnd)``
    (dimensionless, SPEC 12.2); LP is :func:`low_pass`.

    Forces are deviations from the static seat load (the seat's from the neutral angle's
    force, the vehicle's ``m u``); no value at t = 0 is referenced. How well the seat
    reproduces the sustained force, independent of the perception model; finite on every
    record (the floor ``jnd_N`` [N] is the just-noticeable force change).
    """
    fs, fv = as_array(force_seat_N), as_array(force_vehicle_N)
    if fv.size == 0:
        return math.nan
    lp_v = low_pass(fv, sim_dt_s)
    d = low_pass(fs - fv, sim_dt_s)
    return rms(d) / max(rms(lp_v), jnd_N)


def sustained_rms_N(force_vehicle_N: ArrayLike, sim_dt_s: float) -> float:
    """``RMS(LP(F_vehicle))`` [N]: the sustained pathway's vehicle content."""
    return rms(low_pass(as_array(force_vehicle_N), sim_dt_s))


def perceptible_force_error_frac(force_seat_N: ArrayLike, force_vehicle_N: ArrayLike,
                                 sim_dt_s: float, mass_kg: float, *,
                                 weber_frac: float = WEBER_FRAC) -> float:
    """Fraction of samples where ``|LP(F_seat - F_vehicle)|`` exceeds ``weber_frac``
    of the static seat load ``m g0`` (dimensionless, SPEC 11.5).

    The pressure difference threshold under the ischial tuberosities is a 10-14 % Weber
    fraction (Goossens et al., Ergonomics 2005). Forces are deviations from the static
    seat load (SPEC 12.1).
    """
    d = low_pass(as_array(force_seat_N) - as_array(force_vehicle_N), sim_dt_s)
    if d.size == 0:
        return math.nan
    return float(np.mean(np.abs(d) > jnd_force_N(mass_kg, weber_frac=weber_frac)))


def cue_step_response(t_s: ArrayLike, force_seat_N: ArrayLike, force_vehicle_N: ArrayLike,
                      sim_dt_s: float, step_time_s: float, *,
                      window_s: float = CUE_WINDOW_S) -> dict[str, float]:
    """Rise-time difference and overshoot of the low-passed force step (SPEC 11.5).

    In the window ``[step_time_s, step_time_s + window_s]``, with ``dF = LP(F) - F_pre``
    (``F_pre`` the force at the last sample before the step; forces are deviations from
    the static seat load)
    and ``s`` the sign of the vehicle's force step ``m du``:

    - ``cue_rise_time_s`` [s]: the first time ``s dF_seat`` reaches 90 % of ``|m du|``
      minus the first time ``s dF_vehicle`` does (0 for an ideal seat; NaN when the seat
      never reaches it in the window);
    - ``cue_overshoot_frac``: ``max(0, max(s dF_seat) / max(s dF_vehicle) - 1)`` (NaN,
      like the rise time, when the seat never reaches 90 %: without a rise there is no
      overshoot to measure).

    Both NaN without a step (``du = 0`` or no sample before or after ``step_time_s``).
    """
    nan = {"cue_rise_time_s": math.nan, "cue_overshoot_frac": math.nan}
    t = as_array(t_s)
    fs, fv = as_array(force_seat_N), as_array(force_vehicle_N)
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
    if not (hit_s.size and hit_v.size):
        return nan
    rise = float(tw[hit_s[0]] - tw[hit_v[0]])
    peak_v = float(np.max(d_veh))
    overshoot = max(0.0, float(np.max(d_seat)) / peak_v - 1.0) if peak_v > 0 else math.nan
    return {"cue_rise_time_s": rise, "cue_overshoot_frac": overshoot}


# ---------------------------------------------------------------------- actuator
#: A peak within this relative distance of its limit is at the limit (round-off of the
#: plant's limited motion: the plant never exceeds a limit).
AT_LIMIT_RTOL = 1e-9


def peak_frac(x: ArrayLike, limit: float | None) -> float:
    """``max |x| / limit`` (dimensionless, in [0, 1] for a limited signal: a peak within
    :data:`AT_LIMIT_RTOL` above the limit is the limit); NaN when there is no limit."""
    if limit is None or limit <= 0:
        return math.nan
    x = as_array(x)
    frac = float(np.max(np.abs(x)) / limit) if x.size else 0.0
    return 1.0 if 1.0 < frac <= 1.0 + AT_LIMIT_RTOL else frac


def limit_active_frac(*flags: ArrayLike) -> float:
    """Fraction of samples where any of the given boolean limit flags is set."""
    any_flag = np.zeros(np.asarray(flags[0]).shape, dtype=bool)
    for f in flags:
        any_flag |= np.asarray(f, dtype=bool)
    return float(np.mean(any_flag)) if any_flag.size else 0.0


#: Smallest change [rad] of the flap angle after a step for its step metrics to apply
#: (0.1 deg: below it the flap did not respond to the step).
MIN_STEP_RAD = 0.1 * math.pi / 180.0


def step_response(t_s: ArrayLike, theta_rad: ArrayLike, step_time_s: float, *,
                  band_frac: float = 0.02, direction: float = 0.0) -> dict[str, float]:
    """Rise, overshoot and settling of the flap angle's change after a step at
    ``step_time_s``.

    With ``x = s (theta - theta_pre)`` (``theta_pre`` the angle at the last sample before
    the step, ``s`` the sign of the final change) and ``final = x(t_end)``: ``rise_time_s``
    is the time from the first sample at or above 10 % of ``final`` to the first at or
    above 90 % (after the step); ``overshoot_frac = max(0, (max x - final) / final)``;
    ``settling_time_s`` is the time after the step at which ``x`` enters the ``band_frac``
    band around ``final`` for the last time (0 when it never leaves). All NaN when the
    flap's final change is below :data:`MIN_STEP_RAD` (it did not respond), when its sign
    is not ``direction`` (the sign of the demand's step; 0: either) (the flap settled the
    other way: no step response to measure), or there is no sample after the step.
    """
    t, th = as_array(t_s), as_array(theta_rad)
    nan = {"rise_time_s": math.nan, "overshoot_frac": math.nan, "settling_time_s": math.nan}
    after = t >= step_time_s - 1e-12
    if not np.any(after):
        return nan
    before = np.flatnonzero(~after)
    pre = float(th[before[-1]]) if before.size else float(th[0])
    change = float(th[-1]) - pre
    if abs(change) < MIN_STEP_RAD or change * direction < 0:
        return nan
    sign = math.copysign(1.0, change)
    ta, tha = t[after], sign * (th[after] - pre)
    final = abs(change)
    i10 = np.flatnonzero(tha >= 0.1 * final)
    i90 = np.flatnonzero(tha >= 0.9 * final)
    rise = float(ta[i90[0]] - ta[i10[0]]) if i10.size and i90.size else math.nan
    overshoot = max(0.0, (float(np.max(tha)) - final) / final)
    outside = np.flatnonzero(np.abs(tha - final) > band_frac * final)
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
