"""Real-time evaluation of an LTI filter discretised once, with the command lead.

Algorithms that are linear filters from demand to flap angle (classical washout, LQR)
build a :class:`LeadFilter` in ``setup()`` and call :meth:`LeadFilter.step` in ``step()``:
preallocated arrays only, no allocation per call. The filter keeps a short history of its
states and inputs, so that a measured feedback sample (SPEC 11.1), which describes the
flap some periods back, can correct the state at the sample's time
(:meth:`LeadFilter.state_at`) and bring it forward with the inputs since
(:meth:`LeadFilter.replay_from`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from cueing_bench.model.history import HISTORY_PERIODS
from numpy.typing import NDArray

if TYPE_CHECKING:  # pragma: no cover
    import control as ct

__all__ = ["LeadFilter"]


class LeadFilter:
    """SISO continuous filter ``(A, B, C, D)`` run at ``dt_s`` with an output lead.

    At ``t_k`` with input ``u_k`` the filter returns its output predicted ``lead_s``
    ahead under a held input, ``C (e^{A L} x_k + Gamma(L) u_k) + D u_k`` (for
    ``L = dt_s`` and a strictly proper filter this is ``C (A_d x_k + B_d u_k)``; for
    ``L = 0`` it is ``C x_k + D u_k``), then updates the state by the exact
    zero-order-hold step ``x_{k+1} = A_d x_k + B_d u_k``. States keep the coordinates of
    ``sys`` (python-control's ZOH sampling does not transform them).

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
        Ad, Bd = zoh(sys, dt_s)
        AL, BL = zoh(sys, lead_s) if lead_s > 0 else (np.eye(n), np.zeros((n, 1)))
        self.n = n
        self.Ad = Ad
        self.Bd = Bd[:, 0].copy()
        self.C = C[0].copy()
        self.D = D
        self.c_lead = (C @ AL)[0].copy()
        self.d_lead = float((C @ BL)[0, 0]) + D
        self._X = np.zeros((HISTORY_PERIODS, n))
        self._U = np.zeros(HISTORY_PERIODS)
        self._bu = np.zeros(n)
        self.k = 0  # index of the next step

    @property
    def x(self) -> NDArray[np.float64]:
        """The current state ``x_k`` (a view)."""
        return self._X[self.k % HISTORY_PERIODS]

    def reset(self) -> None:
        """Zero the state and the history (filter at rest)."""
        self._X.fill(0.0)
        self._U.fill(0.0)
        self.k = 0

    def input_at(self, i: int) -> float:
        """The input given at step ``i`` (0 before the first step)."""
        return float(self._U[i % HISTORY_PERIODS]) if 0 <= i < self.k else 0.0

    def state_at(self, i: int) -> NDArray[np.float64]:
        """A writable view of the state ``x_i`` (``k - HISTORY_PERIODS < i <= k``)."""
        if not self.k - HISTORY_PERIODS < i <= self.k:
            raise ValueError(f"state x_{i} is not in the history (now k = {self.k})")
        return self._X[i % HISTORY_PERIODS]

    def replay_from(self, i: int) -> None:
        """Recompute ``x_(i+1) .. x_k`` from ``x_i`` with the inputs given since."""
        X, U, H = self._X, self._U, HISTORY_PERIODS
        for j in range(max(i, 0), self.k):
            nxt = X[(j + 1) % H]
            np.dot(self.Ad, X[j % H], out=nxt)
            np.multiply(self.Bd, U[j % H], out=self._bu)
            nxt += self._bu

    def step(self, u: float) -> float:
        """Return the lead-predicted output for input ``u`` and advance one period."""
        H = HISTORY_PERIODS
        i = self.k % H
        x = self._X[i]
        y = float(np.dot(self.c_lead, x)) + self.d_lead * u
        nxt = self._X[(i + 1) % H]
        np.dot(self.Ad, x, out=nxt)
        np.multiply(self.Bd, u, out=self._bu)
        nxt += self._bu
        self._U[i] = u
        self.k += 1
        return y


def zoh(sys: ct.StateSpace, h: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Exact zero-order-hold ``(A_d, B_d)`` over ``h`` seconds (python-control)."""
    import control as ct
    d = ct.sample_system(sys, h, method="zoh")
    return np.asarray(d.A, dtype=float), np.asarray(d.B, dtype=float)
