"""The QP of the linear cueing MPC in its two forms, built once.

``min 1/2 z' P z + q' z  s.t.  l <= A z <= u`` with, per step, only the vectors changing:
``q = q_x x0 + q_d d`` and ``l, u = l0, u0 - b_x x0 - b_d d`` (``x0`` the initial state,
``d`` the previewed demand, empty unless ``prediction='preview'``).

- ``condensed`` (default): the decision is the deviation ``w_i`` of each block's flap
  acceleration from the finite-horizon LQR, ``a_i = -K_i X_i + w_i``
  (:func:`cueing_bench.algorithms.mpc.model.block_model`). For the ``decay`` prediction
  this makes the Hessian exactly diagonal (completing the square of the Riccati
  recursion); each ``w_i`` is scaled to a unit Hessian diagonal. Rows are dense in ``z``
  (N columns).
- ``sparse`` (OSQP's MPC example): ``z = [xs_1..xs_N, as_0..as_(N-1)]`` with the states
  scaled by their peak over the LQR step response and the accelerations by the
  acceleration limit; the dynamics are equality rows; O(1) entries per constraint row.

Both are assembled from the same :class:`~cueing_bench.algorithms.mpc.constraints.ConstraintFamily`
rows. Weights span 5.5e6 .. 1e-4 (SPEC section 5): scaling is what keeps the QP solvable.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.sparse as sp
from cueing_bench.algorithms.mpc.constraints import ConstraintFamily, constraint_families
from cueing_bench.algorithms.mpc.model import (
    AccelForm,
    BlockModel,
    FlapModel,
    accel_form,
    block_model,
    block_schedule,
    flap_model,
    terminal_lqr,
)
from cueing_bench.errors import ConfigError
from numpy.typing import NDArray

__all__ = ["FORMS", "PREDICTIONS", "VARIABLES", "ChannelDesign", "MPCMatrices", "QPData",
           "build_mpc", "channel_design", "family_rows", "horizon_cost", "prediction_maps"]

Array = NDArray[np.float64]
PREDICTIONS = ("hold", "decay", "preview")
FORMS = ("condensed", "sparse")
VARIABLES = ("lqr", "contact")


@dataclass(kw_only=True)
class QPData:
    """The QP ``min 1/2 z'Pz + q'z, l <= Az <= u`` an MPC solves each step, in scaled
    coordinates: the fields every form shares and the backends read. Per step
    ``q = q_x x``, ``l, u = l0, u0 - b_x x`` (plus the demand terms of a preview);
    ``lead_x @ x + lead_z @ z`` is the flap angle at the command's time
    ``t_k + command_lead_s``, ``plan_x @ x + plan_z @ z`` the planned acceleration of each
    block; ``period_block`` the block of each period of the horizon;
    ``successor_z``/``successor_row`` the index one block later of each variable/row (-1:
    none), for a warm start from the shifted plan; ``z_ratio`` the factor of that shift
    for the variables (scale of the successor over the own one); ``n_rows`` the rows of
    each constraint family. One flap: :class:`MPCMatrices`; the four-flap seat:
    :class:`~cueing_bench.algorithms.mpc.mimo.MIMOMatrices`.
    """

    n: int
    horizon: int
    form: str
    P: sp.csc_matrix
    A: sp.csc_matrix
    q_x: Array
    l0: Array
    u0: Array
    b_x: Array
    lead_x: Array
    lead_z: Array
    plan_x: Array
    plan_z: Array
    period_block: NDArray[np.int64]
    successor_z: NDArray[np.int64]
    successor_row: NDArray[np.int64]
    z_ratio: Array
    cost_scale: float
    var_scale: Array
    n_rows: dict[str, int]


@dataclass(kw_only=True)
class MPCMatrices(QPData):
    """The QP of one flap, with everything else the online part needs (see the module
    docstring and :class:`QPData`): the models, the demand terms (``q_d``, ``b_d``,
    ``lead_d``, ``plan_d``: the preview's), the terminal LQR and the state scale.
    """

    model: FlapModel
    accel: AccelForm
    blocks: BlockModel
    q_d: Array
    b_d: Array
    lead_d: Array
    plan_d: Array
    K: Array
    P_terminal: Array
    state_scale: Array
    families: list[ConstraintFamily]

    @property
    def lengths(self) -> tuple[int, ...]:
        """Periods per block."""
        return self.blocks.lengths


def contact_time_s(problem: Any) -> float:
    """``c_s / k`` [s]: the seat force ``r (k theta + c_s w)`` is >= 0 iff
    ``theta + (c_s / k) w >= 0``."""
    c = problem.plant.cushion
    return float(c.damping_Nspm / c.stiffness_Npm)


def _state_scale(fm: FlapModel, K: Array, dt: float) -> Array:
    """Peak of each state over the LQR response to a unit demand step (hold model)."""
    n = fm.A_hold.shape[0]
    Acl = fm.A_hold - np.outer(fm.B, K[0])
    x = np.zeros(n)
    peak = np.zeros(n)
    for _ in range(int(5.0 / dt)):
        x[fm.i_demand] = 1.0
        x = Acl @ x
        peak = np.maximum(peak, np.abs(x))
    peak[fm.i_demand] = 1.0
    return np.where(peak > 0, peak, 1.0)


@dataclass(frozen=True)
class ChannelDesign:
    """The offline model of one channel (one flap or one channel view of the seat): the
    prediction model, its acceleration form, the terminal LQR, the block schedule and the
    block model; ``m`` whole control periods plus ``tau`` [s] is the command lead."""

    model: FlapModel
    accel: AccelForm
    K: Array
    P_terminal: Array
    blocks: BlockModel
    lengths: tuple[int, ...]
    m: int
    tau: float
    preview: bool


def channel_design(problem: Any, *, horizon: int, prediction: str, model: str, Q: float,
                   r1: float, r2: float, R: float, gamma: float | None,
                   pade_order: int | None, blocking: Any = "none",
                   blocked_horizon_s: float = 1.0, Q_sus: float = 0.0) -> ChannelDesign:
    """Model, terminal LQR, block schedule and block model of ``problem``'s flap (the part
    of :func:`build_mpc` that does not depend on the QP form or the constraints).

    Raises
    ------
    ConfigError
        Unknown prediction or model, a horizon shorter than the command lead, a preview
        with blocks.
    """
    if prediction not in PREDICTIONS:
        raise ConfigError(f"mpc: parameter prediction must be one of {', '.join(PREDICTIONS)}"
                          f", got {prediction!r}")
    fm = flap_model(problem, model, Q, r1, r2, R, gamma, pade_order, Q_sus)
    af = accel_form(fm)
    K, P_term = terminal_lqr(fm)
    N = horizon
    dt = problem.dt_s
    lead = problem.command_lead_s
    m = math.floor(lead / dt + 1e-9)
    tau = lead - m * dt
    if m > N - 1:
        raise ConfigError(f"mpc: horizon {N} is shorter than the command lead "
                          f"({lead} s = {m} control periods)")
    lengths = block_schedule(N, blocking, dt, m, blocked_horizon_s)
    preview = prediction == "preview"
    if preview and any(n != 1 for n in lengths):
        raise ConfigError("mpc: prediction='preview' needs blocking='none' (the preview "
                          "holds one demand sample per period of the horizon)")
    bm = block_model(af, lengths, P_term, prediction_hold=prediction != "decay")
    return ChannelDesign(fm, af, K, P_term, bm, lengths, m, tau, preview)


def build_mpc(problem: Any, *, horizon: int, prediction: str, form: str, model: str,
              Q: float, r1: float, r2: float, R: float, gamma: float | None,
              pade_order: int | None, contact: bool = False, blocking: Any = "none",
              blocked_horizon_s: float = 1.0, variables: str = "lqr",
              Q_sus: float = 0.0) -> MPCMatrices:
    """Build the scaled QP of the cueing MPC once (see the module docstring).

    Parameters
    ----------
    problem : CueingProblem
        The design view (plant, perception, timing).
    horizon : int
        Number of decision blocks N.
    prediction : str
        ``decay``, ``hold`` or ``preview``.
    form : str
        ``condensed`` or ``sparse``.
    model : str
        ``segment`` or ``zoh``.
    Q, r1, r2, R : float
        Cost weights.
    Q_sus : float
        Weight on the sustained force error [1/N^2] (SPEC 12.4; 0: without it).
    gamma, pade_order : float or None, int or None
        Design-model options (None: the problem's).
    contact : bool
        Add the ``contact`` rows.
    blocking, blocked_horizon_s
        Move blocking, see :func:`cueing_bench.algorithms.mpc.model.block_schedule`.

    Raises
    ------
    ConfigError
        Unknown option, a preview with the sparse form or with blocks, or a horizon
        shorter than the command lead.
    """
    if prediction not in PREDICTIONS:
        raise ConfigError(f"mpc: parameter prediction must be one of {', '.join(PREDICTIONS)}"
                          f", got {prediction!r}")
    if form not in FORMS:
        raise ConfigError(f"mpc: parameter form must be condensed or sparse, got {form!r}")
    d = channel_design(problem, horizon=horizon, prediction=prediction, model=model, Q=Q,
                       r1=r1, r2=r2, R=R, gamma=gamma, pade_order=pade_order,
                       blocking=blocking, blocked_horizon_s=blocked_horizon_s, Q_sus=Q_sus)
    if d.preview and form == "sparse":
        raise ConfigError("mpc: prediction='preview' needs form='condensed'")
    fm, af, K, bm, lengths, m, tau = d.model, d.accel, d.K, d.blocks, d.lengths, d.m, d.tau
    N, dt, preview = horizon, problem.dt_s, d.preview
    fams = constraint_families(fm, af, lengths, problem.plant.limits,
                               contact_time_s(problem) if contact else None,
                               neutral_rad=problem.neutral_rad)
    if variables not in VARIABLES:
        raise ConfigError(f"mpc: parameter variables must be one of {', '.join(VARIABLES)}, "
                          f"got {variables!r}")
    if variables == "contact":
        if not contact:
            raise ConfigError("mpc: variables='contact' needs contact=true")
        if form != "condensed":
            raise ConfigError("mpc: variables='contact' needs form='condensed'")
        bm = _contact_variables(bm, fams)
    S = _state_scale(fm, K, dt)
    period_block = np.repeat(np.arange(N), lengths).astype(np.int64)
    names = {f.name: f.n_rows for f in fams}
    row_succ = _row_successors(fams)
    if form == "sparse":
        return _sparse(fm, af, bm, fams, K, S, m, tau, period_block, names, row_succ)
    return _condensed(fm, af, bm, fams, K, S, m, tau, preview, period_block, names, row_succ)


def _contact_variables(bm: BlockModel, fams: list[ConstraintFamily]) -> BlockModel:
    """Decision of block i: the contact row's value at its end, ``g_i = c_x1 @ X_(i+1) +
    c_u a_i`` (the seat force there over ``r k theta_max``); with ``X_(i+1) = F X_i + G
    a_i`` that is ``a_i = -K_i X_i + g_i / d_i``, ``K_i = c_x1 @ F / d_i``, ``d_i = c_x1
    @ G + c_u``. The contact rows become ``0 <= g_i`` (one entry each)."""
    fam = next(f for f in fams if f.name == "contact")
    K = np.zeros_like(bm.K)
    d = np.zeros(len(bm.lengths))
    for j, i in enumerate(fam.block):
        d[i] = fam.c_x1[j] @ bm.G[i] + fam.c_u[j]
        K[i] = fam.c_x1[j] @ bm.F[i] / d[i]
    return dataclasses.replace(bm, K=K, input_scale=1.0 / d)


def _row_successors(fams: list[ConstraintFamily]) -> NDArray[np.int64]:
    """Index of the row of the same family one block later (-1: none)."""
    out = []
    start = 0
    for f in fams:
        pos = {int(b): start + j for j, b in enumerate(f.block)}
        out += [pos.get(int(b) + 1, -1) for b in f.block]
        start += f.n_rows
    return np.asarray(out, dtype=np.int64)


def _accel_scale(fams: list[ConstraintFamily]) -> float:
    """Scale of the acceleration variables: the acceleration limit, else 100 rad/s^2."""
    for f in fams:
        if f.name == "segment_accel":
            return f.scale
    return 100.0


def prediction_maps(fm: FlapModel, bm: BlockModel, preview: bool) -> tuple[Array, Array, int]:
    """Maps of ``zraw = [x0; w; d]`` to the knot states ``X_0..X_N`` and block inputs."""
    N = len(bm.lengths)
    n = bm.F.shape[1]
    n_d = N if preview else 0
    nz = n + N + n_d
    X = np.zeros((N + 1, n, nz))
    U = np.zeros((N, nz))
    X[0, :, :n] = np.eye(n)
    for i in range(N):
        U[i] = -bm.K[i] @ X[i]
        U[i, n + i] += 1.0 if bm.input_scale is None else bm.input_scale[i]
        X[i + 1] = bm.F[i] @ X[i] + np.outer(bm.G[i], U[i])
        if n_d:  # the demand state follows the preview: x_n(i+1) = d_(i+1)
            X[i + 1, fm.i_demand, :] = 0.0
            X[i + 1, fm.i_demand, n + N + min(i + 1, N - 1)] = 1.0
    if n_d:  # x0's demand entry is d_0: route it through d
        X[:, :, n + N] += X[:, :, fm.i_demand]
        X[:, :, fm.i_demand] = 0.0
        U[:, n + N] += U[:, fm.i_demand]
        U[:, fm.i_demand] = 0.0
    return X, U, nz


def _lead_coefficients(fm: FlapModel, af: AccelForm, tau: float) -> tuple[Array, float]:
    """theta(t_m + tau) = lx @ X_m + lu a_m."""
    lx = tau * af.vel_x
    lx[fm.i_theta] += 1.0
    return lx, tau * af.vel_u + af.quad_u * tau * tau


def horizon_cost(bm: BlockModel, X: Array, U: Array) -> Array:
    """The horizon cost as the quadratic form ``zraw' M zraw`` of the prediction maps
    ``X, U`` of :func:`prediction_maps` (symmetric)."""
    N = len(bm.lengths)
    nz = X.shape[2]
    M = np.zeros((nz, nz))
    for i in range(N):
        Phi, psi = X[i], U[i]
        Nu = np.outer(Phi.T @ bm.Nb[i], psi)
        M += Phi.T @ bm.Qb[i] @ Phi + Nu + Nu.T + bm.Rb[i] * np.outer(psi, psi)
    M += X[N].T @ bm.P_terminal @ X[N]
    return 0.5 * (M + M.T)


def family_rows(fams: list[ConstraintFamily], X: Array, U: Array) -> Array:
    """The constraint rows of ``fams`` as linear maps of ``zraw`` (one row per family row,
    the families in order; bounds not included)."""
    rows = []
    for f in fams:
        for j, i in enumerate(f.block):
            rows.append(f.c_x0[j] @ X[i] + f.c_u[j] * U[i] + f.c_x1[j] @ X[i + 1])
    return np.vstack(rows)


def _condensed(fm: FlapModel, af: AccelForm, bm: BlockModel, fams: list[ConstraintFamily],
               K: Array, S: Array, m: int, tau: float, preview: bool,
               period_block: NDArray[np.int64], names: dict[str, int],
               row_succ: NDArray[np.int64]) -> MPCMatrices:
    X, U, nz = prediction_maps(fm, bm, preview)
    N = len(bm.lengths)
    n = bm.F.shape[1]
    ix, iv, idd = slice(0, n), slice(n, n + N), slice(n + N, nz)
    M = horizon_cost(bm, X, U)
    H = 2.0 * M[iv, iv]
    # The first block's variable in its natural unit (the acceleration limit; contact
    # variables are fractions of theta_max already), every other one scaled to the same
    # Hessian diagonal (long blocks weigh far more: without it the blocked Hessian is
    # badly conditioned); the cost divided by that diagonal: P has a unit diagonal
    s0 = 1.0 if bm.input_scale is not None else _accel_scale(fams)
    dH = np.diag(H)
    sv = s0 * np.sqrt(dH[0] / dH)
    Hs = H * np.outer(sv, sv)
    cost_scale = float(np.mean(np.diag(Hs)))
    Hs /= cost_scale
    C = family_rows(fams, X, U)
    lo = [f.lower for f in fams]
    hi = [f.upper for f in fams]
    lx, lu = _lead_coefficients(fm, af, tau)
    lead_row = lx @ X[m] + lu * U[m]
    succ_z = np.append(np.arange(1, N), -1).astype(np.int64)
    ratio = np.append(sv[1:] / sv[:-1], 0.0)
    return MPCMatrices(
        model=fm, accel=af, blocks=bm, n=n, horizon=N, form="condensed",
        P=sp.csc_matrix(np.triu(Hs)), A=sp.csc_matrix(C[:, iv] * sv[None, :]),
        q_x=2.0 * sv[:, None] * M[iv, ix] / cost_scale,
        q_d=2.0 * sv[:, None] * M[iv, idd] / cost_scale,
        l0=np.concatenate(lo), u0=np.concatenate(hi), b_x=C[:, ix].copy(),
        b_d=C[:, idd].copy(), lead_x=lead_row[ix].copy(), lead_z=lead_row[iv] * sv,
        lead_d=lead_row[idd].copy(), plan_x=U[:, ix].copy(), plan_z=U[:, iv] * sv[None, :],
        plan_d=U[:, idd].copy(), period_block=period_block, successor_z=succ_z,
        successor_row=row_succ, z_ratio=ratio, K=K, P_terminal=bm.P_terminal,
        cost_scale=cost_scale, var_scale=sv, state_scale=S, n_rows=names, families=fams)


def _sparse(fm: FlapModel, af: AccelForm, bm: BlockModel, fams: list[ConstraintFamily],
            K: Array, S: Array, m: int, tau: float, period_block: NDArray[np.int64],
            names: dict[str, int], row_succ: NDArray[np.int64]) -> MPCMatrices:
    """``z = [xs_1..xs_N, as_0..as_(N-1)]``, ``X_i = S xs_i``, ``a_i = su as_i``."""
    N = len(bm.lengths)
    n = bm.F.shape[1]
    nx, nw = N * n, N * n + N
    su = _accel_scale(fams)

    def cx(i: int) -> int:  # first column of X_i (i >= 1)
        return (i - 1) * n

    def cu(i: int) -> int:
        return nx + i

    H = sp.lil_matrix((nw, nw))
    q_x = np.zeros((nw, n))
    for i in range(N + 1):
        if i >= 1:
            Qi = bm.P_terminal if i == N else bm.Qb[i]
            H[cx(i):cx(i) + n, cx(i):cx(i) + n] = 2.0 * S[:, None] * Qi * S[None, :]
        if i < N:
            H[cu(i), cu(i)] = 2.0 * bm.Rb[i] * su * su
            col = 2.0 * bm.Nb[i] * su
            if i == 0:
                q_x[cu(0), :] = col  # x0 enters the a_0 cross term linearly
            else:
                H[cx(i):cx(i) + n, cu(i)] = (S * col)[:, None]
                H[cu(i), cx(i):cx(i) + n] = (S * col)[None, :]
    H = H.tocsc()
    cost_scale = float(np.mean(H.diagonal()))
    ri: list[int] = []
    rj: list[int] = []
    vals: list[float] = []
    lo: list[float] = []
    hi: list[float] = []
    bx: list[Array] = []
    r = 0

    def put(col: int, val: float) -> None:
        if val != 0.0:
            ri.append(r)
            rj.append(col)
            vals.append(val)

    Sinv = 1.0 / S
    for i in range(N):  # xs_(i+1) - S^-1 F S xs_i - S^-1 G su as_i = [i == 0] S^-1 F x0
        As = Sinv[:, None] * bm.F[i] * S[None, :]
        Bs = Sinv * bm.G[i] * su
        for k in range(n):
            put(cx(i + 1) + k, 1.0)
            put(cu(i), -Bs[k])
            if i > 0:
                for c in np.flatnonzero(As[k]):
                    put(cx(i) + int(c), -As[k, c])
            lo.append(0.0)
            hi.append(0.0)
            bx.append(-(Sinv[k] * bm.F[0][k]) if i == 0 else np.zeros(n))
            r += 1
    n_dyn = r
    for f in fams:
        for j, i in enumerate(f.block):
            b0 = np.zeros(n)
            if i == 0:
                b0 += f.c_x0[j]
            else:
                for c in np.flatnonzero(f.c_x0[j]):
                    put(cx(i) + int(c), f.c_x0[j, c] * S[c])
            put(cu(i), f.c_u[j] * su)
            for c in np.flatnonzero(f.c_x1[j]):
                put(cx(i + 1) + int(c), f.c_x1[j, c] * S[c])
            lo.append(float(f.lower[j]))
            hi.append(float(f.upper[j]))
            bx.append(b0)
            r += 1
    A_csc = sp.csc_matrix((vals, (ri, rj)), shape=(r, nw))
    A_csc.sum_duplicates()
    plan_z = np.zeros((N, nw))
    for i in range(N):
        plan_z[i, cu(i)] = su
    lx, lu = _lead_coefficients(fm, af, tau)
    lead_x = np.zeros(n)
    lead_z = np.zeros(nw)
    if m == 0:
        lead_x += lx
    else:
        lead_z[cx(m):cx(m) + n] += lx * S
    lead_z += lu * plan_z[m]
    # successors one block later: X_(i+1) -> X_(i+2), a_i -> a_(i+1); dynamics rows too
    succ_z = np.full(nw, -1, dtype=np.int64)
    for i in range(1, N):
        succ_z[cx(i):cx(i) + n] = np.arange(cx(i + 1), cx(i + 1) + n)
    succ_z[cu(0):cu(N - 1)] = np.arange(cu(1), cu(N - 1) + 1)
    succ_row = np.full(r, -1, dtype=np.int64)
    succ_row[:n_dyn - n] = np.arange(n, n_dyn)
    succ_row[n_dyn:] = np.where(row_succ >= 0, row_succ + n_dyn, -1)
    ratio = np.where(succ_z >= 0, 1.0, 0.0)
    return MPCMatrices(
        model=fm, accel=af, blocks=bm, n=n, horizon=N, form="sparse",
        P=sp.triu(H / cost_scale, format="csc"), A=A_csc, q_x=q_x / cost_scale,
        q_d=np.zeros((nw, 0)), l0=np.array(lo), u0=np.array(hi), b_x=np.vstack(bx),
        b_d=np.zeros((r, 0)), lead_x=lead_x, lead_z=lead_z, lead_d=np.zeros(0),
        plan_x=np.zeros((N, n)), plan_z=plan_z, plan_d=np.zeros((N, 0)),
        period_block=period_block, successor_z=succ_z, successor_row=succ_row,
        z_ratio=ratio, K=K, P_terminal=bm.P_terminal, cost_scale=cost_scale,
        var_scale=np.concatenate([np.tile(S, N), np.full(N, su)]), state_scale=S,
        n_rows=names, families=fams)
