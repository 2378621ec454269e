"""The moving flap of one run: the drive's command shaping, quantiser and limits (SPEC
section 3 and 12.5).

Order of operations for each control command (:meth:`FlapSimulator.advance`): non-finite
command -> :class:`~cueing_bench.errors.AlgorithmError`; position clamp; the drive's
command shaping (``drive_shaping``, on by default): the command is clipped to the set
reachable in the next period under the rate and acceleration limits and the drive
commands the quantum level whose limited motion ends nearest the clipped command; without
shaping, the inverse cam map, rounding to the position quantum (0.1 deg of disk by
default, half away from zero) and the forward cam map; then the rate limit and the
acceleration limit (with braking so the flap never passes a position limit). The
transport delay and the servo's interpolation are timing, applied by the closed loop.
"""

from __future__ import annotations

import math
from collections.abc import Callable

from cueing_bench.errors import AlgorithmError
from cueing_bench.model.plant import (
    LIMIT_ACCEL,
    LIMIT_ANGLE,
    LIMIT_RATE,
    GSeatPlant,
    drive_target_rad,
)
from cueing_bench.units import DEG

__all__ = ["FlapSimulator"]


def _braking_velocity_radps(room_rad: float, dt_s: float, accel_max: float) -> float:
    """Largest velocity [rad/s] toward a limit ``room_rad`` away from which the flap can
    still stop in time, decelerating by at most ``accel_max * dt_s`` per segment.

    With ``d = accel_max dt_s`` and ``n = floor(v / d)``, the distance covered by
    segments of velocity ``v, v - d, ..., v - n d`` is ``dt ((n+1) v - d n (n+1)/2)``,
    piecewise linear in ``v``; this inverts it.
    """
    if room_rad <= 0.0:
        return 0.0
    d = accel_max * dt_s
    n = math.floor((-1.0 + math.sqrt(1.0 + 8.0 * room_rad / (dt_s * d))) / 2.0)
    return (room_rad / dt_s + d * n * (n + 1) / 2.0) / (n + 1)



