"""Linear MPC cueing solved by OSQP directly (osqp-python 1.x), SPEC section 5.

The QP (see :mod:`algorithms._mpc`) is built once; each step only calls
``update(q=..., l=..., u=...)`` and ``solve()`` with warm start, and checks
``info.status_val``: anything but *solved* counts as a solver failure and the step falls
back to the previous plan's next move.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
import osqp

from algorithms._mpc import LinearMPC

__all__ = ["MPCOsqp"]


class MPCOsqp(LinearMPC):
    """Linear MPC on the shared design model through OSQP.

    Parameters
    ----------
    eps_abs, eps_rel : float
        OSQP absolute/relative tolerances (default 1e-6 / 1e-6).
    max_iter : int
        Iteration cap per solve (default 4000); hitting it is a solver failure.
    polish : bool
        OSQP solution polishing (default False: osqp 1.x prints a line per solve when
        polishing finds no active set, and the default tolerances already give a first
        move within 1e-6 of the exact optimum, see ``benchmarks/mpc_step.py``).
    rho : float
        Initial ADMM step size (default 10; adaptive).
    check_termination : int
        Iterations between convergence checks and rho updates (default 5).
    (plus the common MPC parameters of :class:`algorithms._mpc.LinearMPC`)
    """

    defaults: ClassVar[dict[str, Any]] = {
        **LinearMPC.defaults,
        "eps_abs": 1e-6,
        "eps_rel": 1e-6,
        "max_iter": 4000,
        "polish": False,
        "rho": 10.0,
        "check_termination": 5,
    }

    def setup_solver(self) -> None:
        mm = self.mpc
        self._solver = osqp.OSQP()
        self._solver.setup(
            P=mm.P, q=np.zeros(mm.P.shape[0]), A=mm.A, l=mm.l0.copy(), u=mm.u0.copy(),
            eps_abs=float(self.params["eps_abs"]), eps_rel=float(self.params["eps_rel"]),
            max_iter=int(self.params["max_iter"]), polishing=bool(self.params["polish"]),
            rho=float(self.params["rho"]),
            check_termination=int(self.params["check_termination"]),
            adaptive_rho_interval=int(self.params["check_termination"]),
            warm_starting=True, verbose=False)
        # the low-level solver object: the Python wrapper's update()/solve() add ~40 us of
        # argument checking per step (measured), the C calls below are the same solve
        self._core = self._solver._solver
        self._solved = int(osqp.SolverStatus.OSQP_SOLVED)
        self.iterations = 0
        self.last_status = ""

    def reset_solver(self) -> None:
        # a fresh solver: OSQP's adaptive rho and factorisation carry the history of every
        # earlier solve, so a warm-start reset alone is not a return to the initial state
        self.setup_solver()

    def solve(self, q: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> np.ndarray | None:
        core = self._core
        core.update_data_vec(q=q, l=lower, u=upper)
        core.solve()
        info = core.info
        self.iterations = info.iter
        if info.status_val != self._solved:
            self.last_status = info.status
            return None
        return core.solution.x
