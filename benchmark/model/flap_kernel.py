"""The flap drive of :class:`~cueing_bench.model.flap_drive.FlapSimulator`, compiled: the
same operations in the same order (SPEC sections 3 and 12.5), so that every result is
bit-identical to the Python reference, at a fraction of its cost per control period.

One control period of one flap is :func:`advance_packed`; the closed loop calls
:func:`step_one` (the single flap) or :func:`step_all` (the seat) once per control step,
on one float64 buffer per run (:func:`run_buffer`: one array argument is the cheapest
call numba offers) that holds each flap's parameters, cam tables and their bucket
indexes (:func:`pack_plant`) and the state of every segment.

Compiled by numba (no ``fastmath``: IEEE operations in the order written; Python's
``min``/``max`` argument order is kept for signed zeros) and cached on disk in the user's
cache folder (:func:`~cueing_bench.model.jit.kernel_cache_dir`), so the one-time compile
cost is paid at the first run after an install (:func:`ensure_compiled` measures it).
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from cueing_bench.model import packed
from cueing_bench.model.jit import cache_dir, cached_njit, f8_pointer, kernel_cache_dir, numba
from cueing_bench.model.plant import GSeatPlant
from numpy.typing import NDArray

__all__ = ["BUFFER_HEADER", "HEADER", "VIOLATION_TOL_RAD", "RunBuffer", "advance_packed",
           "cache_dir", "compile_notice", "ensure_compiled", "pack_plant",
           "run_buffer", "step_all", "step_one"]

_jit = cached_njit

#: Degrees to radians, as :data:`cueing_bench.units.DEG` (the same float).
_DEG = math.pi / 180.0
_LIMIT_ANGLE, _LIMIT_RATE, _LIMIT_ACCEL = 1, 2, 4

# The packed row of one flap: a header, the believed cam's disk and flap tables, the true
# cam's, and a bucket index of each table that is searched (a start row per bucket of
# equal width, so that a look-up walks a row or two instead of bisecting).
_THETA_MAX, _RATE, _A_MAX, _HAS_A, _Q, _HAS_Q, _SHAPE, _MISMATCH, _DT = range(9)
_N_BEL, _N_TRUE = 9, 10
_O_BEL_D, _O_BEL_F, _O_TRUE_D, _O_TRUE_F = 11, 12, 13, 14
_O_IDX_BEL_F, _O_IDX_BEL_D, _O_IDX_TRUE_D = 15, 16, 17
#: Length of the header of a packed row.
HEADER = 18
#: Length of the header of a run's buffer (:func:`run_buffer`).
BUFFER_HEADER = 8
# its slots: flaps, packed row width, offsets of the states, commands and feedback, the
# next segment, and the feedback's distance back [control periods]
# and the buffer's length
_B_FLAPS, _B_WIDTH, _B_STATE, _B_COMMANDS, _B_FEEDBACK, _B_NEXT, _B_BACK, _B_SIZE = range(8)
#: Tolerance [rad] beyond which a command counts as leaving the angle limits.
VIOLATION_TOL_RAD = 1e-9


@_jit
def _pymin(a: float, b: float) -> float:  # pragma: no cover - compiled
    """Python's ``min(a, b)`` (the first of equal values: signed zeros kept)."""
    return b if b < a else a


@_jit
def _pymax(a: float, b: float) -> float:  # pragma: no cover - compiled
    """Python's ``max(a, b)``."""
    return b if b > a else a


@_jit
def _interp(x: float, p: NDArray[np.float64], xo: int, yo: int, n: int,
            io: int) -> float:  # pragma: no cover - compiled
    """``cueing_bench.model.plant._interp`` on the tables ``p[xo:xo+n]``,
    ``p[yo:yo+n]``: the interval of ``bisect_right`` (walked to from the start row of
    ``x``'s bucket in the index at ``p[io]``), then the same linear formula."""
    if x <= p[xo]:
        return p[yo]
    if x >= p[xo + n - 1]:
        return p[yo + n - 1]
    n_bkt = int(p[io + 2])
    b = int((x - p[io]) * p[io + 1])
    if b < 0:
        b = 0
    elif b > n_bkt - 1:
        b = n_bkt - 1
    i = int(p[io + 3 + b])
    # the unique i with p[xo + i - 1] <= x < p[xo + i] (1 <= i <= n - 1): bisect_right's
    while p[xo + i - 1] > x:
        i -= 1
    while x >= p[xo + i]:
        i += 1
    x0, x1 = p[xo + i - 1], p[xo + i]
    y0, y1 = p[yo + i - 1], p[yo + i]
    return y0 + (y1 - y0) * (x - x0) / (x1 - x0)


