"""One buffer for several arrays (:mod:`cueing_bench.model.packed`): Python's views and
the compiled accessors see the same parts, in their memory order."""

from __future__ import annotations

import numpy as np
import pytest
from cueing_bench.model import packed
from cueing_bench.model.jit import numba


@numba.njit
def _read_vector(address: int, i: int) -> np.ndarray:  # pragma: no cover - compiled
    return packed.vector_at(address, i).copy()


@numba.njit
def _read_matrix(address: int, i: int) -> np.ndarray:  # pragma: no cover - compiled
    return packed.matrix_at(address, i).copy()


@numba.njit
def _read_fortran(address: int, i: int) -> np.ndarray:  # pragma: no cover - compiled
    return np.ascontiguousarray(packed.fortran_at(address, i))


@numba.njit
def _write(address: int, i: int, r: int, c: int, v: float) -> None:  # pragma: no cover
    packed.fortran_at(address, i)[r, c] = v


def test_parts_round_trip_in_python_and_compiled_code() -> None:
    rng = np.random.default_rng(0)
    vec = rng.normal(size=7)
    mat = rng.normal(size=(4, 5))
    fort = np.asfortranarray(rng.normal(size=(6, 3)))
    scal = np.array([1.5, -0.0, 3.0])
    buf = packed.pack([vec, mat, fort, scal])
    v, m, f, s = packed.views(buf)
    np.testing.assert_array_equal(v, vec)
    np.testing.assert_array_equal(m, mat)
    np.testing.assert_array_equal(f, fort)
    assert f.flags.f_contiguous and not f.flags.c_contiguous
    assert m.flags.c_contiguous
    for view in (v, m, f, s):
        assert np.shares_memory(view, buf)
    # the copies are the buffer's own: changing the inputs changes nothing in it
    vec[0] = 99.0
    assert v[0] != 99.0
    addr = packed.address_of(buf)
    np.testing.assert_array_equal(_read_vector(addr, 0), v)
    np.testing.assert_array_equal(_read_matrix(addr, 1), m)
    np.testing.assert_array_equal(_read_fortran(addr, 2), f)
    np.testing.assert_array_equal(_read_vector(addr, 2), f.ravel(order="F"))
    assert np.signbit(packed.scalar_at(addr, 3, 1))
    assert packed.scalar_at(addr, 3, 2) == 3.0
    _write(addr, 2, 4, 1, 7.25)  # column-major indexing in compiled code ...
    assert f[4, 1] == 7.25  # ... is the view's
    assert packed.address_of(f) == addr + 8 * int(buf[1 + 4 * 2])


def test_parts_start_on_64_byte_boundaries_and_empty_ones_stay_empty() -> None:
    parts = [np.ones(3), np.zeros((4, 0)), np.full((2, 3), 2.0), np.zeros(0), np.ones(5)]
    buf = packed.pack(parts)
    views = packed.views(buf)
    for part, view in zip(parts, views, strict=True):
        assert view.shape == part.shape
        np.testing.assert_array_equal(view, part)
        if view.size:
            assert packed.address_of(view) % 64 == 0
    assert not np.shares_memory(views[2], views[4])


def test_a_part_of_three_dimensions_is_refused() -> None:
    with pytest.raises(ValueError, match="part 0 has 3 dimensions"):
        packed.pack([np.zeros((2, 2, 2))])
