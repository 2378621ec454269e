"""The two unscored warm-up phases before t = 0 (SPEC 12.1): the flight is in progress
when the record starts.

Phase 1 (only with a preload, SPEC 11.6, this module's :func:`warm_up`): with
``preload_deg > 0`` the harness ramps every flap from rest at 0 to the preload, within
the plant's limits, and holds it: a linear command ramp over :data:`RAMP_S` seconds (at most
16.5 deg / 2 s = 0.14 rad/s, far inside the rate and acceleration limits), then the hold,
:data:`WARMUP_S` seconds in all. The drive holds its (quantised) target exactly, so the
flap ends the warm-up at rest at ``plant.quantise_rad(preload)``; that angle is the run's
neutral angle and its force the static seat load that seat forces are deviations from.
Algorithms see no demand during phase 1 and start (``reset()``) at the preload.

Phase 2 (always, run by :func:`cueing_bench.sim.loop.run_closed_loop`): after
``reset()``, :data:`SETTLE_S` seconds of closed loop as usual with the demand held at the
dataset's first sample; plant, servo, quantiser and algorithm states carry over to t = 0,
and the perception models run through it from steady state. The frame, the timing and
the scores cover t >= 0 only.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from cueing_bench.model import flap_kernel
from cueing_bench.model.flap_drive import FlapSimulator
from cueing_bench.model.plant import GSeatPlant
from numpy.typing import NDArray

__all__ = ["RAMP_S", "SETTLE_S", "WARMUP_S", "warm_up", "warm_up_packed"]

#: Length of phase 2 of the warm-up [s] (SPEC 12.1: W = 5 s of closed loop at u(0)).
SETTLE_S = 5.0
#: Length of phase 1 of the warm-up (the preload ramp and hold) [s].
WARMUP_S = 5.0
#: Length of its ramp [s]; the rest holds the preload (the perception model's transient
#: decays by a factor of about exp(-6 s^-1 x 3 s) = 1e-8 before t = 0).
RAMP_S = 2.0


def warm_up(sim: FlapSimulator, preload_rad: float, dt_s: float, *,
            duration_s: float = WARMUP_S, ramp_s: float = RAMP_S) -> float:
    """Drive ``sim`` from rest at 0 to rest at the preload; return the flap angle [rad].

    Parameters
    ----------
    sim : FlapSimulator
        The run's flap (reset to 0 first).
    preload_rad : float
        The preload (neutral angle) [rad]; 0 leaves the flap at rest at 0.
    dt_s : float
        Control period [s]: one command per period, through the plant's limits.
    duration_s, ramp_s : float
        Length of the warm-up and of its ramp [s].

    Returns
    -------
    float
        The angle the flap rests at [rad]: the quantised target the drive holds.
    """
    sim.reset(0.0)
    if preload_rad == 0.0:
        return 0.0
    for command in _ramp(preload_rad, dt_s, duration_s, ramp_s):
        sim.advance(command, dt_s)
    held = _held_rad(sim.plant, preload_rad)
    sim.reset(held)  # at rest: the drive holds its target exactly (not within round-off)
    return held


def warm_up_packed(packed: NDArray[np.float64], plants: Sequence[GSeatPlant],
                   preload_rad: float, dt_s: float, *, duration_s: float = WARMUP_S,
                   ramp_s: float = RAMP_S) -> NDArray[np.float64]:
    """:func:`warm_up` of every flap at once, the drive being the compiled kernel of
    ``packed`` (:func:`~cueing_bench.model.flap_kernel.pack_plant` of ``plants``, the
    closed loop's): the same ramp and hold, the same rest angles [rad]."""
    nf = len(plants)
    if preload_rad == 0.0:
        return np.zeros(nf)
    ramp = _ramp(preload_rad, dt_s, duration_s, ramp_s)
    run = flap_kernel.run_buffer(packed, len(ramp), np.zeros(nf), 1)
    for command in ramp:
        run.commands[:] = command
        flap_kernel.step_all(run.buf)
    return np.array([_held_rad(p, preload_rad) for p in plants])


def _ramp(preload_rad: float, dt_s: float, duration_s: float, ramp_s: float) -> list[float]:
    """Phase 1's commands [rad], one per control period: the ramp, then the hold."""
    n = max(1, round(duration_s / dt_s))
    n_ramp = max(1, min(n, round(ramp_s / dt_s)))
    return [preload_rad * min(1.0, (k + 1) / n_ramp) for k in range(n)]


def _held_rad(plant: GSeatPlant, preload_rad: float) -> float:
    """The angle the drive holds for the preload [rad]: its quantised target."""
    theta_max = plant.limits.theta_max_rad
    return min(plant.quantise_rad(min(max(preload_rad, 0.0), theta_max)), theta_max)
