"""Linear MPC cueing through any QP solver that ``qpsolvers`` knows (SPEC section 5).

The QP of :mod:`cueing_bench.algorithms.mpc.qp` is handed to ``qpsolvers.solve_problem`` with the
backend named by ``solver`` (``daqp``, ``clarabel``, ``osqp``, ``proxqp``, ``highs``, ...
whatever is installed). Dense solvers get dense matrices and sparse ones CSC, both built
once; ``Solution.found`` and the base class's feasibility check decide whether a step
failed. qpsolvers sets the problem up anew on every call and states the two-sided rows
as ``G = [A; -A]``: this is the any-solver path, not the fast one (``mpc_daqp``).
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
import qpsolvers
import scipy.sparse as sp
from cueing_bench.algorithms.mpc.backend import QPResult
from cueing_bench.algorithms.mpc.linear import LinearMPC
from cueing_bench.algorithms.mpc.qp import QPData
from cueing_bench.errors import ConfigError

__all__ = ["MPCQpsolvers", "QpsolversBackend"]


class QpsolversBackend:
    """``qpsolvers.solve_problem`` with a named backend.

    Parameters
    ----------
    solver : str
        An installed qpsolvers backend.
    options : dict
        Extra keyword arguments for the backend (tolerances, iteration caps).
    """

    def __init__(self, solver: str, options: dict[str, Any]) -> None:
        self.name = f"qpsolvers:{solver}"
        self._solver = solver
        self._opts = dict(options)
        self.result = QPResult()

    def setup(self, qp: QPData) -> None:
        P = qp.P + sp.triu(qp.P, k=1).T  # qpsolvers wants the full symmetric matrix
        name = self._solver
        dense = name in qpsolvers.dense_solvers and name not in qpsolvers.sparse_solvers
        Pf = P.toarray() if dense else P.tocsc()
        G = sp.vstack([qp.A, -qp.A]).tocsc()
        self._h = np.zeros(2 * qp.A.shape[0])
        self._m = qp.A.shape[0]
        self._problem = qpsolvers.Problem(Pf, np.zeros(P.shape[0]),
                                          G.toarray() if dense else G, self._h)

    def reset(self) -> None:
        """qpsolvers keeps no state between calls."""

    def solve(self, q: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> QPResult:
        h = self._h
        h[: self._m] = upper
        np.negative(lower, out=h[self._m:])
        prob = self._problem
        prob.q = q
        prob.h = h
        r = self.result
        try:
            sol = qpsolvers.solve_problem(prob, solver=self._solver, **self._opts)
        except Exception as exc:  # a backend error is a failed step, handled by the fallback
            r.found, r.x, r.iterations, r.status = False, None, 0, type(exc).__name__
            return r
        r.found = bool(sol.found) and sol.x is not None
        r.x = np.asarray(sol.x) if r.found else None
        extras = sol.extras if isinstance(sol.extras, dict) else {}
        iters = extras.get("iterations", extras.get("iter", 0))
        r.iterations = int(iters) if isinstance(iters, (int, np.integer)) else 0
        r.status = "found" if r.found else "not found"
        return r


class MPCQpsolvers(LinearMPC):
    """Linear MPC on the shared design model through qpsolvers.

    Parameters
    ----------
    solver : str
        qpsolvers backend (default ``daqp``); must be installed.
    solver_options : dict
        Extra keyword arguments for the backend (tolerances, iteration caps).
    (plus the common MPC parameters of :class:`cueing_bench.algorithms.mpc.linear.LinearMPC`)
    """

    #: the same QP as mpc_daqp through another solver (equal scores, the per-step time
    #: is compared in ``studies/mpc_step.py``): runs when named, out of the default run,
    #: which must stay under 2 minutes on the v2 suite (issue 23)
    in_default_run: ClassVar[bool] = False

    defaults: ClassVar[dict[str, Any]] = {
        **LinearMPC.defaults,
        "solver": "daqp",
        "solver_options": {},
    }

    def make_backend(self) -> QpsolversBackend:
        name = self.params["solver"]
        if name not in qpsolvers.available_solvers:
            raise ConfigError(f"{self.algorithm_name()}: parameter solver {name!r} is not "
                              f"installed; available: {', '.join(qpsolvers.available_solvers)}")
        opts = self.params["solver_options"]
        if not isinstance(opts, dict):
            raise ConfigError(f"{self.algorithm_name()}: parameter solver_options must be a "
                              "table of backend options")
        return QpsolversBackend(name, opts)
