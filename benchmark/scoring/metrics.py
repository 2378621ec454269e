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
from cueing_bench.model.perception import BUILTIN_MODELS
from cueing_bench.model.seat import flap_column
from cueing_bench.scoring.functions import (
    cue_nrmse,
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
    sustained_rms_N,
)
from cueing_bench.scoring.signals import ChannelPathways, RunSignals
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "BETTER",
    "HEADLINE",
    "METRICS",
    "QUALITY_COLUMNS",
    "TIMING_COLUMNS",
    "GateTolerance",
    "Metric",
    "get_metric",
    "metrics_markdown_table",
    "score",
]


#: The headline column (SPEC 12.2): the leaderboard, success, ``compare`` and the README
#: rank by it.
HEADLINE = "cue_nrmse"

#: Allowed values of :attr:`Metric.better`.
BETTER = ("lower", "higher", "abs_lower", "none")


def _onset(chans: list[ChannelPathways]) -> float:
    """Onset pathway pooled over channels (SPEC 11.6, 12.2); one channel: its score."""
    if len(chans) == 1:
        c = chans[0]
        return sensed_nrmse(c.error, c.vehicle, c.floor)
    return pooled_sensed_nrmse([c.error for c in chans], [c.vehicle for c in chans],
                               [c.floor for c in chans])


def _sustained(chans: list[ChannelPathways]) -> float:
    """Sustained pathway pooled over channels like the onset pathway (SPEC 12.2)."""
    if len(chans) == 1:
        c = chans[0]
        return sustained_force_nrmse(c.force_seat_N, c.force_vehicle_N, c.sim_dt_s, c.jnd_N)
    num = den = 0.0
    for c in chans:
        part = sustained_force_nrmse(c.force_seat_N, c.force_vehicle_N, c.sim_dt_s, c.jnd_N)
        scale = max(sustained_rms_N(c.force_vehicle_N, c.sim_dt_s), c.jnd_N)
        num += (part * scale) ** 2
        den += scale ** 2
    return math.sqrt(num / den)


def _sensed_nrmse(s: RunSignals) -> float:
    """Onset pathway under the problem's model (pooled on the seat)."""
    return _onset(s.scored_pathways())


def _sensed_nrmse_alt(s: RunSignals) -> float:
    other = s.alternative_name()
    return math.nan if other is None else _onset(s.scored_pathways(other))


def _sustained_nrmse(s: RunSignals) -> float:
    return _sustained(s.scored_pathways())


def _cue(model: str | None) -> Callable[[RunSignals], float]:
    """The headline under ``model`` (None: the problem's; NaN without its columns)."""
    def compute(s: RunSignals) -> float:
        if not s.has_model(model):
            return math.nan
        chans = s.scored_pathways(model)
        return cue_nrmse(_onset(chans), _sustained(chans))
    return compute


