"""Exact response of a continuous LTI system to a piecewise-affine input.

The suite's signals are piecewise affine between simulation samples: the demand (hence the
vehicle force) is held over each sample period, and the flap moves linearly between
samples, so the seat force ``r (k theta + c_s theta_dot)`` is affine inside each period
(possibly discontinuous at the samples where ``theta_dot`` jumps). Floored at zero
(contact loss), it stays piecewise affine once each period is split where it crosses zero.

This module evaluates the response of ``x' = A x + B f``, ``y = C x + D f`` to such an
input exactly (matrix exponentials, no numerical integration): the per-period update is
the first-order-hold discretisation, the sequence is filtered with ``scipy.signal.lfilter``'s
recurrence (compiled, all state filters in one pass: :mod:`.exact_kernel`), and only
the few periods that cross zero get a per-period correction.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
import scipy.linalg
import scipy.signal
from cueing_bench.model.exact_kernel import filter_states
from numpy.typing import NDArray

__all__ = ["AffineSegments", "affine_response", "foh_blocks", "hold_segments",
           "linear_segments"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class AffineSegments:
    """An input that is affine on each period ``[t_k, t_k + h)``.

    Attributes
    ----------
    start : ndarray, shape (N,)
        Value just after ``t_k`` (right limit), in the input's unit.
    end : ndarray, shape (N,)
        Value just before ``t_k + h`` (left limit), in the input's unit.
    h_s : float
        Period length [s].
    """

    start: FloatArray
    end: FloatArray
    h_s: float


def hold_segments(values: FloatArray, h_s: float) -> AffineSegments:
    """Zero-order hold: each sample is held constant over its period."""
    v = np.asarray(values, dtype=float)
    return AffineSegments(v, v, h_s)


def linear_segments(values: FloatArray, h_s: float) -> AffineSegments:
    """First-order hold: linear from each sample to the next (the last one is held)."""
    v = np.asarray(values, dtype=float)
    end = np.empty_like(v)
    end[:-1] = v[1:]
    end[-1:] = v[-1:]
    return AffineSegments(v, end, h_s)


def foh_blocks(A: FloatArray, B: FloatArray, h_s: float) -> tuple[FloatArray, ...]:
    """Return ``(e^{Ah}, G0, G1)`` with ``G0 = int_0^h e^{A(h-s)} B ds`` and
    ``G1 = int_0^h e^{A(h-s)} B s/h ds`` (the response to a unit ramp over the period)."""
    n = A.shape[0]
    M = np.zeros((n + 2, n + 2))
    M[:n, :n] = A * h_s
    M[:n, n] = B[:, 0] * h_s
    M[n, n + 1] = 1.0
    E = scipy.linalg.expm(M)
    return E[:n, :n], E[:n, n], E[:n, n + 1]


@functools.lru_cache(maxsize=32)
def _shared_foh_blocks(A_bytes: bytes, B_bytes: bytes, n: int,
                       h_s: float) -> tuple[FloatArray, ...]:
    """:func:`foh_blocks` of a model's ``A`` (n x n) and ``B`` (n x 1), given as bytes,
    computed once per process (read-only): the same model and period in every row."""
    A = np.frombuffer(A_bytes).reshape(n, n)
    B = np.frombuffer(B_bytes).reshape(n, 1)
    out = tuple(np.array(m) for m in foh_blocks(A, B, h_s))
    for m in out:
        m.setflags(write=False)
    return out


@functools.lru_cache(maxsize=32)
def _state_filters(Ad_bytes: bytes, n: int) -> tuple[tuple[FloatArray, FloatArray], ...]:
    """Per input ``j``: the transfer functions ``(num, den)`` from ``w_j`` to each state of
    ``x_{k+1} = Ad x_k + w_k`` (``scipy.signal.ss2tf``), once per process (read-only)."""
    Ad = np.frombuffer(Ad_bytes).reshape(n, n)
    eye = np.eye(n)
    out = []
    for j in range(n):
        num, den = scipy.signal.ss2tf(Ad, eye[:, [j]], eye, np.zeros((n, 1)))
        num, den = np.array(num), np.array(den)
        num.setflags(write=False)
        den.setflags(write=False)
        out.append((num, den))
    return tuple(out)


@functools.lru_cache(maxsize=32)
def _stacked_filters(Ad_bytes: bytes, n: int) -> tuple[FloatArray, FloatArray] | None:
    """:func:`_state_filters` as one array of numerators ``(n, n, n + 1)`` and their common
    monic denominator, for :func:`~cueing_bench.model.exact_kernel.filter_states`; None
    when the denominators differ or are not monic (then ``lfilter`` filters each)."""
    filters = _state_filters(Ad_bytes, n)
    den = filters[0][1]
    if den.ndim != 1 or den.size < 2 or den[0] != 1.0 or any(
            not np.array_equal(d, den) for _, d in filters):
        return None
    nums = np.array([num for num, _ in filters], dtype=float)
    if nums.shape != (n, n, den.size):
        return None
    nums.setflags(write=False)
    return nums, den


def _segment_contribution(A: FloatArray, B: FloatArray, a: float, b: float, h_s: float,
                          until_s: float) -> FloatArray:
    """State contribution at ``until_s`` (0 < until_s <= h) of the floored affine input
    ``max(0, a + (b - a) s / h)`` applied over ``[0, until_s]`` from a zero state."""
    n = A.shape[0]
    if (a >= 0.0 and b >= 0.0) or (a <= 0.0 and b <= 0.0):
        raise AssertionError("segment does not cross zero")  # pragma: no cover
    t_cross = a / (a - b) * h_s
    if a > 0.0:  # positive then zero: affine a -> 0 on [0, t_cross]
        span = min(t_cross, until_s)
        slope = (b - a) / h_s
        _, G0, G1 = foh_blocks(A, B, span)
        x = G0 * a + G1 * slope * span
        if until_s > span:
            x = scipy.linalg.expm(A * (until_s - span)) @ x
        return x
    # zero then positive: 0 -> affine on [t_cross, until_s]
    if until_s <= t_cross:
        return np.zeros(n)
    span = until_s - t_cross
    slope = (b - a) / h_s
    _, _, G1 = foh_blocks(A, B, span)
    return G1 * slope * span


def affine_response(A: FloatArray, B: FloatArray, C: FloatArray, D: float,
                    u: AffineSegments, *, floor_zero: bool = False,
                    offset_s: float = 0.0) -> FloatArray:
    """Exact output of a SISO LTI system, starting at rest, to a piecewise-affine input.

    Parameters
    ----------
    A, B, C : ndarray
        State-space matrices (n x n, n x 1, 1 x n) of a continuous system.
    D : float
        Feed-through; the output uses the input's right limit at the evaluation time.
    u : AffineSegments
        The input, ``N`` periods of length ``u.h_s``.
    floor_zero : bool
        Apply ``max(0, u)`` exactly (periods that cross zero are split at the crossing).
    offset_s : float
        Evaluate at ``t_k + offset_s`` with ``0 <= offset_s < h`` instead of at ``t_k``.

    Returns
    -------
    ndarray, shape (N,)
        ``y(t_k + offset_s)`` for ``k = 0 .. N-1``.
    """
    A = np.atleast_2d(np.asarray(A, dtype=float))
    B = np.asarray(B, dtype=float).reshape(-1, 1)
    C = np.asarray(C, dtype=float).reshape(1, -1)
    n = A.shape[0]
    h = float(u.h_s)
    a = np.asarray(u.start, dtype=float)
    b = np.asarray(u.end, dtype=float)
    crossing = np.zeros(a.shape, dtype=bool)
    if floor_zero:
        crossing = (a > 0.0) & (b < 0.0) | (a < 0.0) & (b > 0.0)
        a = np.maximum(a, 0.0)
        b = np.maximum(b, 0.0)
    Ad, G0, G1 = _shared_foh_blocks(A.tobytes(), B.tobytes(), n, h)
    # Injection into x_{k+1}: w_k = G0 a_k + G1 (b_k - a_k), plus exact corrections
    # where the floored input crosses zero inside the period; built as rows, one per
    # state component (contiguous for lfilter): the same products and sums as the outer
    # products ``a G0^T + (b - a) G1^T`` (IEEE multiplication commutes), transposed.
    N = a.size
    slope = b - a
    WT = np.empty((n, N))
    for i in range(n):
        np.multiply(a, G0[i], out=WT[i])
        WT[i] += slope * G1[i]
    a_raw = np.asarray(u.start, dtype=float)
    b_raw = np.asarray(u.end, dtype=float)
    for k in np.flatnonzero(crossing):
        WT[:, k] = _segment_contribution(A, B, a_raw[k], b_raw[k], h, h)
    # States x_k = sum_{j<k} Ad^{k-1-j} w_j (x_0 = 0), each state component by lfilter.
    # num has a leading zero (strictly proper): x_k depends on w_0 .. w_{k-1}.
    stacked = _stacked_filters(Ad.tobytes(), n) if N > 1 else None
    if stacked is not None:  # every filter in one compiled pass, lfilter's recurrence
        X = filter_states(stacked[0], stacked[1], WT)
    else:
        XT = np.zeros((n, N))  # state components as rows: contiguous for lfilter
        if N > 1:
            for j, (num, den) in enumerate(_state_filters(Ad.tobytes(), n)):
                for i in range(n):
                    XT[i] += scipy.signal.lfilter(num[i], den, WT[j])
        X = np.ascontiguousarray(XT.T)  # the layout the products below always had
    if offset_s == 0.0:
        y = X @ C[0]
        return y + D * a
    if not 0.0 < offset_s < h:
        raise ValueError(f"offset_s must lie in [0, {h}) s, got {offset_s}")
    As, G0s, G1s = foh_blocks(A, B, offset_s)
    slope_frac = offset_s / h  # the ramp over [0, offset_s] reaches (b - a) * offset_s / h
    Xs = X @ As.T + np.outer(a, G0s) + np.outer((b - a) * slope_frac, G1s)
    for k in np.flatnonzero(crossing):
        Xs[k] = As @ X[k] + _segment_contribution(A, B, a_raw[k], b_raw[k], h, offset_s)
    value_at = a + (b - a) * slope_frac
    if floor_zero:
        value_at = np.maximum(a_raw + (b_raw - a_raw) * slope_frac, 0.0)
    return Xs @ C[0] + D * value_at
