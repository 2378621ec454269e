"""The per-step arithmetic of :class:`~cueing_bench.model.filters.LeadFilter` (and of the
LQR's measured-feedback correction), compiled.

A filter keeps its matrices, its state and input history in one float64 buffer
(:func:`filter_buffer`); a step is one call with the buffer's address (no array
unboxing). The operations are numpy's, in numpy's order: the matrix-vector and vector
products through the same BLAS routines (numba's ``np.dot`` calls ``dgemv``/``ddot``
as numpy does), every elementwise product rounded before its sum (no ``fastmath``, no
fused multiply-add), so that every output is bit-identical to the numpy reference
(:meth:`LeadFilter.step_numpy <cueing_bench.model.filters.LeadFilter.step_numpy>`).

Both buffers are :mod:`cueing_bench.model.packed` buffers (their header describes the
layout, read by Python and compiled code alike). Filter buffer: ``A_d`` (n x n),
``B_d`` (n), the lead output row ``c_lead`` (n), the state history ``X`` (H x n), the
input history ``U`` (H) and ``[d_lead]``. Correction buffer (:func:`correction_buffer`):
``Phi`` (m x m), ``G0`` (m), ``G1`` (m), the perception state ``x_p`` (m) and a scratch
vector (m).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from cueing_bench.model import packed
from cueing_bench.model.jit import cached_njit, entry_point, types
from numpy.typing import NDArray

__all__ = ["correction_buffer", "entries", "filter_buffer", "kernels",
           "lead_step_at", "lqr_step_at", "replay_at"]

#: parts of a filter buffer and of a correction buffer (packed.pack order)
_AD, _BD, _C_LEAD, _X, _U, _D_LEAD = range(6)
_PHI, _G0, _G1, _XP, _TMP = range(5)


def filter_buffer(Ad: NDArray[np.float64], Bd: NDArray[np.float64],
                  c_lead: NDArray[np.float64], d_lead: float, history: int
                  ) -> NDArray[np.float64]:
    """The buffer of a filter ``x+ = Ad x + Bd u``, ``y = c_lead x + d_lead u`` with
    ``history`` periods of states and inputs (all zero: at rest)."""
    n = Ad.shape[0]
    return packed.pack([np.ascontiguousarray(Ad, dtype=float), Bd, c_lead,
                        np.zeros((history, n)), np.zeros(history), np.array([d_lead])])


def filter_views(buf: NDArray[np.float64]) -> tuple[NDArray[np.float64], ...]:
    """``(Ad, Bd, c_lead, X, U)``: views of a filter buffer's parts."""
    return tuple(packed.views(buf)[:_D_LEAD])


def correction_buffer(phi: NDArray[np.float64], g0: NDArray[np.float64],
                      g1: NDArray[np.float64]) -> NDArray[np.float64]:
    """The buffer of the measured-segment update ``x_p+ = Phi x_p + G0 f0 + G1 df``
    (``x_p`` zero)."""
    m = phi.shape[0]
    return packed.pack([np.ascontiguousarray(phi, dtype=float), g0, g1, np.zeros(m),
                        np.zeros(m)])


def correction_state(buf: NDArray[np.float64]) -> NDArray[np.float64]:
    """The perception state ``x_p`` of a correction buffer (a view)."""
    return packed.views(buf)[_XP]


@cached_njit
def _filter_parts(address: int) -> Any:  # pragma: no cover - compiled
    X = packed.matrix_at(address, _X)
    return (packed.scalar_at(address, _D_LEAD, 0), packed.matrix_at(address, _AD),
            packed.vector_at(address, _BD), packed.vector_at(address, _C_LEAD), X,
            packed.vector_at(address, _U), X.shape[0])


@cached_njit
def _correction_parts(address: int) -> Any:  # pragma: no cover - compiled
    return (packed.matrix_at(address, _PHI), packed.vector_at(address, _G0),
            packed.vector_at(address, _G1), packed.vector_at(address, _XP),
            packed.vector_at(address, _TMP))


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
        phi, g0, g1, xp, tmp = _correction_parts(correction)
        m = xp.shape[0]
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
    fa, ca = packed.address_of(f), packed.address_of(c)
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