def _channel_nrmse(channel: str) -> Callable[[RunSignals], float]:
    def compute(s: RunSignals) -> float:
        if not s.has_channel(channel):
            return math.nan
        c = next(c for c in s.pathways() if c.channel == channel)
        return sensed_nrmse(c.error, c.vehicle, c.floor)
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
               _copy(lambda s, ch: _sustained([p for p in s.pathways() if p.channel == ch]),
                     c), _t(0.01, 1e-9)),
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
    empty_reason : str
        Why the column is empty on a row where ``compute`` gives NaN (the row's
        ``not_applicable`` column lists it).
    """

    name: str
    unit: str
    better: str
    doc: str
    compute: Callable[[RunSignals], float] | None
    tolerance: GateTolerance | None = None
    applies_to: str = "all"
    kind: str = "quality"
    empty_reason: str = "undefined on this run"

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


_NO_RISE = ("the seat's low-passed force never reaches 90 % of m du within 5 s of the step "
            "(or the vehicle force does not step at step_time_s)")


def _t(rel: float, abs_: float) -> GateTolerance:
    return GateTolerance(rel, abs_)


#: Every metric column, in table order (the one place a metric is defined).
METRICS: tuple[Metric, ...] = (
    Metric("cue_nrmse", "1", "lower",
           "headline: sqrt((sensed_nrmse^2 + sustained_force_nrmse^2) / 2), the RMS of the "
           "onset and sustained pathways (SPEC 12.2); 0 is perfect, 1 is no cue",
           _cue(None), _t(0.01, 1e-9)),
    Metric("sensed_rmse", "perception units", "lower",
           "RMS of the sensed error e = y_s - y_a",
           lambda s: sensed_rmse(s.col("sensed_error")), _t(0.01, 1e-12)),
    Metric("sensed_nrmse", "1", "lower",
           "onset pathway: RMS(e) / max(RMS(y_a), F_jnd sqrt(E / T)), E = ||P(s)/s||^2 the "
           "energy of a unit force step's response (SPEC 12.2); on the four-flap seat "
           "pooled over the channels with something to cue, sqrt(sum RMS(e_c)^2 / sum "
           "max(RMS(y_a,c), floor_c)^2)", _sensed_nrmse, _t(0.01, 1e-9)),
    Metric("sensed_nrmse_alt", "1", "lower",
           "sensed_nrmse scored with the perception model the problem's model declares as "
           "its alternative (SPEC 12.3: modified_borah and thesis_reduced -> gum_1s, gum_1s "
           "-> modified_borah; design on one, score on the other)",
           _sensed_nrmse_alt, _t(0.01, 1e-9),
           empty_reason="the problem's perception model declares no registered alternative"),
    *(Metric(f"cue_nrmse_{m}", "1", "lower",
             f"cue_nrmse with the onset pathway scored under the built-in model {m} "
             "(design on the problem's model; the report's leaderboard under each model)",
             _cue(m)) for m in BUILTIN_MODELS),
    Metric("nothing_to_cue", "flag", "none",
           "1 when both of the no-cue pathways are below their just-noticeable floors on "
           "every channel (SPEC 12.2): the dataset is left out of the headline SGM",
           lambda s: float(s.nothing_to_cue)),
    Metric("sensed_peak_error", "perception units", "lower", "largest abs e",
           lambda s: sensed_peak_error(s.col("sensed_error")), _t(0.02, 1e-12)),
    Metric("sensed_corr", "1", "higher",
           "Pearson correlation of seat and vehicle sensed pressure",
           lambda s: sensed_corr(s.col("sensed_seat"), s.col("sensed_vehicle")),
           _t(0.0, 0.005),
           empty_reason="the seat's or the vehicle's sensed pressure is constant"),
    Metric("lag_s", "s", "abs_lower",
           "lag maximising the cross-correlation of y_s with y_a in [-0.5, 1.5] s "
           "(positive: seat late)",
           lambda s: lag_s(s.col("sensed_seat"), s.col("sensed_vehicle"), s.sim_dt_s),
           _t(0.0, 0.005),
           empty_reason="the seat's or the vehicle's sensed pressure is zero"),
    Metric("false_cue_frac", "1", "lower",
           "fraction of samples where seat and vehicle are sensed with opposite signs, "
           "both above 5 % of max abs y_a",
           lambda s: false_cue_frac(s.col("sensed_seat"), s.col("sensed_vehicle")),
           _t(0.05, 0.002)),
    Metric("spurious_cue_frac", "1", "lower",
           "fraction of samples where abs y_s exceeds 5 % of max abs y_a while abs y_a "
           "does not (a cue the vehicle never made)",
           lambda s: spurious_cue_frac(s.col("sensed_seat"), s.col("sensed_vehicle")),
           _t(0.05, 0.002),
           empty_reason="the vehicle's sensed pressure is zero"),
    Metric("sustained_force_nrmse", "1", "lower",
           "sustained pathway: RMS(LP(F_seat - F_vehicle)) / max(RMS(LP(F_vehicle)), F_jnd), "
           "LP a zero-phase 0.5 Hz Butterworth, F_jnd = 0.1 m g0, forces as deviations from "
           "the static seat load (SPEC 12.2); pooled over channels on the four-flap seat",
           _sustained_nrmse, _t(0.01, 1e-9)),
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
           "10-90 % rise time of the flap angle's change after the step (of its final "
           "change, either sign; empty when the flap does not follow the step)",
           lambda s: s.theta_step["rise_time_s"], _t(0.05, 0.005), "step",
           empty_reason="the flap angle changes by less than 0.1 deg after the step, or settles "
                        "against the step's direction"),
    Metric("overshoot_frac", "1", "lower",
           "overshoot of the flap angle's change over its final change",
           lambda s: s.theta_step["overshoot_frac"], _t(0.05, 0.005), "step",
           empty_reason="the flap angle changes by less than 0.1 deg after the step, or settles "
                        "against the step's direction"),
    Metric("settling_time_s", "s", "lower",
           "last entry of the flap angle's change into the 2 % band of its final change, "
           "after the step", lambda s: s.theta_step["settling_time_s"], _t(0.05, 0.01), "step",
           empty_reason="the flap does not settle into the 2 % band before the end, or "
                        "changes by less than 0.1 deg"),
    Metric("cue_rise_time_s", "s", "abs_lower",
           "time LP(dF_seat) first reaches 90 % of m du minus the time LP(dF_vehicle) does, "
           "in the 5 s after the step (0 for an ideal seat; empty when never reached)",
           lambda s: s.cue_step["cue_rise_time_s"], _t(0.05, 0.005), "step",
           empty_reason=_NO_RISE),
    Metric("cue_overshoot_frac", "1", "lower",
           "max(0, max LP(dF_seat) / max LP(dF_vehicle) - 1) in the 5 s after the step",
           lambda s: s.cue_step["cue_overshoot_frac"], _t(0.05, 0.005), "step",
           empty_reason=_NO_RISE + " (no rise, no overshoot)"),
    Metric("sensed_nrmse_heave", "1", "lower",
           "sensed_nrmse of the heave channel alone (with the channel's floor)",
           _channel_nrmse("heave"), _t(0.01, 1e-9)),
    Metric("sensed_nrmse_lateral", "1", "lower",
           "sensed_nrmse of the lateral channel, (F_L - F_R)/2 vs lateral_gain (m_pan/2) "
           "u_y (four-flap seat; with the channel's floor)",
           _channel_nrmse("lateral"), _t(0.01, 1e-9)),
    Metric("sensed_nrmse_surge", "1", "lower",
           "sensed_nrmse of the surge channel, F_BL + F_BR vs m_back u_x (four-flap seat; "
           "with the channel's floor)", _channel_nrmse("surge"), _t(0.01, 1e-9)),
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
#: Quality columns that exist only on the four-flap seat (empty on a single channel).
SEAT_COLUMNS: frozenset[str] = frozenset(
    m.name for m in METRICS if m.name.endswith(("_lateral", "_surge"))
    or m.name == "shared_flap_limit_frac")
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
          step_time_s: float | None, step_time_ns: ArrayLike) -> dict[str, Any]:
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
        is undefined, and ``not_applicable``: the ``metric: reason`` pairs of the empty
        cells (``; ``-separated; the four-flap columns of a single-channel run and the
        step metrics of another dataset are one pair each).
    """
    sig = RunSignals.from_frame(frame, problem, kind=kind, step_time_s=step_time_s,
                                step_time_ns=step_time_ns)
    row: dict[str, Any] = {}
    empty: list[str] = []
    for m in METRICS:
        if m.compute is None:
            continue
        if m.applies_to == "step" and not sig.is_step:
            row[m.name] = math.nan
            continue
        value = float(m.compute(sig))
        row[m.name] = value
        if math.isnan(value) and m.kind == "quality" and (sig.is_seat or m.name
                                                          not in SEAT_COLUMNS):
            empty.append(f"{m.name}: {m.empty_reason}")
    if not sig.is_step:
        empty.append("step metrics: not a step dataset")
    if not sig.is_seat:
        empty.append("four-flap columns: single-channel run")
    row["not_applicable"] = "; ".join(empty)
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
