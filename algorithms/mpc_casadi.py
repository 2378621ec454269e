"""Linear MPC cueing through CasADi's QP interface ``casadi.conic`` (SPEC section 5).

The QP of :mod:`cueing_bench.algorithms.mpc.qp` is handed to ``casadi.conic`` once (its Hessian and
row matrix are constants of the built solver); per step only the numeric vectors change
and the previous primal and dual answer warm-start the next. The plugin is a parameter:
``daqp`` (default: the dense active-set solver), ``qpoases`` (CasADi's classic choice),
``osqp``, ``proxqp`` (``hpipm`` needs an optimal-control structure this dense QP does not
have; ``qrqp`` hits its iteration cap on it). The nonlinear CasADi MPC is its own algorithm,
:mod:`cueing_bench.algorithms.mpc_casadi_nl`.
"""

from __future__ import annotations

import contextlib
from typing import Any, ClassVar

import casadi
import numpy as np
import scipy.sparse as sp
from cueing_bench.algorithms.mpc.backend import QPResult, quiet_c_stdout
from cueing_bench.algorithms.mpc.linear import LinearMPC
from cueing_bench.algorithms.mpc.qp import QPData
from cueing_bench.errors import ConfigError

__all__ = ["PLUGINS", "CasadiConicBackend", "MPCCasadi"]

#: conic plugins this backend configures (when CasADi has them)
PLUGINS = ("daqp", "qpoases", "osqp", "proxqp")


def _plugin_options(name: str, max_iter: int | None) -> dict[str, Any]:
    # a failed solve raises from the buffer's evaluation: the answer's status is then read
    # from stats(), never on a successful step (see CasadiConicBackend.solve)
    opts: dict[str, Any] = {"error_on_fail": True}
    if name == "qpoases":
        opts.update({"printLevel": "none", "nWSR": int(max_iter or 1000), "sparse": False})
    elif name == "osqp":
        opts.update({"warm_start_primal": True, "warm_start_dual": True,
                     "osqp": {"verbose": False, "eps_abs": 1e-6, "eps_rel": 1e-6,
                              "max_iter": int(max_iter or 4000), "polish": False}})
    elif name == "daqp":
        opts.update({"daqp": {"iter_limit": int(max_iter or 1000)}})
    elif name == "proxqp":
        opts.update({"proxqp": {"max_iter": int(max_iter or 10000), "eps_abs": 1e-9}})
    return opts


