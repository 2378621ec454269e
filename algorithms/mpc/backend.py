"""The interface between the linear cueing MPC and a QP solver (qpsolvers' idiom).

A backend is a small object built once per algorithm instance: :meth:`QPBackend.setup`
receives the QP data (:class:`~cueing_bench.algorithms.mpc.qp.QPData`), :meth:`QPBackend.solve`
takes the per-step vectors and answers with a :class:`QPResult` (like
``qpsolvers.Solution``: found, x, plus the iteration count and a status text),
:meth:`QPBackend.reset` forgets warm-start information. One backend module per solver:
``cueing_bench.algorithms.mpc_daqp``, ``mpc_osqp``, ``mpc_qp`` (any qpsolvers backend),
``mpc_casadi`` (``casadi.conic`` plugins).
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import sys
from collections.abc import Iterator
from typing import TYPE_CHECKING, Protocol

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:
    from cueing_bench.algorithms.mpc.qp import QPData

__all__ = ["QPBackend", "QPResult", "quiet_c_stdout"]

Array = NDArray[np.float64]


class QPResult:
    """Answer of one QP solve.

    A backend keeps one record and overwrites it at every solve (no allocation in the
    timed step): read it before the next call.

    Attributes
    ----------
    found : bool
        The solver reports an optimal solution (the MPC still checks it).
    x : ndarray or None
        The solution ``z`` (scaled decision vector), None when not found.
    iterations : int
        Solver iterations (ADMM iterations, active-set changes, ...).
    status : str
        The solver's own status text.
    """

    __slots__ = ("found", "iterations", "status", "x")

    def __init__(self) -> None:
        self.found = False
        self.x: Array | None = None
        self.iterations = 0
        self.status = ""

    def __repr__(self) -> str:
        return (f"QPResult(found={self.found}, iterations={self.iterations}, "
                f"status={self.status!r})")


class QPBackend(Protocol):
    """What the linear MPC needs from a QP solver."""

    #: Short name for reports (``daqp``, ``osqp``, ``qpsolvers:proxqp``, ...).
    name: str

    def setup(self, qp: QPData) -> None:
        """Build the solver's problem once: ``min 1/2 z'Pz + q'z, l <= Az <= u`` with
        ``P = qp.P`` (upper triangle), ``A = qp.A`` and the nominal bounds."""
        ...

    def solve(self, q: Array, lower: Array, upper: Array) -> QPResult:
        """Solve with new vectors (warm- or hot-started as the solver allows)."""
        ...

    def reset(self) -> None:
        """Forget the warm start (a new run)."""
        ...

    # Optional, for the linear MPC's compiled step: ``solve_vector(q, lower, upper)``
    # returns the solution alone (a 1-D C-contiguous float64 array of the QP's size) or
    # None, with ``solve_vector_contract = True`` on the backend (the step reads the
    # array unchecked; without the flag it checks the answer of ``solve``).


@contextlib.contextmanager
def quiet_c_stdout() -> Iterator[None]:
    """Silence what C libraries print on file descriptor 1 (qpOASES's banner)."""
    try:
        fd = sys.stdout.fileno()
    except (AttributeError, OSError, ValueError):
        yield
        return
    sys.stdout.flush()
    saved = os.dup(fd)
    try:
        with open(os.devnull, "w") as devnull:
            os.dup2(devnull.fileno(), fd)
            try:
                yield
            finally:
                _flush_c_stdio()  # what the library buffered goes to /dev/null too
    finally:
        os.dup2(saved, fd)
        os.close(saved)


def _flush_c_stdio() -> None:
    """``fflush(NULL)``: C's stdio buffers (a C++ banner may sit there until exit)."""
    with contextlib.suppress(OSError, AttributeError):  # no C library to ask
        ctypes.CDLL(None).fflush(None)
