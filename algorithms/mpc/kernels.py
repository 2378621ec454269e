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
"""

from __future__ import annotations

from typing import Any

import numpy as np
from cueing_bench.model.jit import cached_njit, entry_point, types
from numpy.typing import NDArray

__all__ = ["accept", "after_accept", "before_solve", "compile_kernels", "entries", "kernels",
           "numpy_accept", "numpy_step"]

Array = NDArray[np.float64]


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


_ENTRIES: dict[str, Any] = {}


def entries(m_layout: str) -> dict[str, Any]:
    """Entry points (no per-call type dispatch) of the three kernels, for a product
    matrix ``M`` of layout ``m_layout`` (``C`` or ``F``)."""
    if m_layout not in _ENTRIES:
        f8, i8, b1 = types.float64, types.int64, types.boolean
        v, m2c = f8[::1], f8[:, ::1]
        m2 = f8[::1, :] if m_layout == "F" else m2c
        _ENTRIES[m_layout] = {
            "before": entry_point(before_solve, m2c, m2c, m2, v, v, i8, i8, f8, f8, i8, i8,
                                  i8, f8),
            "accept": entry_point(accept, v, v, v, m2c, v, b1, v, v),
            "after": entry_point(after_accept, m2c, m2c, v, i8, i8, f8),
        }
    return _ENTRIES[m_layout]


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
    """Compile (or load from the cache) the entry points for the layout ``LinearMPC``
    uses (a column-major ``M``)."""
    entries("F")


def kernels() -> tuple[Any, ...]:
    """The compiled dispatchers (their ``stats`` tell a cache hit from a compile)."""
    return (before_solve, accept, after_accept)
