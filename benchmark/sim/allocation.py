"""Allocation and clip of per-channel commands on the four-flap seat (SPEC 11.6).

One home for the rule ``theta = clip(neutral + MIX @ deviation)`` and its inverse, the
feedback in channel coordinates ``UNMIX @ (theta - neutral)``, ``UNMIX @ velocity``. The
harness's per-channel wrapper (:class:`~cueing_bench.sim.per_channel.PerChannel`) and the
built-in per-channel algorithms (classical, lqr) use it: each channel command is a
deviation from the neutral angle (the preload), the allocation turns the channel
deviations ``[s, l, h]`` into four absolute flap angles and clips each flap to its limits.
The channels cannot see that heave and lateral share the pan flaps: only the last clip
does. An algorithm may first clip each channel to that channel's own range
(:meth:`SeatAllocation.clip_channels`: what its limit and anti-windup know).
Preallocated arrays only: the per-step methods allocate nothing.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from cueing_bench.model.problem import CueingProblem
from cueing_bench.model.seat import CHANNELS, FLAP_NAMES, MIX, UNMIX
from numpy.typing import NDArray

__all__ = ["SeatAllocation"]


class SeatAllocation:
    """Channel views, allocation and clip of a four-flap problem.

    Parameters
    ----------
    problem : CueingProblem
        A four-flap problem (design view).

    Attributes
    ----------
    views : list of CueingProblem
        The single-channel view of each channel, in demand order (:data:`CHANNELS`).
    flaps : ndarray, shape (4,)
        The last allocated flap angles [rad] (reused: copy what you keep).
    channel_clipped : ndarray of bool, shape (3,)
        Whether :meth:`clip_channels` changed each channel in its last call.
    theta_dev, velocity : ndarray, shape (3,)
        The last feedback sample in channel coordinates (deviation from neutral [rad],
        velocity [rad/s]).
    """

    def __init__(self, problem: CueingProblem) -> None:
        seat = problem.seat
        if seat is None:
            raise ValueError("SeatAllocation needs a four-flap problem")
        self.views = [problem.channel_problem(ch) for ch in CHANNELS]
        self.neutral_rad = problem.neutral_rad
        self.theta_max_rad = seat.theta_max_rad.copy()
        self._mix = np.ascontiguousarray(MIX)
        self._unmix = np.ascontiguousarray(UNMIX)
        self.flaps = np.zeros(len(FLAP_NAMES))
        self.theta_dev = np.zeros(len(CHANNELS))
        self.velocity = np.zeros(len(CHANNELS))
        self._dev = np.zeros(len(FLAP_NAMES))
        # each channel's own range in deviations: the equivalent flap's [0, theta_max]
        # around the neutral for heave and surge, +-theta_max for the (signed) lateral
        tmax = float(np.min(self.theta_max_rad))
        n = self.neutral_rad
        self.channel_lo = np.array([-n, -tmax, -n])
        self.channel_hi = np.array([tmax - n, tmax, tmax - n])
        self.channel_clipped = np.zeros(len(CHANNELS), dtype=bool)
        self._before = np.zeros(len(CHANNELS))

    def neutral_flaps(self) -> NDArray[np.float64]:
        """The four flaps at the neutral angle (a new array)."""
        return np.full(len(FLAP_NAMES), self.neutral_rad)

    def place(self, deviation: NDArray[np.float64]) -> NDArray[np.float64]:
        """``neutral + MIX @ deviation`` into :attr:`flaps`, unclipped (an open loop that
        leaves the limits to the plant)."""
        out = self.flaps
        np.dot(self._mix, deviation, out=out)
        out += self.neutral_rad
        return out

    def allocate(self, deviation: NDArray[np.float64]) -> NDArray[np.float64]:
        """``clip(neutral + MIX @ deviation, 0, theta_max)`` into :attr:`flaps`."""
        out = self.place(deviation)
        np.clip(out, 0.0, self.theta_max_rad, out=out)
        return out

    def clip_channels(self, deviation: NDArray[np.float64]) -> NDArray[np.float64]:
        """Clip each channel's deviation to its own range in place (the channel filter's
        own limit, as on a single flap); sets :attr:`channel_clipped`."""
        b = self._before
        b[:] = deviation
        np.clip(deviation, self.channel_lo, self.channel_hi, out=deviation)
        np.not_equal(deviation, b, out=self.channel_clipped)
        return deviation

    def channel_sample(self, theta_rad: Any, velocity_radps: Any) -> None:
        """Store a four-flap feedback sample in channel coordinates (:attr:`theta_dev`:
        ``UNMIX @ (theta - neutral)``, :attr:`velocity`: ``UNMIX @ velocity``)."""
        np.subtract(theta_rad, self.neutral_rad, out=self._dev)
        np.dot(self._unmix, self._dev, out=self.theta_dev)
        np.dot(self._unmix, velocity_radps, out=self.velocity)
