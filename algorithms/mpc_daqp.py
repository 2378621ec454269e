"""Linear MPC cueing solved by DAQP directly (a persistent ``daqp.Model``), SPEC section 5.

The condensed QP of :mod:`cueing_bench.algorithms.mpc.qp` is set up once in a ``daqp.Model`` (the
dense dual active-set solver: factorisation of the Hessian and the least-distance form of
the rows computed once). Each step only calls ``update(f, bupper, blower)`` and
``solve()``: the working set of the previous solve is kept, so a step whose active set
did not change takes one factorisation update; the answer is checked as for every
backend. ``mpc_qp`` (through qpsolvers) rebuilds the problem on every call and doubles its
rows; this is the fast path.
"""

from __future__ import annotations

from typing import Any, ClassVar

import daqp
import numpy as np
from cueing_bench.algorithms.mpc.backend import QPResult
from cueing_bench.algorithms.mpc.linear import LinearMPC
from cueing_bench.algorithms.mpc.qp import QPData
from cueing_bench.errors import ConfigError

__all__ = ["DaqpBackend", "MPCDaqp"]

#: DAQP exit flags (``daqp/include/constants.h``)
_EXITFLAGS = {1: "optimal", 2: "soft optimal", -1: "infeasible", -2: "cycling",
              -3: "unbounded", -4: "iteration limit", -5: "nonconvex",
              -6: "overdetermined initial active set"}


class DaqpBackend:
    """A persistent ``daqp.Model`` on the condensed QP (dense Hessian and rows).

    Parameters
    ----------
    iter_limit : int
        Active-set iterations per solve (DAQP's ``iter_limit``).
    primal_tol, dual_tol : float
        DAQP feasibility / optimality tolerances.
    """

    name = "daqp"
    #: ``solve_vector`` returns DAQP's own solution array (1-D, float64, C-contiguous,
    #: the QP's size) or None: the linear MPC's compiled step takes it unchecked
    solve_vector_contract = True

    def __init__(self, iter_limit: int = 1000, primal_tol: float = 1e-6,
                 dual_tol: float = 1e-12) -> None:
        self._settings = {"iter_limit": int(iter_limit), "primal_tol": float(primal_tol),
                          "dual_tol": float(dual_tol)}
        self.result = QPResult()

    def setup(self, qp: QPData) -> None:
        if qp.form != "condensed":
            raise ConfigError("mpc_daqp: the dense DAQP backend needs form='condensed'")
        P = qp.P.toarray()
        self._H = np.ascontiguousarray(P + np.triu(P, 1).T)
        self._A = np.ascontiguousarray(qp.A.toarray())
        self._m = self._A.shape[0]
        self._sense = np.zeros(self._m, dtype=np.int32)
        self._model = daqp.Model()
        self._lower0 = qp.l0.copy()
        self._upper0 = qp.u0.copy()
        self._zero = np.zeros(self._H.shape[0])
        self._build()

    def _build(self) -> None:
        flag, _ = self._model.setup(self._H, self._zero, self._A, self._upper0.copy(),
                                    self._lower0.copy(), self._sense.copy())
        if flag < 0:
            raise ConfigError(f"mpc_daqp: DAQP setup failed ({_EXITFLAGS.get(flag, flag)})")
        settings = self._model.settings
        settings.update(self._settings)
        self._model.settings = settings
        self._update = self._model.update
        self._solve = self._model.solve

    def reset(self) -> None:
        self._model = daqp.Model()  # forget the working set
        self._build()

    def solve_vector(self, q: np.ndarray, lower: np.ndarray,
                     upper: np.ndarray) -> np.ndarray | None:
        """:meth:`solve`'s solution alone (None when DAQP reports none), the same two
        DAQP calls without the result record: the linear MPC's timed step calls this
        (so a subclass that changes :meth:`solve` changes this too)."""
        self._update(f=q, bupper=upper, blower=lower)
        x, _, flag, _ = self._solve()
        return x if flag == 1 or flag == 2 else None

    def solve(self, q: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> QPResult:
        self._update(f=q, bupper=upper, blower=lower)
        x, _, flag, info = self._solve()
        r = self.result
        r.iterations = info["iterations"]
        if flag == 1 or flag == 2:
            r.found = True
            r.x = x
            r.status = _EXITFLAGS[flag]
        else:
            r.found = False
            r.x = None
            r.status = _EXITFLAGS.get(flag, str(flag))
        return r


class MPCDaqp(LinearMPC):
    """Linear MPC on the shared design model through a persistent DAQP model.

    Parameters
    ----------
    iter_limit : int
        DAQP active-set iterations per solve (default 1000); hitting it is a solver
        failure.
    (plus the common MPC parameters of
    :class:`cueing_bench.algorithms.mpc.linear.LinearMPC`; the form is always ``condensed``)
    """

    defaults: ClassVar[dict[str, Any]] = {
        **LinearMPC.defaults,
        "iter_limit": 1000,
    }

    def make_backend(self) -> DaqpBackend:
        limit = self.params["iter_limit"]
        if isinstance(limit, bool) or not (isinstance(limit, int) and limit >= 1):
            raise ConfigError(f"{self.algorithm_name()}: parameter iter_limit must be a "
                              f"positive integer, got {limit!r}")
        return DaqpBackend(iter_limit=limit)