@_jit
def _flap_to_disk_bel(p: NDArray[np.float64], flap_deg: float) -> float:  # pragma: no cover
    """The believed cam's inverse map [deg]."""
    return _interp(flap_deg, p, int(p[_O_BEL_F]), int(p[_O_BEL_D]), int(p[_N_BEL]),
                   int(p[_O_IDX_BEL_F]))


@_jit
def _disk_to_flap_bel(p: NDArray[np.float64], disk_deg: float) -> float:  # pragma: no cover
    """The believed cam's forward map [deg]."""
    return _interp(disk_deg, p, int(p[_O_BEL_D]), int(p[_O_BEL_F]), int(p[_N_BEL]),
                   int(p[_O_IDX_BEL_D]))


@_jit
def _disk_to_flap_true(p: NDArray[np.float64], disk_deg: float) -> float:  # pragma: no cover
    """The true cam's forward map [deg]."""
    return _interp(disk_deg, p, int(p[_O_TRUE_D]), int(p[_O_TRUE_F]), int(p[_N_TRUE]),
                   int(p[_O_IDX_TRUE_D]))


@_jit
def _disk_max_true(p: NDArray[np.float64]) -> float:  # pragma: no cover - compiled
    """The true cam's full disk travel [deg]."""
    return p[int(p[_O_TRUE_D]) + int(p[_N_TRUE]) - 1]


@_jit
def _drive_target(p: NDArray[np.float64], theta: float, q: float,
                  has_q: bool) -> float:  # pragma: no cover - compiled
    """``drive_target_rad(theta, believed, true, q)`` (with one cam:
    ``CamMap.quantise_rad``): flap -> disk through the believed cam -> rounded to ``q``
    (half away from zero) -> flap through the true cam [rad]."""
    disk = _flap_to_disk_bel(p, theta / _DEG)
    if has_q:
        disk = math.copysign(math.floor(abs(disk) / q + 0.5) * q, disk)
    disk = _pymin(_pymax(disk, 0.0), _disk_max_true(p))
    return _disk_to_flap_true(p, disk) * _DEG


@_jit
def _braking(room: float, dt: float, a_max: float) -> float:  # pragma: no cover - compiled
    """``flap_drive._braking_velocity_radps``."""
    if room <= 0.0:
        return 0.0
    d = a_max * dt
    n = math.floor((-1.0 + math.sqrt(1.0 + 8.0 * room / (dt * d))) / 2.0)
    return (room / dt + d * n * (n + 1) / 2.0) / (n + 1)


@_jit
def _own_rounding(p: NDArray[np.float64], c: float, disk_c: float, q: float, k: int,
                  lo: float, hi: float) -> float:  # pragma: no cover - compiled
    """``_drive_target(p, c, q, True)`` given ``disk_c``, the believed disk angle of ``c``,
    its level below ``k`` and the flap angles ``lo``, ``hi`` [rad] of levels ``k`` and
    ``k + 1``: with one cam and ``disk_c >= 0`` the rounded level is ``k`` or ``k + 1``
    and its angle is ``lo`` or ``hi`` (the same operations on the same table), so no
    look-up is repeated; otherwise the full map."""
    if p[_MISMATCH] == 0.0 and disk_c >= 0.0:
        steps = math.floor(abs(disk_c) / q + 0.5)
        if steps == k:
            return lo
        if steps == k + 1:
            return hi
    return _drive_target(p, c, q, True)


