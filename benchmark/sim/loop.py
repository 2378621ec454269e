"""The closed loop of one algorithm on one dataset, for any number of flaps, with exact
perception.

:func:`run_closed_loop` (and :func:`simulate`, its frame) resamples the dataset to
``sim_dt_s``, calls ``step()`` once per control period (timing each call), moves each flap
through its plant (limits, cam, quantisation, timing of SPEC section 3), computes each
cushion patch's force, and evaluates the sensed pressure of vehicle and seat force exactly
(SPEC section 6): the vehicle force is held over each sample, the flap moves linearly
between samples, and each patch's contact-loss floor is applied exactly inside each
sample period. One flap is the case n = 1 of :class:`FlapLayout`; the four-flap seat
(SPEC 11.6) is n = 4 with three channels.
"""

from __future__ import annotations

import operator
from collections.abc import Hashable
from dataclasses import dataclass
from functools import partial
from typing import Any

import numpy as np
import pandas as pd
from cueing_bench.data.dataset import Dataset
from cueing_bench.errors import AlgorithmError
from cueing_bench.model.exact import hold_segments
from cueing_bench.model.perception import scored_models
from cueing_bench.model.plant import LIMIT_ACCEL, LIMIT_ANGLE, LIMIT_RATE, GSeatPlant
from cueing_bench.model.problem import CueingProblem
from cueing_bench.model.seat import (
    FLAP_NAMES,
    FORCE_WEIGHTS,
    UNMIX,
    ChannelSpec,
    channel_column,
    flap_column,
)
from cueing_bench.model.seat_pressure import (
    flap_rate_radps,
    model_column,
    patch_sensed,
    sensed_relative,
)
from cueing_bench.sim import reuse
from cueing_bench.sim.algorithm import CueingAlgorithm
from cueing_bench.sim.host import host_feed
from cueing_bench.sim.stepper import run_steps
from cueing_bench.sim.warmup import SETTLE_S, warm_up_packed
from numpy.typing import NDArray

__all__ = ["TIMESERIES_COLUMNS", "FlapLayout", "SimResult", "flap_trajectory",
           "run_closed_loop", "sensed_seat_from_theta", "simulate"]

#: Time-series columns of SPEC section 8 (in this order).
TIMESERIES_COLUMNS: tuple[str, ...] = (
    "t_s", "demand_mps2", "theta_cmd_rad", "theta_rad", "theta_dot_radps", "force_vehicle_N",
    "force_seat_N", "sensed_vehicle", "sensed_seat", "sensed_error",
)



def sensed_seat_from_theta(problem: CueingProblem, theta_rad: NDArray[np.float64],
                           neutral_rad: float = 0.0) -> NDArray[np.float64]:
    """Exact sensed pressure of the seat force for a flap angle sampled at ``sim_dt_s``
    and moving linearly between samples (contact-loss floor included), relative to the
    force at rest at ``neutral_rad`` (the preload)."""
    theta = np.asarray(theta_rad, dtype=float)
    h = problem.sim_dt_s
    return patch_sensed(problem.perception, problem.simulated_plant.cushion, theta,
                        flap_rate_radps(theta, h), h, neutral_rad)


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


