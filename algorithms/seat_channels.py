"""The channel plumbing the built-in per-channel filters share (classical, lqr).

On one flap such an algorithm runs one channel core on the problem itself; on the
four-flap seat (SPEC 11.6) one core per channel, each designed on that channel's
equivalent flap, with the allocation and clip of
:class:`~cueing_bench.sim.allocation.SeatAllocation`. :class:`SeatChannels` holds the
cores, resets them, and hands each the drive's feedback (SPEC 11.1) in its channel's
coordinates; the algorithm writes the cores and its own ``step``.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from cueing_bench.model.problem import CueingProblem
from cueing_bench.model.seat import CHANNELS
from cueing_bench.sim.allocation import SeatAllocation

__all__ = ["SeatChannels"]


class SeatChannels:
    """Mixin: one core per channel, their reset and their feedback.

    Attributes set by :meth:`_setup_channels`: ``_neutral`` (the neutral angle [rad]),
    ``_seat`` (the allocation, None on one flap), ``_cores`` (heave last on the seat),
    ``_theta_max`` (the flap's upper limit [rad]) and ``_dev`` (the channel deviations,
    a preallocated array).
    """

    problem: CueingProblem
    _cores: list[Any]
    _seat: SeatAllocation | None

    def _setup_channels(self, make_core: Callable[[CueingProblem], Any]) -> None:
        """Build one core per channel view with ``make_core(view)``."""
        self._neutral = self.problem.neutral_rad
        self._seat = None if self.problem.seat is None else SeatAllocation(self.problem)
        views = [self.problem] if self._seat is None else self._seat.views
        self._cores = [make_core(v) for v in views]
        self._theta_max = self.problem.plant.limits.theta_max_rad
        self._dev = np.zeros(len(self._cores))

    def reset(self) -> None:
        for c in self._cores:
            c.reset()

    def observe(self, theta_rad: Any, velocity_radps: Any, age_periods: float) -> None:
        if self._seat is None:
            self._cores[0].sample = (theta_rad - self._neutral, velocity_radps, age_periods)
            return
        seat = self._seat
        seat.channel_sample(theta_rad, velocity_radps)
        for i, c in enumerate(self._cores):
            c.sample = (float(seat.theta_dev[i]), float(seat.velocity[i]), age_periods)

    def _channels_design(self, allocation: str, summary: Callable[[Any], Any],
                         **extra: Any) -> dict[str, Any]:
        """The seat's ``design()`` record: the allocation and each channel's summary."""
        return {"kind": "per_channel", "allocation": allocation, **extra,
                "channels": {ch: summary(c) for ch, c in zip(CHANNELS, self._cores,
                                                             strict=True)}}
