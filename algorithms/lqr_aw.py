"""``lqr_aw``: the LQR washout with a saturation-aware low gain (anti-windup baseline).

The LQR of section 5 puts a closed-loop pole near -3162 rad/s (``R = 1e-4``). Its flap
feedback then asks for the drive's acceleration limit ``a_max`` for any correction larger
than ``a_max / K_theta`` = 4 mrad, so wherever the limit binds the saturated high-gain
feedback on the flap's double integrator behaves like a relay and, at 1 kHz, falls into a
9 Hz limit cycle (issue 23; the drive's quantisation is not the cause).

``lqr_aw`` is the low-gain design of Lin and Saberi (semi-global stabilisation of a
linear system under input saturation, Systems & Control Letters 21, 1993): the control
weight is raised until the linear law stays inside the saturation over the set of states
it has to handle, so the loop does not wind up there. Here the rule bounds the position
feedback: the set is a position error up to the drive's *braking distance* ``d_b =
v_max^2 / (2 a_max)`` (36 mrad with the SPEC drive), and ``R`` is the smallest value not
below the given ``R`` whose CARE gain on the flap angle satisfies ``K_theta d_b <=
a_max``, i.e. ``K_theta <= 2 a_max^2 / v_max^2`` (found by bisection on ``log10 R``; the
result always meets the bound, and ``K_theta`` falls monotonically with ``R`` in every
case checked). The rate feedback is not bounded by it (``K_v v_max`` is about 11
``a_max`` at the result): a position error the drive cannot remove without braking
saturates the position feedback, a full-rate velocity error still saturates the rate
feedback, and the 1 kHz limit cycle, which lives in the position loop, is gone
(``reports/studies/limit_cycles.md``). On the four-flap seat each channel is designed on
its own view with the flap's full ``a_max``, although a pan flap carries heave and
lateral together. Everything else (feedback, history, command lead, clip, the four-flap
channels, each designed on its own channel view and limits) is :mod:`~cueing_bench.
algorithms.lqr`'s. Without an acceleration limit (``accel_max_radps2 = None``) nothing
saturates and ``lqr_aw`` is ``lqr``.

The rule uses only the problem's published drive limits (the same ``problem`` every
algorithm gets), no dataset; the design weight it chose is reported by ``design()``
(``R_design``).
"""

from __future__ import annotations

import math
from typing import Any, ClassVar

from cueing_bench.algorithms.design import DESIGN_TUNABLE, realtime_defaults, sustained_hz
from cueing_bench.algorithms.lqr import LQRWashout, design_lqr
from cueing_bench.errors import ConfigError
from cueing_bench.model.problem import CueingProblem
from cueing_bench.sim.algorithm import Tunable

__all__ = ["LQRAntiWindup", "low_gain_R", "theta_gain_limit"]

#: Bisection steps on log10 R (1e-12 decades of resolution over 12 decades).
_BISECTION_STEPS = 40
#: Decades above the given R searched for a low-enough gain before giving up.
_MAX_DECADES = 12


def theta_gain_limit(problem: CueingProblem) -> float | None:
    """Largest flap-angle gain ``K_theta`` [rad/s^2 per rad] whose feedback stays
    unsaturated over the drive's braking distance: ``2 a_max^2 / v_max^2``; None when the
    drive has no acceleration limit."""
    lim = problem.plant.limits
    if lim.accel_max_radps2 is None:
        return None
    return 2.0 * lim.accel_max_radps2 ** 2 / lim.rate_max_radps ** 2


