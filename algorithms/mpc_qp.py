"""Linear MPC cueing through any QP solver that ``qpsolvers`` knows (SPEC section 5).

The QP of :mod:`algorithms._mpc` is handed to ``qpsolvers.solve_problem`` with the backend
named by ``solver`` (``daqp``, ``clarabel``, ``osqp``, ``proxqp``, ``highs``, ... whatever
is installed). Dense solvers get dense matrices and sparse ones CSC, both built once;
``Solution.found`` and the base class's feasibility check decide whether a step failed.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
import qpsolvers
import scipy.sparse as sp

from algorithms._mpc import LinearMPC
from benchmark.errors import ConfigError

__all__ = ["MPCQpsolvers"]


class MPCQpsolvers(LinearMPC):
    """Linear MPC on the shared design model through qpsolvers.

    Parameters
    ----------
    solver : str
        qpsolvers backend (default ``daqp``); must be installed.
    solver_options : dict
        Extra keyword arguments for the backend (tolerances, iteration caps).
    (plus the common MPC parameters of :class:`algorithms._mpc.LinearMPC`)
    """

    defaults: ClassVar[dict[str, Any]] = {
        **LinearMPC.defaults,
        "solver": "daqp",
        "solver_options": {},
    }

    def setup_solver(self) -> None:
        name = self.params["solver"]
        if name not in qpsolvers.available_solvers:
            raise ConfigError(f"{self.algorithm_name()}: parameter solver {name!r} is not "
                              f"installed; available: {', '.join(qpsolvers.available_solvers)}")
        opts = self.params["solver_options"]
        if not isinstance(opts, dict):
            raise ConfigError(f"{self.algorithm_name()}: parameter solver_options must be a "
                              "table of backend options")
        mm = self.mpc
        P = mm.P + sp.triu(mm.P, k=1).T  # qpsolvers wants the full symmetric matrix
        dense = name in qpsolvers.dense_solvers and name not in qpsolvers.sparse_solvers
        self._P = P.toarray() if dense else P.tocsc()
        A = mm.A
        G = sp.vstack([A, -A]).tocsc()
        self._G = G.toarray() if dense else G
        self._h = np.zeros(2 * A.shape[0])
        self._m = A.shape[0]
        self._opts = dict(opts)
        self._name = name
        self._problem = qpsolvers.Problem(self._P, np.zeros(P.shape[0]), self._G, self._h)

    def solve(self, q: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> np.ndarray | None:
        h = self._h
        h[: self._m] = upper
        np.negative(lower, out=h[self._m:])
        prob = self._problem
        prob.q = q
        prob.h = h
        try:
            sol = qpsolvers.solve_problem(prob, solver=self._name, **self._opts)
        except Exception:  # a backend error is a failed step, handled by the fallback
            return None
        if not sol.found or sol.x is None:
            return None
        return np.asarray(sol.x)