class FlapSimulator:
    """The moving flap of one run: state plus :meth:`advance` (SPEC section 3).

    Parameters
    ----------
    plant : GSeatPlant
        The (true) plant parameters it simulates.
    """

    __slots__ = ("_a_max", "_believed", "_level_q", "_q", "_quantise", "_rate", "_shape",
                 "_theta_max", "_true", "plant", "theta_rad", "velocity_radps")

    def __init__(self, plant: GSeatPlant) -> None:
        self.plant = plant
        lim = plant.limits
        self._theta_max = lim.theta_max_rad
        self._rate = lim.rate_max_radps
        self._a_max = lim.accel_max_radps2
        self._q = plant.disk_quantum_deg
        self._quantise: Callable[[float, float], float] = plant.cam.quantise_rad
        if plant.drive_cam is not None:  # SPEC 11.3: the drive inverts the design cam
            drive, true, q = plant.drive_cam, plant.cam, plant.disk_quantum_deg
            self._q = q if q is not None else 0.0  # the mapping runs without quantum too

            def mismatched(theta: float, _q: float) -> float:
                return drive_target_rad(theta, drive, true, q)
            self._quantise = mismatched
        self._shape = plant.drive_shaping
        self._level_q = plant.disk_quantum_deg  # None: no levels (shaping only clips)
        # the cam the drive believes (its levels) and the one that moves the flap
        self._believed = plant.drive_cam if plant.drive_cam is not None else plant.cam
        self._true = plant.cam
        self.theta_rad = 0.0
        self.velocity_radps = 0.0

    def reset(self, theta_rad: float = 0.0) -> None:
        """Return to rest at ``theta_rad`` (the neutral angle)."""
        self.theta_rad = float(theta_rad)
        self.velocity_radps = 0.0

    def advance(self, command_rad: float, dt_s: float) -> tuple[float, float, int]:
        """Move the flap over one control segment of ``dt_s`` toward ``command_rad``.

        Returns
        -------
        theta_end_rad : float
            Flap angle at the end of the segment [rad].
        velocity_radps : float
            Constant flap velocity over the segment [rad/s].
        flags : int
            OR of ``LIMIT_ANGLE``, ``LIMIT_RATE``, ``LIMIT_ACCEL`` that were active.

        Raises
        ------
        AlgorithmError
            The command is NaN or infinite.
        """
        if not math.isfinite(command_rad):
            raise AlgorithmError(f"non-finite flap command {command_rad!r} rad")
        theta_max = self._theta_max
        flags = 0
        target = min(max(command_rad, 0.0), theta_max)
        if target != command_rad:
            flags |= LIMIT_ANGLE
        if self._shape:
            target, shaped = self._shaped_target(target, dt_s)
            flags |= shaped
        elif self._q is not None:
            target = min(self._quantise(target, self._q), theta_max)
        theta = self.theta_rad
        v = (target - theta) / dt_s
        rate = self._rate
        if abs(v) > rate:
            v = math.copysign(rate, v)
            flags |= LIMIT_RATE
        a_max = self._a_max
        if a_max is not None:
            dv = a_max * dt_s
            v_prev = self.velocity_radps
            hi = min(v_prev + dv, rate,
                     _braking_velocity_radps(theta_max - theta, dt_s, a_max))
            lo = max(v_prev - dv, -rate, -_braking_velocity_radps(theta, dt_s, a_max))
            v_lim = max(lo, min(v, hi)) if lo <= hi else hi
            if v_lim != v:
                flags |= LIMIT_ACCEL
            v = v_lim
        theta_end = min(max(theta + v * dt_s, 0.0), theta_max)
        v = (theta_end - theta) / dt_s
        self.theta_rad = theta_end
        self.velocity_radps = v
        return theta_end, v, flags

    def _shaped_target(self, target_rad: float, dt_s: float) -> tuple[float, int]:
        """The drive's command shaping (SPEC 12.5) of a clamped target [rad]: the drive
        target and the limit flag of the clip (0 when the target was reachable).

        The target is clipped to ``[theta + v_lo dt, theta + v_hi dt]``, the angles the
        rate and acceleration limits reach in the next period from the drive's own
        (true) state. Of the two quantum levels around the clipped target (levels of the
        cam the drive believes) it commands the one whose limited motion ends nearest;
        when both are reachable that is the drive's own rounding, which is used (bit for
        bit the unshaped path). Without quantisation the clipped target is the command.
        """
        theta = self.theta_rad
        rate = self._rate
        v_lo, v_hi = -rate, rate
        a_max = self._a_max
        if a_max is not None:
            dv = a_max * dt_s
            v_prev = self.velocity_radps
            v_lo = max(v_lo, v_prev - dv)
            v_hi = min(v_hi, v_prev + dv)
        r_lo, r_hi = theta + v_lo * dt_s, theta + v_hi * dt_s
        flags = 0
        c = target_rad
        if c > r_hi:
            c, flags = r_hi, (LIMIT_RATE if v_hi == rate else LIMIT_ACCEL)
        elif c < r_lo:
            c, flags = r_lo, (LIMIT_RATE if v_lo == -rate else LIMIT_ACCEL)
        q = self._level_q
        if q is None:  # only the clip (through the drive's cam when it is mismatched)
            return (c if self._q is None else self._quantise(c, 0.0)), flags
        theta_max = self._theta_max
        believed = self._believed
        disk_max = believed.disk_max_deg
        k = math.floor(max(believed.flap_to_disk_deg(c / DEG), 0.0) / q)
        d_lo, d_hi = k * q, min((k + 1) * q, disk_max)
        lo = believed.disk_to_flap_deg(d_lo) * DEG
        hi = believed.disk_to_flap_deg(d_hi) * DEG
        if lo >= r_lo and hi <= r_hi:  # both reachable: the drive's own rounding
            return min(self._quantise(c, q), theta_max), flags
        e_lo = abs(min(max(lo, r_lo), r_hi) - c)
        e_hi = abs(min(max(hi, r_lo), r_hi) - c)
        if e_lo == e_hi:  # a tie: the drive's own rounding
            return min(self._quantise(c, q), theta_max), flags
        disk = d_lo if e_lo < e_hi else d_hi
        true = self._true
        return min(true.disk_to_flap_deg(min(disk, true.disk_max_deg)) * DEG, theta_max), flags
