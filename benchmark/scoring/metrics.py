"""Scoring metrics (SPEC sections 6 and 11.5): one record per results column, and ``score``.

Every column of the results table that measures something is described by exactly one
:class:`Metric` record in :data:`METRICS`: the function that computes it, its unit, which
direction is better, its gate tolerance, its one-line documentation and the datasets it
applies to. The results columns (:data:`QUALITY_COLUMNS`, :data:`TIMING_COLUMNS`), the
report's definitions, the tolerances of ``cuebench compare``, the documentation site and
the README's metrics table are all derived from these records.

**Adding a metric**: write its function in :mod:`cueing_bench.scoring.functions` (numpydoc
docstring with the formula and unit, an analytic test in ``tests/scoring/``), add a
:class:`Metric` to :data:`METRICS` here, then run ``python -m cueing_bench.report.docgen``
to regenerate the README table and ``docs/metrics.md`` (a test fails until you do).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from cueing_bench.model.seat import flap_column
from cueing_bench.scoring.functions import (
    false_cue_frac,
    lag_s,
    limit_active_frac,
    peak_frac,
    perceptible_force_error_frac,
    pooled_sensed_nrmse,
    sensed_corr,
    sensed_nrmse,
    sensed_peak_error,
    sensed_rmse,
    shared_flap_limit_frac,
    spurious_cue_frac,
    sustained_force_nrmse,
)
from cueing_bench.scoring.signals import RunSignals
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "BETTER",
    "METRICS",
    "QUALITY_COLUMNS",
    "TIMING_COLUMNS",
    "GateTolerance",
    "Metric",
    "get_metric",
    "metrics_markdown_table",
    "score",
]


#: Allowed values of :attr:`Metric.better`.
BETTER = ("lower", "higher", "abs_lower", "none")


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
