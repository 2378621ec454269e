"""The linear MPC's per-step work around its QP solve, compiled.

:meth:`LinearMPC.step <cueing_bench.algorithms.mpc.linear.LinearMPC.step>` without
preview is three pieces of numpy around the solver: the feedback correction of the state
history and the fused product ``[q; l; u] = M [x_k; a; 1]`` (:func:`before_solve`), the
answer check (:func:`accept`: one product for the command, the first acceleration and
every scaled constraint row, then the largest row) and the hold-model prediction of the
next state (:func:`after_accept`). These are the same operations in the same order
(``np.dot`` through the same BLAS routines as numpy, each elementwise product rounded
before its sum, no ``fastmath``), so the commands are bit-identical to the numpy methods
they replace (``current_state``, :func:`numpy_accept`, ``finish_step``; the other MPCs
keep them; :func:`numpy_step` is the whole numpy step), at a fraction of the Python cost
per step.

The step calls them through two entry points that take the address of the MPC's step
buffer (:mod:`cueing_bench.model.packed`, parts in the order of :data:`STEP_PARTS`) and of
its history ring, not arrays: :func:`pre_at` (the sample rule of
:func:`~cueing_bench.model.history.sample_period`, the correction and the product) and
:func:`post_at` (the check, the accepted plan kept, the prediction and the clipped
command); :func:`advance_at` records a fallback move.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from cueing_bench.model import history, packed
from cueing_bench.model.jit import cached_njit, entry_point, f8_pointer, numba, types
from numpy.typing import NDArray

__all__ = ["STEP_PARTS", "accept", "accept_entry", "advance_at", "after_accept",
           "before_solve", "compile_kernels", "kernels", "numpy_accept", "numpy_step", "post_at",
           "pre_at", "step_entries"]

Array = NDArray[np.float64]

#: The parts of the step buffer, in order: the hold model ``[A | B | 0]`` (n x n+2), the
#: fused product (column-major), its result ``[q; l; u]``, a scratch state, the current
#: and the accepted ``[x0; a; 1; z]``, the check's product and result, the relaxed
#: check's shifts, and the scalars ``[b_theta, neutral_rad, theta_max_rad, n, i_theta,
#: i_keep]``.
STEP_PARTS = ("Ahb", "M", "vec", "tmp", "buf", "plan", "W", "o", "dmid2", "half2", "scalars")
_AHB, _M, _VEC, _TMP, _BUF, _PLAN, _W, _O, _DMID2, _HALF2, _SCAL = range(len(STEP_PARTS))
_H = history.HISTORY_PERIODS
_sample_period = cached_njit(history.sample_period)


@cached_njit
def before_solve(rows: Array, Ahb: Array, M: Array, vec: Array, tmp: Array, k: int, s: int,
                 theta_m: float, b_theta: float, n: int, i_theta: int, i_keep: int,
                 demand: float) -> None:  # pragma: no cover - compiled
    """The feedback sample for period ``s`` (``s < 0``: none) corrects the history
    ``rows`` (ring of ``[x_i; a_i; 1]``), then row ``k`` takes the demand and ``vec =
    M @ row_k``."""
    h = rows.shape[0]
    if s >= 0:
        xs = rows[s % h]
        err = theta_m - xs[i_theta]
        if err != 0.0:
            prev = rows[(s - 1) % h]
            prev[n] = prev[n] + err / b_theta
            for j in range(s - 1, k):
                nxt = rows[(j + 1) % h]
                kept = nxt[i_keep]
                np.dot(Ahb, rows[j % h], tmp)
                for i in range(n):
                    nxt[i] = tmp[i]
                nxt[i_keep] = kept
                if j == s - 1:
                    nxt[i_theta] = theta_m
    row = rows[k % h]
    row[i_keep] = demand
    np.dot(M, row, vec)


@cached_njit
def accept(buf: Array, row: Array, z: Array, W: Array, o: Array, relaxed: bool,
           dmid2: Array, half2: Array) -> bool:  # pragma: no cover - compiled
    """``buf = [row; z]``, ``o = W @ buf``; True when every scaled row passes the
    answer check (the relaxed one when ``relaxed``); False for NaN."""
    n2 = row.shape[0]
    if z.shape[0] != buf.shape[0] - n2:  # never written past the buffer
        return False
    for i in range(n2):
        buf[i] = row[i]
    for i in range(z.shape[0]):
        buf[n2 + i] = z[i]
    np.dot(W, buf, o)
    worst = -np.inf
    for i in range(o.shape[0] - 2):
        v = abs(o[2 + i] - dmid2[i]) - half2[i] if relaxed else abs(o[2 + i])
        if v != v:
            return False
        if v > worst:
            worst = v
    return worst <= 0.0 if relaxed else worst <= 1.0


@cached_njit
def after_accept(rows: Array, Ahb: Array, tmp: Array, k: int, n: int,
                 accel: float) -> None:  # pragma: no cover - compiled
    """Row ``k`` takes the input ``accel``; ``x_(k+1) = Ahb @ row_k`` (hold model)."""
    h = rows.shape[0]
    row = rows[k % h]
    row[n] = accel
    np.dot(Ahb, row, tmp)
    nxt = rows[(k + 1) % h]
    for i in range(n):
        nxt[i] = tmp[i]


@cached_njit
def _ring(address: int, width: int) -> Any:  # pragma: no cover - compiled
    return numba.carray(f8_pointer(address), (_H, width))  # type: ignore[call-arg]


@cached_njit
def pre_at(address: int, ring: int, k: int, age: float, theta_m: float,
           demand: float) -> None:  # pragma: no cover - compiled
    """:func:`before_solve` for step ``k`` with the pending feedback sample of age
    ``age`` [periods] (negative: none) and angle ``theta_m``, on the step buffer at
    ``address`` and the history ring at ``ring``."""
    n = int(packed.scalar_at(address, _SCAL, 3))
    s = -1 if age < 0.0 else _sample_period(k, age)
    before_solve(_ring(ring, n + 2), packed.matrix_at(address, _AHB),
                 packed.fortran_at(address, _M), packed.vector_at(address, _VEC),
                 packed.vector_at(address, _TMP), k, s, theta_m,
                 packed.scalar_at(address, _SCAL, 0), n,
                 int(packed.scalar_at(address, _SCAL, 4)),
                 int(packed.scalar_at(address, _SCAL, 5)), demand)


@cached_njit
def _clip(theta: float, neutral: float, theta_max: float) -> float:  # pragma: no cover
    """``min(max(theta + neutral, 0.0), theta_max)`` as Python evaluates it (a -0.0 and
    a NaN pass through)."""
    v = theta + neutral
    if v < 0.0:
        v = 0.0
    if theta_max < v:
        v = theta_max
    return v


@cached_njit
def post_at(address: int, ring: int, z: Array, k: int,
            relaxed: bool) -> float:  # pragma: no cover - compiled
    """Check the answer ``z`` of step ``k`` (:func:`accept`); if it passes, keep
    ``[x0; a; 1; z]`` as the accepted plan, record its first acceleration and predict
    the next state (:func:`after_accept`), and return the clipped command [rad];
    -1.0 if it fails (the history and the accepted plan unchanged)."""
    sc = packed.vector_at(address, _SCAL)
    n = int(sc[3])
    rows = _ring(ring, n + 2)
    buf, o = packed.vector_at(address, _BUF), packed.vector_at(address, _O)
    if not accept(buf, rows[k % _H], z, packed.matrix_at(address, _W), o, relaxed,
                  packed.vector_at(address, _DMID2), packed.vector_at(address, _HALF2)):
        return -1.0
    plan = packed.vector_at(address, _PLAN)
    for i in range(buf.shape[0]):
        plan[i] = buf[i]
    after_accept(rows, packed.matrix_at(address, _AHB), packed.vector_at(address, _TMP), k,
                 n, o[1])
    return _clip(o[0], sc[1], sc[2])


@cached_njit
def advance_at(address: int, ring: int, k: int,
               accel: float) -> None:  # pragma: no cover - compiled
    """:func:`after_accept` with the move ``accel`` (a fallback's) on the buffers at
    ``address`` and ``ring``."""
    n = int(packed.scalar_at(address, _SCAL, 3))
    after_accept(_ring(ring, n + 2), packed.matrix_at(address, _AHB),
                 packed.vector_at(address, _TMP), k, n, accel)


_STEP_ENTRIES: dict[str, Any] = {}


def step_entries() -> dict[str, Any]:
    """Entry points of :func:`pre_at`, :func:`post_at` and :func:`advance_at`."""
    if not _STEP_ENTRIES:
        f8, i8, b1 = types.float64, types.int64, types.boolean
        _STEP_ENTRIES.update({
            "pre": entry_point(pre_at, i8, i8, i8, f8, f8, f8),
            "post": entry_point(post_at, i8, i8, f8[::1], i8, b1),
            "advance": entry_point(advance_at, i8, i8, i8, f8),
        })
    return _STEP_ENTRIES


_ACCEPT: list[Any] = []


def accept_entry() -> Any:
    """The entry point (no per-call type dispatch) of :func:`accept` for arrays, the
    check of the method path (``LinearMPC._accept``)."""
    if not _ACCEPT:
        f8, b1 = types.float64, types.boolean
        v = f8[::1]
        _ACCEPT.append(entry_point(accept, v, v, v, f8[:, ::1], v, b1, v, v))
    return _ACCEPT[0]


def numpy_accept(mpc: Any, row: Array, z: Array, relaxed: bool) -> bool:
    """``LinearMPC._accept`` in numpy (the reference :func:`accept` reproduces)."""
    buf = mpc._buf
    n2 = mpc._n + 2
    buf[:n2] = row
    buf[n2:] = z
    np.dot(mpc._W, buf, out=mpc._o)
    viol = mpc._viol
    if relaxed:
        np.subtract(mpc._o_rows, mpc._dmid2, out=viol)
        np.abs(viol, out=viol)
        np.subtract(viol, mpc._half2, out=viol)
        return bool(viol.item(viol.argmax()) <= 0.0)  # also False for NaN
    np.abs(mpc._o_rows, out=viol)
    return bool(viol.item(viol.argmax()) <= 1.0)  # also False for NaN


def numpy_step(mpc: Any, demand: float) -> float:
    """``LinearMPC.step`` in numpy (``step_by_methods`` with :func:`numpy_accept`): the
    reference the compiled step reproduces."""
    return float(mpc.step_by_methods(
        demand, None, lambda row, z, relaxed: numpy_accept(mpc, row, z, relaxed)))


def compile_kernels() -> None:
    """Compile (or load from the cache) the entry points ``LinearMPC`` uses (the step's,
    and the check of the method path)."""
    accept_entry()
    step_entries()


def kernels() -> tuple[Any, ...]:
    """The compiled dispatchers (their ``stats`` tell a cache hit from a compile)."""
    return (before_solve, accept, after_accept, pre_at, post_at, advance_at)