@dataclass(frozen=True)
class FlapLayout:
    """What the closed loop moves and how the flaps make the channels' forces.

    A single flap is the case of one flap and one channel (heave): the identity for both
    maps, and the scalar interface ``observe(theta, velocity, age)``, ``step(u_z) ->
    theta``. The four-flap seat (SPEC 11.6) has four flaps and three channels.

    Attributes
    ----------
    plants : tuple of GSeatPlant
        One plant per flap (limits, cam, quantisation, cushion patch).
    flap_names : tuple of str or None
        Flap names of the per-flap columns; None for the single flap (scalar interface,
        no per-flap columns).
    unmix : ndarray, shape (n_channels, n_flaps)
        Channel coordinates of the flap angles.
    weights : ndarray, shape (n_channels, n_flaps)
        Channel forces from the patch forces.
    channels : tuple of ChannelSpec
        The channels, in the columns of :meth:`demands` and the rows of the two maps.
    """

    plants: tuple[GSeatPlant, ...]
    flap_names: tuple[str, ...] | None
    unmix: NDArray[np.float64]
    weights: NDArray[np.float64]
    channels: tuple[ChannelSpec, ...]

    @classmethod
    def of(cls, problem: CueingProblem) -> FlapLayout:
        """The layout of the plant ``problem`` simulates (the true one, SPEC 11.3)."""
        seat = problem.simulated_seat
        if seat is None:
            plant = problem.simulated_plant
            one = np.ones((1, 1))
            return cls((plant,), None, one, one,
                       (ChannelSpec("heave", 0, plant.cushion.mass_kg, (0,)),))
        return cls(seat.flaps, FLAP_NAMES, UNMIX, FORCE_WEIGHTS, seat.channels)

    @property
    def scalar(self) -> bool:
        """True for the single flap's scalar interface."""
        return self.flap_names is None

    def demands(self, ds: Dataset) -> NDArray[np.float64]:
        """The demand of each channel [m/s^2], shape (n_samples, n_channels)."""
        return ds.heave_demand_mps2[:, None] if self.scalar else ds.demands_mps2

    def channel(self, matrix: NDArray[np.float64], x: NDArray[np.float64], row: int
                ) -> NDArray[np.float64]:
        """Channel ``row`` of the per-flap signals ``x`` (n_flaps, n): ``matrix[row] @ x``,
        ``x[0]`` itself for the single flap."""
        return x[0] if self.scalar else matrix[row] @ x


@dataclass(frozen=True)
class _Timeline:
    """What a closed loop needs of a (dataset, problem) before it runs, read-only: the
    simulation grid with the warm-up before t = 0, the demand on it, the control steps'
    sample indexes, times and demands, the feedback schedule and the angle limits."""

    t: NDArray[np.float64]
    demand: NDArray[np.float64]
    ctrl_idx: NDArray[np.int64]
    t_ctrl: NDArray[np.float64]
    feed: NDArray[np.float64]
    sample_seg: NDArray[np.int64]
    sample_age: float
    theta_max: NDArray[np.float64]


def _timeline(problem: CueingProblem, layout: FlapLayout, dataset: Dataset,
              dataset_id: Hashable, n0: int) -> _Timeline:
    ds = reuse.resampled(dataset, problem.sim_dt_s, dataset_id)
    r = problem.steps_per_control
    h = problem.sim_dt_s
    t = np.concatenate([ds.t_s[0] + np.arange(-n0, 0) * h, ds.t_s])
    demand_rec = layout.demands(ds)
    demand = np.concatenate([np.repeat(demand_rec[:1], n0, axis=0), demand_rec])
    n_ctrl = (t.size - 1) // r + 1
    ctrl_idx = np.arange(n_ctrl) * r
    demand_ctrl = np.ascontiguousarray(demand[ctrl_idx])
    if problem.host_hz > 0:  # SPEC 12.7: the controller sees the frames a host delivered
        demand_ctrl = host_feed(t, demand, ctrl_idx, problem.host_hz, ds.name,
                                float(ds.t_s[0]))
    feed = demand_ctrl[:, 0].copy() if layout.scalar else demand_ctrl
    sample_seg, sample_age = _feedback_schedule(problem, n_ctrl)
    arrays = dict(t=t, demand=demand, ctrl_idx=ctrl_idx, t_ctrl=t[ctrl_idx], feed=feed,
                  sample_seg=sample_seg,
                  theta_max=np.array([p.limits.theta_max_rad for p in layout.plants]))
    for a in arrays.values():
        a.setflags(write=False)
    return _Timeline(sample_age=sample_age, **arrays)


