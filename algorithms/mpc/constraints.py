"""The hard constraints of the linear cueing MPC, each family stated once.

A family is a set of rows, each local to one decision block ``i``: a linear function of
the block's start state ``X_i``, its held flap acceleration ``a_i`` and its end state
``X_(i+1)``, with bounds (python-control's ``optimal.state_range_constraint`` idiom: one
description that any solver form assembles). :mod:`cueing_bench.algorithms.mpc.qp` substitutes the
prediction into them for the condensed form and maps them onto the decision columns for
the sparse form. Rows are divided by ``scale`` (a limit), so that the bounds and the
answer check are in fractions of a limit.

Families (the plant limits of SPEC section 3, plus two that keep the plan physical):

- ``theta``: the angle at each knot in ``[0, theta_max]``;
- ``segment_rate``: the segment velocity of each block's last period (a block ramps the
  velocity monotonically, so this bounds all of its periods) within the rate limit;
- ``segment_accel``: the held flap acceleration within the acceleration limit (it acts
  between consecutive servo segments, i.e. per period);
- ``contact``: the seat force at the end of each block's last period non-negative,
  ``theta_(i+1) + (c_s / k) w_(i+1) >= 0`` with ``w`` the flap rate there: the plan stays
  where the linear model is exact (the cushion in contact, SPEC section 3's floor);
- ``braking``: ``0 <= theta_N + c w_N <= theta_max`` with ``c = rate/accel + dt``: from
  the terminal state the flap can still stop inside its travel, which keeps the plan
  recursively feasible.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from cueing_bench.algorithms.mpc.model import AccelForm, FlapModel
from numpy.typing import NDArray

__all__ = ["ConstraintFamily", "constraint_families"]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class ConstraintFamily:
    """Rows ``lower <= (c_x0 @ X_i + c_u a_i + c_x1 @ X_(i+1)) / scale <= upper``.

    Attributes
    ----------
    name : str
        Family name (reported in the design as ``constraint_rows``).
    block : ndarray of int, shape (r,)
        Block ``i`` of each row.
    c_x0, c_x1 : ndarray, shape (r, n)
        Coefficients on the block's start and end state.
    c_u : ndarray, shape (r,)
        Coefficient on the block's acceleration.
    lower, upper : ndarray, shape (r,)
        Bounds, already divided by ``scale``.
    scale : float
        The limit the rows are divided by.
    """

    name: str
    block: NDArray[np.int64]
    c_x0: Array
    c_u: Array
    c_x1: Array
    lower: Array
    upper: Array
    scale: float

    @property
    def n_rows(self) -> int:
        """Number of rows."""
        return int(self.block.size)


def _family(name: str, blocks: list[int], n: int, scale: float,
            lower: Array | float, upper: Array | float, *, x0: Array | None = None,
            u: float = 0.0, x1: Array | None = None) -> ConstraintFamily:
    r = len(blocks)
    c_x0 = np.zeros((r, n)) if x0 is None else np.tile(x0, (r, 1))
    c_x1 = np.zeros((r, n)) if x1 is None else np.tile(x1, (r, 1))
    lo = np.broadcast_to(np.asarray(lower, dtype=float), (r,)) / scale
    hi = np.broadcast_to(np.asarray(upper, dtype=float), (r,)) / scale
    return ConstraintFamily(name, np.asarray(blocks, dtype=np.int64), c_x0 / scale,
                            np.full(r, u / scale), c_x1 / scale, lo.copy(), hi.copy(), scale)


def constraint_families(fm: FlapModel, af: AccelForm, lengths: tuple[int, ...],
                        limits: Any, contact_time_s: float | None, *,
                        neutral_rad: float = 0.0) -> list[ConstraintFamily]:
    """The constraint families of one horizon (see the module docstring).

    Parameters
    ----------
    fm, af : FlapModel, AccelForm
        The model and its acceleration form.
    lengths : tuple of int
        Periods per block.
    limits : FlapLimits
        The design view's limits.
    contact_time_s : float or None
        ``c_s / k`` [s] to add the ``contact`` rows, None for none.
    neutral_rad : float
        The flaps' neutral angle (``preload_deg``, SPEC 11.6) [rad]: the model's angle
        is then the deviation from it, and every row's bounds move by the row's angle
        coefficients times the neutral angle (the limits stay absolute).
    """
    N = len(lengths)
    n = fm.A_hold.shape[0]
    blocks = list(range(N))
    e_th = np.zeros(n)
    e_th[fm.i_theta] = 1.0
    e_w = np.zeros(n)
    e_w[fm.i_rate] = 1.0
    th_max, rate = limits.theta_max_rad, limits.rate_max_radps
    a_max = limits.accel_max_radps2
    fams: list[ConstraintFamily] = []
    # With the segment model's contact rows on one-period blocks, theta_(i+1) >= 0 follows
    # from them (by induction from theta_0 >= 0: v_i >= 0 keeps theta from falling,
    # v_i < 0 gives theta_(i+1) >= -(c_s/k) v_i > 0), so those angle rows only bound from
    # above: two rows active on the same knot make the QP degenerate.
    floor = np.zeros(N)
    if contact_time_s is not None and fm.kind == "segment":
        unit = np.asarray(lengths) == 1
        floor[unit] = -th_max
    fams.append(_family("theta", blocks, n, th_max, floor, th_max, x1=e_th))
    fams.append(_family("segment_rate", blocks, n, rate, -rate, rate, x1=af.v_end_x,
                        u=af.v_end_u))
    if contact_time_s is not None:
        tc = contact_time_s
        # force at the end of the block's last period: r (k theta + c_s w) with w the
        # segment velocity (segment model) or the rate state (zoh model) there
        w_x, w_u = (af.v_end_x, af.v_end_u) if fm.kind == "segment" else (e_w, 0.0)
        fams.append(_family("contact", blocks, n, th_max, 0.0, th_max + tc * rate,
                            x1=e_th + tc * w_x, u=tc * w_u))
    if a_max is not None:
        fams.append(_family("segment_accel", blocks, n, a_max, -a_max, a_max, u=1.0))
        c = rate / a_max + fm.dt_s
        fams.append(_family("braking", [N - 1], n, th_max, 0.0, th_max, x1=e_th + c * e_w))
    if neutral_rad:
        i_th = fm.i_theta
        for f in fams:
            shift = neutral_rad * (f.c_x0[:, i_th] + f.c_x1[:, i_th])
            f.lower[:] -= shift  # arrays of this build (the record is frozen)
            f.upper[:] -= shift
    return fams
