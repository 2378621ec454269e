"""The per-step arithmetic of :class:`~cueing_bench.model.filters.LeadFilter` (and of the
LQR's measured-feedback correction), compiled.

A filter keeps its matrices, its state and input history in one float64 buffer
(:func:`filter_buffer`); a step is one call with the buffer's address (no array
unboxing). The operations are numpy's, in numpy's order: the matrix-vector and vector
products through the same BLAS routines (numba's ``np.dot`` calls ``dgemv``/``ddot``
as numpy does), every elementwise product rounded before its sum (no ``fastmath``, no
fused multiply-add), so that every output is bit-identical to the numpy reference
(:meth:`LeadFilter.step_numpy <cueing_bench.model.filters.LeadFilter.step_numpy>`).

Filter buffer: a header ``[size, n, H, d_lead]``, then ``A_d`` (n x n), ``B_d`` (n),
the lead output row ``c_lead`` (n), the state history ``X`` (H x n) and the input
history ``U`` (H). Correction buffer (:func:`correction_buffer`): ``[size, m]``, then
``Phi`` (m x m), ``G0`` (m), ``G1`` (m), the perception state ``x_p`` (m) and a
scratch vector (m).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from cueing_bench.model.jit import cached_njit, entry_point, f8_pointer, numba, types
from numpy.typing import NDArray

__all__ = ["FILTER_HEADER", "correction_buffer", "entries", "filter_buffer", "kernels",
           "lead_step_at", "lqr_step_at", "replay_at"]

#: Length of a filter buffer's header.
FILTER_HEADER = 4
_CORRECTION_HEADER = 2


def filter_buffer(Ad: NDArray[np.float64], Bd: NDArray[np.float64],
                  c_lead: NDArray[np.float64], d_lead: float, history: int
                  ) -> NDArray[np.float64]:
    """The buffer of a filter ``x+ = Ad x + Bd u``, ``y = c_lead x + d_lead u`` with
    ``history`` periods of states and inputs (all zero: at rest)."""
    n = Ad.shape[0]
    size = FILTER_HEADER + n * n + 2 * n + history * n + history
    buf = np.zeros(size)
    buf[:FILTER_HEADER] = (size, n, history, d_lead)
    o = FILTER_HEADER
    buf[o:o + n * n] = np.asarray(Ad, dtype=float).ravel()
    o += n * n
    buf[o:o + n] = Bd
    buf[o + n:o + 2 * n] = c_lead
    return buf


def filter_views(buf: NDArray[np.float64]) -> tuple[NDArray[np.float64], ...]:
    """``(Ad, Bd, c_lead, X, U)``: views of a filter buffer's parts."""
    n, h = int(buf[1]), int(buf[2])
    o = FILTER_HEADER
    Ad = buf[o:o + n * n].reshape(n, n)
    o += n * n
    Bd, c_lead = buf[o:o + n], buf[o + n:o + 2 * n]
    o += 2 * n
    X = buf[o:o + h * n].reshape(h, n)
    U = buf[o + h * n:o + h * n + h]
    return Ad, Bd, c_lead, X, U


def correction_buffer(phi: NDArray[np.float64], g0: NDArray[np.float64],
                      g1: NDArray[np.float64]) -> NDArray[np.float64]:
    """The buffer of the measured-segment update ``x_p+ = Phi x_p + G0 f0 + G1 df``
    (``x_p`` zero)."""
    m = phi.shape[0]
    size = _CORRECTION_HEADER + m * m + 4 * m
    buf = np.zeros(size)
    buf[:_CORRECTION_HEADER] = (size, m)
    o = _CORRECTION_HEADER
    buf[o:o + m * m] = np.asarray(phi, dtype=float).ravel()
    buf[o + m * m:o + m * m + m] = g0
    buf[o + m * m + m:o + m * m + 2 * m] = g1
    return buf


def correction_state(buf: NDArray[np.float64]) -> NDArray[np.float64]:
    """The perception state ``x_p`` of a correction buffer (a view)."""
    m = int(buf[1])
    o = _CORRECTION_HEADER + m * m + 2 * m
    return buf[o:o + m]


@cached_njit
def _filter_parts(address: int) -> Any:  # pragma: no cover - compiled
    ptr: Any = f8_pointer(address)  # type: ignore[call-arg]
    head = numba.carray(ptr, (FILTER_HEADER,))
    size, n, h = int(head[0]), int(head[1]), int(head[2])
    b = numba.carray(ptr, (size,))
    o = FILTER_HEADER
    Ad = b[o:o + n * n].reshape((n, n))
    o += n * n
    Bd = b[o:o + n]
    c_lead = b[o + n:o + 2 * n]
    o += 2 * n
    X = b[o:o + h * n].reshape((h, n))
    U = b[o + h * n:o + h * n + h]
    return head[3], Ad, Bd, c_lead, X, U, h


