"""Linear MPC cueing solved by OSQP directly (osqp-python 1.x), SPEC section 5.

The QP (see :mod:`cueing_bench.algorithms.mpc.qp`) is built once; each step only calls
``update(q=..., l=..., u=...)`` and ``solve()`` and checks ``info.status_val``: anything
but *solved* counts as a solver failure and the step falls back to the previous plan's
next move.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
import osqp
import scipy.sparse as sp
from cueing_bench.algorithms.mpc.backend import QPResult
from cueing_bench.algorithms.mpc.linear import LinearMPC
from cueing_bench.algorithms.mpc.qp import QPData
from cueing_bench.errors import ConfigError

__all__ = ["MPCOsqp", "OsqpBackend", "shifted_warm_start"]


def shifted_warm_start(qp: QPData, x: np.ndarray, y: np.ndarray, xs: np.ndarray,
                       ys: np.ndarray, row_kept: np.ndarray) -> None:
    """The receding horizon's guess for the next QP, written into ``xs`` and ``ys``: the
    primal ``x`` and dual ``y`` moved one block ahead. ``row_kept`` is 1.0 where a row has
    a successor (``qp.successor_row >= 0``) and 0.0 elsewhere, precomputed by the
    caller; a variable or row without a successor starts at 0."""
    np.take(x, qp.successor_z, out=xs)  # -1 (no successor) reads the last entry ...
    xs *= qp.z_ratio  # ... which its ratio 0 clears
    np.take(y, qp.successor_row, out=ys)
    ys *= row_kept


class OsqpBackend:
    """OSQP on either QP form, warm-started from the previous answer.

    Parameters
    ----------
    settings : dict
        OSQP settings (``eps_abs``, ``eps_rel``, ``max_iter``, ``rho``, ...).
    warm_start : str
        ``shifted`` (primal and dual from the previous plan moved one block ahead, the
        receding horizon's own guess), ``previous`` (OSQP's default: the last answer as
        it is) or ``none``.
    row_scaling : bool
        Divide each row ``a_r`` by its norm in the metric of the Hessian,
        ``sqrt(a_r' P^-1 a_r)``, before OSQP's own (Ruiz) equilibration: ADMM's single
        step size then suits every row alike. The solution is unchanged. Condensed form
        only (the sparse form's Hessian is singular).
    """

    name = "osqp"

    def __init__(self, settings: dict[str, Any], warm_start: str = "shifted",
                 row_scaling: bool = False) -> None:
        if warm_start not in ("shifted", "previous", "none"):
            raise ConfigError(f"mpc_osqp: parameter warm_start must be shifted, previous or "
                              f"none, got {warm_start!r}")
        self._settings = dict(settings)
        self._mode = warm_start
        self._row_scaling = row_scaling
        self.result = QPResult()

    def setup(self, qp: QPData) -> None:
        m = qp.A.shape[0]
        if self._row_scaling and qp.form == "condensed":  # the sparse P is singular
            Pd = qp.P.toarray()
            H = Pd + np.triu(Pd, 1).T
            Ad = qp.A.toarray()
            norms = np.sqrt(np.einsum("ij,ij->i", Ad @ np.linalg.inv(H), Ad))
            D = np.where(norms > 0, 1.0 / np.where(norms > 0, norms, 1.0), 1.0)
        else:
            D = np.ones(m)
        self._D = D
        self._ls = np.zeros(m)
        self._us = np.zeros(m)
        self._qp = qp
        self._A_scaled = sp.csc_matrix(sp.diags(D) @ qp.A)
        self._row_kept = (qp.successor_row >= 0).astype(float)
        nz = qp.P.shape[0]
        self._xs = np.zeros(nz)
        self._ys = np.zeros(m)
        self._solved = int(osqp.SolverStatus.OSQP_SOLVED)
        self._build()

    def _build(self) -> None:
        qp, D = self._qp, self._D
        self._solver = osqp.OSQP()
        self._solver.setup(P=qp.P, q=np.zeros(qp.P.shape[0]), A=self._A_scaled,
                           l=qp.l0 * D, u=qp.u0 * D, warm_starting=self._mode != "none",
                           verbose=False, **self._settings)
        # the low-level solver object: the Python wrapper's update()/solve() add argument
        # checking to every step (reports/studies/mpc_step.md); the C calls below are the
        # same solve
        self._core = self._solver._solver

    def reset(self) -> None:
        """A fresh solver: OSQP's adaptive rho and factorisation carry the history of
        every earlier solve, so a zero warm start alone is not a return to the start."""
        self._build()

    def _shift(self) -> None:
        """Warm start of the next solve: this answer moved one block ahead."""
        sol = self._core.solution
        shifted_warm_start(self._qp, sol.x, sol.y, self._xs, self._ys, self._row_kept)
        self._core.warm_start(self._xs, self._ys)

    def solve(self, q: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> QPResult:
        core = self._core
        ls, us = self._ls, self._us
        np.multiply(lower, self._D, out=ls)
        np.multiply(upper, self._D, out=us)
        core.update_data_vec(q=q, l=ls, u=us)
        core.solve()
        info = core.info
        r = self.result
        r.iterations = info.iter
        r.found = info.status_val == self._solved
        r.status = info.status
        if not r.found:
            r.x = None
        elif self._mode == "shifted":
            r.x = core.solution.x.copy()  # before the warm start of the next solve
            self._shift()
        else:
            r.x = core.solution.x
        return r


class MPCOsqp(LinearMPC):
    """Linear MPC on the shared design model through OSQP.

    Parameters
    ----------
    eps_abs, eps_rel : float
        OSQP absolute/relative tolerances (default 1e-6 / 1e-6).
    max_iter : int
        Iteration cap per solve (default 4000); hitting it is a solver failure.
    polish : bool
        OSQP solution polishing (default False).
    rho : float
        Initial ADMM step size (default 1; adaptive, so the start matters little:
        ``reports/studies/osqp_conditioning.md``).
    check_termination : int
        Iterations between convergence checks and rho updates (default 5).
    warm_start : str
        ``shifted`` (default), ``previous`` or ``none``, see :class:`OsqpBackend`.
    row_scaling : bool
        Equilibrate the rows in the Hessian's metric before OSQP's own scaling (default
        False: it helps at 100 Hz but hurts the blocked 1 kHz QP and loosens its
        feasibility, ``reports/studies/osqp_conditioning.md``), see :class:`OsqpBackend`.
    (plus the common MPC parameters of :class:`cueing_bench.algorithms.mpc.linear.LinearMPC`; here
    ``variables='auto'`` means ``contact`` when the contact rows are on: on every
    built-in dataset ADMM needs far fewer iterations with them, see
    ``reports/studies/mpc_step.md``)
    """

    preferred_variables = "contact"
    #: the same QP as mpc_daqp at a multiple of its per-step time
    #: (``reports/studies/mpc_step.md``): runs when named, out of the default run, whose
    #: wall time it alone would dominate
    in_default_run: ClassVar[bool] = False

    defaults: ClassVar[dict[str, Any]] = {
        **LinearMPC.defaults,
        "eps_abs": 1e-6,
        "eps_rel": 1e-6,
        "max_iter": 4000,
        "polish": False,
        "rho": 1.0,
        "check_termination": 5,
        "warm_start": "shifted",
        "row_scaling": False,
    }

    @property
    def _solver(self) -> osqp.OSQP:
        """The ``osqp.OSQP`` object (for tests that change its settings)."""
        return self.backend._solver  # type: ignore[attr-defined]

    def make_backend(self) -> OsqpBackend:
        ct = int(self.params["check_termination"])
        settings = {
            "eps_abs": self._param_float("eps_abs", strictly_positive=True),
            "eps_rel": self._param_float("eps_rel", minimum=0.0),
            "max_iter": int(self.params["max_iter"]),
            "polishing": self._param_bool("polish"),
            "rho": self._param_float("rho", strictly_positive=True),
            "check_termination": ct,
            "adaptive_rho_interval": ct,
        }
        return OsqpBackend(settings, str(self.params["warm_start"]),
                           self._param_bool("row_scaling"))
