"""Shared part of the linear MPC cueing algorithms (SPEC section 5).

The prediction model is the exact ZOH discretisation of the shared design model at
``dt_s``; the stage cost is the sampled ``x' (C_z' Q_z C_z) x + R u^2``; the terminal cost
is the DARE solution of the ``decay`` model. Hard constraints: ``0 <= theta <= theta_max``,
``|theta_dot| <= rate_max``, ``|u| <= accel_max`` (when the preset has one) and, with an
acceleration limit, a terminal braking constraint ``0 <= theta_N + c theta_dot_N <=
theta_max`` (``c = rate_max/accel_max + dt``) that keeps the plan recursively feasible.

Numerics (the weights span 5.5e6 .. 1e-4, SPEC section 5): states are scaled by their
peak response to a unit demand step, the input is pre-stabilised with the terminal LQR gain
(``u = -K x + v``), which makes the condensed Hessian in ``v`` diagonal for the ``decay``
model, and both variables and constraint rows are scaled to unit magnitude. Two QP forms
are built once in setup:

- ``condensed``: variables ``v`` (N), dense constraint matrix (theta, theta_dot, u rows);
- ``sparse``: variables ``[x_1..x_N, v_0..v_{N-1}]`` with the dynamics as equalities.

Per step only the vectors change: ``q = q_x x0 (+ q_d d)``, ``l/u = b - C_x x0 (- C_d d)``.
"""

from __future__ import annotations

import contextlib
import math
import os
import sys
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any, ClassVar

import control as ct
import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

from benchmark import CueingAlgorithm
from benchmark.errors import ConfigError

__all__ = ["LinearMPC", "MPCMatrices", "build_mpc", "quiet_c_stdout"]

Array = NDArray[np.float64]
_PREDICTIONS = ("hold", "decay", "preview")
#: Largest accepted bound violation of an answer, in scaled units (fractions of a limit).
FEAS_TOL = 1e-4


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
            yield
    finally:
        os.dup2(saved, fd)
        os.close(saved)


@dataclass
class MPCMatrices:
    """Everything the online part needs, in scaled coordinates.

    The QP is ``min 1/2 z' P z + q' z  s.t.  l <= A z <= u`` with ``z`` the scaled
    decision vector; ``q = q_x @ x0 + q_d @ d`` and ``l, u = l0/u0 - b_x @ x0 - b_d @ d``.
    """

    n: int
    horizon: int
    form: str
    P: sp.csc_matrix
    A: sp.csc_matrix
    q_x: Array
    q_d: Array
    l0: Array
    u0: Array
    b_x: Array
    b_d: Array
    b_v: Array
    # flap angle at the lead time: theta = lead_x @ x0 + lead_z @ z + lead_d @ d
    lead_x: Array
    lead_z: Array
    lead_d: Array
    # plan of inputs for fallback: U = plan_x @ x0 + plan_z @ z + plan_d @ d (N,)
    plan_x: Array
    plan_z: Array
    plan_d: Array
    # state propagation of the internal model (hold model, unscaled coordinates)
    A_step: Array
    B_step: Array
    K: Array
    P_terminal: Array
    Qx: Array
    R: float
    A_decay: Array
    B_d: Array
    cost_scale: float
    var_scale: Array
    state_scale: Array
    i_theta: int
    i_theta_dot: int
    i_demand: int
    n_rows: dict[str, int]


def _discrete(problem: Any, gamma: float, pade_order: int | None, hold: bool
              ) -> tuple[Array, Array, Any]:
    model = problem.design_model(gamma_radps=gamma, pade_order=pade_order)
    A = model.A.copy()
    if hold:
        A[model.i_demand, :] = 0.0  # x_n' = 0: the demand is held
    sys = ct.ss(A, model.B_u, model.C_z, np.zeros((3, 1)))
    d = ct.sample_system(sys, problem.dt_s, method="zoh")
    return np.asarray(d.A), np.asarray(d.B), model


