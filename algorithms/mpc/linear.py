"""Shared online part of the linear MPC cueing algorithms (SPEC section 5).

The pieces, one job each:

- :mod:`cueing_bench.algorithms.mpc.model`: the prediction model (``segment`` / ``zoh``), its
  acceleration form, move blocks and the Riccati gains;
- :mod:`cueing_bench.algorithms.mpc.constraints`: the constraint families, each stated once;
- :mod:`cueing_bench.algorithms.mpc.qp`: the QP in condensed and sparse form, built once;
- :mod:`cueing_bench.algorithms.mpc.backend`: the solver interface (:class:`QPBackend` returning a
  :class:`QPResult`);
- this module: :class:`LinearMPC`, the algorithm: state handling with the measured
  feedback, the per-step vector update, the answer check and the fallback.

Closed loop: with ``feedback`` (default) the internal state takes the drive's position
feedback (``observe()``, SPEC 11.1) as its flap state: the quantised, limited motion the
flap really made; without it the model assumes its plan was executed. The ``contact``
rows (default on) keep the planned seat force non-negative, where the linear model is
exact.
"""

from __future__ import annotations

import functools
import math
from typing import Any, ClassVar

import numpy as np
from cueing_bench.algorithms.design import (
    DESIGN_DEFAULTS,
    DESIGN_TUNABLE,
    read_design_params,
    realtime_defaults,
)
from cueing_bench.algorithms.mpc import kernels as mpc_kernels
from cueing_bench.algorithms.mpc.backend import QPBackend, QPResult, quiet_c_stdout
from cueing_bench.algorithms.mpc.compiled_step import CompiledStep
from cueing_bench.algorithms.mpc.constraints import ConstraintFamily, constraint_families
from cueing_bench.algorithms.mpc.mimo import SeatMPC, build_mimo_mpc
from cueing_bench.algorithms.mpc.model import FlapModel, flap_model
from cueing_bench.algorithms.mpc.qp import (
    FORMS,
    PREDICTIONS,
    MPCMatrices,
    build_mpc,
    contact_time_s,
)
from cueing_bench.errors import ConfigError
from cueing_bench.model.history import HISTORY_PERIODS, FeedbackHistory
from cueing_bench.model.seat import CHANNELS
from cueing_bench.sim.algorithm import CueingAlgorithm, Tunable
from numpy.typing import NDArray

__all__ = ["FEAS_TOL", "ConstraintFamily", "FlapModel", "LinearMPC", "MPCMatrices",
           "QPBackend", "QPResult", "build_mpc", "constraint_families", "contact_time_s",
           "flap_model", "quiet_c_stdout"]

Array = NDArray[np.float64]
_MODELS = ("segment", "zoh")
#: Largest accepted bound violation of an answer, in scaled units (fractions of a limit).
FEAS_TOL = 1e-4
#: bound widening [scaled units, limits are 1] that drops a row in the relaxed retry
_RELAXED = 1e9


