"""The linear MPC's timed step, compiled around the solver call.

:class:`CompiledStep` is the part of
:class:`~cueing_bench.algorithms.mpc.linear.LinearMPC` that runs at every control period
when no subclass hooks a method it replaces (a subclass that overrides
``current_state``, ``_apply_feedback``, ``finish_step``, ``_accept`` or
``_solve_checked`` keeps the method path, ``LinearMPC.step_by_methods``). A step is
three calls: the compiled :func:`pre_at <cueing_bench.algorithms.mpc.kernels.pre_at>`
(feedback sample, history correction, ``[q; l; u]``), the solver (``solve_vector`` of a
backend that declares its contract: the solution or None, no result record), and the
compiled :func:`post_at <cueing_bench.algorithms.mpc.kernels.post_at>` (answer check, accepted
plan, prediction, clipped command). A rejected answer takes the Python path of the
relaxed retry and the fallback (:meth:`CompiledStep._step_rejected`). The step's arrays
live in one buffer (:mod:`cueing_bench.model.packed`) whose address the kernels take, so
an instance refuses to be copied or pickled (:meth:`CompiledStep.__reduce_ex__`): a copy
would step on the original's buffers.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
from cueing_bench.algorithms.mpc import kernels as mpc_kernels
from cueing_bench.errors import AlgorithmError
from cueing_bench.model import packed
from cueing_bench.model.history import HISTORY_PERIODS
from numpy.typing import NDArray

if TYPE_CHECKING:
    from cueing_bench.algorithms.mpc.backend import QPBackend

__all__ = ["CompiledStep"]

Array = NDArray[np.float64]


class CompiledStep:
    """Mixin of ``LinearMPC``: the step buffer and the compiled step."""

    # set by LinearMPC.setup (declared for the type checker)
    _Ahb: Array
    _Mrow: Array
    _vec: Array
    _tmp: Array
    _buf: Array
    _plan_buf: Array
    _W: Array
    _o: Array
    _dmid2: Array
    _half2: Array
    _hist: Any
    _n: int
    _nq: int
    _step_index: int
    _plan_age: int
    _fb_theta: float
    _compiled_step: bool
    _relaxable: bool
    _relax_dl: Array
    _relax_du: Array
    _l2: Array
    _u2: Array
    _neutral: float
    _theta_max: float
    contact_relaxed_count: int
    solver_failure_count: int
    backend: QPBackend
    _solve: Any

    if TYPE_CHECKING:  # LinearMPC's
        def _fallback(self, x: Array) -> tuple[float, float]: ...

        def step_by_methods(self, demand: float, future: Array | None = None,
                            accept: Any = None) -> float: ...

    def __reduce_ex__(self, protocol: Any) -> Any:
        """Refused: the compiled step holds the addresses of this instance's buffers, a
        copy (``copy``, ``deepcopy``, pickle) would step on them."""
        raise TypeError(f"{type(self).__name__} cannot be copied or pickled (its compiled "
                        "step holds the addresses of its buffers); build a new one from "
                        "the problem and its parameters")

    def _bind_step_pack(self, scalars: Array) -> None:
        """Move the step's arrays and ``scalars`` (``kernels.STEP_PARTS``) into one buffer
        and bind the views and the addresses the kernels take."""
        if not self._Mrow.flags.f_contiguous:  # pre_at reads it column-major
            raise ValueError("the MPC's fused product matrix must be column-major")
        self._pack = packed.pack([self._Ahb, self._Mrow, self._vec, self._tmp, self._buf,
                                  self._plan_buf, self._W, self._o, self._dmid2,
                                  self._half2, scalars])
        (self._Ahb, self._Mrow, self._vec, self._tmp, self._buf, self._plan_buf, self._W,
         self._o, self._dmid2, self._half2, _) = packed.views(self._pack)
        nq, m = self._nq, self._dmid2.shape[0]
        self._q, self._l, self._u = (self._vec[:nq], self._vec[nq:nq + m],
                                     self._vec[nq + m:])
        self._o_rows = self._o[2:]
        self._ring = self._hist.data[0]
        self._rows = self._hist.rows[0]
        self._xrows = self._hist.states[0]
        self._address = packed.address_of(self._pack)
        self._ring_address = packed.address_of(self._ring)
        entries = mpc_kernels.step_entries()
        self._kpre, self._kpost, self._kadvance = (entries["pre"], entries["post"],
                                                   entries["advance"])

    def _bind_solver(self, wrapped: bool) -> None:
        """The step's solver call: the backend's ``solve_vector`` when the backend
        declares its contract (``solve_vector_contract = True``: the solution as a 1-D
        C-contiguous float64 array of the QP's size, or None; the kernels read it
        unchecked) and no subclass wraps ``solve`` (``wrapped``), else the answer of
        ``_solve``, checked (:meth:`_vector_of`). To watch the solver of a built
        algorithm, replace ``_solve_vector`` (the studies do)."""
        direct = getattr(self.backend, "solve_vector", None)
        trusted = getattr(self.backend, "solve_vector_contract", False) is True
        self._solve_vector = (direct if direct is not None and trusted and not wrapped
                              else self._vector_of)

    def _vector_of(self, q: Array, lower: Array, upper: Array) -> Array | None:
        """``_solve``'s answer as the step's kernels take it (a 1-D C-contiguous float64
        array of the QP's size), None when the solver found none."""
        res = self._solve(q, lower, upper)
        z = res.x
        if not res.found or z is None:
            return None
        if not (type(z) is np.ndarray and z.dtype == np.float64 and z.ndim == 1
                and z.flags.c_contiguous):
            z = np.ascontiguousarray(z, dtype=np.float64).reshape(-1)
        if z.shape[0] != self._buf.shape[0] - self._n - 2:
            raise AlgorithmError(f"{type(self).__name__}: the solver answered with "
                                 f"{z.shape[0]} values for a QP of "
                                 f"{self._buf.shape[0] - self._n - 2} variables")
        return z

    def step(self, demand: float, future: Array | None = None) -> float:
        if not self._compiled_step:  # a subclass hooks a method the kernels replace
            return self.step_by_methods(demand, future)
        k = self._step_index
        hist = self._hist
        self._kpre(self._address, self._ring_address, k, hist.pending_age, self._fb_theta,
                   demand)
        hist.pending_age = -1.0  # the sample is consumed (FeedbackHistory.take's rule)
        z = self._solve_vector(self._q, self._l, self._u)
        cmd = -1.0 if z is None else self._kpost(self._address, self._ring_address, z, k,
                                                 False)
        if cmd == -1.0:  # no answer, or one that fails the check (commands are >= 0)
            cmd = self._step_rejected(k)
        else:
            self._plan_age = 0
        self._step_index = k + 1
        return cmd

    def _step_rejected(self, k: int) -> float:
        """The step's answer failed: the retry without the contact rows (when the QP has
        them), else the fallback move (``LinearMPC._solve_checked``'s rule)."""
        if self._relaxable:
            np.add(self._l, self._relax_dl, out=self._l2)
            np.add(self._u, self._relax_du, out=self._u2)
            z = self._solve_vector(self._q, self._l2, self._u2)
            if z is not None:
                cmd = self._kpost(self._address, self._ring_address, z, k, True)
                if cmd != -1.0:
                    self.contact_relaxed_count += 1
                    self._plan_age = 0
                    return cmd
        self.solver_failure_count += 1
        accel, theta = self._fallback(self._rows[k % HISTORY_PERIODS][:self._n])
        self._kadvance(self._address, self._ring_address, k, accel)
        return min(max(theta + self._neutral, 0.0), self._theta_max)