def build_mpc(problem: Any, *, horizon: int, prediction: str, form: str, Q: float, r1: float,
              r2: float, R: float, gamma: float | None, pade_order: int | None) -> MPCMatrices:
    """Build the scaled QP of the cueing MPC once (see the module docstring)."""
    gamma_v = problem.gamma_radps if gamma is None else gamma
    A_dec, B_d, model = _discrete(problem, gamma_v, pade_order, hold=False)
    A_hold, _, _ = _discrete(problem, gamma_v, pade_order, hold=True)
    n = A_dec.shape[0]
    i_th, i_thd, i_n = model.i_theta, model.i_theta_dot, model.i_demand
    Cz = model.C_z
    Qx = Cz.T @ np.diag([Q, r1, r2]) @ Cz
    Qx = 0.5 * (Qx + Qx.T)
    Rm = np.array([[R]])
    K, P_term, _ = ct.dlqr(A_dec, B_d, Qx, Rm)
    K = np.asarray(K)
    P_term = 0.5 * (np.asarray(P_term) + np.asarray(P_term).T)
    A_pred = A_dec if prediction == "decay" else A_hold
    N = horizon
    dt = problem.dt_s
    lim = problem.plant.limits
    a_max = lim.accel_max_radps2

    # ---- state scaling: peak of each state over the LQR response to a unit demand step
    Acl = A_hold - B_d @ K
    x = np.zeros(n)
    peak = np.zeros(n)
    for _ in range(int(5.0 / dt)):
        x[i_n] = 1.0
        x = Acl @ x
        peak = np.maximum(peak, np.abs(x))
    peak[i_n] = 1.0
    state_scale = np.where(peak > 0, peak, 1.0)

    # ---- stacked prediction with u_j = -K x_j + v_j (all in unscaled coordinates)
    # z_raw = [x0 (n); v (N); d (N)] where d_j is the demand at step j (preview only)
    n_d = N if prediction == "preview" else 0
    nz = n + N + n_d
    Xmap = np.zeros((N + 1, n, nz))  # x_j = Xmap[j] @ z_raw
    Umap = np.zeros((N, nz))
    Xmap[0, :, :n] = np.eye(n)
    e_n = np.zeros(n)
    e_n[i_n] = 1.0
    for j in range(N):
        Umap[j] = -K[0] @ Xmap[j]
        Umap[j, n + j] += 1.0
        Xmap[j + 1] = A_pred @ Xmap[j] + np.outer(B_d[:, 0], Umap[j])
        if n_d:
            # the demand state follows the preview: x_n(j+1) = d_(j+1)
            Xmap[j + 1, i_n, :] = 0.0
            if j + 1 < N:
                Xmap[j + 1, i_n, n + N + j + 1] = 1.0
            else:
                Xmap[j + 1, i_n, n + N + N - 1] = 1.0
    if n_d:
        # x0's demand entry is d_0 (the measured demand): route it through d
        for j in range(N + 1):
            Xmap[j, :, n + N] += Xmap[j, :, i_n]
            Xmap[j, :, i_n] = 0.0
        Umap[:, n + N] += Umap[:, i_n]
        Umap[:, i_n] = 0.0

    # ---- cost z_raw' M z_raw
    M = np.zeros((nz, nz))
    for j in range(N):
        M += Xmap[j].T @ Qx @ Xmap[j] + R * np.outer(Umap[j], Umap[j])
    M += Xmap[N].T @ P_term @ Xmap[N]
    M = 0.5 * (M + M.T)
    iv = slice(n, n + N)
    ix = slice(0, n)
    idd = slice(n + N, nz)

    u_scale = a_max if a_max is not None else 100.0
    # ---- constraint rows on z_raw: value = row @ z_raw, bounds lo..hi
    rows: list[Array] = []
    lo: list[float] = []
    hi: list[float] = []
    names: dict[str, int] = {}
    def add(block: Array, low: float, high: float, scale: float, label: str) -> None:
        names[label] = names.get(label, 0) + block.shape[0]
        rows.append(block / scale)
        lo.extend([low / scale] * block.shape[0])
        hi.extend([high / scale] * block.shape[0])
    # The plant moves the flap linearly between command knots, so its rate is the segment
    # velocity v_j = theta_dot_j + u_j dt / 2 and its acceleration (SPEC section 3) is
    # (v_j - v_(j-1)) / dt: constrain exactly those, plus the angle at the knots.
    th_rows = np.stack([Xmap[j, i_th] for j in range(1, N + 1)])
    v_rows = np.stack([Xmap[j, i_thd] + 0.5 * dt * Umap[j] for j in range(N)])
    add(th_rows, 0.0, lim.theta_max_rad, lim.theta_max_rad, "theta")
    add(v_rows, -lim.rate_max_radps, lim.rate_max_radps, lim.rate_max_radps, "segment_rate")
    v_prev_col: list[float] = []
    if a_max is not None:
        dv = np.vstack([v_rows[:1], v_rows[1:] - v_rows[:-1]])
        add(dv, -a_max * dt, a_max * dt, a_max * dt, "segment_accel")
        v_prev_col = [0.0] * (2 * N) + [-1.0 / (a_max * dt)] + [0.0] * (N - 1)
        c = lim.rate_max_radps / a_max + dt
        term = (Xmap[N, i_th] + c * Xmap[N, i_thd])[None, :]
        add(term, 0.0, lim.theta_max_rad, lim.theta_max_rad, "braking")
        v_prev_col.append(0.0)
    Cfull = np.vstack(rows)
    lo_a, hi_a = np.array(lo), np.array(hi)
    # bounds also move with the previous segment velocity: l = l0 - b_x x0 - b_v v_prev
    b_v = np.array(v_prev_col) if v_prev_col else np.zeros(Cfull.shape[0])

    # ---- lead-time flap angle (SPEC section 3: the command is theta at t_k + lead)
    lead = problem.command_lead_s
    m = math.floor(lead / dt + 1e-9)
    tau = lead - m * dt
    if m > N - 1:
        raise ConfigError(f"mpc: horizon {N} is shorter than the command lead "
                          f"({lead} s = {m} control periods)")
    lead_row = Xmap[m, i_th] + tau * Xmap[m, i_thd] + 0.5 * tau * tau * Umap[m]

    if form == "sparse":
        return _sparse_form(problem, A_pred, B_d, K, P_term, Qx, R, N, model, state_scale,
                            u_scale, m, tau, A_hold, A_dec)
    if form != "condensed":
        raise ConfigError(f"mpc: parameter form must be condensed or sparse, got {form!r}")
    # J = z_raw' M z_raw with v = sv * z:  1/2 z' P z + q' z,  P = 2 Sv M_vv Sv / c
    sv = np.full(N, u_scale)
    H = 2.0 * M[iv, iv] * np.outer(sv, sv)
    cost_scale = float(np.mean(np.diag(H)))
    P = sp.csc_matrix(np.triu(H / cost_scale))
    q_x = 2.0 * sv[:, None] * M[iv, ix] / cost_scale
    q_d = 2.0 * sv[:, None] * M[iv, idd] / cost_scale
    A_csc = sp.csc_matrix(Cfull[:, iv] * sv[None, :])
    b_x = Cfull[:, ix].copy()
    b_d = Cfull[:, idd].copy()
    var_scale = sv
    lead_z = lead_row[iv] * sv
    plan_z = Umap[:, iv] * sv[None, :]
    l0, u0 = lo_a, hi_a
    return MPCMatrices(
        n=n, horizon=N, form=form, P=P, A=A_csc, q_x=q_x, q_d=q_d, l0=l0, u0=u0,
        b_x=b_x, b_d=b_d, b_v=b_v, lead_x=lead_row[ix].copy(), lead_z=lead_z,
        lead_d=lead_row[idd].copy(),
        plan_x=Umap[:, ix].copy(), plan_z=plan_z, plan_d=Umap[:, idd].copy(),
        A_step=A_hold, B_step=B_d[:, 0].copy(), K=K, P_terminal=P_term, Qx=Qx, R=R,
        A_decay=A_dec, B_d=B_d, cost_scale=cost_scale, var_scale=var_scale,
        state_scale=state_scale, i_theta=i_th, i_theta_dot=i_thd, i_demand=i_n,
        n_rows=names)


