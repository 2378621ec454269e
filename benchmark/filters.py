"""Real-time evaluation of an LTI filter discretised once, with the command lead.

Algorithms that are linear filters from demand to flap angle (classical washout, LQR)
build a :class:`LeadFilter` in ``setup()`` and call :meth:`LeadFilter.step` in ``step()``:
preallocated arrays only, no allocation per call.
"""

from __future__ import annotations

import control as ct
import numpy as np

__all__ = ["LeadFilter"]


class LeadFilter:
    """SISO continuous filter ``(A, B, C, D)`` run at ``dt_s`` with an output lead.

    At ``t_k`` with input ``u_k`` the filter returns its output predicted ``lead_s``
    ahead under a held input, ``C (e^{A L} x_k + Gamma(L) u_k) + D u_k`` (for
    ``L = dt_s`` and a strictly proper filter this is ``C (A_d x_k + B_d u_k)``; for
    ``L = 0`` it is ``C x_k + D u_k``), then updates the state by the exact
    zero-order-hold step ``x_{k+1} = A_d x_k + B_d u_k``.

    Parameters
    ----------
    sys : control.StateSpace
        Continuous single-input single-output filter.
    dt_s : float
        Update period [s].
    lead_s : float
        Prediction horizon of the output [s], >= 0.
    """

    def __init__(self, sys: ct.StateSpace, dt_s: float, lead_s: float = 0.0) -> None:
        if sys.ninputs != 1 or sys.noutputs != 1 or not sys.isctime():
            raise ValueError("LeadFilter needs a continuous SISO state-space system")
        A = np.asarray(sys.A, dtype=float)
        C = np.asarray(sys.C, dtype=float)
        D = float(np.asarray(sys.D)[0, 0])
        n = A.shape[0]
        Ad, Bd = _zoh(sys, dt_s)
        AL, BL = _zoh(sys, lead_s) if lead_s > 0 else (np.eye(n), np.zeros((n, 1)))
        self.Ad = Ad
        self.Bd = Bd[:, 0].copy()
        self.c_lead = (C @ AL)[0].copy()
        self.d_lead = float((C @ BL)[0, 0]) + D
        self.x = np.zeros(n)
        self._ax = np.zeros(n)
        self._bu = np.zeros(n)

    def reset(self) -> None:
        """Zero the state (filter at rest)."""
        self.x.fill(0.0)

    def step(self, u: float) -> float:
        """Return the lead-predicted output for input ``u`` and advance one period."""
        y = float(np.dot(self.c_lead, self.x)) + self.d_lead * u
        np.dot(self.Ad, self.x, out=self._ax)
        np.multiply(self.Bd, u, out=self._bu)
        np.add(self._ax, self._bu, out=self.x)
        return y


def _zoh(sys: ct.StateSpace, h: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold ``(A_d, B_d)`` over ``h`` seconds (python-control)."""
    d = ct.sample_system(sys, h, method="zoh")
    return np.asarray(d.A, dtype=float), np.asarray(d.B, dtype=float)