@_jit
def _shaped_target(p: NDArray[np.float64], target: float, theta: float,
                   v_prev: float, dt: float) -> tuple[float, int]:  # pragma: no cover
    """``FlapSimulator._shaped_target``."""
    rate = p[_RATE]
    v_lo, v_hi = -rate, rate
    if p[_HAS_A] != 0.0:
        dv = p[_A_MAX] * dt
        v_lo = _pymax(v_lo, v_prev - dv)
        v_hi = _pymin(v_hi, v_prev + dv)
    r_lo, r_hi = theta + v_lo * dt, theta + v_hi * dt
    flags = 0
    c = target
    if c > r_hi:
        c = r_hi
        flags = _LIMIT_RATE if v_hi == rate else _LIMIT_ACCEL
    elif c < r_lo:
        c = r_lo
        flags = _LIMIT_RATE if v_lo == -rate else _LIMIT_ACCEL
    mismatch = p[_MISMATCH] != 0.0
    if p[_HAS_Q] == 0.0:  # only the clip (through the drive's cam when it is mismatched)
        return (_drive_target(p, c, 0.0, False) if mismatch else c), flags
    q = p[_Q]
    theta_max = p[_THETA_MAX]
    disk_max = p[int(p[_O_BEL_D]) + int(p[_N_BEL]) - 1]
    disk_c = _flap_to_disk_bel(p, c / _DEG)
    k = math.floor(_pymax(disk_c, 0.0) / q)
    d_lo = k * q
    d_hi = _pymin((k + 1) * q, disk_max)
    lo = _disk_to_flap_bel(p, d_lo) * _DEG
    hi = _disk_to_flap_bel(p, d_hi) * _DEG
    if (lo >= r_lo and hi <= r_hi) or (  # both reachable, or a tie: the drive's rounding
            abs(_pymin(_pymax(lo, r_lo), r_hi) - c) == abs(_pymin(_pymax(hi, r_lo), r_hi) - c)):
        return _pymin(_own_rounding(p, c, disk_c, q, k, lo, hi), theta_max), flags
    e_lo = abs(_pymin(_pymax(lo, r_lo), r_hi) - c)
    e_hi = abs(_pymin(_pymax(hi, r_lo), r_hi) - c)
    disk = d_lo if e_lo < e_hi else d_hi
    end = _disk_to_flap_true(p, _pymin(disk, _disk_max_true(p))) * _DEG
    return _pymin(end, theta_max), flags


@_jit
def advance_packed(p: NDArray[np.float64], theta: float, v_prev: float,
                   command: float) -> tuple[float, float, int]:  # pragma: no cover
    """``FlapSimulator.advance`` of a finite ``command`` [rad] from the state ``theta``
    [rad], ``v_prev`` [rad/s] over one control period ``p[_DT]``: the end angle [rad], the
    segment's velocity [rad/s] and the limit flags."""
    theta_max = p[_THETA_MAX]
    dt = p[_DT]
    flags = 0
    target = _pymin(_pymax(command, 0.0), theta_max)
    if target != command:
        flags |= _LIMIT_ANGLE
    if p[_SHAPE] != 0.0:
        target, shaped = _shaped_target(p, target, theta, v_prev, dt)
        flags |= shaped
    elif p[_HAS_Q] != 0.0 or p[_MISMATCH] != 0.0:
        target = _pymin(_drive_target(p, target, p[_Q], p[_HAS_Q] != 0.0), theta_max)
    v = (target - theta) / dt
    rate = p[_RATE]
    if abs(v) > rate:
        v = math.copysign(rate, v)
        flags |= _LIMIT_RATE
    if p[_HAS_A] != 0.0:
        a_max = p[_A_MAX]
        dv = a_max * dt
        hi = _pymin(_pymin(v_prev + dv, rate), _braking(theta_max - theta, dt, a_max))
        lo = _pymax(_pymax(v_prev - dv, -rate), -_braking(theta, dt, a_max))
        v_lim = _pymax(lo, _pymin(v, hi)) if lo <= hi else hi
        if v_lim != v:
            flags |= _LIMIT_ACCEL
        v = v_lim
    theta_end = _pymin(_pymax(theta + v * dt, 0.0), theta_max)
    v = (theta_end - theta) / dt
    return theta_end, v, flags


