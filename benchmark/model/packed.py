"""Several float64 arrays in one buffer, for compiled code called by the buffer's address.

A compiled kernel called with arrays pays numba's unboxing for each (about 80 ns an
array); called with the integer address of one buffer that holds them all it pays none.
:func:`pack` lays the arrays out once and writes a header that describes them, so that the
layout has one home: Python reads its views back with :func:`views`, compiled code with
:func:`vector_at`, :func:`matrix_at` and :func:`fortran_at` (part ``i`` in the order
given to :func:`pack`).

Header: ``[n_parts, then per part: offset, rows, cols, column-major (0 or 1)]``; a
one-dimensional part has ``cols = -1``. Every part starts on a 64-byte boundary. The
owner keeps the buffer alive for as long as compiled code holds its address.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from cueing_bench.model.jit import cached_njit, f8_pointer, numba
from numpy.typing import NDArray

__all__ = ["address_of", "fortran_at", "matrix_at", "pack", "scalar_at", "vector_at",
           "views"]

Array = NDArray[np.float64]
_PER_PART = 4
_ALIGN = 8  # float64 entries in 64 bytes


def pack(parts: Sequence[Array]) -> Array:
    """One buffer holding copies of ``parts`` (1-D, or 2-D in their own memory order: a
    column-major part stays column-major), after the header that describes them; every
    part starts on a 64-byte boundary (as BLAS finds numpy's own arrays)."""
    arrays = [np.asarray(p, dtype=np.float64) for p in parts]
    for i, a in enumerate(arrays):
        if a.ndim not in (1, 2):
            raise ValueError(f"pack: part {i} has {a.ndim} dimensions (1 or 2 allowed)")
    header = 1 + _PER_PART * len(arrays)
    buf = np.zeros(header + sum(a.size + _ALIGN for a in arrays))
    buf[0] = len(arrays)
    base = address_of(buf) // 8
    offset = header
    for i, a in enumerate(arrays):
        offset += -(base + offset) % _ALIGN  # to the next 64-byte boundary
        fortran = a.ndim == 2 and a.flags.f_contiguous and not a.flags.c_contiguous
        rows, cols = (a.shape[0], -1) if a.ndim == 1 else a.shape
        buf[1 + _PER_PART * i:1 + _PER_PART * (i + 1)] = (offset, rows, cols, float(fortran))
        buf[offset:offset + a.size] = a.ravel(order="F" if fortran else "C")
        offset += a.size
    return buf


def views(buf: Array) -> list[Array]:
    """The parts of a :func:`pack` buffer as views (2-D parts in their memory order)."""
    out = []
    for i in range(int(buf[0])):
        o, r, c, f = (int(v) for v in buf[1 + _PER_PART * i:1 + _PER_PART * (i + 1)])
        flat = buf[o:o + (r if c < 0 else r * c)]
        out.append(flat if c < 0 else flat.reshape((r, c), order="F" if f else "C"))
    return out


def address_of(a: Array) -> int:
    """The address of an array's first element (for a kernel that takes addresses)."""
    return int(a.__array_interface__["data"][0])


@cached_njit
def _part(address: int, i: int) -> tuple[int, int, int]:  # pragma: no cover - compiled
    head = numba.carray(f8_pointer(address),  # type: ignore[call-arg]
                        (1 + _PER_PART * (i + 1),))
    j = 1 + _PER_PART * i
    return int(head[j]), int(head[j + 1]), int(head[j + 2])


@cached_njit
def vector_at(address: int, i: int) -> Any:  # pragma: no cover - compiled
    """Part ``i`` of the buffer at ``address`` as a 1-D array (a 2-D part flattened in its
    memory order)."""
    o, r, c = _part(address, i)
    return numba.carray(f8_pointer(address + 8 * o),  # type: ignore[call-arg]
                        (r if c < 0 else r * c,))


@cached_njit
def matrix_at(address: int, i: int) -> Any:  # pragma: no cover - compiled
    """Part ``i`` (row-major, 2-D) of the buffer at ``address``."""
    o, r, c = _part(address, i)
    return numba.carray(f8_pointer(address + 8 * o), (r, c))  # type: ignore[call-arg]


@cached_njit
def fortran_at(address: int, i: int) -> Any:  # pragma: no cover - compiled
    """Part ``i`` (column-major, 2-D) of the buffer at ``address``."""
    o, r, c = _part(address, i)
    return numba.farray(f8_pointer(address + 8 * o), (r, c))  # type: ignore[call-arg]


@cached_njit
def scalar_at(address: int, i: int, j: int) -> float:  # pragma: no cover - compiled
    """Entry ``j`` of part ``i`` of the buffer at ``address``."""
    o, _, _ = _part(address, i)
    return numba.carray(f8_pointer(address + 8 * (o + j)),  # type: ignore[call-arg]
                        (1,))[0]
