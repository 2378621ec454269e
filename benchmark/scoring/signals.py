"""The signals of one closed-loop run that the metrics read (:class:`RunSignals`).

A time-series frame (``simulate`` output or a stored ``timeseries/*`` file) and the problem
description stored in ``results.meta.json``: any row can be re-scored from its files. Also
the cross-scoring under the perception model the run's model declares as its
``alternative`` (``sensed_nrmse_alt``), exact as in SPEC section 6.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np
from cueing_bench.errors import ConfigError
from cueing_bench.model.perception import PerceptionModel, get_perception
from cueing_bench.model.seat import CHANNELS, channel_column, flap_column
from cueing_bench.model.seat_pressure import model_column
from cueing_bench.scoring.functions import (
    as_array,
    cue_step_response,
    jnd_force_N,
    rms,
    sensed_floor,
    step_response,
    step_timing,
    sustained_rms_N,
)
from numpy.typing import ArrayLike, NDArray

__all__ = ["ChannelPathways", "RunSignals"]


@dataclass(frozen=True)
class ChannelPathways:
    """The two pathways of one channel under one perception model (SPEC 12.2).

    Attributes
    ----------
    channel : str
        ``heave``, ``lateral`` or ``surge``.
    error, vehicle : ndarray
        Sensed error ``e = y_s - y_a`` and vehicle sensed pressure ``y_a`` (model units).
    floor : float
        Floor of the onset pathway's denominator (model units).
    force_seat_N, force_vehicle_N : ndarray
        Channel forces [N], deviations from the static seat load.
    jnd_N : float
        Just-noticeable force change of the channel [N] (the sustained pathway's floor).
    sim_dt_s : float
        Sample period [s].
    """

    channel: str
    error: NDArray[np.float64]
    vehicle: NDArray[np.float64]
    floor: float
    force_seat_N: NDArray[np.float64]
    force_vehicle_N: NDArray[np.float64]
    jnd_N: float
    sim_dt_s: float

    @cached_property
    def onset_idle(self) -> bool:
        """The vehicle's sensed pressure is below one just-noticeable event."""
        return rms(self.vehicle) < self.floor

    @cached_property
    def sustained_idle(self) -> bool:
        """The vehicle's sustained force is below the just-noticeable force change."""
        return sustained_rms_N(self.force_vehicle_N, self.sim_dt_s) < self.jnd_N

    @property
    def idle(self) -> bool:
        """Nothing to cue on this channel: both of ``none``'s pathways below their floors."""
        return self.onset_idle and self.sustained_idle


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
        return cls(frame, problem, kind, step_time_s, as_array(step_time_ns))

    def col(self, name: str) -> NDArray[np.float64]:
        """A frame column as a float array (read once per run; read-only, since every
        metric shares it)."""
        cache = self._col_cache
        if name not in cache:
            arr = as_array(self.frame[name])
            if arr.flags.writeable:  # a view of the frame's own column: never written
                arr = arr.view()
                arr.flags.writeable = False
            cache[name] = arr
        return cache[name]

    @cached_property
    def _col_cache(self) -> dict[str, NDArray[np.float64]]:
        return {}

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
        """A channel's column (``base`` for heave, see
        :func:`cueing_bench.model.seat.channel_column`)."""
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
            return float(as_array(self.frame[name])[0])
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
        t, fv = self.col("t_s"), self.col("force_vehicle_N")
        before, after = fv[t < self.step_time_s - 1e-12], fv[t >= self.step_time_s - 1e-12]
        jump = float(after[0] - before[-1]) if before.size and after.size else 0.0
        return step_response(t, self.col("theta_rad"), self.step_time_s,
                             direction=math.copysign(1.0, jump) if jump else 0.0)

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

    @property
    def duration_s(self) -> float:
        """Scored duration ``T`` [s]: samples times the simulation period."""
        return len(self.col("t_s")) * self.sim_dt_s

    def alternative_name(self) -> str | None:
        """The model the run is cross-scored with (``sensed_nrmse_alt``): the one the run's
        model declares as its ``alternative``, when the frame has its columns."""
        try:
            other = get_perception(str(self.problem.get("perception"))).alternative
        except ConfigError:
            return None
        if other is None or not self.has_model(other):
            return None
        return other

    def has_model(self, model: str | None) -> bool:
        """Whether the frame holds the sensed signals under ``model`` (None: the
        problem's)."""
        if model is None or model == self.problem.get("perception"):
            return True
        return model_column("sensed_vehicle", model) in _columns(self.frame)

    def _model(self, model: str | None) -> PerceptionModel | None:
        try:
            return get_perception(str(self.problem.get("perception") if model is None
                                      else model))
        except ConfigError:
            return None

    def _jnd_N(self, channel: str) -> float:
        """``F_jnd`` of a channel [N] (SPEC 12.2)."""
        seat = self.seat
        if seat is None:
            return jnd_force_N(float(self.plant["mass_kg"]))
        m = {"heave": float(seat["mass_pan_kg"]), "lateral": 0.5 * float(seat["mass_pan_kg"]),
             "surge": float(seat["mass_back_kg"])}[channel]
        return jnd_force_N(m)

    def pathways(self, model: str | None = None) -> list[ChannelPathways]:
        """The two pathways of every channel of the run under ``model`` (None: the
        problem's own; another built-in model: the frame's ``*__<model>`` columns)."""
        key = None if model == self.problem.get("perception") else model
        cache = self._pathway_cache
        if key in cache:
            return cache[key]
        pm = self._model(key)
        out = []
        chans = CHANNELS if self.is_seat else (str(self.problem.get("channel", "heave")),)
        for ch in chans:
            col_ch = ch if self.is_seat else "heave"
            if key is None:
                y_a = self.channel("sensed_vehicle", col_ch)
                e = self.channel("sensed_error", col_ch)
            else:
                y_a = self.channel(model_column("sensed_vehicle", key), col_ch)
                e = self.channel(model_column("sensed_seat", key), col_ch) - y_a
            jnd = self._jnd_N(ch)
            floor = 0.0 if pm is None else sensed_floor(pm.step_energy, pm.dc_gain, jnd,
                                                        self.duration_s)
            out.append(ChannelPathways(ch, e, y_a, floor,
                                       self.channel("force_seat_N", col_ch),
                                       self.channel("force_vehicle_N", col_ch), jnd,
                                       self.sim_dt_s))
        cache[key] = out
        return out

    @cached_property
    def _pathway_cache(self) -> dict[str | None, list[ChannelPathways]]:
        return {}

    def scored_pathways(self, model: str | None = None) -> list[ChannelPathways]:
        """:meth:`pathways` without the channels that have nothing to cue (SPEC 12.2);
        all of them when every channel is idle."""
        chans = self.pathways(model)
        busy = [c for c in chans if not c.idle]
        return busy or chans

    @property
    def nothing_to_cue(self) -> bool:
        """Every channel idle under the problem's model (SPEC 12.2)."""
        return all(c.idle for c in self.pathways())


def _columns(frame: Any) -> Any:
    return frame.columns if hasattr(frame, "columns") else frame.keys()