#: Floats per flap of the last-advance memo (:func:`_advance_memo`): its inputs (angle,
#: velocity, command), its outputs (end angle, velocity, flags) and a valid flag.
MEMO_WIDTH = 7


@_jit
def _same(a: float, b: float) -> bool:  # pragma: no cover - compiled
    """``a`` and ``b`` are the same float (a signed zero is not the other zero)."""
    return a == b and math.copysign(1.0, a) == math.copysign(1.0, b)


@_jit
def _advance_memo(buf: NDArray[np.float64], mo: int, p: NDArray[np.float64], theta: float,
                  v_prev: float, command: float) -> tuple[float, float, int]:  # pragma: no cover
    """:func:`advance_packed`, which is a function of its arguments alone, remembered for
    the last arguments of each flap at ``buf[mo:mo + MEMO_WIDTH]``: a flap at rest under a
    held command (``none``, an idle channel) is not recomputed; the same floats out."""
    if (buf[mo + 6] != 0.0 and _same(buf[mo], theta) and _same(buf[mo + 1], v_prev)
            and _same(buf[mo + 2], command)):
        return buf[mo + 3], buf[mo + 4], int(buf[mo + 5])
    theta_end, v, flags = advance_packed(p, theta, v_prev, command)
    buf[mo] = theta
    buf[mo + 1] = v_prev
    buf[mo + 2] = command
    buf[mo + 3] = theta_end
    buf[mo + 4] = v
    buf[mo + 5] = flags
    buf[mo + 6] = 1.0
    return theta_end, v, flags


@_jit
def _feedback_row(buf: NDArray[np.float64], k: int) -> int:  # pragma: no cover - compiled
    """The state row of the feedback of step ``k + 1``: segment ``k + 1 - back``, or row 0
    (the neutral rest) while no segment has ended."""
    j = k + 1 - int(buf[_B_BACK])
    return j + 1 if j >= 0 else 0


@_jit
def step_one(buf: NDArray[np.float64], command: float) -> tuple[float, float]:  # pragma: no cover
    """The next segment of the single flap toward a finite ``command`` [rad], in the run's
    buffer (:func:`run_buffer`, which counts the segments); returns the next step's
    feedback: angle [rad] and velocity [rad/s]."""
    k = int(buf[_B_NEXT])
    buf[_B_NEXT] = k + 1
    so = int(buf[_B_STATE])
    p = buf[BUFFER_HEADER:BUFFER_HEADER + int(buf[_B_WIDTH])]
    s = so + 4 * k
    mo = int(buf[_B_FEEDBACK]) + 2  # the memo after the feedback slots
    theta_end, v, flags = _advance_memo(buf, mo, p, buf[s], buf[s + 1], command)
    s += 4
    buf[s] = theta_end
    buf[s + 1] = v
    buf[s + 2] = flags
    buf[s + 3] = command
    f = so + 4 * _feedback_row(buf, k)
    return buf[f], buf[f + 1]


@_jit
def step_one_at(address: int, command: float) -> tuple[float, float]:  # pragma: no cover
    """:func:`step_one` on the buffer at ``address`` (``RunBuffer.address``): an integer
    argument instead of an array skips numba's array unboxing, about a sixth of a call.
    The caller keeps the buffer alive (:class:`RunBuffer` holds it)."""
    ptr: Any = f8_pointer(address)  # type: ignore[call-arg]
    head = numba.carray(ptr, (BUFFER_HEADER,))
    return step_one(numba.carray(ptr, (int(head[_B_SIZE]),)), command)