def _sparse_form(problem: Any, A_pred: Array, B_d: Array, K: Array, P_term: Array,
                 Qx: Array, R: float, N: int, model: Any, S: Array, u_scale: float, m: int,
                 tau: float, A_hold: Array, A_dec: Array) -> MPCMatrices:
    """Sparse (OSQP-example) form: variables ``w = [xs_1..xs_N, us_0..us_{N-1}]`` with
    ``x_j = S xs_j`` and ``u_j = u_scale us_j``; the dynamics are equality rows, so every
    row and block has O(1) entries and the cost per iteration grows linearly with N."""
    n = A_pred.shape[0]
    i_th, i_thd = model.i_theta, model.i_theta_dot
    lim = problem.plant.limits
    a_max = lim.accel_max_radps2
    dt = problem.dt_s
    nx, nw = N * n, N * n + N
    su = u_scale
    Sinv = 1.0 / S
    col_x = lambda j: j * n  # noqa: E731 - column of xs_(j+1)
    col_u = lambda j: nx + j  # noqa: E731
    # cost
    blocks = [S[:, None] * Qx * S[None, :]] * (N - 1) + [S[:, None] * P_term * S[None, :]]
    H = sp.block_diag([*blocks, sp.identity(N) * (R * su * su)], format="csc") * 2.0
    cost_scale = float(np.mean(H.diagonal()))
    P = sp.triu(H / cost_scale, format="csc")
    rows_i: list[int] = []
    rows_j: list[int] = []
    vals: list[float] = []
    lo: list[float] = []
    hi: list[float] = []
    bx: list[Array] = []
    bv: list[float] = []
    names: dict[str, int] = {}
    r = 0

    def row(entries: list[tuple[int, float]], low: float, high: float, bxr: Array | None,
            bvr: float, label: str, scale: float) -> None:
        nonlocal r
        for col, val in entries:
            rows_i.append(r)
            rows_j.append(col)
            vals.append(val / scale)
        lo.append(low / scale)
        hi.append(high / scale)
        bx.append(np.zeros(n) if bxr is None else bxr / scale)
        bv.append(bvr / scale)
        names[label] = names.get(label, 0) + 1
        r += 1

    Ascaled = Sinv[:, None] * A_pred * S[None, :]
    Bscaled = Sinv * B_d[:, 0] * su
    for j in range(N):  # xs_(j+1) - Ascaled xs_j - Bscaled us_j = [j == 0] S^-1 A x0
        for i in range(n):
            ent = [(col_x(j) + i, 1.0), (col_u(j), -Bscaled[i])]
            if j > 0:
                ent += [(col_x(j - 1) + k, -Ascaled[i, k]) for k in range(n)
                        if Ascaled[i, k] != 0.0]
            b0 = -(Sinv[i] * A_pred[i]) if j == 0 else None
            row(ent, 0.0, 0.0, b0, 0.0, "dynamics", 1.0)
    for j in range(1, N + 1):
        row([(col_x(j - 1) + i_th, S[i_th])], 0.0, lim.theta_max_rad, None, 0.0, "theta",
            lim.theta_max_rad)

    def v_entries(j: int) -> tuple[list[tuple[int, float]], Array | None]:
        """Segment velocity v_j = theta_dot_j + u_j dt / 2."""
        ent = [(col_u(j), 0.5 * dt * su)]
        if j == 0:
            e = np.zeros(n)
            e[i_thd] = 1.0
            return ent, e
        return [*ent, (col_x(j - 1) + i_thd, S[i_thd])], None

    for j in range(N):
        ent, b0 = v_entries(j)
        row(ent, -lim.rate_max_radps, lim.rate_max_radps, b0, 0.0, "segment_rate",
            lim.rate_max_radps)
    if a_max is not None:
        for j in range(N):
            ent, b0 = v_entries(j)
            bvr = 0.0
            if j == 0:
                bvr = -1.0
            else:
                ent_prev, b_prev = v_entries(j - 1)
                ent = ent + [(c, -v) for c, v in ent_prev]
                if b_prev is not None:
                    b0 = -b_prev
            row(ent, -a_max * dt, a_max * dt, b0, bvr, "segment_accel", a_max * dt)
        c = lim.rate_max_radps / a_max + dt
        row([(col_x(N - 1) + i_th, S[i_th]), (col_x(N - 1) + i_thd, c * S[i_thd])], 0.0,
            lim.theta_max_rad, None, 0.0, "braking", lim.theta_max_rad)
    A_csc = sp.csc_matrix((vals, (rows_i, rows_j)), shape=(r, nw))
    A_csc.sum_duplicates()
    lead_x = np.zeros(n)
    lead_z = np.zeros(nw)
    plan_z = np.zeros((N, nw))
    for j in range(N):
        plan_z[j, col_u(j)] = su
    for idx, coef in ((i_th, 1.0), (i_thd, tau)):
        if m == 0:
            lead_x[idx] += coef
        else:
            lead_z[col_x(m - 1) + idx] += coef * S[idx]
    lead_z += 0.5 * tau * tau * plan_z[m]
    names.pop("dynamics")
    return MPCMatrices(
        n=n, horizon=N, form="sparse", P=P, A=A_csc, q_x=np.zeros((nw, n)),
        q_d=np.zeros((nw, 0)), l0=np.array(lo), u0=np.array(hi), b_x=np.vstack(bx),
        b_d=np.zeros((r, 0)), b_v=np.array(bv), lead_x=lead_x, lead_z=lead_z,
        lead_d=np.zeros(0), plan_x=np.zeros((N, n)), plan_z=plan_z, plan_d=np.zeros((N, 0)),
        A_step=A_hold, B_step=B_d[:, 0].copy(), K=K, P_terminal=P_term, Qx=Qx, R=R,
        A_decay=A_dec, B_d=B_d, cost_scale=cost_scale,
        var_scale=np.concatenate([np.tile(S, N), np.full(N, su)]), state_scale=S,
        i_theta=i_th, i_theta_dot=i_thd, i_demand=model.i_demand, n_rows=names)