class LinearMPC(CompiledStep, CueingAlgorithm):
    """Base of the linear MPC algorithms: model, QP data, state handling, fallback.

    A subclass names its solver in :meth:`make_backend`; everything else is shared.

    Parameters
    ----------
    horizon : int
        Number of decision blocks N (default 50).
    blocking : str or list of int
        Move blocking (default ``auto``): ``none`` (one control period per block),
        ``geometric`` (block lengths growing geometrically from one period so that the
        horizon covers ``blocked_horizon_s``; each block holds a flap acceleration, its
        dynamics and cost discretised exactly), ``auto`` (``none`` when the control period
        is at least 10 ms, else ``geometric``: the ``default`` preset's 100 Hz horizon
        stays 50 periods, the ``realtime`` preset's 1 kHz one covers 1 s with 50 blocks),
        or an explicit list of N block lengths [control periods] whose first
        ``command_lead / dt + 1`` entries are 1.
    blocked_horizon_s : float
        Time [s] the ``geometric`` blocks cover (default 1.0).
    prediction : str
        Demand prediction: ``decay`` (shaping-filter model, default), ``hold`` (constant)
        or ``preview`` (the dataset's future demand: an offline upper bound; needs
        ``blocking='none'`` and ``form='condensed'``).
    model : str
        ``segment`` (default: the flap moves linearly between knots, as the servo moves
        it) or ``zoh`` (SPEC section 5's held flap acceleration), see
        :mod:`cueing_bench.algorithms.mpc.model`.
    form : str
        QP form: ``condensed`` (default) or ``sparse``, see :mod:`cueing_bench.algorithms.mpc.qp`.
    Q, r1, r2, R : float
        Cost weights as for ``lqr`` (sensed error, theta [1/rad^2], flap rate
        [s^2/rad^2], flap acceleration [s^4/rad^2]).
    Q_sus : float
        Weight on the sustained force error ``z_sus`` [1/N^2] as for ``lqr`` (SPEC 12.4),
        default 0.
    gamma_radps : float or None
        Shaping-filter break frequency [rad/s]; None = the problem's.
    pade_order : int or None
        Pade order of the perception delay; None = the problem's.
    feedback : bool
        Take the drive's position feedback as the initial flap state (default True,
        SPEC 11.1). The sample ``observe()`` hands over is the end angle and velocity of
        the last completed servo segment, i.e. the quantised, limited motion the flap
        really made; the MPC corrects the input of that segment in its state history so
        that the model's angle at the sample time is the measured one, and brings the
        state forward with the inputs it issued since. Without it the internal model
        assumes each plan's first move was executed. False gives SPEC section 5's loop
        (the ``dlqr`` equality test).
    variables : str
        Decision variables of the condensed QP (the same optimum either way): ``lqr``
        (the deviation of each block's acceleration from the finite-horizon LQR: a
        diagonal Hessian), ``contact`` (the contact row's value at each block's end, i.e.
        the planned seat force: the contact rows become one-entry rows; needs
        ``contact=true``) or ``auto`` (default: what suits the backend; ``lqr`` except
        for ``mpc_osqp``), see :mod:`cueing_bench.algorithms.mpc.qp`.
    mimo : bool
        Four-flap seat only (SPEC 11.6; ignored elsewhere): solve one QP per step over
        all three channels with the constraints stated per flap and coupled through the
        mixing (default True, :mod:`cueing_bench.algorithms.mpc.mimo`); False runs the MPC per
        channel through :class:`~cueing_bench.sim.per_channel.PerChannel` (one single-channel
        QP per channel, allocation and clip), the comparison row. The MIMO QP needs
        ``form='condensed'`` and no preview.
    contact : bool
        Keep the planned seat force non-negative (default True): rows ``theta_(i+1) +
        (c_s/k) w_(i+1) >= 0`` with ``w`` the flap rate at the end of each block, so the
        plan stays where the linear model is exact (the cushion in contact, SPEC section
        3's floor) instead of counting on negative forces the seat cannot make (a fast
        retraction the seat floors at 0 N). It also forbids planning a retraction faster
        than the cushion follows, which would be harmless when the wanted force is 0
        anyway (``reports/studies/mpc_variants.md`` measures both).
    """

    defaults: ClassVar[dict[str, Any]] = {
        "horizon": 50,
        "blocking": "auto",
        "blocked_horizon_s": 1.0,
        "prediction": "decay",
        "model": "segment",
        "form": "condensed",
        "feedback": True,
        "contact": True,
        "variables": "auto",
        "mimo": True,
        **DESIGN_DEFAULTS,
    }
    #: SPEC 11.6: the MPC takes the four-flap interface itself (the MIMO QP) ...
    channels: ClassVar[tuple[str, ...]] = CHANNELS
    #: ... unless its parameter ``mimo`` is false: then the harness runs it per channel
    #: (:func:`cueing_bench.sim.per_channel.build_algorithm`)
    seat_switch: ClassVar[str | None] = "mimo"
    #: the same weight ranges as the lqr: an equal tuning budget over the same space
    tunable: ClassVar[dict[str, Tunable]] = dict(DESIGN_TUNABLE)
    #: SPEC 12.6, at 1 kHz: mpc_daqp's tuned weights (every linear MPC backend solves its
    #: QP, so all of them take them)
    preset_defaults, preset_defaults_source = realtime_defaults(
        "mpc_daqp", {"Q": 1715378.9738835057, "r1": 403.3982393377585,
                 "r2": 19736.8216735162,
                 "R": 0.0061467873490242434,
                 "Q_sus": 2.9479895782413643})

    # ------------------------------------------------------------------ offline
    def qp_options(self) -> dict[str, Any]:
        """The validated structure of the QP (from the parameters)."""
        name = self.algorithm_name()
        N = self.params["horizon"]
        if isinstance(N, bool) or not (isinstance(N, int) and N >= 2):
            raise ConfigError(f"{name}: parameter horizon must be an integer >= 2, got {N!r}")
        for key, allowed in (("prediction", PREDICTIONS), ("model", _MODELS),
                             ("form", FORMS)):
            if self.params[key] not in allowed:
                raise ConfigError(f"{name}: parameter {key} must be one of "
                                  f"{', '.join(allowed)}, got {self.params[key]!r}")
        pred = self.params["prediction"]
        if pred == "preview" and self.params["form"] != "condensed":
            raise ConfigError(f"{name}: prediction='preview' needs form='condensed'")
        blocking = self.params["blocking"]
        if not isinstance(blocking, (str, list, tuple)):
            raise ConfigError(f"{name}: parameter blocking must be none, auto, geometric or "
                              f"a list of block lengths, got {blocking!r}")
        return {"horizon": N, "prediction": pred, "form": self.params["form"],
                "model": self.params["model"], "contact": self._param_bool("contact"),
                "blocking": blocking,
                "blocked_horizon_s": self._param_float("blocked_horizon_s",
                                                       strictly_positive=True),
                "variables": self._variables()}

    #: what ``variables='auto'`` means for this backend (when the contact rows are on)
    preferred_variables: ClassVar[str] = "lqr"

    def _variables(self) -> str:
        v = self.params["variables"]
        if v != "auto":
            return str(v)
        if (self.preferred_variables == "contact" and self.params["contact"] is True
                and self.params["form"] == "condensed"):
            return "contact"
        return "lqr"

    def make_backend(self) -> QPBackend:
        """The QP solver (backend-specific)."""
        raise NotImplementedError

    def setup(self) -> None:
        if self.problem.seat is not None:
            self._setup_seat()
            return
        opts = self.qp_options()
        self._feedback = self._param_bool("feedback")
        try:
            self.mpc = build_mpc(self.problem, **opts, **read_design_params(self))
        except ConfigError as exc:
            raise ConfigError(str(exc).replace("mpc:", f"{self.algorithm_name()}:", 1)
                              ) from None
        mm = self.mpc
        fm, af = mm.model, mm.accel
        n = mm.n
        self.needs_preview = opts["prediction"] == "preview"
        self.preview_steps = int(opts["horizon"]) if self.needs_preview else 0
        self._preview = mm.q_d.shape[1] > 0
        nq = mm.q_x.shape[0]
        self._nq = nq
        m = mm.A.shape[0]
        nz = mm.P.shape[0]
        # History ring: row i holds [x_i; a_i; 1] (x_i at t_i, a_i over [t_i, t_(i+1)],
        # a constant 1 so that affine maps of the state are one product).
        self._hist = FeedbackHistory(n + 2, n)
        self._hist.data[0, :, n + 1] = 1.0
        self._rows = self._hist.rows[0]
        self._xrows = self._hist.states[0]
        # fused per-step update, one product: [q; l; u] = Mrow @ [x0; a; 1] (q = q_x x0,
        # l = l0 - b_x x0, u = u0 - b_x x0)
        Mx = np.vstack([-mm.q_x, mm.b_x, mm.b_x])
        c0 = np.concatenate([np.zeros(nq), mm.l0, mm.u0])
        # column-major: BLAS's product with this tall, narrow matrix is faster that way
        # (reports/studies/mpc_step.md); W is the same either way
        self._Mrow = np.asfortranarray(np.hstack([-Mx, np.zeros((Mx.shape[0], 1)),
                                                  c0[:, None]]))
        self._Md = np.ascontiguousarray(np.vstack([-mm.q_d, mm.b_d, mm.b_d]))
        self._vec = np.zeros(nq + 2 * m)
        self._q = self._vec[:nq]
        self._l = self._vec[nq:nq + m]
        self._u = self._vec[nq + m:]
        self._dvec = np.zeros_like(self._vec)
        self._d = np.zeros(mm.q_d.shape[1])
        self._d_plan = np.zeros_like(self._d)
        # One product of W with [x0; a; 1; z] gives the command (theta at the lead time),
        # the first acceleration and, per row, (A z - mid) / (half + FEAS_TOL) (mid =
        # (l + u) / 2 moves with x0 like l and u): the answer check |A z - mid| - half <=
        # FEAS_TOL is then max |row| <= 1, one product and one reduction per step.
        Ad = mm.A.toarray()
        mid0 = 0.5 * (mm.l0 + mm.u0)
        half = 0.5 * (mm.u0 - mm.l0)
        self._row_scale = 1.0 / (half + FEAS_TOL)  # every family's bounds are finite
        W = np.vstack([
            np.concatenate([mm.lead_x, [0.0, 0.0], mm.lead_z]),
            np.concatenate([mm.plan_x[0], [0.0, 0.0], mm.plan_z[0]]),
            self._row_scale[:, None] * np.hstack([mm.b_x, np.zeros((m, 1)),
                                                  -mid0[:, None], Ad]),
        ])
        self._W = np.ascontiguousarray(W)
        self._Wd = np.ascontiguousarray(np.vstack([mm.lead_d, mm.plan_d[0],
                                                   self._row_scale[:, None] * mm.b_d]))
        self._o = np.zeros(W.shape[0])
        self._o_rows = self._o[2:]
        self._viol = np.zeros(m)
        # two [x0; a; 1; z] buffers: the current step's and the last accepted plan's
        self._buf = np.zeros(n + 2 + nz)
        self._plan_buf = np.zeros(n + 2 + nz)
        # per-period hold model in acceleration form, [A | B | 0] on the rows [x; a; 1]
        self._Ahb = np.ascontiguousarray(np.hstack([af.A_hold, af.B[:, None],
                                                    np.zeros((n, 1))]))
        self._A_hold, self._B = af.A_hold, af.B
        self._i_theta, self._i_demand = int(fm.i_theta), int(fm.i_demand)
        self._b_theta = float(af.B[fm.i_theta])
        self._setup_relaxation(mm)
        self._n = n
        self._tmp = np.zeros(n)
        self._theta_max = self.problem.plant.limits.theta_max_rad
        # the model's angle is the deviation from the neutral angle (the preload)
        self._neutral = self.problem.neutral_rad
        # the step's work around the solve, compiled (.compiled_step, .kernels;
        # bit-identical) on one buffer, unless a subclass overrides a method it replaces
        self._bind_step_pack(np.array([self._b_theta, self._neutral, self._theta_max, n,
                                       self._i_theta, self._i_demand], dtype=np.float64))
        # x_(j+1) = Ahb @ [x_j; a_j; 1]: the replay's step (hold model, method path)
        self._advance = functools.partial(np.dot, self._Ahb)
        self._kaccept = mpc_kernels.accept_entry()
        self._compiled_step = not self._preview and all(getattr(type(self), m) is getattr(
            LinearMPC, m) for m in ("current_state", "_apply_feedback", "finish_step",
                                    "_accept", "_solve_checked"))
        self._a_max = self.problem.plant.limits.accel_max_radps2
        self._dt = self.problem.dt_s
        self._lead_steps = math.floor(self.problem.command_lead_s / self._dt + 1e-9)
        self._lead_tau = self.problem.command_lead_s - self._lead_steps * self._dt
        self._periods = int(sum(mm.lengths))
        self.backend = self.make_backend()
        self.backend.setup(mm)
        # a subclass may wrap solve() (tests inject failures that way); else call the
        # backend directly (one Python call less per step)
        overridden = type(self).solve is not LinearMPC.solve
        self._solve = self.solve if overridden else self.backend.solve
        self._bind_solver(overridden)

    def _setup_seat(self) -> None:
        """The MIMO QP of the four-flap seat (:mod:`cueing_bench.algorithms.mpc.mimo`); its online
        part (:class:`~cueing_bench.algorithms.mpc.mimo.SeatMPC`) takes over ``observe``, ``step``,
        ``reset`` and ``design``."""
        name = self.algorithm_name()
        if not self._param_bool("mimo"):
            raise ConfigError(f"{name}: mimo=false on the four-flap seat is the per-channel "
                              "wrapper's job (cueing_bench.sim.per_channel.build_algorithm)")
        opts = self.qp_options()
        self._feedback = self._param_bool("feedback")
        self.needs_preview = False
        self.preview_steps = 0
        try:
            self.mpc = build_mimo_mpc(self.problem, **opts,  # type: ignore[assignment]
                                      **read_design_params(self))
        except ConfigError as exc:
            raise ConfigError(str(exc).replace("mpc:", f"{name}:", 1)) from None
        self.backend = self.make_backend()
        self.backend.setup(self.mpc)
        overridden = type(self).solve is not LinearMPC.solve
        self._solve = self.solve if overridden else self.backend.solve
        seat = SeatMPC(self, self.mpc, FEAS_TOL)  # type: ignore[arg-type]
        #: the MIMO QP has no retry without its contact rows (a failed step falls back)
        self.contact_relaxed_count = 0
        self.seat_mpc = seat
        self._l, self._u = seat._l, seat._u  # the current bounds (check_answer)
        # the online part is the seat's (bound once: no dispatch in the timed step)
        self.observe = seat.observe  # type: ignore[method-assign]
        self.step = seat.step  # type: ignore[method-assign,assignment]
        self.reset = seat.reset  # type: ignore[method-assign]
        self.design = seat.design  # type: ignore[method-assign]

    def solve(self, q: Array, lower: Array, upper: Array) -> QPResult:
        """Solve the QP for the current vectors (the backend's answer record)."""
        return self.backend.solve(q, lower, upper)

    def _setup_relaxation(self, mm: MPCMatrices) -> None:
        """Bounds of the retry without the contact rows (see :meth:`_solve_checked`).

        The contact rows are a model-validity aid, not a limit of the seat. The measured
        state of a quantised flap (a disk step within one 1 ms period reads as a velocity of
        rad/s) can leave no plan that keeps the seat force non-negative within the
        acceleration limit: the QP is infeasible (on the ``realtime`` preset, see
        ``reports/studies/realtime_quantisation.md``). The retry drops the contact rows
        (bounds widened by :data:`_RELAXED`) and restores ``theta >= 0`` on the knots where
        the contact rows implied it (the angle rows' floor of one-period blocks).
        """
        m = mm.A.shape[0]
        dl, du = np.zeros(m), np.zeros(m)
        # the families are the last rows (the sparse form's dynamics rows come first)
        start = m - sum(f.n_rows for f in mm.families)
        for fam in mm.families:
            rows = slice(start, start + fam.n_rows)
            if fam.name == "contact":
                dl[rows], du[rows] = -_RELAXED, _RELAXED
            elif fam.name == "theta":
                # the absolute floor theta >= 0 is the (scaled) lower bound -shift of a
                # row whose block the contact rows did not cover (shift: the neutral
                # angle's part of the row, 0 without a preload); unit blocks have -1 - shift
                i_th = mm.model.i_theta
                shift = self.problem.neutral_rad * (fam.c_x0[:, i_th] + fam.c_x1[:, i_th])
                dl[rows] = np.maximum(0.0, -shift - fam.lower)
            start += fam.n_rows
        self._relaxable = bool(np.any(du))
        self._relax_dl, self._relax_du = dl, du
        self._l2, self._u2 = np.zeros(m), np.zeros(m)
        # the relaxed check on the scaled rows: |o - dmid| <= (half + dhalf + tol) / (half
        # + tol), i.e. |o - dmid2| - half2 <= 0
        scale = self._row_scale
        self._half2 = 1.0 + 0.5 * (du - dl) * scale
        self._dmid2 = 0.5 * (du + dl) * scale

    def _accept(self, row: Array, z: Array, relaxed: bool) -> bool:
        """Put ``[row; z]`` in the step buffer, evaluate the command, the first
        acceleration and the rows (``self._o``); True when ``z`` passes the answer
        check against the bounds it was solved for (:func:`.kernels.accept`)."""
        if not (type(z) is np.ndarray and z.dtype == np.float64 and z.ndim == 1
                and z.flags.c_contiguous):
            z = np.ascontiguousarray(z, dtype=np.float64).reshape(-1)
        return bool(self._kaccept(self._buf, row, z, self._W, self._o, relaxed,
                                  self._dmid2, self._half2))

    def _solve_checked(self, row: Array, accept: Any = None) -> bool:
        """Solve the step's QP and check the answer; when that fails and the QP has
        contact rows, retry without them (counted in ``contact_relaxed_count``). True
        when an answer was accepted (then in ``self._buf`` and ``self._o``). ``accept``:
        the check (default :meth:`_accept`)."""
        accept = self._accept if accept is None else accept
        res = self._solve(self._q, self._l, self._u)
        if res.found and res.x is not None and accept(row, res.x, False):
            return True
        if not self._relaxable:
            return False
        np.add(self._l, self._relax_dl, out=self._l2)
        np.add(self._u, self._relax_du, out=self._u2)
        res = self._solve(self._q, self._l2, self._u2)
        if res.found and res.x is not None and accept(row, res.x, True):
            self.contact_relaxed_count += 1
            return True
        return False

    # ------------------------------------------------------------------ online
    def reset(self) -> None:
        self._hist.reset(slice(None, -1))  # the constant 1 stays
        self._step_index = 0
        self._fb_theta = 0.0
        self._buf.fill(0.0)
        self._plan_buf.fill(0.0)
        self._plan_age = self._periods
        self.solver_failure_count = 0
        self.contact_relaxed_count = 0
        self.backend.reset()

    def observe(self, theta_rad: float, velocity_radps: float, age_periods: float) -> None:
        if self._feedback:
            self._fb_theta = theta_rad - self._neutral
            self._hist.pending_age = age_periods  # FeedbackHistory.hold, one call less

    def _apply_feedback(self, k: int) -> None:
        """Correct the state history with the feedback sample.

        The sample ends the segment of the input ``a_(s-1)``, ``s = k - age``: that input
        is corrected so that the model's angle at ``t_s`` is the measured one (the
        segment velocity becomes the measured one), then ``x_s .. x_k`` are recomputed
        with the inputs issued since (hold model)."""
        s = self._hist.take(k)
        if s is None:  # no sample, or x_(s-1) has left the ring
            return
        theta_m = self._fb_theta
        xs = self._xrows[s % HISTORY_PERIODS]
        err = theta_m - xs.item(self._i_theta)
        if err == 0.0:
            return
        prev = self._rows[(s - 1) % HISTORY_PERIODS]
        prev[self._n] = prev.item(self._n) + err / self._b_theta
        self._hist.replay(0, s, k, theta_m, self._i_theta, self._i_demand, self._advance)

    def current_state(self, demand: float) -> Array:
        """Bring in the pending feedback sample and the demand; the history row
        ``[x_k; a; 1]`` of this step (a view)."""
        k = self._step_index
        if self._hist.pending_age >= 0.0:
            self._apply_feedback(k)
        row = self._rows[k % HISTORY_PERIODS]
        row[self._i_demand] = demand
        return row

    def finish_step(self, accel: float, theta: float) -> float:
        """Record the input ``a_k``, predict ``x_(k+1)`` (hold model) and return the
        clipped command (``theta``: the planned deviation from the neutral angle; the
        command is absolute)."""
        k = self._step_index
        H = HISTORY_PERIODS
        row = self._rows[k % H]
        row[self._n] = accel
        np.dot(self._Ahb, row, out=self._xrows[(k + 1) % H])
        self._step_index = k + 1
        return min(max(theta + self._neutral, 0.0), self._theta_max)

    def step_by_methods(self, demand: float, future: Array | None = None,
                        accept: Any = None) -> float:
        """:meth:`step` through ``current_state``, ``_solve_checked`` (with ``accept``)
        and ``finish_step``: what a subclass that overrides one of them gets, and with
        the numpy check the reference of the compiled step."""
        row = self.current_state(demand)
        if self._preview:
            return self._step_preview(row, demand, future)
        np.dot(self._Mrow, row, out=self._vec)
        if self._solve_checked(row, accept):
            o = self._o
            self._plan_buf[:] = self._buf  # the accepted plan (the fallback's)
            self._plan_age = 0
            return self.finish_step(o.item(1), o.item(0))
        self.solver_failure_count += 1
        accel, theta = self._fallback(row[:self._n])
        return self.finish_step(accel, theta)

    def _step_preview(self, row: Array, demand: float, future: Array | None) -> float:
        """``step()`` with the previewed demand (an offline upper bound)."""
        vec, d = self._vec, self._d
        d[0] = demand
        d[1:] = demand if future is None else future[: d.size - 1]
        i_d = self._i_demand
        row[i_d] = 0.0  # routed through d
        np.dot(self._Mrow, row, out=vec)
        np.dot(self._Md, d, out=self._dvec)
        vec -= self._dvec
        res = self._solve(self._q, self._l, self._u)
        accepted = False
        if res.found:
            buf = self._buf
            n2 = self._n + 2
            buf[:n2] = row
            buf[n2:] = res.x
            o = self._W @ buf + self._Wd @ d
            if np.max(np.abs(o[2:])) <= 1.0:
                accepted = True
                theta, accel = float(o[0]), float(o[1])
                self._plan_buf[:] = buf
                self._d_plan[:] = d
                self._plan_age = 0
        row[i_d] = demand
        if not accepted:
            self.solver_failure_count += 1
            accel, theta = self._fallback(row[:self._n])
        return self.finish_step(accel, theta)

    def check_answer(self, z: Array) -> float:
        """Largest bound violation of ``z`` for the current vectors [fractions of a limit]
        (what the answer check of every step compares with ``FEAS_TOL``)."""
        Az = self.mpc.A @ z
        return float(max(np.max(Az - self._u), np.max(self._l - Az)))

    # ------------------------------------------------------------------ fallback
    def _braking_accel(self, x: Array) -> float:
        """An acceleration that slows the flap toward rest within the acceleration limit."""
        fm = self.mpc.model
        a = self._a_max if self._a_max is not None else math.inf
        w = float(x[fm.i_rate])
        if fm.kind == "segment":  # w: the last segment velocity
            v_new = math.copysign(max(abs(w) - a * self._dt, 0.0), w)
            return (v_new - w) / self._dt
        return min(max(-w / self._dt, -a), a)

    def _fallback(self, x: Array) -> tuple[float, float]:
        """Next move of the previous plan (it stays feasible: the constraints do not depend
        on the demand), else a braking move; returns (acceleration, theta at the lead
        time)."""
        mm = self.mpc
        self._plan_age += 1
        n = self._n
        pb = self._plan_buf
        plan = mm.plan_x @ pb[:n] + mm.plan_z @ pb[n + 2:]
        if self._preview:
            plan += mm.plan_d @ self._d_plan
        x = x.copy()
        moves = []
        for j in range(self._lead_steps + 1):
            p = self._plan_age + j
            a = float(plan[mm.period_block[p]]) if p < self._periods else self._braking_accel(x)
            moves.append(a)
            if j < self._lead_steps:
                x = self._A_hold @ x + self._B * a
        af = mm.accel
        a_m = moves[-1]
        tau = self._lead_tau
        theta = float(x[mm.model.i_theta] + tau * (af.vel_x @ x + af.vel_u * a_m)
                      + af.quad_u * tau * tau * a_m)
        return moves[0], theta

    # ------------------------------------------------------------------ reporting
    def design(self) -> dict[str, Any]:
        mm = self.mpc
        pred = self.params["prediction"]
        return {
            "kind": "mpc",
            "model": mm.model.kind,
            "states": list(mm.model.state_labels),
            "horizon": mm.horizon,
            "block_periods": list(mm.lengths),
            "horizon_s": float(sum(mm.lengths) * self.problem.dt_s),
            "prediction": pred + (" (offline upper bound: sees the future demand)"
                                  if pred == "preview" else ""),
            "form": mm.form,
            "backend": self.backend.name,
            "n_variables": int(mm.P.shape[0]),
            "n_constraints": int(mm.A.shape[0]),
            "constraint_rows": mm.n_rows,
            "feedback": self._feedback,
            "contact": bool(self.params["contact"]),
            "terminal_K": [float(v) for v in mm.K.ravel()],
        }
