"""The control steps of one closed-loop run: feedback, the timed ``observe()`` + ``step()``,
the command checks and the flap drive (SPEC sections 3, 10 and 11.1).

The drive is the compiled kernel of :mod:`cueing_bench.model.flap_kernel`; this module is
the Python around it, written to do as little as possible between two timed steps: plain
floats and lists on the single flap, one kernel call per step (which also returns the
next step's feedback), the row-budget check once per 64 steps.
"""

from __future__ import annotations

import array
import gc
import itertools
import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
from cueing_bench.errors import AlgorithmError, RowTimeoutError
from cueing_bench.model import flap_kernel
from cueing_bench.model.jit import entry_point
from cueing_bench.sim.algorithm import CueingAlgorithm
from numba.core import types as numba_types
from numpy.typing import NDArray

__all__ = ["BUDGET_CHECK_STEPS", "COMMAND_VIOLATION_TOL_RAD", "StepLog", "run_steps"]

#: Tolerance [rad] beyond which a command counts as leaving the angle limits.
COMMAND_VIOLATION_TOL_RAD = flap_kernel.VIOLATION_TOL_RAD
#: The row budget is checked before every this many control steps.
BUDGET_CHECK_STEPS = 64


@dataclass(frozen=True)
class StepLog:
    """What the control steps of a run produced.

    Attributes
    ----------
    commands, theta_end, velocity : ndarray, shape (n_ctrl, n_flaps)
        Each step's command [rad], and the angle [rad] at the end of and the velocity
        [rad/s] over its servo segment.
    flags : ndarray of int64, shape (n_ctrl, n_flaps)
        Limit flags of each segment.
    step_ns : ndarray of int64, shape (n_ctrl,)
        Wall time of each ``observe()`` + ``step()`` [ns].
    violations, violations_settle : int
        Commands beyond the angle limits (by more than
        :data:`COMMAND_VIOLATION_TOL_RAD`): in all and before step ``n_settle``.
    failures_settle : int
        The algorithm's ``solver_failure_count`` at step ``n_settle``.
    """

    commands: NDArray[np.float64]
    theta_end: NDArray[np.float64]
    velocity: NDArray[np.float64]
    flags: NDArray[np.int64]
    step_ns: NDArray[np.int64]
    violations: int
    violations_settle: int
    failures_settle: int


def _chunks(n_ctrl: int, *splits: int) -> list[tuple[int, int]]:
    """Spans of at most :data:`BUDGET_CHECK_STEPS` steps, split at each of ``splits``."""
    edges = sorted({*range(0, n_ctrl, BUDGET_CHECK_STEPS), *(min(s, n_ctrl) for s in splits),
                    n_ctrl})
    return list(itertools.pairwise(edges))


def _future(padded: Any, held_preview: NDArray[np.float64] | None, feed: NDArray[np.float64],
            k: int, preview_n: int) -> NDArray[np.float64]:
    """Step ``k``'s preview: the next ``preview_n`` demands, or the held frame."""
    if held_preview is None:
        return padded[k + 1:k + 1 + preview_n]
    held_preview[...] = feed[k]  # a host delivered nothing beyond the held frame
    return held_preview