@cached_njit
def _replay(Ad: Any, Bd: Any, X: Any, U: Any, h: int, i: int,
            k: int) -> None:  # pragma: no cover - compiled
    n = Bd.shape[0]
    for j in range(max(i, 0), k):
        nxt = X[(j + 1) % h]
        np.dot(Ad, X[j % h], nxt)
        u = U[j % h]
        for m in range(n):
            nxt[m] = nxt[m] + Bd[m] * u


@cached_njit
def _step(d_lead: float, Ad: Any, Bd: Any, c_lead: Any, X: Any, U: Any, h: int, k: int,
          u: float) -> float:  # pragma: no cover - compiled
    i = k % h
    x = X[i]
    y = np.dot(c_lead, x) + d_lead * u
    nxt = X[(i + 1) % h]
    np.dot(Ad, x, nxt)
    for m in range(Bd.shape[0]):
        nxt[m] = nxt[m] + Bd[m] * u
    U[i] = u
    return y


@cached_njit
def lead_step_at(address: int, k: int, u: float) -> float:  # pragma: no cover - compiled
    """The lead output for input ``u`` at step ``k``; the state moves to ``x_(k+1)``."""
    d_lead, Ad, Bd, c_lead, X, U, h = _filter_parts(address)
    return _step(d_lead, Ad, Bd, c_lead, X, U, h, k, u)


@cached_njit
def replay_at(address: int, i: int, k: int) -> None:  # pragma: no cover - compiled
    """Recompute ``x_(i+1) .. x_k`` from ``x_i`` with the inputs given since."""
    _, Ad, Bd, _, X, U, h = _filter_parts(address)
    _replay(Ad, Bd, X, U, h, i, k)


@cached_njit
def lqr_step_at(address: int, correction: int, k: int, s: int, has_sample: bool,
                update: bool, f0: float, df: float, theta_m: float, v_m: float,
                u: float) -> float:  # pragma: no cover - compiled
    """One step of the LQR channel: with a feedback sample for step ``s``, first the
    measured segment's perception update (when ``update``; ``f0`` and ``df`` the
    force at its start and its change), then ``x_s = (x_p, theta_m, v_m)`` and the
    replay to step ``k``; then the lead output for ``u`` (:func:`lead_step_at`)."""
    d_lead, Ad, Bd, c_lead, X, U, h = _filter_parts(address)
    if has_sample:
        ptr: Any = f8_pointer(correction)  # type: ignore[call-arg]
        head = numba.carray(ptr, (_CORRECTION_HEADER,))
        size, m = int(head[0]), int(head[1])
        b = numba.carray(ptr, (size,))
        o = _CORRECTION_HEADER
        phi = b[o:o + m * m].reshape((m, m))
        o += m * m
        g0 = b[o:o + m]
        g1 = b[o + m:o + 2 * m]
        xp = b[o + 2 * m:o + 3 * m]
        tmp = b[o + 3 * m:o + 4 * m]
        if update:
            np.dot(phi, xp, tmp)
            for i in range(m):
                tmp[i] = tmp[i] + g0[i] * f0
            for i in range(m):
                tmp[i] = tmp[i] + g1[i] * df
            for i in range(m):
                xp[i] = tmp[i]
        x = X[s % h]
        for i in range(m):
            x[i] = xp[i]
        x[m] = theta_m
        x[m + 1] = v_m
        _replay(Ad, Bd, X, U, h, s, k)
    return _step(d_lead, Ad, Bd, c_lead, X, U, h, k, u)


def compile_kernel() -> None:
    """Compile (or load from the cache) the entry points."""
    f = filter_buffer(np.eye(3) * 0.5, np.ones(3), np.ones(3), 0.0, 4)
    c = correction_buffer(np.eye(1) * 0.5, np.ones(1), np.ones(1))
    fa, ca = int(f.ctypes.data), int(c.ctypes.data)
    lead_step_at(fa, 0, 1.0)
    replay_at(fa, 0, 1)
    lqr_step_at(fa, ca, 1, 0, True, True, 1.0, 0.5, 0.1, 0.0, 1.0)


_ENTRIES: dict[str, Any] = {}


def entries() -> dict[str, Any]:
    """The entry points of :func:`lead_step_at`, :func:`replay_at` and :func:`lqr_step_at`
    for their argument types (no per-call type dispatch), compiled or loaded on first
    use."""
    if not _ENTRIES:
        i8, f8, b1 = types.int64, types.float64, types.boolean
        _ENTRIES.update(lead=entry_point(lead_step_at, i8, i8, f8),
                        replay=entry_point(replay_at, i8, i8, i8),
                        lqr=entry_point(lqr_step_at, i8, i8, i8, i8, b1, b1, f8, f8, f8, f8,
                                        f8))
    return _ENTRIES


def kernels() -> tuple[Any, ...]:
    """The compiled dispatchers (their ``stats`` tell a cache hit from a compile)."""
    return (lead_step_at, replay_at, lqr_step_at)
