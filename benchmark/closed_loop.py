"""Closed loop of one algorithm on one demand signal, with exact perception.

:func:`simulate` resamples the dataset to ``sim_dt_s``, calls ``step()`` once per control
period (timing each call), moves the flap through the plant (limits, cam, quantisation,
timing of SPEC section 3), computes the seat force, and evaluates the sensed pressure of
vehicle and seat force exactly (SPEC section 6): the vehicle force is held over each
sample, the flap moves linearly between samples, and the seat force's contact-loss floor
is applied exactly inside each sample period.
"""

from __future__ import annotations

import gc
import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from benchmark.algorithm import CueingAlgorithm
from benchmark.dataset import Dataset
from benchmark.errors import AlgorithmError, RowTimeoutError
from benchmark.exact import AffineSegments, hold_segments
from benchmark.perception import PerceptionModel
from benchmark.plant import LIMIT_ACCEL, LIMIT_ANGLE, LIMIT_RATE, CushionParams
from benchmark.problem import CueingProblem
from benchmark.warmup import warm_up

__all__ = ["TIMESERIES_COLUMNS", "SimResult", "flap_trajectory", "reference_force_N",
           "run_closed_loop", "sensed_relative", "sensed_seat_from_theta", "simulate"]

#: Time-series columns of SPEC section 8 (in this order).
TIMESERIES_COLUMNS: tuple[str, ...] = (
    "t_s", "demand_mps2", "theta_cmd_rad", "theta_rad", "theta_dot_radps", "force_vehicle_N",
    "force_seat_N", "sensed_vehicle", "sensed_seat", "sensed_error",
)

#: Tolerance [rad] beyond which a command counts as leaving the angle limits.
COMMAND_VIOLATION_TOL_RAD = 1e-9


def _seat_force_segments(c: CushionParams, h: float, theta_rad: NDArray[np.float64]
                         ) -> tuple[AffineSegments, NDArray[np.float64]]:
    """Affine seat-force segments (before the floor) and the flap rate per sample of
    period ``h`` [s]."""
    r, k, cs = c.lever_m_per_rad, c.stiffness_Npm, c.damping_Nspm
    theta_dot = np.empty_like(theta_rad)
    theta_dot[:-1] = np.diff(theta_rad) / h
    theta_dot[-1:] = 0.0
    theta_next = np.empty_like(theta_rad)
    theta_next[:-1] = theta_rad[1:]
    theta_next[-1:] = theta_rad[-1:]
    start = r * (k * theta_rad + cs * theta_dot)
    end = r * (k * theta_next + cs * theta_dot)
    return AffineSegments(start, end, h), theta_dot


def sensed_seat_from_theta(problem: CueingProblem, theta_rad: NDArray[np.float64],
                           neutral_rad: float = 0.0) -> NDArray[np.float64]:
    """Exact sensed pressure of the seat force for a flap angle sampled at ``sim_dt_s``
    and moving linearly between samples (contact-loss floor included), relative to the
    force at rest at ``neutral_rad`` (the preload)."""
    cushion = problem.simulated_plant.cushion
    seg, _ = _seat_force_segments(cushion, problem.sim_dt_s,
                                  np.asarray(theta_rad, dtype=float))
    return sensed_relative(problem.perception, seg, reference_force_N(cushion, neutral_rad))


def reference_force_N(c: CushionParams, neutral_rad: float) -> float:
    """Force [N] of a patch at rest at the neutral angle (the preload's force, SPEC 11.6)."""
    return max(0.0, c.lever_m_per_rad * c.stiffness_Npm * neutral_rad) if neutral_rad else 0.0


def sensed_relative(perception: PerceptionModel, seat: AffineSegments,
                    reference_N: float) -> NDArray[np.float64]:
    """Exact sensed pressure of the floored seat force ``max(0, F)`` relative to a constant
    reference force: ``P(max(0, F) - F_ref)`` with the perception model at steady state at
    ``F_ref`` at t = 0 (SPEC 11.6: the preload's force is the t = 0 reference). Computed
    as ``P(max(0, F)) - P(F_ref)`` from rest (the model is linear); ``F_ref = 0`` is the
    plain floored response."""
    y = perception.sensed(seat, floor_zero=True)
    if reference_N != 0.0:
        y = y - perception.sensed(hold_segments(np.full(seat.start.size, reference_N),
                                                seat.h_s))
    return y


