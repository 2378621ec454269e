"""The MPC's unconstrained twin: its terminal LQR gain, the same feedback, a clip, no QP.

SPEC 11.2: the DARE gain of the (unblocked) segment model at ``dt_s``, which is the
terminal gain of the MPCs at their defaults, run on the same discretisation and the same
state handling (:class:`cueing_bench.algorithms.mpc.linear.LinearMPC`: feedback, history,
command lead) with the plan's pre-stabilised decision fixed at zero, i.e. ``v = -K x``. It
is one row away from the MPCs: the difference between the two is what the constraints buy.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
from cueing_bench.algorithms.design import realtime_defaults
from cueing_bench.algorithms.mpc.backend import QPResult
from cueing_bench.algorithms.mpc.linear import LinearMPC
from cueing_bench.algorithms.mpc.qp import QPData

__all__ = ["MPCUnconstrained"]

_QP_ONLY = ("horizon", "prediction", "form", "contact", "blocking", "blocked_horizon_s",
            "variables", "mimo")


class _NoQP:
    """The twin solves no QP."""

    name = "none"

    def setup(self, qp: QPData) -> None:
        self.result = QPResult()

    def reset(self) -> None:
        """Nothing to forget."""

    def solve(self, q: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> QPResult:
        raise AssertionError("the unconstrained twin solves no QP")  # pragma: no cover


class MPCUnconstrained(LinearMPC):
    """Unconstrained twin of the linear MPC: ``v = -K x`` (DARE gain), feedback, clip.

    Parameters
    ----------
    model, Q, r1, r2, R, Q_sus, gamma_radps, pade_order, feedback
        As for the MPCs (:class:`~cueing_bench.algorithms.mpc.linear.LinearMPC`): the
        prediction model, the cost weights, the design model's options and the drive's
        position feedback (default True).
    """

    defaults: ClassVar[dict[str, Any]] = {k: v for k, v in LinearMPC.defaults.items()
                                          if k not in _QP_ONLY}
    #: SPEC 12.6, at 1 kHz: its own tune's best (the same trial as mpc_daqp's)
    preset_defaults, preset_defaults_source = realtime_defaults(
        "mpc_unconstrained", {"Q": 1715378.9738835057, "r1": 403.3982393377585,
                 "r2": 19736.8216735162,
                 "R": 0.0061467873490242434,
                 "Q_sus": 2.9479895782413643})
    #: no QP to couple the channels in: on the four-flap seat it runs per channel
    #: (cueing_bench.sim.per_channel.PerChannel: allocation and clip), like before
    channels: ClassVar[tuple[str, ...]] = ("heave",)
    seat_switch: ClassVar[str | None] = None

    def qp_options(self) -> dict[str, Any]:
        """A minimal horizon (the lead prediction only needs the first period or two) and
        the ``decay`` prediction, whose DARE gives the gain."""
        lead_periods = int(self.problem.command_lead_s / self.problem.dt_s + 1e-9)
        return {"horizon": max(2, lead_periods + 2), "prediction": "decay",
                "form": "condensed", "model": self.params["model"], "contact": False,
                "blocking": "none", "blocked_horizon_s": 1.0, "variables": "lqr"}

    def make_backend(self) -> _NoQP:
        return _NoQP()

    def setup(self) -> None:
        super().setup()
        mm = self.mpc
        # [theta at the lead time; first acceleration] = G2 @ [x; a; 1]
        z2 = np.zeros((2, 2))
        self._G2 = np.ascontiguousarray(np.hstack([np.vstack([mm.lead_x, mm.plan_x[0]]),
                                                   z2]))
        self._o2 = np.zeros(2)

    def step(self, demand: float, future: np.ndarray | None = None) -> float:
        row = self.current_state(demand)
        o2 = self._o2
        np.dot(self._G2, row, out=o2)
        return self.finish_step(float(o2[1]), float(o2[0]))

    def design(self) -> dict[str, Any]:
        mm = self.mpc
        return {
            "kind": "state_feedback",
            "model": mm.model.kind,
            "states": list(mm.model.state_labels),
            "K": [float(v) for v in mm.K.ravel()],
            "feedback": self._feedback,
        }
