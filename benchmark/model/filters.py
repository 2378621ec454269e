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

from typing import TYPE_CHECKING, Any

import numpy as np
from cueing_bench.model import packed
from cueing_bench.model.filter_kernel import entries, filter_buffer, filter_views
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
        self.C = C[0].copy()
        self.D = D
        self.d_lead = float((C @ BL)[0, 0]) + D
        # matrices and history in one buffer, stepped by compiled code (the same numpy
        # operations: bit-identical to step_numpy); the attributes are views of it
        self._buf = filter_buffer(Ad, Bd[:, 0], (C @ AL)[0], self.d_lead, HISTORY_PERIODS)
        self._bind()
        self.k = 0  # index of the next step

    def _bind(self) -> None:
        self.Ad, self.Bd, self.c_lead, self._X, self._U = filter_views(self._buf)
        self._address = packed.address_of(self._buf)
        kernels = entries()
        self._kstep, self._kreplay = kernels["lead"], kernels["replay"]

    def __getstate__(self) -> dict[str, Any]:
        """Pickled and deep-copied without the views (rebuilt on the new buffer)."""
        state = self.__dict__.copy()
        for name in ("Ad", "Bd", "c_lead", "_X", "_U", "_address", "_kstep", "_kreplay"):
            state.pop(name, None)
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._bind()

    @property
    def address(self) -> int:
        """The data address of the filter's buffer (valid while the filter lives), for
        :func:`~cueing_bench.model.filter_kernel.lqr_step_at`."""
        return self._address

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
        self._kreplay(self._address, i, self.k)

    def step(self, u: float) -> float:
        """Return the lead-predicted output for input ``u`` and advance one period."""
        y = self._kstep(self._address, self.k, u)
        self.k += 1
        return y

    def replay_from_numpy(self, i: int) -> None:
        """:meth:`replay_from` in numpy (the reference the compiled step reproduces)."""
        X, U, H = self._X, self._U, HISTORY_PERIODS
        bu = np.empty(self.n)
        for j in range(max(i, 0), self.k):
            nxt = X[(j + 1) % H]
            np.dot(self.Ad, X[j % H], out=nxt)
            np.multiply(self.Bd, U[j % H], out=bu)
            nxt += bu

    def step_numpy(self, u: float) -> float:
        """:meth:`step` in numpy (the reference the compiled step reproduces)."""
        H = HISTORY_PERIODS
        i = self.k % H
        x = self._X[i]
        y = float(np.dot(self.c_lead, x)) + self.d_lead * u
        nxt = self._X[(i + 1) % H]
        np.dot(self.Ad, x, out=nxt)
        nxt += np.multiply(self.Bd, u)
        self._U[i] = u
        self.k += 1
        return y


def zoh(sys: ct.StateSpace, h: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Exact zero-order-hold ``(A_d, B_d)`` over ``h`` seconds (python-control)."""
    import control as ct
    d = ct.sample_system(sys, h, method="zoh")
    return np.asarray(d.A, dtype=float), np.asarray(d.B, dtype=float)
