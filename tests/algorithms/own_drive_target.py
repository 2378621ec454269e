"""Reference for the drive's shaping (SPEC 12.5): the MPCs' own drive target of the first
release, kept for the parity test only.

Until SPEC 12.5 the linear MPCs shaped their own commands (parameter ``drive_target``)
from their internal model of the flap; now the simulated drive shapes every algorithm's
commands from its true state. :class:`OwnTargetDaqp` is ``mpc_daqp`` with the old private
shaping, run on a problem with ``drive_shaping = false``; the test compares its scores with
``mpc_daqp`` under the drive's shaping.

The text below is the original module's.

The drive (SPEC section 3) does not move the flap to the commanded angle: it rounds the
target to its position quantum (through the cam, in disk units) and then moves toward
the rounded target within its rate and acceleration limits. A plan whose next angle lies
between two quantum levels is therefore not reproduced by commanding that angle: the
rounding goes to the nearer level, and from rest under the acceleration limit at 1 kHz
(one segment moves at most ``a_max dt^2`` = 1e-4 rad, under half a quantum) every
first move rounds to *no* motion, so a plan that respects the limits never starts.

:class:`DriveTarget` inverts that path with the design view's limits, cam and quantum
(information every algorithm has): of the two quantum levels around the planned angle
it commands the one whose limited motion ends nearest to the plan. Where no limit acts
that is the level the drive's own rounding picks; where one acts (an accelerating or
braking flap), a level beyond the plan, which the limit then stops exactly at the
planned angle.
"""

from __future__ import annotations

import math
from bisect import bisect_right
from typing import Any

from cueing_bench.algorithms.mpc_daqp import MPCDaqp

__all__ = ["DriveTarget", "OwnTargetDaqp"]

_DEG = math.pi / 180.0


class DriveTarget:
    """Choose the drive target for a planned flap angle one control period ahead.

    Parameters
    ----------
    problem : CueingProblem
        The design view (limits, cam, quantum, timing).
    """

    def __init__(self, problem: Any) -> None:
        plant = problem.plant
        lim = plant.limits
        self.theta_max = lim.theta_max_rad
        self._rate = lim.rate_max_radps
        self._a_max = lim.accel_max_radps2
        self._dt = problem.dt_s
        q = plant.disk_quantum_deg
        # the plan's next angle is the angle at the end of the next servo segment only for
        # an interpolating servo without extra delay (command lead = one period)
        self.active = q is not None and abs(problem.command_lead_s - problem.dt_s) < 1e-12
        self._levels: list[float] = []
        if q is not None:
            # every angle the drive can hold: the cam of each disk step, computed as the
            # plant's own quantiser computes it (bit for bit)
            cam = plant.cam
            n = math.floor(cam.disk_max_deg / q + 1e-9)
            disks = [k * q for k in range(n + 1)]
            if disks[-1] < cam.disk_max_deg:
                disks.append(cam.disk_max_deg)
            self._levels = sorted({min(cam.disk_to_flap_deg(d) * _DEG, self.theta_max)
                                   for d in disks})
        gaps = [b - a for a, b in zip(self._levels, self._levels[1:], strict=False)]
        self._gap = max(gaps) if gaps else 0.0

    def target(self, theta_plan: float, theta_now: float, v_prev: float) -> float:
        """The command for a plan that wants the flap at ``theta_plan`` one period from
        now, the flap being at ``theta_now`` having moved at ``v_prev`` over the last
        segment (the clipped plan when inactive)."""
        th = min(max(theta_plan, 0.0), self.theta_max)
        if not self.active:
            return th
        dt = self._dt
        v_lo, v_hi = -self._rate, self._rate
        a_max = self._a_max
        if a_max is not None:
            v_lo = max(v_lo, v_prev - a_max * dt)
            v_hi = min(v_hi, v_prev + a_max * dt)
        r_lo, r_hi = theta_now + v_lo * dt, theta_now + v_hi * dt
        gap = self._gap
        if r_lo <= th - gap and th + gap <= r_hi:
            return th  # both neighbouring levels reachable: the drive's rounding is best
        levels = self._levels
        i = bisect_right(levels, th)
        if i == 0 or i == len(levels):
            return th
        lo, hi = levels[i - 1], levels[i]
        if lo == th:
            return th
        e_lo = abs(min(max(lo, r_lo), r_hi) - th)
        e_hi = abs(min(max(hi, r_lo), r_hi) - th)
        if e_lo < e_hi:
            return lo
        if e_hi < e_lo:
            return hi
        return lo if th - lo < hi - th else hi  # a tie: the drive's own rounding


class OwnTargetDaqp(MPCDaqp):
    """``mpc_daqp`` commanding its own drive target (the first release's ``drive_target``)."""

    name = "mpc_daqp_own_target"

    def setup(self) -> None:
        super().setup()
        self._own = DriveTarget(self.problem)

    def finish_step(self, accel: float, theta: float) -> float:
        super().finish_step(accel, theta)
        k = self._step_index - 1  # the step just finished, as the original code saw it
        rows, i_th = self._rows, self._i_theta
        th_now = rows[k % len(rows)].item(i_th)
        v_prev = (th_now - rows[(k - 1) % len(rows)].item(i_th)) / self._dt if k else 0.0
        n0 = self._neutral
        return self._own.target(theta + n0, th_now + n0, v_prev)