def run_closed_loop(problem: CueingProblem, algorithm: CueingAlgorithm, dataset: Dataset,
                    *, reset: bool = True, budget_s: float | None = None,
                    settle_s: float = SETTLE_S) -> SimResult:
    """Run ``algorithm`` in closed loop with the (true) plant on ``dataset``.

    Each control period the harness hands the algorithm the drive's position feedback
    (``observe(theta_rad, velocity_radps, age_periods)``: the end angle and velocity of
    the last completed servo segment of each flap, SPEC 11.1), then calls
    ``step(demand)``; both calls together are the timed step (garbage collection is off
    while the loop runs). With one flap the arguments and the command are floats; on the
    four-flap seat (``problem.seat``, SPEC 11.6) ``observe`` gets arrays in
    :data:`~cueing_bench.model.seat.FLAP_NAMES` order (reused: copy what you keep),
    ``step`` gets ``[u_x, u_y, u_z]`` and returns the four absolute flap angles.

    Parameters
    ----------
    problem : CueingProblem
        Plant, perception and timing; the simulated plant is ``problem.simulated_plant``
        or ``problem.simulated_seat`` (the true one, SPEC 11.3).
    algorithm : CueingAlgorithm
        The cueing algorithm; ``reset()`` is called first unless ``reset=False``.
    dataset : Dataset
        Specific-force history; resampled to ``problem.sim_dt_s``.
    reset : bool
        Call ``algorithm.reset()`` before the run.
    budget_s : float, optional
        Wall-time budget [s] of the closed loop; exceeding it raises
        :class:`~cueing_bench.errors.RowTimeoutError`.
    settle_s : float
        Length [s] of phase 2 of the warm-up (SPEC 12.1): closed loop at the first demand
        sample before t = 0, cut off the frame, the timing and the scores. The harness
        always uses :data:`~cueing_bench.sim.warmup.SETTLE_S` (5 s); 0 is for tests of
        the loop's mechanics.

    Raises
    ------
    AlgorithmError
        The algorithm returned a non-finite command (or not one per flap), raised (the
        cause is chained), or sets ``needs_preview`` without a positive integer
        ``preview_steps``.
    RowTimeoutError
        The run took longer than ``budget_s``.

    Notes
    -----
    The flight is in progress at t = 0 (SPEC 12.1). With a preload (``problem.preload_rad
    > 0``, SPEC 11.6) each flap first goes through phase 1 of the warm-up,
    :func:`cueing_bench.sim.warmup.warm_up_packed`, to rest at the preload. Then, after
    ``reset()``, phase 2: ``settle_s`` seconds of closed loop as usual with the demand held
    at the dataset's first sample; every state carries over to t = 0. The perception
    models run through phase 2: the vehicle's from steady state for the force ``m u(0)``,
    each patch's from steady state at its neutral force; forces and sensed pressures are
    deviations from the static seat load (the neutral angle's force). The frame, the
    step timing, the command violations and the solver failures cover t >= 0 only.
    Each patch's force is floored at zero on its own; a
    channel's sensed pressure is the weighted sum of its patches' exact floored responses
    (the perception model is linear). Besides the problem's perception model, the frame
    holds the sensed signals under each model of
    :func:`~cueing_bench.model.perception.scored_models` (``sensed_vehicle__<model>``,
    ``sensed_seat__<model>``), for ``sensed_nrmse_alt`` and the per-model headline.

    Time-series columns: SPEC section 8's, holding the heave channel (on the seat
    ``theta_*`` is the heave coordinate ``(theta_L + theta_R) / 2`` and ``force_seat_N =
    F_L + F_R``), the other channels' copies named by
    :func:`~cueing_bench.model.seat.channel_column`, and on the seat per flap
    ``theta_cmd_<flap>_rad``, ``theta_<flap>_rad``, ``theta_dot_<flap>_radps``,
    ``theta_ddot_<flap>_radps2``, ``force_<flap>_N`` and ``limit_{angle,rate,accel}_<flap>``.
    """
    dataset_id, problem_id = reuse.dataset_key(dataset), reuse.problem_key(problem)
    layout = reuse.memo("layout", problem_id, partial(FlapLayout.of, problem))
    scalar = layout.scalar
    r = problem.steps_per_control
    h = problem.sim_dt_s
    dt = problem.dt_s
    # phase 2 of the warm-up (SPEC 12.1): n_settle control periods at the first demand
    # sample before t = 0, run and timed like the rest, then cut off the frame
    n_settle = round(settle_s / dt)
    n0 = n_settle * r
    tl = reuse.memo("timeline", (dataset_id, problem_id, n0),  # once per (dataset, problem)
                    partial(_timeline, problem, layout, dataset, dataset_id, n0))
    t, demand, ctrl_idx = tl.t, tl.demand, tl.ctrl_idx
    n_ctrl = ctrl_idx.size
    # what step() is given: the scalar floats, or a row of the seat's own copy
    feed = tl.feed if scalar else tl.feed.copy()
    lead_samples = round(problem.command_lead_s / h)
    theta_max = tl.theta_max

    packed = reuse.packed_drives(problem_id, layout.plants, dt)
    neutral = reuse.neutral_angles(problem_id, partial(  # phase 1, unscored
        warm_up_packed, packed, layout.plants, problem.preload_rad, dt))
    if reset:
        algorithm.reset()
    try:
        preview_n = operator.index(algorithm.preview_steps) if algorithm.needs_preview else 0
    except TypeError:
        preview_n = 0
    if algorithm.needs_preview and preview_n < 1:
        raise AlgorithmError(f"{algorithm.algorithm_name()} sets needs_preview but declares "
                             f"preview_steps = {algorithm.preview_steps!r} (need >= 1)")
    padded = np.concatenate([feed, np.repeat(feed[-1:], preview_n, axis=0)]) if preview_n \
        else None
    log = run_steps(algorithm, packed, neutral, feed,
                    padded, preview_n, problem.host_hz > 0, tl.sample_seg, tl.sample_age,
                    theta_max, n_settle, tl.t_ctrl, layout.flap_names, budget_s)
    commands, theta_end, velocity, flags = log.commands, log.theta_end, log.velocity, log.flags
    step_ns = log.step_ns
    violations, violations_settle = log.violations, log.violations_settle
    failures_settle = log.failures_settle

    vehicle_key = (dataset_id, problem_id, n0)
    cols = _columns(problem, layout, t, demand, commands, theta_end, velocity, flags,
                    neutral, step_ns, ctrl_idx, lead_samples, vehicle_key)
    # t >= 0 only; the frame owns its columns (the shared, read-only ones are copied)
    frame = pd.DataFrame({k: v[n0:] if v.flags.writeable else v[n0:].copy()
                          for k, v in cols.items()}, copy=False)
    return SimResult(frame=frame, step_time_ns=step_ns[n_settle:], n_steps=n_ctrl - n_settle,
                     command_violation_count=violations - violations_settle,
                     solver_failure_count=int(getattr(algorithm, "solver_failure_count", 0))
                     - failures_settle,
                     problem=problem.describe(), dataset=dataset.name, kind=dataset.kind,
                     step_time_s=dataset.step_time_s)