@_jit
def step_all(buf: NDArray[np.float64]) -> int:  # pragma: no cover - compiled
    """The next segment of every flap toward the commands [rad] in the buffer's command
    slots; the next step's feedback into its feedback slots.

    Returns 2 (nothing moved) when a command is not finite, else 1 when a command leaves
    ``[0, theta_max]`` by more than :data:`VIOLATION_TOL_RAD`, else 0.
    """
    nf = int(buf[_B_FLAPS])
    width = int(buf[_B_WIDTH])
    so = int(buf[_B_STATE])
    co = int(buf[_B_COMMANDS])
    fo = int(buf[_B_FEEDBACK])
    k = int(buf[_B_NEXT])
    status = 0
    for i in range(nf):
        c = buf[co + i]
        if not math.isfinite(c):
            return 2
        theta_max = buf[BUFFER_HEADER + i * width + _THETA_MAX]
        if c < -VIOLATION_TOL_RAD or c > theta_max + VIOLATION_TOL_RAD:
            status = 1
    buf[_B_NEXT] = k + 1
    for i in range(nf):
        p = buf[BUFFER_HEADER + i * width:BUFFER_HEADER + (i + 1) * width]
        s = so + 4 * (k * nf + i)
        theta_end, v, flags = _advance_memo(buf, fo + 2 * nf + MEMO_WIDTH * i, p, buf[s],
                                            buf[s + 1], buf[co + i])
        s += 4 * nf
        buf[s] = theta_end
        buf[s + 1] = v
        buf[s + 2] = flags
        buf[s + 3] = buf[co + i]
    row = _feedback_row(buf, k)
    for i in range(nf):
        f = so + 4 * (row * nf + i)
        buf[fo + i] = buf[f]
        buf[fo + nf + i] = buf[f + 1]
    return status


def _bucket_index(xs: NDArray[np.float64]) -> NDArray[np.float64]:
    """A strictly increasing table's bucket index: ``[x0, 1 / width, n_buckets, start
    row of each bucket...]`` with ``n - 1`` buckets of equal width over the table."""
    n_bkt = xs.size - 1
    width = (xs[-1] - xs[0]) / n_bkt
    edges = xs[0] + np.arange(n_bkt) * width
    starts = np.clip(np.searchsorted(xs, edges, side="right"), 1, xs.size - 1)
    return np.concatenate([[xs[0], 1.0 / width, n_bkt], starts.astype(float)])


def pack_plant(plants: Sequence[GSeatPlant], dt_s: float) -> NDArray[np.float64]:
    """One packed row per plant for a control period of ``dt_s`` [s]: its limits,
    quantum, shaping, cam tables (the cam the drive believes, then the one that moves the
    flap) and their bucket indexes; shape ``(n_flaps, width)``."""
    rows = []
    for plant in plants:
        lim = plant.limits
        q = plant.disk_quantum_deg
        believed = plant.drive_cam if plant.drive_cam is not None else plant.cam
        true = plant.cam
        a_max = lim.accel_max_radps2
        head = np.zeros(HEADER)
        head[_THETA_MAX] = lim.theta_max_rad
        head[_RATE] = lim.rate_max_radps
        head[_A_MAX] = 0.0 if a_max is None else a_max
        head[_HAS_A] = a_max is not None
        head[_Q] = 0.0 if q is None else q
        head[_HAS_Q] = q is not None
        head[_SHAPE] = bool(plant.drive_shaping)
        head[_MISMATCH] = plant.drive_cam is not None
        head[_DT] = dt_s
        head[_N_BEL] = believed.disk_deg.size
        head[_N_TRUE] = true.disk_deg.size
        parts = [(_O_BEL_D, believed.disk_deg), (_O_BEL_F, believed.flap_deg),
                 (_O_TRUE_D, true.disk_deg), (_O_TRUE_F, true.flap_deg),
                 (_O_IDX_BEL_F, _bucket_index(believed.flap_deg)),
                 (_O_IDX_BEL_D, _bucket_index(believed.disk_deg)),
                 (_O_IDX_TRUE_D, _bucket_index(true.disk_deg))]
        offset = HEADER
        for slot, part in parts:
            head[slot] = offset
            offset += part.size
        rows.append(np.concatenate([head, *(part for _, part in parts)]))
    out = np.zeros((len(rows), max(r.size for r in rows)))
    for i, r in enumerate(rows):
        out[i, :r.size] = r
    return out