def flap_trajectory(theta_end: NDArray[np.float64], velocity: NDArray[np.float64],
                    flags: NDArray[np.int64], neutral: float, n_sim: int, r: int,
                    lead_samples: int, h: float, dt: float, theta_max: float
                    ) -> tuple[NDArray[np.float64], NDArray[np.int64], NDArray[np.float64]]:
    """One flap's angle, limit flags and acceleration on the simulation grid from its
    servo segments (segment ``k`` spans samples ``(s_k, s_k + r]`` with
    ``s_k = k r + lead - r``; the flap rests at ``neutral`` before segment 0)."""
    n_ctrl = theta_end.size
    s0 = lead_samples - r
    idx = np.arange(n_sim) - s0
    seg = np.where(idx >= 1, (idx - 1) // r, -1)
    seg_c = np.clip(seg, 0, n_ctrl - 1)
    theta_start = np.concatenate([[neutral], theta_end[:-1]])
    frac = np.clip(idx - seg_c * r, 0, r) * h
    theta = np.where(seg < 0, neutral, theta_start[seg_c] + velocity[seg_c] * frac)
    past_end = seg > n_ctrl - 1
    theta = np.where(past_end, theta_end[-1], theta)
    theta = np.clip(theta, 0.0, theta_max)  # exact already; guards round-off only
    seg_flags = np.where((seg >= 0) & ~past_end, flags[seg_c], 0)
    v_prev = np.concatenate([[0.0], velocity[:-1]])
    accel_seg = (velocity - v_prev) / dt
    accel = np.where((seg >= 0) & ~past_end, accel_seg[seg_c], 0.0)
    return theta, seg_flags, accel


@dataclass(frozen=True)
class SimResult:
    """Outcome of one closed-loop run: the time series and the counters that go with it.

    Attributes
    ----------
    frame : pandas.DataFrame
        One row per simulation sample (see :func:`simulate`).
    step_time_ns : ndarray of int64
        Wall time of each control step (``observe()`` + ``step()``) [ns].
    n_steps : int
        Control steps.
    command_violation_count : int
        Steps whose command left the angle limits by more than 1e-9 rad.
    solver_failure_count : int
        Steps whose solver failed (as the algorithm counted them).
    problem : dict
        ``problem.describe()``.
    dataset, kind : str
        Dataset name and kind.
    step_time_s : float or None
        Step time of a step dataset.
    """

    frame: pd.DataFrame
    step_time_ns: NDArray[np.int64]
    n_steps: int
    command_violation_count: int
    solver_failure_count: int
    problem: dict[str, Any]
    dataset: str
    kind: str
    step_time_s: float | None


def _feedback_schedule(problem: CueingProblem, n_ctrl: int) -> tuple[NDArray[np.int64], float]:
    """Index of the servo segment whose end is the feedback sample at each step (-1: none
    yet, the flap rests at neutral) and the sample's age [control periods], SPEC 11.1."""
    age = problem.feedback_age_periods
    lead = problem.command_lead_s / problem.dt_s
    # segment j ends at t_j + lead = t_k - age dt  =>  j = k - age - lead
    back = round(age + lead)
    return np.arange(n_ctrl, dtype=np.int64) - back, age


def run_closed_loop(problem: CueingProblem, algorithm: CueingAlgorithm, dataset: Dataset,
                    *, reset: bool = True, budget_s: float | None = None) -> SimResult:
    """Run ``algorithm`` in closed loop with the (true) plant on ``dataset``.

    Each control period the harness hands the algorithm the drive's position feedback
    (``observe(theta_rad, velocity_radps, age_periods)``: the end angle and velocity of
    the last completed servo segment, SPEC 11.1), then calls ``step(demand)``; both calls
    together are the timed step (garbage collection is off while the loop runs).

    Parameters
    ----------
    problem : CueingProblem
        Plant, perception and timing; the simulated plant is ``problem.simulated_plant``
        (the true plant, SPEC 11.3).
    algorithm : CueingAlgorithm
        The cueing algorithm; ``reset()`` is called first unless ``reset=False``.
    dataset : Dataset
        Specific-force history; resampled to ``problem.sim_dt_s``.
    reset : bool
        Call ``algorithm.reset()`` before the run.
    budget_s : float, optional
        Wall-time budget [s] of the closed loop; exceeding it raises
        :class:`~benchmark.errors.RowTimeoutError`.

    Raises
    ------
    AlgorithmError
        The algorithm returned a non-finite command, or raised (the cause is chained).
    RowTimeoutError
        The run took longer than ``budget_s``.

    Notes
    -----
    With a preload (``problem.preload_rad > 0``, SPEC 11.6) the flap first goes through the
    unscored warm-up of :func:`benchmark.warmup.warm_up`; the run starts with the flap at
    rest at the preload, and the sensed seat pressure is that of the force change from the
    preload's force (the perception model at steady state at t = 0). A four-flap problem
    (``problem.seat``) runs in :func:`benchmark.seat_loop.run_seat_loop`.
    """
    if problem.seat is not None:
        from benchmark.seat_loop import run_seat_loop

        return run_seat_loop(problem, algorithm, dataset, reset=reset, budget_s=budget_s)
    ds = dataset.resample(problem.sim_dt_s)
    t = ds.t_s
    demand = ds.heave_demand_mps2
    n_sim = t.size
    r = problem.steps_per_control
    h = problem.sim_dt_s
    dt = problem.dt_s
    n_ctrl = (n_sim - 1) // r + 1
    ctrl_idx = np.arange(n_ctrl) * r
    demand_ctrl = demand[ctrl_idx].copy()
    lead_samples = round(problem.command_lead_s / h)
    plant = problem.simulated_plant
    theta_max = plant.limits.theta_max_rad

    servo = plant.simulator()
    neutral = warm_up(servo, problem.preload_rad, dt)  # unscored, before t = 0
    if reset:
        algorithm.reset()
    preview_n = int(algorithm.params.get("horizon", 0)) if algorithm.needs_preview else 0
    padded = np.concatenate([demand_ctrl, np.full(preview_n, demand_ctrl[-1])])
    sample_seg, sample_age = _feedback_schedule(problem, n_ctrl)

    commands = np.empty(n_ctrl)
    theta_end = np.empty(n_ctrl)
    velocity = np.empty(n_ctrl)
    flags = np.empty(n_ctrl, dtype=np.int64)
    step_ns = np.empty(n_ctrl, dtype=np.int64)
    clock = time.perf_counter_ns
    step = algorithm.step
    observe = algorithm.observe
    advance = servo.advance
    violations = 0
    name = algorithm.algorithm_name()
    deadline_ns = None if budget_s is None else clock() + int(budget_s * 1e9)
    gc_was_on = gc.isenabled()
    gc.disable()
    try:
        for k in range(n_ctrl):
            if deadline_ns is not None and k % 64 == 0 and clock() > deadline_ns:
                raise RowTimeoutError(f"{name} exceeded the row budget of {budget_s:g} s at "
                                      f"t = {t[ctrl_idx[k]]:.3f} s")
            d = float(demand_ctrl[k])
            j = int(sample_seg[k])
            if j >= 0:
                fb_theta, fb_v, fb_age = float(theta_end[j]), float(velocity[j]), sample_age
            else:  # no segment has ended yet: the flap rests at neutral now
                fb_theta, fb_v, fb_age = neutral, 0.0, 0.0
            try:
                if preview_n:
                    future = padded[k + 1:k + 1 + preview_n]
                    t0 = clock()
                    observe(fb_theta, fb_v, fb_age)
                    cmd = step(d, future)
                    t1 = clock()
                else:
                    t0 = clock()
                    observe(fb_theta, fb_v, fb_age)
                    cmd = step(d)
                    t1 = clock()
            except AlgorithmError:
                raise
            except Exception as exc:
                raise AlgorithmError(f"{name}.step() raised at t = {t[ctrl_idx[k]]:.4f} s: "
                                     f"{type(exc).__name__}: {exc}") from exc
            step_ns[k] = t1 - t0
            try:
                cmd = float(cmd)
            except (TypeError, ValueError):
                raise AlgorithmError(f"{name}.step() returned {type(cmd).__name__}, "
                                     "not a number") from None
            if not math.isfinite(cmd):
                raise AlgorithmError(f"{name}.step() returned a non-finite command ({cmd}) "
                                     f"at t = {t[ctrl_idx[k]]:.4f} s")
            if cmd < -COMMAND_VIOLATION_TOL_RAD or cmd > theta_max + COMMAND_VIOLATION_TOL_RAD:
                violations += 1
            commands[k] = cmd
            theta_end[k], velocity[k], flags[k] = advance(cmd, dt)
    finally:
        if gc_was_on:
            gc.enable()

    theta, seg_flags, accel = flap_trajectory(theta_end, velocity, flags, neutral, n_sim, r,
                                              lead_samples, h, dt, theta_max)
    theta_cmd = np.repeat(commands, r)[:n_sim]
    force_vehicle = plant.cushion.mass_kg * demand
    seat_seg, theta_dot = _seat_force_segments(plant.cushion, h, theta)
    force_seat = np.maximum(seat_seg.start, 0.0)
    perception = problem.perception
    sensed_vehicle = perception.sensed(hold_segments(force_vehicle, h))
    sensed_seat = sensed_relative(perception, seat_seg,
                                  reference_force_N(plant.cushion, neutral))
    step_time_us = np.full(n_sim, np.nan)
    step_time_us[ctrl_idx] = step_ns / 1e3

    frame = pd.DataFrame({
        "t_s": t,
        "demand_mps2": demand,
        "theta_cmd_rad": theta_cmd,
        "theta_rad": theta,
        "theta_dot_radps": theta_dot,
        "force_vehicle_N": force_vehicle,
        "force_seat_N": force_seat,
        "sensed_vehicle": sensed_vehicle,
        "sensed_seat": sensed_seat,
        "sensed_error": sensed_seat - sensed_vehicle,
        "theta_ddot_radps2": accel,
        "limit_angle": (seg_flags & LIMIT_ANGLE) != 0,
        "limit_rate": (seg_flags & LIMIT_RATE) != 0,
        "limit_accel": (seg_flags & LIMIT_ACCEL) != 0,
        "step_time_us": step_time_us,
    })
    if neutral != 0.0:
        frame["theta_neutral_rad"] = neutral
    return SimResult(frame=frame, step_time_ns=step_ns, n_steps=n_ctrl,
                     command_violation_count=violations,
                     solver_failure_count=int(getattr(algorithm, "solver_failure_count", 0)),
                     problem=problem.describe(), dataset=ds.name, kind=ds.kind,
                     step_time_s=ds.step_time_s)


def simulate(problem: CueingProblem, algorithm: CueingAlgorithm, dataset: Dataset,
             *, reset: bool = True, budget_s: float | None = None) -> pd.DataFrame:
    """Run ``algorithm`` in closed loop with the plant on ``dataset`` (SPEC section 10).

    The frame of :func:`run_closed_loop`; see there for the parameters.

    Returns
    -------
    pandas.DataFrame
        One row per simulation sample with :data:`TIMESERIES_COLUMNS` plus
        ``theta_ddot_radps2`` (acceleration between control segments), the limit flags
        ``limit_angle``, ``limit_rate``, ``limit_accel`` (bool) and ``step_time_us`` (wall
        time of the step issued at that sample, NaN where none was). ``attrs`` holds
        ``step_time_ns`` (int array), ``command_violation_count``,
        ``solver_failure_count``, ``n_steps`` and the problem description (a
        convenience: most pandas operations drop ``attrs``; :func:`run_closed_loop`
        returns them in a :class:`SimResult`).
    """
    res = run_closed_loop(problem, algorithm, dataset, reset=reset, budget_s=budget_s)
    frame = res.frame
    frame.attrs.update({
        "step_time_ns": res.step_time_ns, "n_steps": res.n_steps,
        "command_violation_count": res.command_violation_count,
        "solver_failure_count": res.solver_failure_count, "problem": res.problem,
        "dataset": res.dataset, "kind": res.kind, "step_time_s": res.step_time_s,
    })
    return frame
