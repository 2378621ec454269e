"""Exact sensed pressure of a cushion patch driven by a flap (SPEC sections 6 and 11.6).

The flap angle is sampled at ``h_s`` and moves linearly between samples, so the patch force
``r (k theta + c_s theta_dot)`` (:meth:`~cueing_bench.model.plant.CushionParams.force_raw_N`)
is affine inside each sample; the contact-loss floor ``max(0, F)`` is applied exactly
inside each sample by the perception model, and the pressure is taken relative to the
patch's force at rest at the neutral angle (the preload). The closed loop and the scoring
(the cross-scored perception model) both use these functions.
"""

from __future__ import annotations

import numpy as np
from cueing_bench.model.exact import AffineSegments, hold_segments
from cueing_bench.model.perception import PerceptionModel
from cueing_bench.model.plant import CushionParams
from numpy.typing import NDArray

__all__ = ["flap_rate_radps", "model_column", "patch_sensed", "sensed_relative"]


def model_column(base: str, model: str) -> str:
    """Time-series column of a sensed signal under another perception model than the
    problem's (``sensed_seat``, ``gum_1s`` -> ``sensed_seat__gum_1s``)."""
    return f"{base}__{model}"


def flap_rate_radps(theta_rad: NDArray[np.float64], h_s: float) -> NDArray[np.float64]:
    """Rate [rad/s] of each linear segment of a flap angle sampled at ``h_s`` [s]
    (``(theta[i + 1] - theta[i]) / h_s``; 0 for the last sample, which holds)."""
    theta_dot = np.empty_like(theta_rad)
    theta_dot[:-1] = np.diff(theta_rad) / h_s
    theta_dot[-1:] = 0.0
    return theta_dot


def sensed_relative(perception: PerceptionModel, seat: AffineSegments,
                    reference_N: float) -> NDArray[np.float64]:
    """Exact sensed pressure of the floored seat force ``max(0, F)`` relative to a constant
    reference force: ``P(max(0, F) - F_ref)`` with the perception model at steady state at
    ``F_ref`` at t = 0 (SPEC 11.6: the preload's force is the t = 0 reference). Computed
    as ``P(max(0, F)) - P(F_ref)`` from rest (the model is linear); ``F_ref = 0`` is the
    plain floored response."""
    y = perception.sensed(seat, floor_zero=True)
    if reference_N != 0.0:
        y = y - perception.sensed(hold_segments(np.full(seat.start.size, reference_N),
                                                seat.h_s))
    return np.asarray(y)


def patch_sensed(perception: PerceptionModel, cushion: CushionParams,
                 theta_rad: NDArray[np.float64], theta_dot_radps: NDArray[np.float64],
                 h_s: float, neutral_rad: float) -> NDArray[np.float64]:
    """Exact sensed pressure of one cushion patch whose flap follows ``theta_rad`` with
    segment rates ``theta_dot_radps`` (sampled at ``h_s`` [s]), relative to its force at
    rest at ``neutral_rad`` [rad]."""
    seg = cushion.force_segments(theta_rad, theta_dot_radps, h_s)
    return sensed_relative(perception, seg, cushion.rest_force_N(neutral_rad))
