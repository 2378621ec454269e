"""Closed loop of one algorithm on the four-flap seat (SPEC 11.6), with exact perception.

The multi-channel twin of :func:`benchmark.closed_loop.run_closed_loop`: the same timing,
feedback schedule and warm-up, for four flaps at once. Each control period the algorithm
gets ``observe(theta_rad[4], velocity_radps[4], age_periods)`` (the drive's position
feedback of every flap, in :data:`~benchmark.seat.FLAP_NAMES` order; the arrays are reused,
copy what you keep) and ``step([u_x, u_y, u_z])``, and returns the four absolute flap
angles. Each flap is its own section-3 plant; each cushion patch's force is floored at zero
on its own, and the channel forces are the patch forces weighted by
:data:`~benchmark.seat.FORCE_WEIGHTS`, so the sensed pressure of each channel is the
weighted sum of the patches' exact floored responses (the perception model is linear).

Time-series columns: SPEC section 8's, holding the heave channel (``theta_*`` the heave
coordinate ``(theta_L + theta_R) / 2``, ``force_seat_N = F_L + F_R``), plus
the lateral and surge channels' copies of ``demand_mps2``, ``force_vehicle_N``,
``force_seat_N``, ``sensed_vehicle``, ``sensed_seat``, ``sensed_error`` (named by
:func:`channel_column`: ``force_seat_lateral_N``, ``sensed_error_surge``), and per flap
``theta_cmd_<flap>_rad``, ``theta_<flap>_rad``, ``theta_dot_<flap>_radps``,
``theta_ddot_<flap>_radps2``, ``force_<flap>_N`` and ``limit_{angle,rate,accel}_<flap>``.
"""

from __future__ import annotations

import gc
import time
from typing import Any

import numpy as np
import pandas as pd

from benchmark.algorithm import CueingAlgorithm
from benchmark.closed_loop import (
    COMMAND_VIOLATION_TOL_RAD,
    SimResult,
    _feedback_schedule,
    _seat_force_segments,
    flap_trajectory,
    reference_force_N,
    sensed_relative,
)
from benchmark.dataset import Dataset
from benchmark.errors import AlgorithmError, RowTimeoutError
from benchmark.exact import hold_segments
from benchmark.plant import LIMIT_ACCEL, LIMIT_ANGLE, LIMIT_RATE
from benchmark.problem import CueingProblem
from benchmark.seat import (
    CHANNELS,
    FLAP_NAMES,
    FORCE_WEIGHTS,
    UNMIX,
    channel_column,
    flap_column,
)
from benchmark.warmup import warm_up

__all__ = ["run_seat_loop"]

_HEAVE = CHANNELS.index("heave")