_LIMIT_FLAGS = ((LIMIT_ANGLE, "limit_angle"), (LIMIT_RATE, "limit_rate"),
                (LIMIT_ACCEL, "limit_accel"))


def _columns(problem: CueingProblem, layout: FlapLayout, t: NDArray[np.float64],
             demand: NDArray[np.float64], commands: NDArray[np.float64],
             theta_end: NDArray[np.float64], velocity: NDArray[np.float64],
             flags: NDArray[np.int64], neutral: NDArray[np.float64],
             step_ns: NDArray[np.int64], ctrl_idx: NDArray[np.int64], lead_samples: int,
             vehicle_key: Hashable) -> dict[str, NDArray[Any]]:
    """The time-series columns of a run: the flaps on the simulation grid, their patch
    forces and the channels' exact sensed pressures (SPEC sections 6 and 8); the vehicle's
    are computed once per ``vehicle_key`` (:func:`~cueing_bench.sim.reuse.vehicle_sensed`)."""
    nf, n_sim = len(layout.plants), t.size
    r, h, dt = problem.steps_per_control, problem.sim_dt_s, problem.dt_s
    perception = problem.perception
    theta = np.empty((nf, n_sim))
    theta_dot = np.empty((nf, n_sim))
    accel = np.empty((nf, n_sim))
    force = np.empty((nf, n_sim))
    sensed = np.empty((nf, n_sim))
    fl = np.empty((nf, n_sim), dtype=np.int64)
    segs = []
    for i, plant in enumerate(layout.plants):
        theta[i], fl[i], accel[i] = flap_trajectory(
            theta_end[:, i], velocity[:, i], flags[:, i], float(neutral[i]), n_sim, r,
            lead_samples, h, dt, plant.limits.theta_max_rad)
        theta_dot[i] = flap_rate_radps(theta[i], h)
        seg = plant.cushion.force_segments(theta[i], theta_dot[i], h)
        rest_N = plant.cushion.rest_force_N(float(neutral[i]))
        segs.append((seg, rest_N))
        force[i] = np.maximum(seg.start, 0.0) - rest_N  # deviation from the static load
        sensed[i] = sensed_relative(perception, seg, rest_N)
    other_models = scored_models(perception)
    other_sensed = {m.name: np.stack([sensed_relative(m, seg, rest_N) for seg, rest_N in segs])
                    for m in other_models}
    theta_cmd = np.repeat(commands, r, axis=0)[:n_sim].T
    to_ch = layout.channel
    names = [c.name for c in layout.channels]
    heave = names.index("heave")
    cols: dict[str, NDArray[Any]] = {"t_s": t}
    for row, spec in enumerate(layout.channels):
        ch = spec.name
        u = demand[:, spec.index]
        f_vehicle = spec.mass_kg * u
        vehicle = hold_segments(f_vehicle, h)
        f0 = float(f_vehicle[0])
        y_a = reuse.vehicle_sensed((vehicle_key, ch, ""),
                                   partial(perception.sensed_from_steady, vehicle, f0))
        y_s = to_ch(layout.weights, sensed, row)
        for model in other_models:  # the same pair under each other scored model
            cols[channel_column(model_column("sensed_vehicle", model.name), ch)] = \
                reuse.vehicle_sensed((vehicle_key, ch, model.name),
                                     partial(model.sensed_from_steady, vehicle, f0))
            cols[channel_column(model_column("sensed_seat", model.name), ch)] = to_ch(
                layout.weights, other_sensed[model.name], row)
        cols[channel_column("demand_mps2", ch)] = u
        if ch == "heave":
            cols["theta_cmd_rad"] = to_ch(layout.unmix, theta_cmd, row)
            cols["theta_rad"] = to_ch(layout.unmix, theta, row)
            cols["theta_dot_radps"] = to_ch(layout.unmix, theta_dot, row)
        cols[channel_column("force_vehicle_N", ch)] = f_vehicle
        cols[channel_column("force_seat_N", ch)] = to_ch(layout.weights, force, row)
        cols[channel_column("sensed_vehicle", ch)] = y_a
        cols[channel_column("sensed_seat", ch)] = y_s
        cols[channel_column("sensed_error", ch)] = y_s - y_a
    pan = list(layout.channels[heave].flaps)
    cols["theta_ddot_radps2"] = to_ch(layout.unmix, accel, heave)
    for bit, label in _LIMIT_FLAGS:
        cols[label] = np.any((fl[pan] & bit) != 0, axis=0)
    step_time_us = np.full(n_sim, np.nan)
    step_time_us[ctrl_idx] = step_ns / 1e3
    cols["step_time_us"] = step_time_us
    if layout.flap_names is None:
        if neutral[0] != 0.0:
            cols["theta_neutral_rad"] = np.full(n_sim, float(neutral[0]))
        return cols
    for i, fname in enumerate(layout.flap_names):
        cols[flap_column("theta_cmd", fname, "rad")] = theta_cmd[i]
        cols[flap_column("theta", fname, "rad")] = theta[i]
        cols[flap_column("theta_dot", fname, "radps")] = theta_dot[i]
        cols[flap_column("theta_ddot", fname, "radps2")] = accel[i]
        cols[flap_column("force", fname, "N")] = force[i]
        for bit, label in _LIMIT_FLAGS:
            cols[flap_column(label, fname)] = (fl[i] & bit) != 0
        if neutral[i] != 0.0:
            cols[flap_column("theta_neutral", fname, "rad")] = np.full(n_sim, neutral[i])
    return cols


def simulate(problem: CueingProblem, algorithm: CueingAlgorithm, dataset: Dataset,
             *, reset: bool = True, budget_s: float | None = None,
             settle_s: float = SETTLE_S) -> pd.DataFrame:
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
    res = run_closed_loop(problem, algorithm, dataset, reset=reset, budget_s=budget_s,
                          settle_s=settle_s)
    frame = res.frame
    frame.attrs.update({
        "step_time_ns": res.step_time_ns, "n_steps": res.n_steps,
        "command_violation_count": res.command_violation_count,
        "solver_failure_count": res.solver_failure_count, "problem": res.problem,
        "dataset": res.dataset, "kind": res.kind, "step_time_s": res.step_time_s,
    })
    return frame