def low_gain_R(problem: CueingProblem, p: dict[str, Any]) -> float:
    """The low-gain control weight of one channel: the smallest ``R >= p["R"]`` whose
    CARE gain on theta is at most :func:`theta_gain_limit` (``p["R"]`` itself without an
    acceleration limit).

    Raises
    ------
    ConfigError
        No ``R`` within 12 decades above the given one meets the limit.
    """
    k_max = theta_gain_limit(problem)
    r0 = p["R"]
    if k_max is None:
        return float(r0)
    model = problem.design_model(gamma_radps=p["gamma"], pade_order=p["pade_order"],
                                 sustained_hz=sustained_hz(p))

    def k_theta(log_r: float) -> float:
        d = design_lqr(model, p["Q"], p["r1"], p["r2"], 10.0 ** log_r, p["Q_sus"])
        return abs(float(d["K"][0, model.i_theta]))

    lo = math.log10(r0)
    if k_theta(lo) <= k_max:
        return float(r0)
    hi = lo + 1.0
    while True:
        try:
            if k_theta(hi) <= k_max:
                break
        except ConfigError as exc:  # the CARE fails far out: no low-gain design on the way
            raise ConfigError(f"lqr_aw: no R up to {10.0 ** hi:.3g} keeps the flap-angle "
                              f"gain below {k_max:.4g} (Q={p['Q']}, r1={p['r1']}, "
                              f"r2={p['r2']}; the CARE fails at R = {10.0 ** hi:.3g}: "
                              f"{exc})") from None
        if hi - math.log10(r0) >= _MAX_DECADES:
            raise ConfigError(f"lqr_aw: no R up to {10.0 ** hi:.3g} keeps the flap-angle "
                              f"gain below {k_max:.4g} (Q={p['Q']}, r1={p['r1']}, "
                              f"r2={p['r2']}); lower Q or raise r1")
        lo, hi = hi, hi + 1.0
    for _ in range(_BISECTION_STEPS):
        mid = 0.5 * (lo + hi)
        if k_theta(mid) > k_max:
            lo = mid
        else:
            hi = mid
    return float(10.0 ** hi)


class LQRAntiWindup(LQRWashout):
    """LQR washout with the low-gain weight of Lin and Saberi (see the module).

    Parameters
    ----------
    Q : float
        Weight on the sensed pressure error ``e`` (model units^-2), default 5.5e6.
    r1 : float
        Weight on the flap angle [1/rad^2], default 1.25e4.
    r2 : float
        Weight on the flap rate [s^2/rad^2], default 1e3.
    R : float
        Lower bound of the weight on the flap acceleration [s^4/rad^2], default 1e-4;
        the design raises it until ``K_theta <= 2 a_max^2 / v_max^2`` (``design()``
        reports the value used as ``R_design``).
    Q_sus : float
        Weight on the sustained force error [1/N^2] (SPEC 12.4), default 0.
    gamma_radps : float or None
        Shaping-filter break frequency of the demand model [rad/s]; None = the problem's.
    pade_order : int or None
        Pade order of the perception delay in the design model; None = the problem's.
    feedback : bool
        Close the loop on the drive's position feedback (default True), as ``lqr``.
    """

    variants: ClassVar[dict[str, dict[str, Any]]] = {}
    #: named, or in the realtime studies: the default run keeps its 2-minute budget
    in_default_run: ClassVar[bool] = False
    #: R is set by the low-gain rule from its lower bound; the other weights are tuned
    tunable: ClassVar[dict[str, Tunable]] = {k: v for k, v in DESIGN_TUNABLE.items()
                                             if k != "R"}

    #: SPEC 12.6, at 1 kHz (R stays the lower bound: the rule sets it)
    preset_defaults, preset_defaults_source = realtime_defaults(
        "lqr_aw", {"Q": 2208550.6204790934, "r1": 4075.314659592046,
                 "r2": 544.8578376843776,
                 "Q_sus": 1.3027001822224396})

    def channel_weights(self, view: CueingProblem, p: dict[str, Any]) -> dict[str, Any]:
        return {**p, "R": low_gain_R(view, p)}

    def design(self) -> dict[str, Any]:
        record = super().design()
        record["R_design"] = [float(c.R) for c in self._cores]
        record["theta_gain_limit"] = theta_gain_limit(self.problem)
        return record
