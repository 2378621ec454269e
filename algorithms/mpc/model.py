"""Prediction model of the linear cueing MPC: per-period discretisation and move blocks.

The shared design model (SPEC section 4) is discretised at ``dt_s`` in one of two ways
(parameter ``model``):

- ``zoh``: SPEC section 5 literally: the exact ZOH discretisation with the flap
  acceleration ``u = theta_ddot`` held over each period, states ``[x_p, theta,
  theta_dot, x_n]``, stage cost ``x' C_z' Q_z C_z x + R u^2``. Between knots the model's
  flap follows a parabola, while the servo (SPEC section 3) moves it linearly.
- ``segment`` (default): the exact discretisation for the motion the servo really makes:
  the natural input is the segment velocity ``v`` of the linearly moving flap, states
  ``[x_p, theta, v_prev, x_n]``, the seat force inside a period is affine and the
  perception block is discretised with a first-order hold; the demand is held within a
  period, as the controller samples it, and the ``decay`` prediction lets it decay by
  ``exp(-gamma dt)`` from period to period (the sampled shaping filter); stage cost
  ``Q e^2 + r1 theta^2 + r2 v^2 + R ((v - v_prev) / dt)^2``.

Both are also written in *acceleration form* (:class:`AccelForm`), whose input is the
flap acceleration of a period (for ``segment``: ``a = (v - v_prev) / dt``, an exact
change of variables). Move blocks hold that input over several periods
(:func:`block_schedule`), so a block holds a flap acceleration, never a velocity, and the
acceleration limit, which acts between consecutive 1-period servo segments, stays a bound
on the block's input. :func:`block_model` discretises each block exactly (dynamics and the
sum of its per-period stage costs) and runs the finite-horizon Riccati recursion over the
blocks from the terminal DARE cost; its gains pre-stabilise the QP.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import control as ct
import numpy as np
from cueing_bench.algorithms.design import SUSTAINED_HZ
from cueing_bench.errors import ConfigError
from cueing_bench.model.exact import foh_blocks
from numpy.typing import NDArray

__all__ = ["AccelForm", "BlockModel", "FlapModel", "accel_form", "block_model",
           "block_schedule", "flap_model", "terminal_lqr"]

Array = NDArray[np.float64]
MODELS = ("segment", "zoh")


@dataclass(frozen=True)
class FlapModel:
    """A discrete prediction model of flap + perception + demand and its stage cost, in
    its natural input (``segment``: segment velocity; ``zoh``: flap acceleration).

    ``x_{j+1} = A x_j + B u_j``; segment velocity ``v_j = v_x @ x_j + v_u u_j``; flap angle
    ``tau`` into period ``j``: ``theta = x[i_theta] + (vel_x @ x_j + vel_u u_j) tau
    (+ quad_u u_j tau^2)``; stage cost ``x'Qx x + 2 x'N u + R u^2``.
    """

    kind: str
    dt_s: float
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
    i_rate: int  # the rate state: v_prev (segment) or theta_dot (zoh)
    i_vprev: int | None  # state holding the previous segment velocity (segment model)
    n_perception: int
    C_e: Array  # sensed error e = C_e @ x
    state_labels: tuple[str, ...]


def flap_model(problem: Any, kind: str, Q: float, r1: float, r2: float, R: float,
               gamma: float | None, pade_order: int | None, Q_sus: float = 0.0) -> FlapModel:
    """Discretise the shared design model at ``dt_s`` as ``segment`` or ``zoh``.

    With ``Q_sus > 0`` the design model carries the sustained-force state of SPEC 12.4
    (the last perception state, a 0.5 Hz first-order low-pass of the force error) and the
    stage cost adds ``Q_sus z_sus^2`` [1/N^2].

    Raises
    ------
    ConfigError
        ``kind`` is not ``segment`` or ``zoh``.
    """
    if kind not in MODELS:
        raise ConfigError(f"mpc: parameter model must be one of {', '.join(MODELS)}, "
                          f"got {kind!r}")
    dm = problem.design_model(gamma_radps=gamma, pade_order=pade_order,
                              sustained_hz=SUSTAINED_HZ if Q_sus > 0 else None)
    W_sus = dm.sustained_weight(Q_sus)
    dt = problem.dt_s
    A = dm.A
    npc, i_th, i_thd, i_n = dm.n_perception, dm.i_theta, dm.i_theta_dot, dm.i_demand
    n = A.shape[0]
    Cz = dm.C_z
    Ce = np.zeros(n)
    Ce[:npc] = Cz[0, :npc]
    if kind == "zoh":
        Qx = Cz.T @ np.diag([Q, r1, r2]) @ Cz + W_sus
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
        return FlapModel("zoh", dt, A_dec, A_hold, B, Qx, np.zeros(n), R, v_x, 0.5 * dt,
                         v_x.copy(), 0.0, 0.5, i_th, i_n, i_thd, None, npc, Ce,
                         tuple(dm.continuous.state_labels))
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
    acc = R / dt**2
    Qx = Q * np.outer(Ce, Ce) + W_sus
    Qx[i_th, i_th] += r1
    Qx[i_thd, i_thd] += acc
    Nx = np.zeros(n)
    Nx[i_thd] = -acc
    labels = list(dm.continuous.state_labels)
    labels[i_thd] = "v_prev"
    return FlapModel("segment", dt, A_dec, A_hold, B, 0.5 * (Qx + Qx.T), Nx, r2 + acc,
                     np.zeros(n), 1.0, np.zeros(n), 1.0, 0.0, i_th, i_n, i_thd, i_thd, npc,
                     Ce, tuple(labels))


@dataclass(frozen=True)
class AccelForm:
    """The model with the flap acceleration of each period as its input.

    ``x_{j+1} = A x_j + B a_j``; stage cost ``x'Q x + 2 x'N a + R a^2``; the segment
    velocity of period ``j`` is ``v_x @ x_j + v_u a_j`` and, read at the period's end,
    ``v_end_x @ x_{j+1} + v_end_u a_j``; the flap angle ``tau`` into the period is
    ``theta_j + (vel_x @ x_j + vel_u a_j) tau + quad_u a_j tau^2``.
    """

    A_decay: Array
    A_hold: Array
    B: Array
    Q: Array
    N: Array
    R: float
    v_x: Array
    v_u: float
    v_end_x: Array
    v_end_u: float
    vel_x: Array
    vel_u: float
    quad_u: float
    #: the natural input as a function of (x, a): ``u = nat_x @ x + nat_u a``
    nat_x: Array
    nat_u: float


def accel_form(fm: FlapModel) -> AccelForm:
    """Rewrite a :class:`FlapModel` with the flap acceleration as input (exact)."""
    n = fm.A_hold.shape[0]
    dt = fm.dt_s
    if fm.kind == "zoh":
        e = np.zeros(n)
        e[fm.i_rate] = 1.0
        # segment velocity of the period read at its end: theta_dot_(j+1) - a dt / 2
        return AccelForm(fm.A_decay, fm.A_hold, fm.B, fm.Qx, fm.N, fm.R, fm.v_x, fm.v_u,
                         e, -0.5 * dt, fm.vel_x, fm.vel_u, fm.quad_u, np.zeros(n), 1.0)
    ev = np.zeros(n)
    ev[fm.i_rate] = 1.0
    # v = v_prev + dt a
    Q = fm.Qx + np.outer(fm.N, ev) + np.outer(ev, fm.N) + fm.R * np.outer(ev, ev)
    N = dt * (fm.N + fm.R * ev)
    return AccelForm(fm.A_decay + np.outer(fm.B, ev), fm.A_hold + np.outer(fm.B, ev),
                     dt * fm.B, 0.5 * (Q + Q.T), N, fm.R * dt * dt, ev, dt, ev, 0.0,
                     ev.copy(), dt, 0.0, ev.copy(), dt)


def terminal_lqr(fm: FlapModel) -> tuple[Array, Array]:
    """DARE gain and cost of the ``decay`` model in its natural input (``control.dlqr``):
    the terminal cost of every horizon and the gain of the unconstrained twin."""
    K, P, _ = ct.dlqr(fm.A_decay, fm.B[:, None], fm.Qx, np.array([[fm.R]]), fm.N[:, None])
    P = np.asarray(P)
    return np.asarray(K), 0.5 * (P + P.T)


def block_schedule(horizon: int, blocking: Any, dt_s: float, lead_periods: int,
                   blocked_horizon_s: float) -> tuple[int, ...]:
    """Periods per decision block.

    Parameters
    ----------
    horizon : int
        Number of decision blocks N.
    blocking : str or sequence of int
        ``none``: one period per block; ``geometric``: lengths growing geometrically from
        one period so that the blocks cover ``blocked_horizon_s``; ``auto``: ``none`` when
        the control period is at least 10 ms, else ``geometric``; or an explicit list of
        N block lengths [periods].
    dt_s : float
        Control period [s].
    lead_periods : int
        Whole control periods of the command lead; the first ``lead_periods + 1`` blocks
        are one period long (the command is read at a knot).
    blocked_horizon_s : float
        Time [s] the ``geometric`` blocks cover (at least).

    Raises
    ------
    ConfigError
        A list of the wrong length or with non-positive entries, too few unit blocks for
        the lead, or an unknown ``blocking``.
    """
    if isinstance(blocking, str):
        mode = blocking
        if mode == "auto":
            mode = "none" if dt_s >= 0.01 - 1e-12 else "geometric"
        if mode == "none":
            return (1,) * horizon
        if mode != "geometric":
            raise ConfigError(f"mpc: parameter blocking must be none, auto, geometric or a "
                              f"list of {horizon} block lengths, got {blocking!r}")
        total = max(horizon, math.ceil(blocked_horizon_s / dt_s - 1e-9))
        return _geometric(horizon, total, lead_periods + 1)
    try:
        lengths = tuple(int(v) for v in blocking)
    except (TypeError, ValueError):
        raise ConfigError(f"mpc: parameter blocking must be none, auto, geometric or a list "
                          f"of integers, got {blocking!r}") from None
    if len(lengths) != horizon or any(n < 1 for n in lengths) or any(
            float(v) != int(v) for v in blocking):
        raise ConfigError(f"mpc: parameter blocking must list {horizon} (the horizon) "
                          f"positive integers, got {list(blocking)!r}")
    if any(n != 1 for n in lengths[:lead_periods + 1]):
        raise ConfigError(f"mpc: the first {lead_periods + 1} blocks must be one period long "
                          "(the command lead is read at a knot)")
    return lengths


def _geometric(N: int, total: int, n_unit: int) -> tuple[int, ...]:
    """N integer lengths, the first ``n_unit`` equal to 1, non-decreasing, growing by a
    constant ratio, summing to at least ``total``."""
    if total <= N:
        return (1,) * N
    n_unit = min(n_unit, N - 1)

    def lengths(g: float) -> list[int]:
        return [1] * n_unit + [max(1, round(g ** (i + 1))) for i in range(N - n_unit)]

    lo, hi = 1.0, 2.0
    while sum(lengths(hi)) < total:
        hi *= 2.0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if sum(lengths(mid)) >= total:
            hi = mid
        else:
            lo = mid
    out = lengths(hi)
    for i in range(1, len(out)):  # rounding can break monotonicity
        out[i] = max(out[i], out[i - 1])
    return tuple(out)


@dataclass(frozen=True)
class BlockModel:
    """Exact block discretisation of the acceleration form over a block schedule.

    For block ``i`` of ``lengths[i]`` periods holding the acceleration ``a_i``:
    ``X_(i+1) = F[i] X_i + G[i] a_i`` (the ``decay`` or ``hold`` demand model), block cost
    ``[X; a]' [[Qb, Nb], [Nb', Rb]] [X; a]`` (the sum of the per-period stage costs) on the
    ``decay`` model, and ``K[i]``, the finite-horizon LQR gain of block ``i`` (Riccati
    recursion over the blocks from the terminal cost ``P_terminal``).
    """

    lengths: tuple[int, ...]
    F: Array  # (N, n, n) prediction model
    G: Array  # (N, n)
    Qb: Array  # (N, n, n) decay model
    Nb: Array  # (N, n)
    Rb: Array  # (N,)
    K: Array  # (N, n)
    P_terminal: Array
    P0: Array  # cost-to-go at the first knot (unconstrained optimum: x0' P0 x0)
    #: acceleration per unit of the decision (None: the deviation is the acceleration)
    input_scale: Array | None = None


def _block(A: Array, B: Array, Q: Array, N: Array, R: float, n_per: int
           ) -> tuple[Array, Array, Array, Array, float]:
    n = A.shape[0]
    Ak = np.eye(n)
    Sk = np.zeros(n)
    Qb = np.zeros((n, n))
    Nb = np.zeros(n)
    Rb = 0.0
    for _ in range(n_per):
        Qb += Ak.T @ Q @ Ak
        Nb += Ak.T @ (Q @ Sk + N)
        Rb += float(Sk @ Q @ Sk + 2.0 * Sk @ N + R)
        Sk = A @ Sk + B
        Ak = A @ Ak
    return Ak, Sk, 0.5 * (Qb + Qb.T), Nb, Rb


def block_model(af: AccelForm, lengths: tuple[int, ...], P_terminal: Array,
                prediction_hold: bool) -> BlockModel:
    """Discretise each block exactly and run the Riccati recursion (see
    :class:`BlockModel`). Dynamics and block costs follow the prediction (``hold``: the
    demand held over the horizon); the gains come from the ``decay`` model, whose
    terminal cost is the DARE solution."""
    N = len(lengths)
    n = af.A_hold.shape[0]
    F = np.zeros((N, n, n))
    G = np.zeros((N, n))
    Qb = np.zeros((N, n, n))
    Nb = np.zeros((N, n))
    Rb = np.zeros(N)
    K = np.zeros((N, n))
    dec: dict[int, tuple[Any, ...]] = {}
    pred: dict[int, tuple[Any, ...]] = {}
    for n_per in set(lengths):
        dec[n_per] = _block(af.A_decay, af.B, af.Q, af.N, af.R, n_per)
        pred[n_per] = (_block(af.A_hold, af.B, af.Q, af.N, af.R, n_per) if prediction_hold
                       else dec[n_per])
    for i, n_per in enumerate(lengths):
        F[i], G[i], Qb[i], Nb[i], Rb[i] = pred[n_per]
    P = P_terminal.copy()
    for i in range(N - 1, -1, -1):
        Fd, Gd, Qd, Nd, Rd = dec[lengths[i]]
        S = Rd + Gd @ P @ Gd
        L = Gd @ P @ Fd + Nd
        K[i] = L / S
        P = Qd + Fd.T @ P @ Fd - np.outer(L, L) / S
        P = 0.5 * (P + P.T)
    return BlockModel(tuple(lengths), F, G, Qb, Nb, Rb, K, P_terminal, P)