class LinearMPC(CueingAlgorithm):
    """Base of the linear MPC backends: model, QP data, fallback and bookkeeping.

    Parameters
    ----------
    horizon : int
        Prediction horizon N [control periods], default 50.
    prediction : str
        Demand prediction: ``decay`` (shaping-filter model, default), ``hold`` (constant)
        or ``preview`` (the dataset's future demand: an offline upper bound).
    form : str
        QP form: ``condensed`` (default) or ``sparse``.
    Q, r1, r2, R : float
        Cost weights as for ``lqr`` (sensed error, theta [1/rad^2], theta_dot [s^2/rad^2],
        flap acceleration [s^4/rad^2]).
    gamma_radps : float or None
        Shaping-filter break frequency [rad/s]; None = the problem's.
    pade_order : int or None
        Pade order of the perception delay; None = the problem's.
    """

    defaults: ClassVar[dict[str, Any]] = {
        "horizon": 50,
        "prediction": "decay",
        "form": "condensed",
        "Q": 5.5e6,
        "r1": 1.25e4,
        "r2": 1.0e3,
        "R": 1.0e-4,
        "gamma_radps": None,
        "pade_order": None,
    }
    #: Forms a backend supports.
    forms: ClassVar[tuple[str, ...]] = ("condensed", "sparse")

    def setup(self) -> None:
        N = self.params["horizon"]
        if not (isinstance(N, int) and N >= 2):
            raise ConfigError(f"{self.algorithm_name()}: parameter horizon must be an integer "
                              f">= 2, got {N!r}")
        pred = self.params["prediction"]
        if pred not in _PREDICTIONS:
            raise ConfigError(f"{self.algorithm_name()}: parameter prediction must be one of "
                              f"{', '.join(_PREDICTIONS)}, got {pred!r}")
        form = self.params["form"]
        if form not in self.forms:
            raise ConfigError(f"{self.algorithm_name()}: parameter form must be one of "
                              f"{', '.join(self.forms)}, got {form!r}")
        if pred == "preview" and form != "condensed":
            raise ConfigError(f"{self.algorithm_name()}: prediction='preview' needs "
                              "form='condensed'")
        order = self.params["pade_order"]
        if order is not None and not (isinstance(order, int) and order >= 1):
            raise ConfigError(f"{self.algorithm_name()}: parameter pade_order must be a "
                              f"positive integer or None, got {order!r}")
        self.mpc = build_mpc(
            self.problem, horizon=N, prediction=pred, form=form,
            Q=self._param_float("Q", minimum=0.0), r1=self._param_float("r1", minimum=0.0),
            r2=self._param_float("r2", minimum=0.0),
            R=self._param_float("R", strictly_positive=True),
            gamma=self._param_float_or_none("gamma_radps", strictly_positive=True),
            pade_order=order)
        mm = self.mpc
        self.needs_preview = pred == "preview"
        self._x = np.zeros(mm.n)
        self._xn = np.zeros(mm.n)
        self._d = np.zeros(mm.q_d.shape[1])
        self._q = np.zeros(mm.q_x.shape[0])
        self._l = np.zeros(mm.A.shape[0])
        self._u = np.zeros(mm.A.shape[0])
        self._tmp = np.zeros(mm.A.shape[0])
        self._Az = np.zeros(mm.A.shape[0])
        self._bv = np.zeros(mm.A.shape[0])
        self._plan = np.zeros(N)
        self._plan_age = N  # no plan yet
        self._v_prev = 0.0  # velocity of the last flap segment [rad/s]
        self._theta_max = self.problem.plant.limits.theta_max_rad
        self._a_max = self.problem.plant.limits.accel_max_radps2
        self._dt = self.problem.dt_s
        self._lead_steps = math.floor(self.problem.command_lead_s / self._dt + 1e-9)
        self._lead_tau = self.problem.command_lead_s - self._lead_steps * self._dt
        self.solve_iterations: list[int] = []
        self.setup_solver()

    # backend hooks ---------------------------------------------------------------
    def setup_solver(self) -> None:
        """Build the solver once (backend-specific)."""
        raise NotImplementedError

    def solve(self, q: Array, lower: Array, upper: Array) -> Array | None:
        """Solve the QP for the current vectors; return ``z`` or None on failure."""
        raise NotImplementedError

    # online part -----------------------------------------------------------------
    def reset(self) -> None:
        self._x.fill(0.0)
        self._plan.fill(0.0)
        self._plan_age = self.mpc.horizon
        self._v_prev = 0.0
        self.solver_failure_count = 0
        self.reset_solver()

    def reset_solver(self) -> None:
        """Forget warm-start information (backend-specific)."""

    def step(self, demand: float, future: Array | None = None) -> float:
        mm = self.mpc
        x = self._x
        x[mm.i_demand] = demand
        if mm.q_d.shape[1]:
            self._d[0] = demand
            if future is not None:
                self._d[1:] = future[: mm.horizon - 1]
            else:
                self._d[1:] = demand
            x[mm.i_demand] = 0.0
        q = self._q
        np.dot(mm.q_x, x, out=q)
        np.dot(mm.b_x, x, out=self._tmp)
        if self._v_prev != 0.0:
            np.multiply(mm.b_v, self._v_prev, out=self._bv)
            self._tmp += self._bv
        if mm.q_d.shape[1]:
            q += mm.q_d @ self._d
            self._tmp += mm.b_d @ self._d
        np.subtract(mm.l0, self._tmp, out=self._l)
        np.subtract(mm.u0, self._tmp, out=self._u)
        z = self.solve(q, self._l, self._u)
        if z is not None and not self._acceptable(z):
            z = None
        if z is not None:
            theta = float(mm.lead_x @ x + mm.lead_z @ z)
            np.dot(mm.plan_x, x, out=self._plan)
            self._plan += mm.plan_z @ z
            if mm.q_d.shape[1]:
                theta += float(mm.lead_d @ self._d)
                self._plan += mm.plan_d @ self._d
            u0 = float(self._plan[0])
            self._plan_age = 0
        else:
            self.solver_failure_count += 1
            u0, theta = self._fallback()
        x[mm.i_demand] = demand
        self._v_prev = float(x[mm.i_theta_dot]) + 0.5 * self._dt * u0
        # internal model: the hold model over this period with the applied input
        np.dot(mm.A_step, x, out=self._xn)
        self._xn += mm.B_step * u0
        x[:] = self._xn
        return min(max(theta, 0.0), self._theta_max)

    def _acceptable(self, z: Array) -> bool:
        """Check an answer: finite and within the (scaled) bounds to ``FEAS_TOL``."""
        if not np.all(np.isfinite(z)):
            return False
        Az = self._Az
        Az[:] = self.mpc.A @ z
        return bool(np.all(Az >= self._l - FEAS_TOL) and np.all(Az <= self._u + FEAS_TOL))

    def _fallback(self) -> tuple[float, float]:
        """Next move of the previous plan, else a braking hold; returns (u, theta_lead)."""
        mm = self.mpc
        x = self._x
        self._plan_age += 1
        th, thd = x[mm.i_theta], x[mm.i_theta_dot]
        if self._plan_age < mm.horizon:
            u0 = float(self._plan[self._plan_age])
        else:
            u0 = -thd / self._dt
            if self._a_max is not None:
                u0 = min(max(u0, -self._a_max), self._a_max)
        # lead angle under this move (and the plan's next moves) from the model
        dt = self._dt
        theta, vel, u = th, thd, u0
        for j in range(self._lead_steps):
            theta += vel * dt + 0.5 * u * dt * dt
            vel += u * dt
            k = self._plan_age + j + 1
            u = float(self._plan[k]) if k < mm.horizon else (
                min(max(-vel / dt, -(self._a_max or math.inf)), self._a_max or math.inf))
        tau = self._lead_tau
        theta += vel * tau + 0.5 * u * tau * tau
        return u0, theta

    def design(self) -> dict[str, Any]:
        mm = self.mpc
        return {
            "kind": "mpc",
            "horizon": mm.horizon,
            "prediction": self.params["prediction"] + (
                " (offline upper bound: sees the future demand)"
                if self.params["prediction"] == "preview" else ""),
            "form": mm.form,
            "n_variables": int(mm.P.shape[0]),
            "n_constraints": int(mm.A.shape[0]),
            "constraint_rows": mm.n_rows,
            "terminal_K": [float(v) for v in mm.K.ravel()],
        }
