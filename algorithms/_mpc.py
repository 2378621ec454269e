"""Shared part of the linear MPC cueing algorithms (SPEC section 5).

Prediction model: the shared design model, discretised at ``dt_s`` in one of two ways
(parameter ``model``):

- ``zoh``: SPEC section 5 literally: the exact ZOH discretisation with the flap
  acceleration ``u = theta_ddot`` held over each period, states ``[x_p, theta,
  theta_dot, x_n]``, stage cost ``x' C_z' Q_z C_z x + R u^2``. Between knots the model's
  flap follows a parabola, while the servo (SPEC section 3) moves it linearly: the
  cushion damping then sees a velocity ramp in the model that the flap never makes.
- ``segment`` (default): the exact discretisation for the motion the servo really makes:
  the input is the segment velocity ``v`` of the linearly moving flap, states ``[x_p,
  theta, v_prev, x_n]``, the seat force inside a period is affine and the perception
  block is discretised with a first-order hold; the demand is held within a period, as
  the controller samples it, and the ``decay`` prediction lets it decay by
  ``exp(-gamma dt)`` from period to period (the sampled shaping filter); stage cost
  ``Q e^2 + r1 theta^2 + r2 v^2 + R ((v - v_prev) / dt)^2`` (the flap acceleration as
  SPEC section 3 defines it). At
  100 Hz this matches the continuous LQR where ``zoh`` loses a factor of about 2.5
  (``benchmarks/mpc_step.py`` and the tests measure both).

Terminal cost: the DARE solution of the ``decay`` model (``control.dlqr``). Hard
constraints on what the plant limits: the angle at the knots, the segment velocity, the
change of segment velocity per period (when the preset has an acceleration limit) and a
terminal braking constraint ``0 <= theta_N + c v_N <= theta_max`` (``c = rate/accel +
dt``) that keeps the plan recursively feasible.

Closed loop: with ``feedback`` (default) the internal state takes the drive's position
feedback (``observe()``, SPEC 11.1) as its flap state: the quantised, limited motion the
flap really made; without it the model assumes its plan was executed. Optional
``contact`` rows keep the planned seat force non-negative (the linear model is exact only
while the cushion is in contact). See :class:`LinearMPC` for both.

Numerics (weights 5.5e6 .. 1e-4, SPEC section 5): the input is pre-stabilised with the
terminal LQR gain (``u = -K x + v``), which makes the condensed Hessian diagonal for the
``decay`` model; variables, states and constraint rows are scaled to unit magnitude.
QP forms, built once: ``condensed`` (variables ``v``, dense rows) and ``sparse``
(``[x_1..x_N, u_0..u_{N-1}]`` with the dynamics as equality rows). Per step only the
vectors change: ``q = q_x x0 + q_d d``, ``l, u = l0/u0 - b_x x0 - b_d d - b_v v_prev``.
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

from algorithms.lqr import DESIGN_DEFAULTS, read_design_params
from benchmark import CueingAlgorithm
from benchmark.errors import ConfigError
from benchmark.exact import foh_blocks
from benchmark.filters import HISTORY_PERIODS

__all__ = ["FlapModel", "LinearMPC", "MPCMatrices", "build_mpc", "flap_model",
           "quiet_c_stdout"]

Array = NDArray[np.float64]
_PREDICTIONS = ("hold", "decay", "preview")
_MODELS = ("segment", "zoh")
#: Largest accepted bound violation of an answer, in scaled units (fractions of a limit).
FEAS_TOL = 1e-4
#: ``observe()`` not called since the last step (age < 0).
_NO_SAMPLE = (0.0, 0.0, -1.0)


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


@dataclass(frozen=True)
class FlapModel:
    """A discrete prediction model of flap + perception + demand and its stage cost.

    ``x_{j+1} = A x_j + B u_j``; segment velocity ``v_j = v_x @ x_j + v_u u_j``; flap angle
    ``tau`` into period ``j``: ``theta = x[i_theta] + (lead_x @ x_j + lead_u u_j) tau
    (+ lead_q u_j tau^2)``; stage cost ``x'Qx x + 2 x'N u + R u^2``.
    """

    kind: str
    A_decay: Array
    A_hold: Array
    B: Array  # (n,)
    Qx: Array
    N: Array  # (n,)
    R: float
    v_x: Array
    v_u: float
    vel_x: Array  # theta rate at the start of a period (for the lead)
    vel_u: float
    quad_u: float  # coefficient of u tau^2 in theta(tau)
    i_theta: int
    i_demand: int
    i_vprev: int | None  # state holding the previous segment velocity (segment model)
    state_labels: tuple[str, ...]


def flap_model(problem: Any, kind: str, Q: float, r1: float, r2: float, R: float,
               gamma: float | None, pade_order: int | None) -> FlapModel:
    """Discretise the shared design model at ``dt_s`` as ``segment`` or ``zoh``."""
    dm = problem.design_model(gamma_radps=gamma, pade_order=pade_order)
    dt = problem.dt_s
    A = dm.A
    npc, i_th, i_thd, i_n = dm.n_perception, dm.i_theta, dm.i_theta_dot, dm.i_demand
    n = A.shape[0]
    Cz = dm.C_z
    if kind == "zoh":
        Qx = Cz.T @ np.diag([Q, r1, r2]) @ Cz
        Qx = 0.5 * (Qx + Qx.T)
        mats = []
        for hold in (False, True):
            Ac = A.copy()
            if hold:
                Ac[i_n, :] = 0.0  # the demand is held over the period
            d = ct.sample_system(ct.ss(Ac, dm.B_u, np.eye(n), 0.0), dt, method="zoh")
            mats.append((np.asarray(d.A), np.asarray(d.B)[:, 0]))
        (A_dec, B), (A_hold, _) = mats
        v_x = np.zeros(n)
        v_x[i_thd] = 1.0
        return FlapModel("zoh", A_dec, A_hold, B, Qx, np.zeros(n), R, v_x, 0.5 * dt,
                         v_x.copy(), 0.0, 0.5, i_th, i_n, None,
                         tuple(dm.continuous.state_labels))
    if kind != "segment":
        raise ConfigError(f"mpc: parameter model must be one of {', '.join(_MODELS)}, "
                          f"got {kind!r}")
    c = problem.plant.cushion
    rk = c.lever_m_per_rad * c.stiffness_Npm
    rc = c.lever_m_per_rad * c.damping_Nspm
    idx = [*range(npc), i_n]  # perception and demand states, driven by the seat force
    Bf = np.zeros((npc + 1, 1))
    Bf[:npc, 0] = A[:npc, i_th] / rk  # B_p: the force enters through r k theta
    # The controller samples the demand and holds it over each period (as the evaluation
    # does, SPEC section 6): within a period x_n is constant; the decay model lets it decay
    # by exp(-gamma dt) from one period to the next (the sampled shaping filter).
    Az = A[np.ix_(idx, idx)].copy()
    Az[-1, :] = 0.0
    Ad, G0, G1 = foh_blocks(Az, Bf, dt)
    # force over the period: rk theta_k + rc v + rk v tau  (affine in tau)
    A_hold = np.zeros((n, n))
    B = np.zeros(n)
    for a, ia in enumerate(idx):
        for b, ib in enumerate(idx):
            A_hold[ia, ib] = Ad[a, b]
        A_hold[ia, i_th] = G0[a] * rk
        B[ia] = G0[a] * rc + G1[a] * rk * dt
    A_hold[i_th, i_th] = 1.0  # theta' = theta + v dt
    B[i_th] = dt
    B[i_thd] = 1.0  # v_prev' = v  (the theta_dot slot holds the last segment velocity)
    A_dec = A_hold.copy()
    A_dec[i_n, i_n] = math.exp(A[i_n, i_n] * dt)  # A[i_n, i_n] = -gamma
    Ce = np.zeros(n)
    Ce[:npc] = Cz[0, :npc]
    acc = R / dt**2
    Qx = Q * np.outer(Ce, Ce)
    Qx[i_th, i_th] += r1
    Qx[i_thd, i_thd] += acc
    Nx = np.zeros(n)
    Nx[i_thd] = -acc
    labels = list(dm.continuous.state_labels)
    labels[i_thd] = "v_prev"
    return FlapModel("segment", A_dec, A_hold, B, 0.5 * (Qx + Qx.T), Nx, r2 + acc,
                     np.zeros(n), 1.0, np.zeros(n), 1.0, 0.0, i_th, i_n, i_thd, tuple(labels))


@dataclass
class MPCMatrices:
    """Everything the online part needs, in scaled coordinates.

    The QP is ``min 1/2 z' P z + q' z  s.t.  l <= A z <= u`` with ``z`` the scaled
    decision vector; ``q = q_x x0 + q_d d`` and ``l, u = l0/u0 - b_x x0 - b_d d - b_v v``
    (``v`` the previous segment velocity, for the ``zoh`` model).
    """

    model: FlapModel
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
    lead_x: Array
    lead_z: Array
    lead_d: Array
    plan_x: Array
    plan_z: Array
    plan_d: Array
    K: Array
    P_terminal: Array
    cost_scale: float
    var_scale: Array
    state_scale: Array
    n_rows: dict[str, int]


def _contact_time_s(problem: Any) -> float:
    """``c_s / k`` [s]: the seat force ``r (k theta + c_s w)`` is >= 0 iff
    ``theta + (c_s / k) w >= 0``."""
    c = problem.plant.cushion
    return float(c.damping_Nspm / c.stiffness_Npm)


def _theta_floor(fm: FlapModel, contact: bool, lim: Any) -> float:
    """Lower bound of the knot-angle rows. With the contact rows of the ``segment``
    model ``theta_(j+1) >= 0`` follows from them (by induction from ``theta_0 >= 0``:
    ``v_j >= 0`` keeps theta from falling, ``v_j < 0`` gives ``theta_(j+1) >= -(c_s/k)
    v_j > 0``), so the angle rows only bound from above: two rows active on the same
    knot make the QP degenerate."""
    return -lim.theta_max_rad if contact and fm.kind == "segment" else 0.0


def _prediction(fm: FlapModel, K: Array, N: int, preview: bool, A_pred: Array
                ) -> tuple[Array, Array, int]:
    """Stacked maps of ``z_raw = [x0; v; d]`` to the states ``x_0..x_N`` and inputs."""
    n = A_pred.shape[0]
    n_d = N if preview else 0
    nz = n + N + n_d
    X = np.zeros((N + 1, n, nz))
    U = np.zeros((N, nz))
    X[0, :, :n] = np.eye(n)
    for j in range(N):
        U[j] = -K[0] @ X[j]
        U[j, n + j] += 1.0
        X[j + 1] = A_pred @ X[j] + np.outer(fm.B, U[j])
        if n_d:  # the demand state follows the preview: x_n(j+1) = d_(j+1)
            X[j + 1, fm.i_demand, :] = 0.0
            X[j + 1, fm.i_demand, n + N + min(j + 1, N - 1)] = 1.0
    if n_d:  # x0's demand entry is d_0: route it through d
        X[:, :, n + N] += X[:, :, fm.i_demand]
        X[:, :, fm.i_demand] = 0.0
        U[:, n + N] += U[:, fm.i_demand]
        U[:, fm.i_demand] = 0.0
    return X, U, nz


def build_mpc(problem: Any, *, horizon: int, prediction: str, form: str, model: str,
              Q: float, r1: float, r2: float, R: float, gamma: float | None,
              pade_order: int | None, contact: bool = False) -> MPCMatrices:
    """Build the scaled QP of the cueing MPC once (see the module docstring).

    ``contact=True`` adds the rows ``theta_(j+1) + (c_s / k) w_j >= 0`` (``w_j`` the flap
    rate at the end of period ``j``): the planned seat force stays non-negative, i.e.
    the plan stays where the linear model is exact.
    """
    fm = flap_model(problem, model, Q, r1, r2, R, gamma, pade_order)
    n = fm.A_decay.shape[0]
    K, P_term, _ = ct.dlqr(fm.A_decay, fm.B[:, None], fm.Qx, np.array([[fm.R]]),
                           fm.N[:, None])
    K = np.asarray(K)
    P_term = 0.5 * (np.asarray(P_term) + np.asarray(P_term).T)
    A_pred = fm.A_decay if prediction == "decay" else fm.A_hold
    N = horizon
    dt = problem.dt_s
    lim = problem.plant.limits
    a_max = lim.accel_max_radps2
    u_scale = lim.rate_max_radps if fm.kind == "segment" else (a_max or 100.0)

    # state scaling: peak of each state over the LQR response to a unit demand step
    Acl = fm.A_hold - np.outer(fm.B, K[0])
    x = np.zeros(n)
    peak = np.zeros(n)
    for _ in range(int(5.0 / dt)):
        x[fm.i_demand] = 1.0
        x = Acl @ x
        peak = np.maximum(peak, np.abs(x))
    peak[fm.i_demand] = 1.0
    state_scale = np.where(peak > 0, peak, 1.0)

    lead = problem.command_lead_s
    m = math.floor(lead / dt + 1e-9)
    tau = lead - m * dt
    if m > N - 1:
        raise ConfigError(f"mpc: horizon {N} is shorter than the command lead "
                          f"({lead} s = {m} control periods)")
    if form == "sparse":
        if prediction == "preview":
            raise ConfigError("mpc: prediction='preview' needs form='condensed'")
        return _sparse_form(problem, fm, A_pred, K, P_term, N, state_scale, u_scale, m, tau,
                            contact)
    if form != "condensed":
        raise ConfigError(f"mpc: parameter form must be condensed or sparse, got {form!r}")

    X, U, nz = _prediction(fm, K, N, prediction == "preview", A_pred)
    ix, iv, idd = slice(0, n), slice(n, n + N), slice(n + N, nz)
    M = np.zeros((nz, nz))
    for j in range(N):
        Nu = np.outer(X[j].T @ fm.N, U[j])
        M += X[j].T @ fm.Qx @ X[j] + Nu + Nu.T + fm.R * np.outer(U[j], U[j])
    M += X[N].T @ P_term @ X[N]
    M = 0.5 * (M + M.T)

    rows: list[Array] = []
    lo: list[float] = []
    hi: list[float] = []
    bv: list[float] = []
    names: dict[str, int] = {}

    def add(block: Array, low: float, high: float, scale: float, label: str,
            b_vprev: float = 0.0) -> None:
        names[label] = names.get(label, 0) + block.shape[0]
        rows.append(block / scale)
        lo.extend([low / scale] * block.shape[0])
        hi.extend([high / scale] * block.shape[0])
        bv.extend([b_vprev / scale] + [0.0] * (block.shape[0] - 1))

    v_rows = np.stack([fm.v_x @ X[j] + fm.v_u * U[j] for j in range(N)])
    theta_rows = np.stack([X[j, fm.i_theta] for j in range(1, N + 1)])
    add(theta_rows, _theta_floor(fm, contact, lim), lim.theta_max_rad, lim.theta_max_rad,
        "theta")
    if contact:
        tc = _contact_time_s(problem)
        rate_end = v_rows if fm.kind == "segment" else np.stack(
            [fm.v_x @ X[j] for j in range(1, N + 1)])
        add(theta_rows + tc * rate_end, 0.0, lim.theta_max_rad + tc * lim.rate_max_radps,
            lim.theta_max_rad, "contact")
    add(v_rows, -lim.rate_max_radps, lim.rate_max_radps, lim.rate_max_radps, "segment_rate")
    if a_max is not None:
        first = v_rows[:1].copy()
        b_first = 0.0
        if fm.i_vprev is not None:
            first = first - X[0, fm.i_vprev][None, :]
        else:
            b_first = -1.0  # v_prev is an outside parameter for the zoh model
        add(np.vstack([first, v_rows[1:] - v_rows[:-1]]), -a_max * dt, a_max * dt,
            a_max * dt, "segment_accel", b_first)
        c = lim.rate_max_radps / a_max + dt
        vel_N = fm.v_x @ X[N] if fm.i_vprev is None else X[N, fm.i_vprev]
        add((X[N, fm.i_theta] + c * vel_N)[None, :], 0.0, lim.theta_max_rad,
            lim.theta_max_rad, "braking")
    Cfull = np.vstack(rows)
    lead_row = (X[m, fm.i_theta] + tau * (fm.vel_x @ X[m] + fm.vel_u * U[m])
                + fm.quad_u * tau * tau * U[m])

    sv = np.full(N, u_scale)
    H = 2.0 * M[iv, iv] * np.outer(sv, sv)
    cost_scale = float(np.mean(np.diag(H)))
    return MPCMatrices(
        model=fm, n=n, horizon=N, form="condensed",
        P=sp.csc_matrix(np.triu(H / cost_scale)),
        A=sp.csc_matrix(Cfull[:, iv] * sv[None, :]),
        q_x=2.0 * sv[:, None] * M[iv, ix] / cost_scale,
        q_d=2.0 * sv[:, None] * M[iv, idd] / cost_scale,
        l0=np.array(lo), u0=np.array(hi), b_x=Cfull[:, ix].copy(), b_d=Cfull[:, idd].copy(),
        b_v=np.array(bv), lead_x=lead_row[ix].copy(), lead_z=lead_row[iv] * sv,
        lead_d=lead_row[idd].copy(), plan_x=U[:, ix].copy(), plan_z=U[:, iv] * sv[None, :],
        plan_d=U[:, idd].copy(), K=K, P_terminal=P_term, cost_scale=cost_scale, var_scale=sv,
        state_scale=state_scale, n_rows=names)


def _sparse_form(problem: Any, fm: FlapModel, A_pred: Array, K: Array, P_term: Array,
                 N: int, S: Array, su: float, m: int, tau: float, contact: bool
                 ) -> MPCMatrices:
    """Sparse (OSQP-example) form: ``w = [xs_1..xs_N, us_0..us_{N-1}]``, ``x_j = S xs_j``,
    ``u_j = su us_j``; dynamics as equality rows, O(1) entries per row, cost per
    iteration linear in N."""
    n = A_pred.shape[0]
    lim = problem.plant.limits
    a_max = lim.accel_max_radps2
    dt = problem.dt_s
    nx, nw = N * n, N * n + N

    def cx(j: int) -> int:  # first column of x_j (j >= 1)
        return (j - 1) * n

    def cu(j: int) -> int:
        return nx + j

    # cost: sum_j x_j'Qx x_j + 2 x_j'N u_j + R u_j^2 (j >= 1 for x), + x_N' P x_N
    H = sp.lil_matrix((nw, nw))
    q_x = np.zeros((nw, n))
    for j in range(1, N + 1):
        Qj = P_term if j == N else fm.Qx
        H[cx(j):cx(j) + n, cx(j):cx(j) + n] = 2.0 * S[:, None] * Qj * S[None, :]
        if j < N:
            col = 2.0 * S * fm.N * su
            H[cx(j):cx(j) + n, cu(j)] = col[:, None]
            H[cu(j), cx(j):cx(j) + n] = col[None, :]
    for j in range(N):
        H[cu(j), cu(j)] = 2.0 * fm.R * su * su
    q_x[cu(0), :] = 2.0 * fm.N * su  # x0 enters the u_0 cross term linearly
    H = H.tocsc()
    cost_scale = float(np.mean(H.diagonal()))
    rows_i: list[int] = []
    rows_j: list[int] = []
    vals: list[float] = []
    lo: list[float] = []
    hi: list[float] = []
    bx: list[Array] = []
    bv: list[float] = []
    names: dict[str, int] = {}
    r = 0

    def row(entries: list[tuple[int, float]], low: float, high: float, b0: Array | None,
            b_vprev: float, label: str, scale: float) -> None:
        nonlocal r
        for col, val in entries:
            rows_i.append(r)
            rows_j.append(col)
            vals.append(val / scale)
        lo.append(low / scale)
        hi.append(high / scale)
        bx.append(np.zeros(n) if b0 is None else b0 / scale)
        bv.append(b_vprev / scale)
        names[label] = names.get(label, 0) + 1
        r += 1

    Sinv = 1.0 / S
    As = Sinv[:, None] * A_pred * S[None, :]
    Bs = Sinv * fm.B * su
    for j in range(N):  # xs_(j+1) - As xs_j - Bs us_j = [j == 0] S^-1 A x0
        for i in range(n):
            ent = [(cx(j + 1) + i, 1.0), (cu(j), -Bs[i])]
            if j > 0:
                ent += [(cx(j) + k, -As[i, k]) for k in range(n) if As[i, k] != 0.0]
            row(ent, 0.0, 0.0, -(Sinv[i] * A_pred[i]) if j == 0 else None, 0.0, "dynamics",
                1.0)
    th_floor = _theta_floor(fm, contact, lim)
    for j in range(1, N + 1):
        row([(cx(j) + fm.i_theta, S[fm.i_theta])], th_floor, lim.theta_max_rad, None, 0.0,
            "theta", lim.theta_max_rad)

    def v_terms(j: int) -> tuple[list[tuple[int, float]], Array]:
        """Segment velocity v_j = v_x x_j + v_u u_j as (entries, x0 coefficients)."""
        ent = [(cu(j), fm.v_u * su)]
        if j == 0:
            return ent, fm.v_x.copy()
        return ent + [(cx(j) + int(i), float(fm.v_x[i] * S[i])) for i in np.flatnonzero(fm.v_x)
                      ], np.zeros(n)

    for j in range(N):
        ent, b0 = v_terms(j)
        row(ent, -lim.rate_max_radps, lim.rate_max_radps, b0, 0.0, "segment_rate",
            lim.rate_max_radps)
    if contact:
        tc = _contact_time_s(problem)
        i_w = int(np.flatnonzero(fm.v_x)[0]) if fm.kind == "zoh" else -1
        for j in range(N):
            th = [(cx(j + 1) + fm.i_theta, S[fm.i_theta])]
            if fm.kind == "segment":
                v_ent, v_b0 = v_terms(j)
                c_ent, c_b0 = th + [(col, tc * val) for col, val in v_ent], tc * v_b0
            else:  # the rate state at knot j + 1
                c_ent, c_b0 = [*th, (cx(j + 1) + i_w, tc * S[i_w])], np.zeros(n)
            row(c_ent, 0.0, lim.theta_max_rad + tc * lim.rate_max_radps, c_b0, 0.0,
                "contact", lim.theta_max_rad)
    if a_max is not None:
        for j in range(N):
            ent, b0 = v_terms(j)
            b_vprev = 0.0
            if j == 0:
                if fm.i_vprev is not None:
                    b0 = b0.copy()
                    b0[fm.i_vprev] -= 1.0
                else:
                    b_vprev = -1.0
            else:
                prev, b_prev = v_terms(j - 1)
                ent = ent + [(col, -val) for col, val in prev]
                b0 = b0 - b_prev
            row(ent, -a_max * dt, a_max * dt, b0, b_vprev, "segment_accel", a_max * dt)
        c = lim.rate_max_radps / a_max + dt
        i_vel = fm.i_vprev if fm.i_vprev is not None else int(np.flatnonzero(fm.v_x)[0])
        row([(cx(N) + fm.i_theta, S[fm.i_theta]), (cx(N) + i_vel, c * S[i_vel])], 0.0,
            lim.theta_max_rad, None, 0.0, "braking", lim.theta_max_rad)
    A_csc = sp.csc_matrix((vals, (rows_i, rows_j)), shape=(r, nw))
    A_csc.sum_duplicates()
    plan_z = np.zeros((N, nw))
    for j in range(N):
        plan_z[j, cu(j)] = su
    lead_x = np.zeros(n)
    lead_z = np.zeros(nw)
    for i in range(n):  # theta(tau) = theta_m + tau (vel_x x_m + vel_u u_m) + quad tau^2 u_m
        coef = (1.0 if i == fm.i_theta else 0.0) + tau * fm.vel_x[i]
        if coef == 0.0:
            continue
        if m == 0:
            lead_x[i] += coef
        else:
            lead_z[cx(m) + i] += coef * S[i]
    lead_z += (tau * fm.vel_u + fm.quad_u * tau * tau) * plan_z[m]
    names.pop("dynamics")
    return MPCMatrices(
        model=fm, n=n, horizon=N, form="sparse", P=sp.triu(H / cost_scale, format="csc"),
        A=A_csc, q_x=q_x / cost_scale, q_d=np.zeros((nw, 0)), l0=np.array(lo),
        u0=np.array(hi), b_x=np.vstack(bx), b_d=np.zeros((r, 0)), b_v=np.array(bv),
        lead_x=lead_x, lead_z=lead_z, lead_d=np.zeros(0), plan_x=np.zeros((N, n)),
        plan_z=plan_z, plan_d=np.zeros((N, 0)), K=K, P_terminal=P_term,
        cost_scale=cost_scale, var_scale=np.concatenate([np.tile(S, N), np.full(N, su)]),
        state_scale=S, n_rows=names)


class LinearMPC(CueingAlgorithm):
    """Base of the linear MPC backends: model, QP data, fallback and bookkeeping.

    Parameters
    ----------
    horizon : int
        Prediction horizon N [control periods], default 50.
    prediction : str
        Demand prediction: ``decay`` (shaping-filter model, default), ``hold`` (constant)
        or ``preview`` (the dataset's future demand: an offline upper bound).
    model : str
        ``segment`` (default: the flap moves linearly between knots, as the servo moves
        it) or ``zoh`` (SPEC section 5's held flap acceleration), see the module docstring.
    form : str
        QP form: ``condensed`` (default) or ``sparse``.
    Q, r1, r2, R : float
        Cost weights as for ``lqr`` (sensed error, theta [1/rad^2], flap rate
        [s^2/rad^2], flap acceleration [s^4/rad^2]).
    gamma_radps : float or None
        Shaping-filter break frequency [rad/s]; None = the problem's.
    pade_order : int or None
        Pade order of the perception delay; None = the problem's.
    feedback : bool
        Take the drive's position feedback as the initial flap state (default True,
        SPEC 11.1). The sample ``observe()`` hands over is the end angle and velocity of
        the last completed servo segment, i.e. the quantised, limited motion the flap
        really made; the MPC corrects the input of that segment in its state history so
        that the model's angle at the sample time is the measured one (for the
        ``segment`` model the input is then the measured segment velocity), and brings
        the state forward with the inputs it issued since. Without it the internal model
        assumes each plan's first move was executed and drifts from the quantised flap by
        up to half a disk step per command. False gives SPEC section 5's loop (the
        ``dlqr`` equality test).
    contact : bool
        Keep the planned seat force non-negative (default False): rows ``theta_(j+1) +
        (c_s/k) w_j >= 0`` with ``w_j`` the flap rate at the end of period ``j``, so the
        plan stays where the linear model is exact (the cushion in contact, SPEC section
        3's floor) instead of counting on negative forces the seat cannot make. It
        improves most datasets that unload the seat (``sine_1hz`` 0.31 -> 0.18,
        ``jsbsim_ah1s_flight_test`` 1.63 -> 1.02; ``sine_0p1hz`` 0.46 -> 0.49 is the
        exception), but OSQP's iterations on such plans
        reach its 4000 cap (17 failed steps over the built-in datasets, p99 60 ms),
        while DAQP through ``mpc_qp`` solves them exactly in the usual time; so it is
        off by default (``benchmarks/mpc_variants.py``). Linear QP only: the
        nonlinear CasADi variant models the floor itself.
    """

    defaults: ClassVar[dict[str, Any]] = {
        "horizon": 50,
        "prediction": "decay",
        "model": "segment",
        "form": "condensed",
        "feedback": True,
        "contact": False,
        **DESIGN_DEFAULTS,
    }

    def qp_options(self) -> dict[str, Any]:
        """The validated structure of the QP: ``horizon``, ``prediction``, ``form``,
        ``model`` and ``contact`` (from the parameters)."""
        name = self.algorithm_name()
        N = self.params["horizon"]
        if isinstance(N, bool) or not (isinstance(N, int) and N >= 2):
            raise ConfigError(f"{name}: parameter horizon must be an integer >= 2, got {N!r}")
        for key, allowed in (("prediction", _PREDICTIONS), ("model", _MODELS),
                             ("form", ("condensed", "sparse"))):
            if self.params[key] not in allowed:
                raise ConfigError(f"{name}: parameter {key} must be one of "
                                  f"{', '.join(allowed)}, got {self.params[key]!r}")
        pred = self.params["prediction"]
        if pred == "preview" and self.params["form"] != "condensed":
            raise ConfigError(f"{name}: prediction='preview' needs form='condensed'")
        return {"horizon": N, "prediction": pred, "form": self.params["form"],
                "model": self.params["model"], "contact": self._param_bool("contact")}

    def setup(self) -> None:
        opts = self.qp_options()
        N = opts["horizon"]
        pred = opts["prediction"]
        self._feedback = self._param_bool("feedback")
        self.mpc = build_mpc(self.problem, **opts, **read_design_params(self))
        mm = self.mpc
        fm = mm.model
        self.needs_preview = pred == "preview"
        self._preview = mm.q_d.shape[1] > 0
        self._x = np.zeros(mm.n)
        self._xn = np.zeros(mm.n)
        self._d = np.zeros(mm.q_d.shape[1])
        m_rows = mm.A.shape[0]
        self._q = np.zeros(mm.q_x.shape[0])
        self._l = np.zeros(m_rows)
        self._u = np.zeros(m_rows)
        self._tmp = np.zeros(m_rows)
        self._Az = np.zeros(m_rows)
        self._viol = np.zeros(m_rows)
        self._bv = np.zeros(m_rows)
        self._A_dense = mm.A.toarray()  # the answer check: a dense mat-vec is ~2 us
        self._plan = np.zeros(N)
        self._plan_age = N
        self._v_prev = 0.0
        self._theta_max = self.problem.plant.limits.theta_max_rad
        self._a_max = self.problem.plant.limits.accel_max_radps2
        self._dt = self.problem.dt_s
        self._lead_steps = math.floor(self.problem.command_lead_s / self._dt + 1e-9)
        self._lead_tau = self.problem.command_lead_s - self._lead_steps * self._dt
        self._A_hold = fm.A_hold
        self._B = fm.B
        self._b_theta = float(fm.B[fm.i_theta])
        self._a_theta = fm.A_hold[fm.i_theta].copy()
        # state and input history (x_i at t_i, u_i over [t_i, t_i+1]) for the feedback
        self._XH = np.zeros((HISTORY_PERIODS, mm.n))
        self._UH = np.zeros(HISTORY_PERIODS)
        self._DH = np.zeros(HISTORY_PERIODS)
        self._step_index = 0
        self._sample = _NO_SAMPLE
        self.setup_solver()

    # backend hooks ---------------------------------------------------------------
    def setup_solver(self) -> None:
        """Build the solver once (backend-specific)."""
        raise NotImplementedError

    def solve(self, q: Array, lower: Array, upper: Array) -> Array | None:
        """Solve the QP for the current vectors; return ``z`` or None on failure."""
        raise NotImplementedError

    def reset_solver(self) -> None:
        """Forget warm-start information (backend-specific)."""

    # online part -----------------------------------------------------------------
    def reset(self) -> None:
        self._x.fill(0.0)
        self._XH.fill(0.0)
        self._UH.fill(0.0)
        self._DH.fill(0.0)
        self._step_index = 0
        self._sample = _NO_SAMPLE
        self._plan.fill(0.0)
        self._plan_age = self.mpc.horizon
        self._v_prev = 0.0
        self.solver_failure_count = 0
        self.reset_solver()

    def observe(self, theta_rad: float, velocity_radps: float, age_periods: float) -> None:
        self._sample = (theta_rad, velocity_radps, age_periods)

    def _apply_feedback(self) -> None:
        """Correct the state history with the feedback sample and bring ``x_k`` forward.

        The sample ends the segment of the input ``u_(s-1)``, ``s = k - age``: that input
        is corrected so that the model's angle at ``t_s`` is the measured one, then
        ``x_s .. x_k`` are recomputed with the inputs issued since (hold model)."""
        theta_m, _, age = self._sample
        self._sample = _NO_SAMPLE
        k = self._step_index
        s = k - round(age)
        if age < 0.0 or s < 1 or s <= k - HISTORY_PERIODS:
            return
        H = HISTORY_PERIODS
        XH, UH = self._XH, self._UH
        i_th = self.mpc.model.i_theta
        i_d = self.mpc.model.i_demand
        x_prev = XH[(s - 1) % H]
        u = UH[(s - 1) % H]
        u += (theta_m - float(self._a_theta @ x_prev) - self._b_theta * u) / self._b_theta
        UH[(s - 1) % H] = u
        for j in range(s - 1, k):
            nxt = XH[(j + 1) % H]
            np.dot(self._A_hold, XH[j % H], out=nxt)
            nxt += self._B * UH[j % H]
            if j == s - 1:
                nxt[i_th] = theta_m  # exact, whatever the round-off
            if j + 1 < k:
                nxt[i_d] = self._DH[(j + 1) % H]  # the demand that step saw
        self._x[:] = XH[k % H]
        fm = self.mpc.model
        self._v_prev = float(fm.v_x @ XH[(k - 1) % H]) + fm.v_u * float(UH[(k - 1) % H])

    def step(self, demand: float, future: Array | None = None) -> float:
        mm = self.mpc
        fm = mm.model
        x = self._x
        if self._feedback:
            self._apply_feedback()
        x[fm.i_demand] = demand
        if self._preview:
            self._d[0] = demand
            self._d[1:] = demand if future is None else future[: mm.horizon - 1]
            x[fm.i_demand] = 0.0  # routed through d
        q = self._q
        np.dot(mm.q_x, x, out=q)
        np.dot(mm.b_x, x, out=self._tmp)
        if self._v_prev != 0.0:
            np.multiply(mm.b_v, self._v_prev, out=self._bv)
            self._tmp += self._bv
        if self._preview:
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
            if self._preview:
                theta += float(mm.lead_d @ self._d)
                self._plan += mm.plan_d @ self._d
            u0 = float(self._plan[0])
            self._plan_age = 0
        else:
            self.solver_failure_count += 1
            x[fm.i_demand] = demand
            u0, theta = self._fallback()
        x[fm.i_demand] = demand
        return self._advance_model(u0, theta)

    def _advance_model(self, u0: float, theta: float) -> float:
        """Record ``x_k`` and ``u_k``, predict ``x_(k+1)`` (hold model) and return the
        clipped command."""
        fm = self.mpc.model
        x = self._x
        H = HISTORY_PERIODS
        k = self._step_index
        self._XH[k % H] = x
        self._UH[k % H] = u0
        self._DH[k % H] = x[fm.i_demand]
        self._v_prev = float(fm.v_x @ x) + fm.v_u * u0
        np.dot(self._A_hold, x, out=self._xn)
        self._xn += self._B * u0
        x[:] = self._xn
        self._XH[(k + 1) % H] = x
        self._step_index = k + 1
        return min(max(theta, 0.0), self._theta_max)

    def _acceptable(self, z: Array) -> bool:
        """Check an answer: finite and within the (scaled) bounds to ``FEAS_TOL``."""
        Az, viol = self._Az, self._viol
        np.dot(self._A_dense, z, out=Az)
        np.subtract(self._l, Az, out=viol)
        if not viol.max() <= FEAS_TOL:  # also False for NaN
            return False
        np.subtract(Az, self._u, out=viol)
        return bool(viol.max() <= FEAS_TOL)

    def _braking_input(self, x: Array) -> float:
        """An input that slows the flap toward rest within the acceleration limit."""
        fm = self.mpc.model
        a = self._a_max if self._a_max is not None else math.inf
        if fm.kind == "segment":
            v = float(x[fm.i_vprev]) if fm.i_vprev is not None else 0.0
            return math.copysign(max(abs(v) - a * self._dt, 0.0), v)
        thd = float(fm.v_x @ x)
        return min(max(-thd / self._dt, -a), a)

    def _fallback(self) -> tuple[float, float]:
        """Next move of the previous plan (it stays feasible: the constraints do not depend
        on the demand), else a braking move; returns (input, theta at the lead time)."""
        mm = self.mpc
        self._plan_age += 1
        x = self._x.copy()
        moves = []
        for j in range(self._lead_steps + 1):
            k = self._plan_age + j
            u = float(self._plan[k]) if k < mm.horizon else self._braking_input(x)
            moves.append(u)
            if j < self._lead_steps:
                x = self._A_hold @ x + self._B * u
        fm = mm.model
        u_m = moves[-1]
        tau = self._lead_tau
        theta = float(x[fm.i_theta] + tau * (fm.vel_x @ x + fm.vel_u * u_m)
                      + fm.quad_u * tau * tau * u_m)
        return moves[0], theta

    def design(self) -> dict[str, Any]:
        mm = self.mpc
        pred = self.params["prediction"]
        return {
            "kind": "mpc",
            "model": mm.model.kind,
            "states": list(mm.model.state_labels),
            "horizon": mm.horizon,
            "prediction": pred + (" (offline upper bound: sees the future demand)"
                                  if pred == "preview" else ""),
            "form": mm.form,
            "n_variables": int(mm.P.shape[0]),
            "n_constraints": int(mm.A.shape[0]),
            "constraint_rows": mm.n_rows,
            "feedback": self._feedback,
            "terminal_K": [float(v) for v in mm.K.ravel()],
        }