def run_steps(algorithm: CueingAlgorithm, packed: NDArray[np.float64],
              neutral: NDArray[np.float64], feed: NDArray[np.float64],
              padded: NDArray[np.float64] | None, preview_n: int, held: bool,
              sample_seg: NDArray[np.int64], sample_age: float,
              theta_max: NDArray[np.float64], n_settle: int, t_step: NDArray[np.float64],
              flap_names: tuple[str, ...] | None, budget_s: float | None) -> StepLog:
    """Run the control steps of one closed loop.

    Parameters
    ----------
    algorithm : CueingAlgorithm
        Reset already.
    packed : ndarray
        The flaps' drives, :func:`~cueing_bench.model.flap_kernel.pack_plant`.
    neutral : ndarray, shape (n_flaps,)
        Each flap's rest angle before segment 0 [rad].
    feed : ndarray, shape (n_ctrl,) or (n_ctrl, n_channels)
        The demand each ``step()`` is given [m/s^2] (1-D: the scalar interface).
    padded : ndarray or None
        ``feed`` followed by ``preview_n`` copies of its last row: step ``k``'s preview
        (the second argument of ``step()``) is ``padded[k + 1:k + 1 + preview_n]``; None
        without preview.
    preview_n : int
        Preview length [control steps].
    held : bool
        A host delivered the frames (SPEC 12.7): the preview holds the current frame.
    sample_seg : ndarray of int64, shape (n_ctrl,)
        The segment whose end is each step's feedback (negative: none has ended).
    sample_age : float
        The feedback's age [control periods] once a segment has ended.
    theta_max : ndarray, shape (n_flaps,)
        Angle limits [rad] of the violation count.
    n_settle : int
        The first scored step (the counters' split).
    t_step : ndarray, shape (n_ctrl,)
        Time of each step [s] (for messages).
    flap_names : tuple of str or None
        The flaps of the seat (for messages); None: the single flap.
    budget_s : float or None
        Wall-time budget [s].

    Raises
    ------
    AlgorithmError
        The algorithm raised, or returned a non-finite command or not one per flap.
    RowTimeoutError
        The budget ran out.
    """
    n_ctrl, nf = feed.shape[0], neutral.size
    back = np.arange(n_ctrl) - sample_seg  # one age >= 1: the problem's timing ensures it
    run = flap_kernel.run_buffer(packed, n_ctrl, neutral, int(back.max()))
    if np.any(back != back[0]):
        raise AlgorithmError("the feedback schedule is not one segment age")
    buf = run.buf
    first_fb = int(back[0])  # the first step whose feedback is a segment's end (age > 0)
    step_ns = array.array("q")  # int64 [ns], no object per step
    name = algorithm.algorithm_name()
    lo_bad = -COMMAND_VIOLATION_TOL_RAD
    hi_bad = theta_max + COMMAND_VIOLATION_TOL_RAD
    clock = time.perf_counter_ns
    deadline_ns = None if budget_s is None else clock() + int(budget_s * 1e9)
    violations = violations_settle = failures_settle = 0
    step: Any = algorithm.step
    observe: Any = algorithm.observe
    ns_append = step_ns.append
    chunks = _chunks(n_ctrl, n_settle, first_fb)
    preview = padded is not None
    held_preview = np.empty((preview_n, *feed.shape[1:])) if preview and held else None
    gc_was_on = gc.isenabled()
    gc.disable()
    k = 0
    try:
        if flap_names is None:
            kstep = entry_point(flap_kernel.step_one_at, numba_types.int64, numba_types.float64)
            address = run.address  # `run` keeps the buffer alive through the loop
            feed_list = feed.tolist()
            hi0 = float(hi_bad[0])
            fb_theta, fb_v = float(neutral[0]), 0.0
            for a, b in chunks:
                if a == n_settle:  # t = 0: the counters cover the scored span only
                    violations_settle = violations
                    failures_settle = int(getattr(algorithm, "solver_failure_count", 0))
                if deadline_ns is not None and a % BUDGET_CHECK_STEPS == 0 \
                        and clock() > deadline_ns:
                    raise RowTimeoutError(f"{name} exceeded the row budget of {budget_s:g} s "
                                          f"at t = {t_step[a]:.3f} s")
                age = sample_age if a >= first_fb else 0.0  # 0: the flap rests at neutral
                for k in range(a, b):
                    if not preview:
                        t0 = clock()
                        observe(fb_theta, fb_v, age)
                        cmd = step(feed_list[k])
                        t1 = clock()
                    else:
                        f = _future(padded, held_preview, feed, k, preview_n)
                        t0 = clock()
                        observe(fb_theta, fb_v, age)
                        cmd = step(feed_list[k], f)
                        t1 = clock()
                    ns_append(t1 - t0)
                    try:
                        x = float(cmd)
                    except (TypeError, ValueError):
                        raise AlgorithmError(f"{name}.step() returned {type(cmd).__name__}, "
                                             "not a number") from None
                    if not lo_bad <= x <= hi0:
                        if not math.isfinite(x):
                            raise AlgorithmError(f"{name}.step() returned a non-finite "
                                                 f"command ({x}) at t = {t_step[k]:.4f} s")
                        violations += 1
                    fb_theta, fb_v = kstep(address, x)
        else:
            fb_t, fb_vv = run.fb_theta, run.fb_v  # reused: the seat's feedback
            kall = entry_point(flap_kernel.step_all, numba_types.float64[::1])
            cbuf = run.commands
            for a, b in chunks:
                if a == n_settle:
                    violations_settle = violations
                    failures_settle = int(getattr(algorithm, "solver_failure_count", 0))
                if deadline_ns is not None and a % BUDGET_CHECK_STEPS == 0 \
                        and clock() > deadline_ns:
                    raise RowTimeoutError(f"{name} exceeded the row budget of {budget_s:g} s "
                                          f"at t = {t_step[a]:.3f} s")
                age = sample_age if a >= first_fb else 0.0
                for k in range(a, b):
                    d = feed[k]
                    if not preview:
                        t0 = clock()
                        observe(fb_t, fb_vv, age)
                        cmd = step(d)
                        t1 = clock()
                    else:
                        f = _future(padded, held_preview, feed, k, preview_n)
                        t0 = clock()
                        observe(fb_t, fb_vv, age)
                        cmd = step(d, f)
                        t1 = clock()
                    ns_append(t1 - t0)
                    try:
                        cbuf[:] = np.asarray(cmd, dtype=float).reshape(nf)
                    except (TypeError, ValueError):
                        raise AlgorithmError(f"{name}.step() returned {cmd!r}, not {nf} flap "
                                             f"angles ({', '.join(flap_names)})") from None
                    status = kall(buf)
                    if status:
                        if status == 2:
                            raise AlgorithmError(f"{name}.step() returned a non-finite "
                                                 f"command ({cbuf}) at t = {t_step[k]:.4f} s")
                        violations += 1
    except (AlgorithmError, RowTimeoutError):
        raise
    except Exception as exc:
        raise AlgorithmError(f"{name}.step() raised at t = {t_step[k]:.4f} s: "
                             f"{type(exc).__name__}: {exc}") from exc
    finally:
        if gc_was_on:
            gc.enable()
    seg = run.state[1:]
    return StepLog(commands=seg[:, :, 3].copy(), theta_end=seg[:, :, 0].copy(),
                   velocity=seg[:, :, 1].copy(), flags=seg[:, :, 2].astype(np.int64),
                   step_ns=np.frombuffer(step_ns, dtype=np.int64).copy(), violations=violations,
                   violations_settle=violations_settle, failures_settle=failures_settle)