def run_seat_loop(problem: CueingProblem, algorithm: CueingAlgorithm, dataset: Dataset,
                  *, reset: bool = True, budget_s: float | None = None) -> SimResult:
    """Run a multi-channel ``algorithm`` on the four-flap seat of ``problem``.

    Parameters and errors as :func:`benchmark.closed_loop.run_closed_loop`; the algorithm's
    ``step`` must return four finite flap angles [rad] (an array-like of shape (4,)).
    """
    seat = problem.simulated_seat
    if seat is None:
        raise AlgorithmError("run_seat_loop needs a four-flap problem")
    ds = dataset.resample(problem.sim_dt_s)
    t = ds.t_s
    demand = ds.demands_mps2  # (n_sim, 3): [u_x, u_y, u_z]
    n_sim = t.size
    r = problem.steps_per_control
    h = problem.sim_dt_s
    dt = problem.dt_s
    n_ctrl = (n_sim - 1) // r + 1
    ctrl_idx = np.arange(n_ctrl) * r
    demand_ctrl = np.ascontiguousarray(demand[ctrl_idx])
    lead_samples = round(problem.command_lead_s / h)
    nf = len(FLAP_NAMES)
    theta_max = seat.theta_max_rad
    servos = [f.simulator() for f in seat.flaps]
    neutral = np.array([warm_up(s, problem.preload_rad, dt) for s in servos])
    if reset:
        algorithm.reset()
    preview_n = int(algorithm.params.get("horizon", 0)) if algorithm.needs_preview else 0
    padded = np.concatenate([demand_ctrl, np.repeat(demand_ctrl[-1:], preview_n, axis=0)])
    sample_seg, sample_age = _feedback_schedule(problem, n_ctrl)

    commands = np.empty((n_ctrl, nf))
    theta_end = np.empty((n_ctrl, nf))
    velocity = np.empty((n_ctrl, nf))
    flags = np.empty((n_ctrl, nf), dtype=np.int64)
    step_ns = np.empty(n_ctrl, dtype=np.int64)
    fb_theta = np.empty(nf)
    fb_v = np.empty(nf)
    lo_bad = -COMMAND_VIOLATION_TOL_RAD
    hi_bad = theta_max + COMMAND_VIOLATION_TOL_RAD
    clock = time.perf_counter_ns
    # the four-flap interface passes arrays where the single-channel annotations say float
    step: Any = algorithm.step
    observe: Any = algorithm.observe
    advances = [s.advance for s in servos]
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
            d = demand_ctrl[k]
            j = int(sample_seg[k])
            if j >= 0:
                fb_theta[:] = theta_end[j]
                fb_v[:] = velocity[j]
                fb_age = sample_age
            else:  # no segment has ended yet: the flaps rest at neutral now
                fb_theta[:] = neutral
                fb_v[:] = 0.0
                fb_age = 0.0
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
                c = np.asarray(cmd, dtype=float).reshape(nf)
            except (TypeError, ValueError):
                raise AlgorithmError(f"{name}.step() returned {cmd!r}, not {nf} flap angles "
                                     f"({', '.join(FLAP_NAMES)})") from None
            if not np.all(np.isfinite(c)):
                raise AlgorithmError(f"{name}.step() returned a non-finite command ({c}) "
                                     f"at t = {t[ctrl_idx[k]]:.4f} s")
            if np.any(c < lo_bad) or np.any(c > hi_bad):
                violations += 1
            commands[k] = c
            for i in range(nf):
                theta_end[k, i], velocity[k, i], flags[k, i] = advances[i](float(c[i]), dt)
    finally:
        if gc_was_on:
            gc.enable()

    perception = problem.perception
    cols: dict[str, np.ndarray] = {"t_s": t}
    theta = np.empty((nf, n_sim))
    theta_dot = np.empty((nf, n_sim))
    accel = np.empty((nf, n_sim))
    force = np.empty((nf, n_sim))
    sensed = np.empty((nf, n_sim))
    fl = np.empty((nf, n_sim), dtype=np.int64)
    for i, flap in enumerate(seat.flaps):
        theta[i], fl[i], accel[i] = flap_trajectory(
            theta_end[:, i], velocity[:, i], flags[:, i], float(neutral[i]), n_sim, r,
            lead_samples, h, dt, float(theta_max[i]))
        seg, theta_dot[i] = _seat_force_segments(flap.cushion, h, theta[i])
        force[i] = np.maximum(seg.start, 0.0)
        sensed[i] = sensed_relative(perception, seg,
                                    reference_force_N(flap.cushion, float(neutral[i])))
    theta_cmd = np.repeat(commands, r, axis=0)[:n_sim].T
    chan_theta = UNMIX @ theta
    chan_theta_cmd = UNMIX @ theta_cmd
    chan_theta_dot = UNMIX @ theta_dot
    chan_accel = UNMIX @ accel
    for spec in seat.channels:
        ch = spec.name
        w = FORCE_WEIGHTS[spec.index]
        u = demand[:, spec.index]
        f_vehicle = spec.mass_kg * u
        y_a = perception.sensed(hold_segments(f_vehicle, h))
        y_s = w @ sensed
        cols[channel_column("demand_mps2", ch)] = u
        if ch == "heave":
            cols["theta_cmd_rad"] = chan_theta_cmd[_HEAVE]
            cols["theta_rad"] = chan_theta[_HEAVE]
            cols["theta_dot_radps"] = chan_theta_dot[_HEAVE]
        cols[channel_column("force_vehicle_N", ch)] = f_vehicle
        cols[channel_column("force_seat_N", ch)] = w @ force
        cols[channel_column("sensed_vehicle", ch)] = y_a
        cols[channel_column("sensed_seat", ch)] = y_s
        cols[channel_column("sensed_error", ch)] = y_s - y_a
    pan = list(seat.channel("heave").flaps)
    cols["theta_ddot_radps2"] = chan_accel[_HEAVE]
    for bit, label in ((LIMIT_ANGLE, "limit_angle"), (LIMIT_RATE, "limit_rate"),
                       (LIMIT_ACCEL, "limit_accel")):
        cols[label] = np.any((fl[pan] & bit) != 0, axis=0)
    step_time_us = np.full(n_sim, np.nan)
    step_time_us[ctrl_idx] = step_ns / 1e3
    cols["step_time_us"] = step_time_us
    for i, fname in enumerate(FLAP_NAMES):
        cols[flap_column("theta_cmd", fname, "rad")] = theta_cmd[i]
        cols[flap_column("theta", fname, "rad")] = theta[i]
        cols[flap_column("theta_dot", fname, "radps")] = theta_dot[i]
        cols[flap_column("theta_ddot", fname, "radps2")] = accel[i]
        cols[flap_column("force", fname, "N")] = force[i]
        for bit, label in ((LIMIT_ANGLE, "limit_angle"), (LIMIT_RATE, "limit_rate"),
                           (LIMIT_ACCEL, "limit_accel")):
            cols[flap_column(label, fname)] = (fl[i] & bit) != 0
        if neutral[i] != 0.0:
            cols[flap_column("theta_neutral", fname, "rad")] = np.full(n_sim, neutral[i])
    frame = pd.DataFrame(cols)
    return SimResult(frame=frame, step_time_ns=step_ns, n_steps=n_ctrl,
                     command_violation_count=violations,
                     solver_failure_count=int(getattr(algorithm, "solver_failure_count", 0)),
                     problem=problem.describe(), dataset=ds.name, kind=ds.kind,
                     step_time_s=ds.step_time_s)
