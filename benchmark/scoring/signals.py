"""The signals of one closed-loop run that the metrics read (:class:`RunSignals`).

A time-series frame (``simulate`` output or a stored ``timeseries/*`` file) and the problem
description stored in ``results.meta.json``: any row can be re-scored from its files. Also
the cross-scoring under the perception model the run's model declares as its
``alternative`` (``sensed_nrmse_alt``), exact as in SPEC section 6.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np
from cueing_bench.errors import ConfigError
from cueing_bench.model.exact import hold_segments
from cueing_bench.model.perception import PerceptionModel, get_perception
from cueing_bench.model.plant import CushionParams
from cueing_bench.model.seat import channel_column, flap_column
from cueing_bench.model.seat_pressure import patch_sensed
from cueing_bench.scoring.functions import as_array, cue_step_response, step_response, step_timing
from numpy.typing import ArrayLike, NDArray

__all__ = ["RunSignals"]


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
        """A frame column as a float array."""
        return as_array(self.frame[name])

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
            out.append((as_array(y_s), y_a))
        return out


def _columns(frame: Any) -> Any:
    return frame.columns if hasattr(frame, "columns") else frame.keys()


def _cushion(p: Mapping[str, Any]) -> CushionParams:
    """The cushion patch of a plant or flap description (``problem.describe()``)."""
    return CushionParams(mass_kg=float(p["mass_kg"]), stiffness_Npm=float(p["stiffness_Npm"]),
                         damping_Nspm=float(p["damping_Nspm"]),
                         lever_m_per_rad=float(p["lever_m_per_rad"]))
