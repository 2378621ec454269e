"""Single-channel algorithms on the four-flap seat: one instance per channel (SPEC 11.6).

An algorithm whose ``channels`` class attribute is only ``("heave",)`` knows one demand and
one flap. On a four-flap problem :func:`build_algorithm` wraps it in :class:`PerChannel`:
one instance per channel, each built on that channel's single-channel view
(:meth:`~cueing_bench.model.problem.CueingProblem.channel_problem`: the channel's equivalent flap,
the same timing, perception and preload), and an allocation stage that turns the three
channel angles into the four flap angles and clips each flap to its limits. It cannot see
that heave and lateral share the pan flaps: only the clip does.

- Each channel instance commands the absolute angle of its equivalent flap, whose neutral
  is the preload; the channel's deviation from that neutral is its command. Flap angles:
  ``theta = neutral + MIX @ deviation`` (:data:`~cueing_bench.model.seat.MIX`), then clipped to
  ``[0, theta_max]``. Without a preload a single-channel algorithm therefore cues positive
  lateral demands only (its flap cannot go below its neutral), as it cues positive heave
  demands only.
- Feedback (SPEC 11.1): the measured flap angles and velocities go to each instance in its
  channel's coordinates (:data:`~cueing_bench.model.seat.UNMIX`, plus the neutral), so each sees the
  motion its channel really made, clips included.
- A class that handles the seat itself but names a boolean ``seat_switch`` parameter
  (the linear MPCs: ``mimo``) is wrapped too when that parameter is false: the
  per-channel run of an algorithm that also has a multi-channel one, for comparison.
- A class with ``per_channel = False`` declares that it cannot cue lateral and surge as if
  each were a flap: :func:`build_algorithm` raises :class:`ChannelSupportError` and the
  harness records the row as ``skipped`` with that message.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, ClassVar

import numpy as np
from cueing_bench.errors import CueingBenchError
from cueing_bench.model.problem import CueingProblem
from cueing_bench.model.seat import CHANNELS
from cueing_bench.sim.algorithm import CueingAlgorithm
from cueing_bench.sim.allocation import SeatAllocation
from numpy.typing import NDArray

__all__ = ["ChannelSupportError", "PerChannel", "build_algorithm", "handles_seat",
           "wrap_per_channel"]


class ChannelSupportError(CueingBenchError):
    """The algorithm declares that it cannot run the problem (its rows are ``skipped``,
    with the reason), e.g. it cannot cue the problem's channels."""


def handles_seat(cls: type[CueingAlgorithm], params: Mapping[str, Any] | None = None
                 ) -> bool:
    """True when ``cls`` takes the four-flap interface itself with ``params``: its
    ``channels`` include every channel and, when it names a ``seat_switch`` parameter
    (the linear MPCs: ``mimo``), that parameter is not false."""
    if not set(CHANNELS) <= set(getattr(cls, "channels", ("heave",))):
        return False
    switch = getattr(cls, "seat_switch", None)
    if switch is None:
        return True
    return {**cls.defaults, **(params or {})}.get(switch, True) is not False


def build_algorithm(cls: type[CueingAlgorithm], problem: CueingProblem,
                    **params: Any) -> CueingAlgorithm:
    """Construct ``cls`` for ``problem``: directly on a single-channel problem or when it
    handles the seat, else wrapped per channel (:class:`PerChannel`).

    Raises
    ------
    ChannelSupportError
        A four-flap problem and a single-channel class with ``per_channel = False``.
    """
    if problem.seat is None or handles_seat(cls, params):
        return cls(problem, **params)
    if not getattr(cls, "per_channel", True):
        raise ChannelSupportError(
            f"skipped: {cls.algorithm_name()} handles channels "
            f"{', '.join(cls.channels)} only and declares per_channel = False, so it "
            f"cannot run on the four-flap seat (channels {', '.join(CHANNELS)})")
    return wrap_per_channel(cls)(problem, **params)