@dataclass(frozen=True)
class RunBuffer:
    """The one float64 array a run's kernel calls work in, and views of its parts.

    Attributes
    ----------
    buf : ndarray
        Header, the packed plants, the segment states, the commands, the feedback and
        each flap's last-advance memo.
    state : ndarray, shape (n_ctrl + 1, n_flaps, 4)
        Row ``k + 1``: segment ``k``'s end angle [rad], velocity [rad/s], limit flags and
        command [rad]; row 0: each flap at rest at its neutral angle.
    commands : ndarray, shape (n_flaps,)
        The command slots :func:`step_all` reads [rad].
    fb_theta, fb_v : ndarray, shape (n_flaps,)
        The feedback slots it writes [rad], [rad/s].
    """

    buf: NDArray[np.float64]
    state: NDArray[np.float64]
    commands: NDArray[np.float64]
    fb_theta: NDArray[np.float64]
    fb_v: NDArray[np.float64]

    @property
    def address(self) -> int:
        """The buffer's data address (valid while this object lives)."""
        return packed.address_of(self.buf)


def run_buffer(packed: NDArray[np.float64], n_ctrl: int, neutral: NDArray[np.float64],
               back: int) -> RunBuffer:
    """The buffer of a run of ``n_ctrl`` control steps of the flaps ``packed``
    (:func:`pack_plant`) from rest at ``neutral`` [rad]; step ``k``'s feedback is the end
    of segment ``k - back`` (``back >= 1``, SPEC 11.1)."""
    if back < 1:
        raise ValueError(f"feedback from segment k - {back}: it has not run yet")
    nf, width = packed.shape
    so = BUFFER_HEADER + nf * width
    n_state = (n_ctrl + 1) * nf * 4
    co = so + n_state
    fo = co + nf
    buf = np.zeros(fo + 2 * nf + MEMO_WIDTH * nf)  # the last-advance memo of each flap
    buf[:8] = (nf, width, so, co, fo, 0, back, buf.size)
    buf[BUFFER_HEADER:so] = packed.ravel()
    state = buf[so:co].reshape(n_ctrl + 1, nf, 4)
    state[0, :, 0] = neutral
    buf[fo:fo + nf] = neutral
    return RunBuffer(buf, state, buf[co:fo], buf[fo:fo + nf], buf[fo + nf:fo + 2 * nf])


def compile_notice(extra: Sequence[tuple[Any, Sequence[Any]]] = ()) -> str | None:
    """Compile or load the suite's kernels (:func:`ensure_compiled`, then each ``extra``
    ``(compile_function, dispatchers)`` of a higher layer, e.g. the MPC step's); a
    one-line notice of the one-time cost when one of them was compiled, None when the
    cache served them all."""
    t0 = time.perf_counter()
    ensure_compiled()
    for compile_more, _ in extra:
        compile_more()
    seconds = time.perf_counter() - t0
    from cueing_bench.model import exact_kernel, filter_kernel

    compiled: tuple[Any, ...] = (step_one, step_one_at, step_all, *exact_kernel.kernels(),
                                 *filter_kernel.kernels(), *(d for _, ds in extra for d in ds))
    misses = sum(sum(f.stats.cache_misses.values()) for f in compiled)
    if not misses:
        return None
    return (f"compiled the numba kernels (flap drive, filters, exact response, MPC step) in "
            f"{seconds:.1f} s (once per install or upgrade; cached in {kernel_cache_dir()})")


def ensure_compiled() -> float:
    """Compile (or load from the cache) the kernel's entry points; the wall time [s] it
    took. Long only at the first run after an install or an upgrade."""
    # the exact response's state filters and the linear filters' steps
    from cueing_bench.model import exact_kernel, filter_kernel

    t0 = time.perf_counter()
    exact_kernel.compile_kernel()
    filter_kernel.compile_kernel()
    for nf in (1, 2):
        run = run_buffer(pack_plant([GSeatPlant()] * nf, 0.01), 2, np.zeros(nf), 1)
        if nf == 1:
            step_one(run.buf, 0.01)
            step_one_at(run.address, 0.01)
        else:
            run.commands[:] = 0.01
            step_all(run.buf)
    return time.perf_counter() - t0
