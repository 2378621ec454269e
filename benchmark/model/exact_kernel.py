"""The state sequence of :func:`cueing_bench.model.exact.affine_response`, compiled.

``x_{k+1} = A_d x_k + w_k`` from rest, as the exact response computes it: per input
component ``j`` and state component ``i`` the transfer function ``num[j][i] / den``
(``scipy.signal.ss2tf``) filters ``w_j``, and state ``i`` is the sum over ``j`` in order.
:func:`filter_states` runs all ``n x n`` filters in one pass over the samples, each with
``scipy.signal.lfilter``'s own recurrence (the direct form II transposed: ``y = z_0 +
b_0 x``, ``z_m = (z_(m+1) + x b_(m+1)) - y a_(m+1)``, ``z_(n-1) = x b_n - y a_n``), so
every state is bit-identical to the ``n x n`` calls of ``lfilter`` it replaces, and
writes the states as rows of one array (the layout the output products use), with no
intermediate copy. The denominator must be monic (``ss2tf``'s always is; lfilter divides
by ``a_0``).

Compiled by numba without ``fastmath`` (no contraction into fused multiply-adds: each
product rounded, as scipy's C loop rounds it) and cached with the flap kernel
(:func:`~cueing_bench.model.jit.cache_dir`).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from cueing_bench.model.jit import cached_njit
from numpy.typing import NDArray

__all__ = ["compile_kernel", "filter_states", "kernels"]


@cached_njit
def _filter_states(nums: NDArray[np.float64], den: NDArray[np.float64],
                   w: NDArray[np.float64],
                   out: NDArray[np.float64]) -> None:  # pragma: no cover - compiled
    n = w.shape[0]
    n_samples = w.shape[1]
    order = den.shape[0] - 1
    z = np.zeros((n, n, order))  # the delays of filter (j, i)
    for k in range(n_samples):  # all filters in one pass: the output written once
        for i in range(n):
            acc = 0.0
            for j in range(n):
                x = w[j, k]
                b = nums[j, i]
                zz = z[j, i]
                y = zz[0] + b[0] * x
                for m in range(order - 1):
                    zz[m] = zz[m + 1] + x * b[m + 1] - y * den[m + 1]
                zz[order - 1] = x * b[order] - y * den[order]
                acc = acc + y
            out[k, i] = acc


@cached_njit
def _filter_states3(nums: NDArray[np.float64], den: NDArray[np.float64],
                    w: NDArray[np.float64],
                    out: NDArray[np.float64]) -> None:  # pragma: no cover - compiled
    """:func:`_filter_states` for three states (every perception model of the suite):
    the same recurrence with the delays in three arrays and the coefficients hoisted
    (about 3x faster: no view per filter and sample)."""
    n_samples = w.shape[1]
    a1, a2, a3 = den[1], den[2], den[3]
    B = np.empty((9, 4))  # filter f = 3 i + j: from input j to state i
    for i in range(3):
        for j in range(3):
            for m in range(4):
                B[3 * i + j, m] = nums[j, i, m]
    z0 = np.zeros(9)
    z1 = np.zeros(9)
    z2 = np.zeros(9)
    for k in range(n_samples):
        for i in range(3):
            acc = 0.0
            for j in range(3):
                f = 3 * i + j
                x = w[j, k]
                y = z0[f] + B[f, 0] * x
                z0[f] = z1[f] + x * B[f, 1] - y * a1
                z1[f] = z2[f] + x * B[f, 2] - y * a2
                z2[f] = x * B[f, 3] - y * a3
                acc = acc + y
            out[k, i] = acc


def filter_states(nums: NDArray[np.float64], den: NDArray[np.float64],
                  w: NDArray[np.float64]) -> NDArray[np.float64]:
    """States ``X[k, i] = sum_j lfilter(nums[j, i], den, w[j])[k]`` (sum over ``j`` in
    order, from 0.0).

    Parameters
    ----------
    nums : ndarray, shape (n, n, order + 1)
        ``nums[j, i]``: numerator from input ``j`` to state ``i``.
    den : ndarray, shape (order + 1,)
        The common denominator, monic (``den[0] == 1``).
    w : ndarray, shape (n, N)
        The inputs, one contiguous row per component.

    Returns
    -------
    ndarray, shape (N, n)
        The states, one row per sample.
    """
    if den.shape[0] < 2 or den[0] != 1.0 or nums.shape[2] != den.shape[0]:
        raise ValueError("filter_states needs a monic denominator of order >= 1 and "
                         "numerators of its length")
    out = np.empty((w.shape[1], w.shape[0]))
    kernel = _filter_states3 if nums.shape[:2] == (3, 3) and den.shape[0] == 4 \
        else _filter_states
    kernel(np.ascontiguousarray(nums, dtype=float), np.ascontiguousarray(den, dtype=float),
           np.ascontiguousarray(w, dtype=float), out)
    return out


def kernels() -> tuple[Any, ...]:
    """The compiled dispatchers (their ``stats`` tell a cache hit from a compile)."""
    return (_filter_states, _filter_states3)


def compile_kernel() -> None:
    """Compile (or load from the cache) the kernel for float64 arrays."""
    filter_states(np.zeros((1, 1, 2)), np.array([1.0, -0.5]), np.zeros((1, 2)))
    filter_states(np.zeros((3, 3, 4)), np.array([1.0, -0.5, 0.1, 0.0]), np.zeros((3, 2)))