_WRAPPERS: dict[type[CueingAlgorithm], type[PerChannel]] = {}


def wrap_per_channel(cls: type[CueingAlgorithm]) -> type[PerChannel]:
    """The :class:`PerChannel` subclass for ``cls`` (same name, parameters, variants)."""
    if cls not in _WRAPPERS:
        _WRAPPERS[cls] = type(f"PerChannel_{cls.__name__}", (PerChannel,), {
            "inner": cls, "name": cls.algorithm_name(), "defaults": dict(cls.defaults),
            "preset_defaults": dict(cls.preset_defaults),
            "preset_defaults_source": dict(cls.preset_defaults_source),
            "variants": dict(cls.variants), "reference": cls.reference,
            "in_default_run": cls.in_default_run, "tunable": dict(cls.tunable),
            "__doc__": f"{cls.algorithm_name()} run per channel (allocation and clip).\n\n"
                       + (cls.__doc__ or "")})
    return _WRAPPERS[cls]


class PerChannel(CueingAlgorithm):
    """One instance of a single-channel algorithm per channel, allocation and clip.

    Parameters
    ----------
    problem : CueingProblem
        A four-flap problem (design view).
    **params
        The wrapped algorithm's parameters, given to every channel instance.
    """

    #: The wrapped single-channel class (set by :func:`wrap_per_channel`).
    inner: ClassVar[type[CueingAlgorithm]] = CueingAlgorithm
    channels: ClassVar[tuple[str, ...]] = CHANNELS

    def __init__(self, problem: CueingProblem, **params: Any) -> None:
        if problem.seat is None:
            raise CueingBenchError("PerChannel needs a four-flap problem")
        self.problem = problem
        self._seat = SeatAllocation(problem)
        self.instances = [self.inner(view, **params) for view in self._seat.views]
        self.params = self.instances[0].params
        self.needs_preview = any(a.needs_preview for a in self.instances)
        # the largest a channel declares (the loop checks it is a positive integer)
        self.preview_steps = max((a.preview_steps for a in self.instances
                                  if a.needs_preview), default=0)
        self._neutral = problem.neutral_rad
        self._ch = np.zeros(len(CHANNELS))
        self._dev = np.zeros(len(CHANNELS))
        self._obs_theta = np.zeros(len(CHANNELS))
        self.reset()

    @property
    def solver_failure_count(self) -> int:
        """Failed solver steps of all channel instances."""
        return sum(int(getattr(a, "solver_failure_count", 0)) for a in self.instances)

    @solver_failure_count.setter
    def solver_failure_count(self, value: int) -> None:  # the base class resets it
        for a in self.instances:
            a.solver_failure_count = value

    def reset(self) -> None:
        for a in self.instances:
            a.reset()

    def observe(self, theta_rad: Any, velocity_radps: Any, age_periods: float) -> None:
        seat = self._seat
        seat.channel_sample(theta_rad, velocity_radps)
        th = self._obs_theta
        np.add(seat.theta_dev, self._neutral, out=th)  # each channel's absolute angle
        v = seat.velocity
        for i, a in enumerate(self.instances):
            a.observe(float(th[i]), float(v[i]), age_periods)

    def step(self, demand: Any, future: NDArray[np.float64] | None = None) -> Any:
        ch = self._ch
        for i, a in enumerate(self.instances):
            if a.needs_preview:
                ch[i] = a.step(float(demand[i]),
                               None if future is None else future[:, i])
            else:
                ch[i] = a.step(float(demand[i]))
        np.subtract(ch, self._neutral, out=self._dev)
        return self._seat.allocate(self._dev)

    def design(self) -> dict[str, Any]:
        return {"kind": "per_channel", "allocation": "theta = neutral + MIX @ channel "
                "deviation, clipped to each flap's limits",
                "channels": {ch: a.design() for ch, a in zip(CHANNELS, self.instances,
                                                              strict=True)}}