class CasadiConicBackend:
    """``casadi.conic`` with a named plugin, built once, warm-started.

    Parameters
    ----------
    plugin : str
        One of :data:`PLUGINS` that CasADi has.
    max_iter : int or None
        Iteration cap of the plugin (None: its default above).
    """

    def __init__(self, plugin: str, max_iter: int | None = None) -> None:
        if plugin not in PLUGINS or not casadi.has_conic(plugin):
            have = [p for p in PLUGINS if casadi.has_conic(p)]
            raise ConfigError(f"mpc_casadi: parameter qp_solver must be one of "
                              f"{', '.join(have)}, got {plugin!r}")
        self.name = f"casadi:{plugin}"
        self._plugin = plugin
        self._opts = _plugin_options(plugin, max_iter)
        self.result = QPResult()

    def setup(self, qp: QPData) -> None:
        P = qp.P + sp.triu(qp.P, k=1).T
        dense = self._plugin in ("daqp", "qpoases")
        self._H = casadi.DM(P.toarray() if dense else P)
        self._A = casadi.DM(qp.A.toarray() if dense else qp.A)
        nz, m = qp.P.shape[0], qp.A.shape[0]
        self._nz, self._m = nz, m
        # the solver's arguments and results as numpy arrays bound once (CasADi's buffer
        # interface: no conversion per call, far cheaper than a keyword call)
        self._args = {"h": np.asarray(self._H.nonzeros(), dtype=float),
                      "g": np.zeros(nz), "a": np.asarray(self._A.nonzeros(), dtype=float),
                      "lba": qp.l0.copy(), "uba": qp.u0.copy(),
                      "lbx": np.full(nz, -np.inf), "ubx": np.full(nz, np.inf),
                      "x0": np.zeros(nz), "lam_x0": np.zeros(nz), "lam_a0": np.zeros(m),
                      "q": np.zeros(0), "p": np.zeros(0)}
        self.reset()

    def _bind(self) -> None:
        conic = self._conic
        buf, self._eval = conic.buffer()
        for i, name in enumerate(conic.name_in()):
            buf.set_arg(i, memoryview(self._args[name]))  # type: ignore[call-arg, arg-type]
        self._res = {name: np.zeros(conic.nnz_out(i))
                     for i, name in enumerate(conic.name_out())}
        for i, name in enumerate(conic.name_out()):
            buf.set_res(i, memoryview(self._res[name]))  # type: ignore[call-arg, arg-type]
        self._buffer = buf  # keeps the bindings alive
        self._g, self._lba, self._uba = self._args["g"], self._args["lba"], self._args["uba"]
        self._x0, self._lam0 = self._args["x0"], self._args["lam_a0"]
        self._x, self._lam = self._res["x"], self._res["lam_a"]
        self._stats = buf.stats  # the statistics of the buffer's own evaluations

    def reset(self) -> None:
        """A fresh conic solver and a zero warm start (qpOASES keeps its working set from
        earlier calls)."""
        self._args["x0"].fill(0.0)
        self._args["lam_a0"].fill(0.0)
        self._args["g"].fill(0.0)
        # qpOASES prints its licence banner when its memory is first made (the buffer)
        with quiet_c_stdout():
            self._conic = casadi.conic("cueing_mpc", self._plugin,
                                       {"h": self._H.sparsity(), "a": self._A.sparsity()},
                                       self._opts)
            self._bind()
            # the nominal QP (optimum 0): the same start at every reset; a failure there
            # (a tiny iteration cap) is reported by the first step instead
            with contextlib.suppress(RuntimeError):
                self._eval()
        self._x0.fill(0.0)
        self._lam0.fill(0.0)

    def solve(self, q: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> QPResult:
        """Solve; ``stats()`` is read only when the plugin reports a failure.

        CasADi 3.8's ``FunctionBuffer.stats()`` leaks memory on every call and stalls
        periodically; at 1 kHz that alone made steps miss their deadline (the figures:
        ``reports/studies/mpc_step.md``, the CasADi 1 kHz section). The plugins run with
        ``error_on_fail`` so that a failure raises instead; ``iterations`` is then -1 (not
        read) on a successful step.
        """
        self._g[:] = q
        self._lba[:] = lower
        self._uba[:] = upper
        r = self.result
        try:
            self._eval()
        except RuntimeError as exc:
            stats = self._stats()
            r.found = False
            r.x = None
            if stats.get("success"):  # CasADi refused the input before the plugin ran:
                # the statistics are still the last successful solve's
                r.status = "input rejected: " + (str(exc).splitlines() or [""])[0][:160]
                r.iterations = 0
                return r
            r.status = str(stats.get("return_status", stats.get("unified_return_status", "")))
            r.iterations = int(stats.get("iter_count", stats.get("n_iter", 0)) or 0)
            return r
        r.found = True
        r.status = "solved"
        r.iterations = -1
        self._x0[:] = self._x
        self._lam0[:] = self._lam
        r.x = self._x.copy()
        return r


class MPCCasadi(LinearMPC):
    """Linear MPC on the shared design model through ``casadi.conic``.

    Parameters
    ----------
    qp_solver : str
        The conic plugin (default ``daqp``), see :data:`PLUGINS`.
    max_iter : int or None
        Iteration cap of the plugin (None: 1000 active-set iterations for ``daqp`` and
        ``qpoases``, 4000 for ``osqp``, 10000 for ``proxqp``); hitting it is a solver
        failure.
    (plus the common MPC parameters of :class:`cueing_bench.algorithms.mpc.linear.LinearMPC`)
    """

    #: the same QP as mpc_daqp through another solver (equal scores, the per-step time
    #: is compared in ``studies/mpc_step.py``): runs when named, out of the default run,
    #: which must stay under 2 minutes on the v2 suite (issue 23)
    in_default_run: ClassVar[bool] = False

    defaults: ClassVar[dict[str, Any]] = {
        **LinearMPC.defaults,
        "qp_solver": "daqp",
        "max_iter": None,
    }

    def make_backend(self) -> CasadiConicBackend:
        limit = self.params["max_iter"]
        if limit is not None and (isinstance(limit, bool) or not isinstance(limit, int)
                                  or limit < 1):
            raise ConfigError(f"{self.algorithm_name()}: parameter max_iter must be a "
                              f"positive integer or None, got {limit!r}")
        return CasadiConicBackend(str(self.params["qp_solver"]), limit)
