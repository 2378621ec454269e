"""Scoring metrics (SPEC sections 6 and 11.5): pure functions of arrays, and one record each.

``y_a``, ``y_s`` are the sensed pressure of the vehicle and the seat force (perception
model units), ``e = y_s - y_a``, all on the ``sim_dt_s`` grid.

Every column of the results table that measures something is described by exactly one
:class:`Metric` record in :data:`METRICS`: the function that computes it, its unit, which
direction is better, its gate tolerance, its one-line documentation and the datasets it
applies to. The results columns (:data:`QUALITY_COLUMNS`, :data:`TIMING_COLUMNS`), the
report's definitions, the tolerances of ``cuebench compare``, the documentation site and
the README's metrics table are all derived from these records.

**Adding a metric** is one place: write its function here (numpydoc docstring with the
formula and unit, an analytic test in ``tests/test_metrics.py``), add a :class:`Metric`
to :data:`METRICS`, then run ``python -m cueing_bench.report.docgen`` to regenerate the README table
and ``docs/metrics.md`` (a test fails until you do).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np
import scipy.signal
from cueing_bench.errors import ConfigError
from cueing_bench.model.exact import hold_segments
from cueing_bench.model.perception import PerceptionModel, get_perception
from cueing_bench.model.plant import CushionParams
from cueing_bench.model.seat import channel_column, flap_column
from cueing_bench.model.seat_pressure import patch_sensed
from cueing_bench.units import G0_MPS2
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "BETTER",
    "LP_CUTOFF_HZ",
    "METRICS",
    "QUALITY_COLUMNS",
    "TIMING_COLUMNS",
    "GateTolerance",
    "Metric",
    "RunSignals",
    "cue_step_response",
    "false_cue_frac",
    "get_metric",
    "lag_s",
    "limit_active_frac",
    "low_pass",
    "metrics_markdown_table",
    "peak_frac",
    "perceptible_force_error_frac",
    "pooled_sensed_nrmse",
    "score",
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
#: Allowed values of :attr:`Metric.better`.
BETTER = ("lower", "higher", "abs_lower", "none")


def _f(x: ArrayLike) -> NDArray[np.float64]:
    return np.asarray(x, dtype=float)


# ---------------------------------------------------------------------- sensed pressure
def sensed_rmse(e: ArrayLike) -> float:
    """RMS of the sensed error, ``sqrt(mean(e^2))`` (perception model units)."""
    e = _f(e)
    return float(np.sqrt(np.mean(e * e)))


def sensed_nrmse(e: ArrayLike, y_a: ArrayLike) -> float:
    """``RMS(e) / RMS(y_a)`` (dimensionless); NaN when the vehicle signal is zero."""
    ya = _f(y_a)
    denom = float(np.sqrt(np.mean(ya * ya)))
    return sensed_rmse(e) / denom if denom > 0 else math.nan


def pooled_sensed_nrmse(errors: list[ArrayLike], vehicles: list[ArrayLike]) -> float:
    """Pooled score of several channels (SPEC 11.6, dimensionless):
    ``sqrt(sum_c RMS(e_c)^2 / sum_c RMS(y_a,c)^2)``.

    A channel whose vehicle signal is zero still adds its error, so cues on an idle
    channel are penalised. NaN when every vehicle signal is zero.
    """
    num = sum(float(np.mean(_f(e) ** 2)) for e in errors)
    den = sum(float(np.mean(_f(y) ** 2)) for y in vehicles)
    return math.sqrt(num / den) if den > 0 else math.nan


def sensed_peak_error(e: ArrayLike) -> float:
    """``max |e|`` (perception model units)."""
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


def false_cue_frac(y_s: ArrayLike, y_a: ArrayLike, *,
                   threshold_frac: float = CUE_THRESHOLD_FRAC) -> float:
    """Fraction of all samples where ``y_s`` and ``y_a`` have opposite signs while both
    exceed ``threshold_frac * max|y_a|`` in magnitude (dimensionless)."""
    ys, ya = _f(y_s), _f(y_a)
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
    ys, ya = _f(y_s), _f(y_a)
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
    xv = _f(x)
    sos = scipy.signal.butter(2, cutoff_hz, btype="low", output="sos", fs=1.0 / sim_dt_s)
    padlen = min(3 * (2 * len(sos) + 1), max(xv.size - 1, 0))
    if xv.size < 2:
        return xv.copy()
    return np.asarray(scipy.signal.sosfiltfilt(sos, xv, padtype="odd", padlen=padlen))


def _relative(x: ArrayLike) -> NDArray[np.float64]:
    xv = _f(x)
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
    t = _f(t_s)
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


# ---------------------------------------------------------------------- one run's signals
@dataclass(frozen=True)
class RunSignals:
    """The arrays and constants of one closed-loop run that the metrics are computed from.

    Build it with :meth:`from_frame` from a time-series frame (``simulate`` output or a
    stored ``timeseries/*`` file) and the problem description stored in
    ``results.meta.json`` (``CueingProblem.describe()``), so any row can be re-scored from
    its files.
    """

    frame: Any
    problem: Mapping[str, Any]
    kind: str
    step_time_s: float | None
    step_time_ns: NDArray[np.float64]

    @classmethod
    def from_frame(cls, frame: Any, problem: Mapping[str, Any], *, kind: str,
                   step_time_s: float | None, step_time_ns: ArrayLike) -> RunSignals:
        """Bundle a frame (a DataFrame or a mapping of column name to array) with its
        problem description."""
        return cls(frame, problem, kind, step_time_s, _f(step_time_ns))

    def col(self, name: str) -> NDArray[np.float64]:
        """A frame column as a float array."""
        return _f(self.frame[name])

    @property
    def plant(self) -> Mapping[str, Any]:
        """Description of the simulated (true) plant: ``problem["true_plant"]`` when the
        design view differs from it (SPEC 11.3), else the problem itself."""
        true = self.problem.get("true_plant")
        return true if isinstance(true, Mapping) else self.problem

    @property
    def seat(self) -> Mapping[str, Any] | None:
        """Description of the simulated four-flap seat (SPEC 11.6), None for one channel."""
        for key in ("true_seat", "seat"):
            v = self.problem.get(key)
            if isinstance(v, Mapping):
                return v
        return None

    @property
    def is_seat(self) -> bool:
        """A four-flap run (per-channel and per-flap columns)."""
        return self.seat is not None

    def channel(self, base: str, channel: str) -> NDArray[np.float64]:
        """A channel's column (``base`` for heave, see :func:`cueing_bench.model.seat.channel_column`)."""
        return self.col(channel_column(base, channel))

    def has_channel(self, channel: str) -> bool:
        """Whether the run has signals of ``channel``: all three on the seat, the problem's
        one channel (``heave``) otherwise."""
        if self.is_seat:
            return True
        return channel == str(self.problem.get("channel", "heave"))

    def flaps_of(self, channel: str) -> list[str]:
        """Names of the flaps of a channel of the seat."""
        seat = self.seat
        assert seat is not None
        return list(seat["channels"][channel]["flaps"])

    def neutral_rad(self, flap: str | None = None) -> float:
        """The run's neutral (preload) angle [rad] of a flap (the single flap: None), from
        the ``theta_neutral*`` column the closed loop writes with a preload; 0 without."""
        name = "theta_neutral_rad" if flap is None else flap_column("theta_neutral", flap,
                                                                     "rad")
        if name in _columns(self.frame):
            return float(_f(self.frame[name])[0])
        return 0.0

    @property
    def sim_dt_s(self) -> float:
        """Simulation period [s]."""
        return float(self.problem["sim_dt_s"])

    @property
    def dt_s(self) -> float:
        """Control period [s]."""
        return float(self.problem["dt_s"])

    @property
    def is_step(self) -> bool:
        """A step dataset with a step time (the step metrics apply)."""
        return self.kind == "step" and self.step_time_s is not None

    @cached_property
    def theta_step(self) -> dict[str, float]:
        """:func:`step_response` of the flap angle."""
        assert self.step_time_s is not None
        return step_response(self.col("t_s"), self.col("theta_rad"), self.step_time_s)

    @cached_property
    def cue_step(self) -> dict[str, float]:
        """:func:`cue_step_response` of the forces."""
        assert self.step_time_s is not None
        return cue_step_response(self.col("t_s"), self.col("force_seat_N"),
                                 self.col("force_vehicle_N"), self.sim_dt_s,
                                 self.step_time_s)

    @cached_property
    def timing(self) -> dict[str, float]:
        """:func:`step_timing` of the step wall times."""
        return step_timing(self.step_time_ns, self.dt_s)

    def alternative_perception(self) -> PerceptionModel | None:
        """The perception model the run is cross-scored with (``sensed_nrmse_alt``): the
        one the run's model declares as its ``alternative``; None when it declares none
        or is not registered here."""
        try:
            other = get_perception(str(self.problem.get("perception"))).alternative
            return None if other is None else get_perception(other)
        except ConfigError:
            return None

    def sensed_alt(self) -> tuple[NDArray[np.float64], NDArray[np.float64]] | None:
        """``(y_s, y_a)`` under the other built-in perception model (None for a plugin one).

        Exact, as in SPEC section 6: the vehicle force held over each sample, the seat
        force ``r (k theta + c_s theta_dot)`` affine inside each sample (theta linear,
        theta_dot the frame's finite difference), floored at zero exactly.
        """
        model = self.alternative_perception()
        if model is None:
            return None
        h = self.sim_dt_s
        y_s = patch_sensed(model, _cushion(self.plant), self.col("theta_rad"),
                           self.col("theta_dot_radps"), h, self.neutral_rad())
        y_a = model.sensed(hold_segments(self.col("force_vehicle_N"), h))
        return y_s, y_a

    def sensed_alt_seat(self) -> list[tuple[NDArray[np.float64], NDArray[np.float64]]] | None:
        """``(y_s, y_a)`` of each channel of the seat under the other built-in perception
        model: each patch's force floored exactly on its own, the channel's the weighted
        sum (None for a plugin model)."""
        model = self.alternative_perception()
        seat = self.seat
        if model is None or seat is None:
            return None
        h = self.sim_dt_s
        patch = {}
        for fl in seat["flaps"]:
            name = str(fl["name"])
            patch[name] = patch_sensed(
                model, _cushion(fl), self.col(flap_column("theta", name, "rad")),
                self.col(flap_column("theta_dot", name, "radps")), h, self.neutral_rad(name))
        out = []
        for ch, spec in seat["channels"].items():
            w = spec["force_weights"]
            y_s = sum(float(wi) * patch[str(fl["name"])]
                      for wi, fl in zip(w, seat["flaps"], strict=True) if wi != 0.0)
            y_a = model.sensed(hold_segments(self.channel("force_vehicle_N", str(ch)), h))
            out.append((_f(y_s), y_a))
        return out


def _columns(frame: Any) -> Any:
    return frame.columns if hasattr(frame, "columns") else frame.keys()


def _cushion(p: Mapping[str, Any]) -> CushionParams:
    """The cushion patch of a plant or flap description (``problem.describe()``)."""
    return CushionParams(mass_kg=float(p["mass_kg"]), stiffness_Npm=float(p["stiffness_Npm"]),
                         damping_Nspm=float(p["damping_Nspm"]),
                         lever_m_per_rad=float(p["lever_m_per_rad"]))


def _sensed_nrmse_alt(s: RunSignals) -> float:
    if s.is_seat:
        chans = s.sensed_alt_seat()
        if chans is None:
            return math.nan
        return pooled_sensed_nrmse([ys - ya for ys, ya in chans], [ya for _, ya in chans])
    alt = s.sensed_alt()
    if alt is None:
        return math.nan
    y_s, y_a = alt
    return sensed_nrmse(y_s - y_a, y_a)


def _sensed_nrmse(s: RunSignals) -> float:
    """Single channel: RMS(e) / RMS(y_a); seat: the pooled score of SPEC 11.6."""
    if s.is_seat:
        chans = ("heave", "lateral", "surge")
        return pooled_sensed_nrmse([s.channel("sensed_error", c) for c in chans],
                                   [s.channel("sensed_vehicle", c) for c in chans])
    return sensed_nrmse(s.col("sensed_error"), s.col("sensed_vehicle"))


def _channel_nrmse(channel: str) -> Callable[[RunSignals], float]:
    def compute(s: RunSignals) -> float:
        if not s.has_channel(channel):
            return math.nan
        return sensed_nrmse(s.channel("sensed_error", channel),
                            s.channel("sensed_vehicle", channel))
    return compute


def _flap_peak(s: RunSignals, quantity: str, unit: str, limit_key: str,
               channel: str) -> float:
    """Largest ``peak |x| / limit`` over the flaps of a channel of the seat."""
    assert s.seat is not None
    peaks = []
    for fl in s.seat["flaps"]:
        if fl["name"] in s.flaps_of(channel):
            lim = fl.get(limit_key)
            peaks.append(peak_frac(s.col(flap_column(quantity, str(fl["name"]), unit)),
                                   None if lim is None else float(lim)))
    return max(peaks) if peaks else math.nan


def _actuator(column: str, quantity: str, unit: str, limit_key: str,
              channel: str = "heave") -> Callable[[RunSignals], float]:
    """Peak fraction of a limit: the single flap's column, or the largest over the flaps
    of ``channel`` on the seat."""
    def compute(s: RunSignals) -> float:
        if s.is_seat:
            return _flap_peak(s, quantity, unit, limit_key, channel)
        if channel != "heave":
            return math.nan
        return peak_frac(s.col(column), _limit(s, limit_key))
    return compute


def _limit_active_surge(s: RunSignals) -> float:
    if not s.is_seat:
        return math.nan
    flags = [s.frame[flap_column(f"limit_{kind}", fl)] for fl in s.flaps_of("surge")
             for kind in ("angle", "rate", "accel")]
    return limit_active_frac(*flags)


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
    left, right = _f(theta_left_rad), _f(theta_right_rad)
    if left.size == 0:
        return math.nan

    def at(x: NDArray[np.float64]) -> NDArray[np.bool_]:
        return (x <= AT_LIMIT_RAD) | (x >= theta_max_rad - AT_LIMIT_RAD)

    shared = (at(left) | at(right)) & (np.abs(left - right) > LATERAL_ON_RAD)
    return float(np.mean(shared))


def _shared_limit(s: RunSignals) -> float:
    if not s.is_seat:
        return math.nan
    assert s.seat is not None
    pan = s.flaps_of("heave")
    lim = min(float(f["theta_max_rad"]) for f in s.seat["flaps"] if f["name"] in pan)
    return shared_flap_limit_frac(s.col(flap_column("theta", pan[0], "rad")),
                                  s.col(flap_column("theta", pan[1], "rad")), lim)


def _copy(fn: Callable[[RunSignals, str], float], channel: str
          ) -> Callable[[RunSignals], float]:
    """A metric of one channel of the seat (NaN on a single-channel run)."""
    def compute(s: RunSignals) -> float:
        if not s.is_seat:
            return math.nan
        return fn(s, channel)
    return compute


def _ch_metrics(channel: str) -> tuple[Metric, ...]:
    """The lateral or surge copies of the sensed-pressure and sustained-force metrics."""
    c = channel

    def e(s: RunSignals, ch: str) -> NDArray[np.float64]:
        return s.channel("sensed_error", ch)

    def ys(s: RunSignals, ch: str) -> NDArray[np.float64]:
        return s.channel("sensed_seat", ch)

    def ya(s: RunSignals, ch: str) -> NDArray[np.float64]:
        return s.channel("sensed_vehicle", ch)

    return (
        Metric(f"sensed_rmse_{c}", "perception units", "lower",
               f"sensed_rmse of the {c} channel (four-flap seat)",
               _copy(lambda s, ch: sensed_rmse(e(s, ch)), c), _t(0.01, 1e-12)),
        Metric(f"sensed_peak_error_{c}", "perception units", "lower",
               f"sensed_peak_error of the {c} channel (four-flap seat)",
               _copy(lambda s, ch: sensed_peak_error(e(s, ch)), c), _t(0.02, 1e-12)),
        Metric(f"sensed_corr_{c}", "1", "higher",
               f"sensed_corr of the {c} channel (four-flap seat)",
               _copy(lambda s, ch: sensed_corr(ys(s, ch), ya(s, ch)), c), _t(0.0, 0.005)),
        Metric(f"lag_s_{c}", "s", "abs_lower", f"lag_s of the {c} channel (four-flap seat)",
               _copy(lambda s, ch: lag_s(ys(s, ch), ya(s, ch), s.sim_dt_s), c),
               _t(0.0, 0.005)),
        Metric(f"false_cue_frac_{c}", "1", "lower",
               f"false_cue_frac of the {c} channel (four-flap seat)",
               _copy(lambda s, ch: false_cue_frac(ys(s, ch), ya(s, ch)), c),
               _t(0.05, 0.002)),
        Metric(f"spurious_cue_frac_{c}", "1", "lower",
               f"spurious_cue_frac of the {c} channel (four-flap seat; empty when the "
               "channel is idle)",
               _copy(lambda s, ch: spurious_cue_frac(ys(s, ch), ya(s, ch)), c),
               _t(0.05, 0.002)),
        Metric(f"sustained_force_nrmse_{c}", "1", "lower",
               f"sustained_force_nrmse of the {c} channel's force (four-flap seat)",
               _copy(lambda s, ch: sustained_force_nrmse(
                   s.channel("force_seat_N", ch), s.channel("force_vehicle_N", ch),
                   s.sim_dt_s), c), _t(0.01, 1e-9)),
    )


def _limit(s: RunSignals, key: str) -> float | None:
    v = s.plant.get(key)
    return None if v is None else float(v)


# ---------------------------------------------------------------------- the records
@dataclass(frozen=True)
class GateTolerance:
    """How much a metric may get worse before ``cuebench compare`` calls it a regression:
    more than ``max(rel * |baseline|, abs)`` in the metric's worse direction."""

    rel: float
    abs: float


@dataclass(frozen=True)
class Metric:
    """One results column: its definition, unit, direction, gate and documentation.

    Attributes
    ----------
    name : str
        Column name in ``results.csv`` (part of the contract, SPEC sections 6 and 11.5).
    unit : str
        Unit of the value (``1`` for dimensionless, ``count``, ``s``, ``us``, ...).
    better : str
        ``lower``, ``higher``, ``abs_lower`` (smaller magnitude is better) or ``none``.
    doc : str
        One line (report, README, documentation site).
    compute : callable or None
        ``compute(signals: RunSignals) -> float``; None for a column the harness fills in
        itself (counts it keeps during the loop, the setup time).
    tolerance : GateTolerance or None
        Default gate tolerance of ``cuebench compare``; None: shown, not gated.
    applies_to : str
        ``all`` datasets or only ``step`` datasets (empty elsewhere).
    kind : str
        ``quality`` (what the cue is like) or ``timing`` (compute time; never gated).
    """

    name: str
    unit: str
    better: str
    doc: str
    compute: Callable[[RunSignals], float] | None
    tolerance: GateTolerance | None = None
    applies_to: str = "all"
    kind: str = "quality"

    def __post_init__(self) -> None:
        if self.better not in BETTER:
            raise ValueError(f"metric {self.name}: better must be one of {BETTER}")
        if self.applies_to not in ("all", "step"):
            raise ValueError(f"metric {self.name}: applies_to must be all or step")
        if self.kind not in ("quality", "timing"):
            raise ValueError(f"metric {self.name}: kind must be quality or timing")
        if self.kind == "timing" and self.tolerance is not None:
            raise ValueError(f"metric {self.name}: timing metrics are never gated")
        if self.tolerance is not None and self.better == "none":
            raise ValueError(f"metric {self.name}: a gated metric needs a better direction")

    @property
    def gated(self) -> bool:
        """Whether ``cuebench compare`` gates it by default."""
        return self.tolerance is not None

    def describe_gate(self) -> str:
        """``rel 1 %, abs 1e-09`` or ``not gated``."""
        if self.tolerance is None:
            return "not gated"
        return f"rel {100 * self.tolerance.rel:g} %, abs {self.tolerance.abs:g}"


def _t(rel: float, abs_: float) -> GateTolerance:
    return GateTolerance(rel, abs_)


#: Every metric column, in table order (the one place a metric is defined).
METRICS: tuple[Metric, ...] = (
    Metric("sensed_rmse", "perception units", "lower",
           "RMS of the sensed error e = y_s - y_a",
           lambda s: sensed_rmse(s.col("sensed_error")), _t(0.01, 1e-12)),
    Metric("sensed_nrmse", "1", "lower",
           "sensed_rmse / RMS(y_a): 0 is perfect, 1 is as bad as no cue at all; on the "
           "four-flap seat pooled over the channels, sqrt(sum RMS(e_c)^2 / sum "
           "RMS(y_a,c)^2)", _sensed_nrmse, _t(0.01, 1e-9)),
    Metric("sensed_nrmse_alt", "1", "lower",
           "sensed_nrmse scored with the other built-in perception model than the "
           "problem's (design on one, score on the other; empty for a plugin model)",
           _sensed_nrmse_alt, _t(0.01, 1e-9)),
    Metric("sensed_peak_error", "perception units", "lower", "largest abs e",
           lambda s: sensed_peak_error(s.col("sensed_error")), _t(0.02, 1e-12)),
    Metric("sensed_corr", "1", "higher",
           "Pearson correlation of seat and vehicle sensed pressure",
           lambda s: sensed_corr(s.col("sensed_seat"), s.col("sensed_vehicle")),
           _t(0.0, 0.005)),
    Metric("lag_s", "s", "abs_lower",
           "lag maximising the cross-correlation of y_s with y_a in [-0.5, 1.5] s "
           "(positive: seat late)",
           lambda s: lag_s(s.col("sensed_seat"), s.col("sensed_vehicle"), s.sim_dt_s),
           _t(0.0, 0.005)),
    Metric("false_cue_frac", "1", "lower",
           "fraction of samples where seat and vehicle are sensed with opposite signs, "
           "both above 5 % of max abs y_a",
           lambda s: false_cue_frac(s.col("sensed_seat"), s.col("sensed_vehicle")),
           _t(0.05, 0.002)),
    Metric("spurious_cue_frac", "1", "lower",
           "fraction of samples where abs y_s exceeds 5 % of max abs y_a while abs y_a "
           "does not (a cue the vehicle never made)",
           lambda s: spurious_cue_frac(s.col("sensed_seat"), s.col("sensed_vehicle")),
           _t(0.05, 0.002)),
    Metric("sustained_force_nrmse", "1", "lower",
           "RMS(LP(F_seat) - LP(F_vehicle)) / RMS(LP(F_vehicle)), LP a zero-phase 0.5 Hz "
           "Butterworth: the sustained force, independent of the perception model",
           lambda s: sustained_force_nrmse(s.col("force_seat_N"), s.col("force_vehicle_N"),
                                           s.sim_dt_s), _t(0.01, 1e-9)),
    Metric("perceptible_force_error_frac", "1", "lower",
           "fraction of samples where abs(LP(F_seat) - LP(F_vehicle)) exceeds 10 % of the "
           "static seat load m g0 (Weber fraction of seat pressure)",
           lambda s: perceptible_force_error_frac(
               s.col("force_seat_N"), s.col("force_vehicle_N"), s.sim_dt_s,
               float(s.plant["mass_kg"])), _t(0.05, 0.002)),
    Metric("theta_peak_frac", "1", "none",
           "peak flap angle / angle limit (four-flap seat: largest over the pan flaps)",
           _actuator("theta_rad", "theta", "rad", "theta_max_rad")),
    Metric("rate_peak_frac", "1", "none",
           "peak flap rate / rate limit (four-flap seat: largest over the pan flaps)",
           _actuator("theta_dot_radps", "theta_dot", "radps", "rate_max_radps")),
    Metric("accel_peak_frac", "1", "none",
           "peak flap acceleration (between control segments) / its limit (four-flap "
           "seat: largest over the pan flaps)",
           _actuator("theta_ddot_radps2", "theta_ddot", "radps2", "accel_max_radps2")),
    Metric("limit_active_frac", "1", "none",
           "fraction of samples where the plant clipped a command (any limit)",
           lambda s: limit_active_frac(s.frame["limit_angle"], s.frame["limit_rate"],
                                       s.frame["limit_accel"])),
    Metric("command_violation_count", "count", "lower",
           "control steps whose command left the angle limits by more than 1e-9 rad before "
           "the plant clipped it", None, _t(0.0, 0.0)),
    Metric("solver_failure_count", "count", "lower",
           "control steps whose solver failed or hit its limit (status solver_failure "
           "above 1 % of steps)", None, _t(0.0, 0.0)),
    Metric("rise_time_s", "s", "lower",
           "10-90 % rise time of the flap angle after the step (of its final value)",
           lambda s: s.theta_step["rise_time_s"], _t(0.05, 0.005), "step"),
    Metric("overshoot_frac", "1", "lower",
           "overshoot of the flap angle over its final value",
           lambda s: s.theta_step["overshoot_frac"], _t(0.05, 0.005), "step"),
    Metric("settling_time_s", "s", "lower",
           "last entry of the flap angle into the 2 % band of its final value, after the "
           "step", lambda s: s.theta_step["settling_time_s"], _t(0.05, 0.01), "step"),
    Metric("cue_rise_time_s", "s", "abs_lower",
           "time LP(dF_seat) first reaches 90 % of m du minus the time LP(dF_vehicle) does, "
           "in the 5 s after the step (0 for an ideal seat; empty when never reached)",
           lambda s: s.cue_step["cue_rise_time_s"], _t(0.05, 0.005), "step"),
    Metric("cue_overshoot_frac", "1", "lower",
           "max(0, max LP(dF_seat) / max LP(dF_vehicle) - 1) in the 5 s after the step",
           lambda s: s.cue_step["cue_overshoot_frac"], _t(0.05, 0.005), "step"),
    Metric("sensed_nrmse_heave", "1", "lower",
           "sensed_nrmse of the heave channel alone (empty when its RMS(y_a) = 0)",
           _channel_nrmse("heave"), _t(0.01, 1e-9)),
    Metric("sensed_nrmse_lateral", "1", "lower",
           "sensed_nrmse of the lateral channel, (F_L - F_R)/2 vs lateral_gain (m_pan/2) "
           "u_y (four-flap seat; empty when its RMS(y_a) = 0)",
           _channel_nrmse("lateral"), _t(0.01, 1e-9)),
    Metric("sensed_nrmse_surge", "1", "lower",
           "sensed_nrmse of the surge channel, F_BL + F_BR vs m_back u_x (four-flap seat; "
           "empty when its RMS(y_a) = 0)", _channel_nrmse("surge"), _t(0.01, 1e-9)),
    *_ch_metrics("lateral"),
    *_ch_metrics("surge"),
    Metric("theta_peak_frac_surge", "1", "none",
           "peak backrest flap angle / angle limit (four-flap seat)",
           _actuator("", "theta", "rad", "theta_max_rad", "surge")),
    Metric("rate_peak_frac_surge", "1", "none",
           "peak backrest flap rate / rate limit (four-flap seat)",
           _actuator("", "theta_dot", "radps", "rate_max_radps", "surge")),
    Metric("accel_peak_frac_surge", "1", "none",
           "peak backrest flap acceleration / its limit (four-flap seat)",
           _actuator("", "theta_ddot", "radps2", "accel_max_radps2", "surge")),
    Metric("limit_active_frac_surge", "1", "none",
           "fraction of samples where the plant clipped a backrest flap's command (four-flap "
           "seat)", _limit_active_surge),
    Metric("shared_flap_limit_frac", "1", "none",
           "fraction of samples where a pan flap is at an angle limit while the pan flaps "
           "differ by more than 0.05 deg: heave and lateral compete for one flap's range "
           "(four-flap seat)", _shared_limit),
    Metric("setup_time_s", "s", "lower", "offline construction time (design, QP set-up)",
           None, kind="timing"),
    Metric("step_time_median_us", "us", "lower", "median wall time of step()",
           lambda s: s.timing["step_time_median_us"], kind="timing"),
    Metric("step_time_p99_us", "us", "lower", "99th percentile wall time of step()",
           lambda s: s.timing["step_time_p99_us"], kind="timing"),
    Metric("step_time_max_us", "us", "lower", "largest wall time of step()",
           lambda s: s.timing["step_time_max_us"], kind="timing"),
    Metric("deadline_miss_frac", "1", "lower",
           "fraction of steps slower than the control period",
           lambda s: s.timing["deadline_miss_frac"], kind="timing"),
)

_BY_NAME: dict[str, Metric] = {m.name: m for m in METRICS}
if len(_BY_NAME) != len(METRICS):  # pragma: no cover - a programming error
    raise RuntimeError("duplicate metric name in METRICS")

#: Result columns that measure cueing quality (the gated ones are gated by ``compare``).
QUALITY_COLUMNS: tuple[str, ...] = tuple(m.name for m in METRICS if m.kind == "quality")
#: Result columns that measure compute time (reported, never gated).
TIMING_COLUMNS: tuple[str, ...] = tuple(m.name for m in METRICS if m.kind == "timing")


def get_metric(name: str) -> Metric:
    """The :class:`Metric` record of a column.

    Raises
    ------
    KeyError
        No such metric.
    """
    return _BY_NAME[name]


def score(frame: Any, problem: Mapping[str, Any], *, kind: str,
          step_time_s: float | None, step_time_ns: ArrayLike) -> dict[str, float]:
    """Every computed metric of one closed-loop run.

    Parameters
    ----------
    frame : DataFrame or mapping
        Column name -> array: the columns of a ``simulate`` frame (a pandas DataFrame
        works), including ``theta_ddot_radps2`` and the limit flags.
    problem : mapping
        The problem description, ``CueingProblem.describe()`` (as stored in
        ``results.meta.json``): periods, perception model, the simulated plant's limits,
        mass and cushion.
    kind : str
        Dataset kind (``step`` enables the step metrics).
    step_time_s : float or None
        Step time of a step dataset [s].
    step_time_ns : array_like
        Wall time of each control step [ns].

    Returns
    -------
    dict
        ``{column: value}`` for every :data:`METRICS` record with a ``compute`` function;
        NaN where a metric does not apply (``applies_to = "step"`` on other datasets) or
        is undefined.
    """
    sig = RunSignals.from_frame(frame, problem, kind=kind, step_time_s=step_time_s,
                                step_time_ns=step_time_ns)
    row: dict[str, float] = {}
    for m in METRICS:
        if m.compute is None:
            continue
        if m.applies_to == "step" and not sig.is_step:
            row[m.name] = math.nan
            continue
        row[m.name] = float(m.compute(sig))
    return row


# ---------------------------------------------------------------------- documentation
def _better_text(m: Metric) -> str:
    return {"lower": "lower", "higher": "higher", "abs_lower": "closer to 0",
            "none": "-"}[m.better]


def metrics_markdown_table() -> str:
    """The Markdown table of every metric (README and documentation site), generated from
    :data:`METRICS`."""
    lines = ["| column | unit | better | gate (default) | datasets | meaning |",
             "|---|---|---|---|---|---|"]
    for m in METRICS:
        gate = m.describe_gate() if m.kind == "quality" else "timing, not gated"
        lines.append(f"| `{m.name}` | {m.unit} | {_better_text(m)} | {gate} | "
                     f"{'step only' if m.applies_to == 'step' else 'all'} | {m.doc} |")
    return "\n".join(lines) + "\n"
