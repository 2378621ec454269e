"""The linear MPCs on the four-flap seat: one MIMO QP over the three channels (SPEC 11.6).

On a four-flap problem a :class:`~cueing_bench.algorithms.mpc.linear.LinearMPC` (parameter
``mimo``, default True) solves one QP per step over all three channels instead of one per channel:

- **Model**: the three channel prediction models stacked block-diagonally, each built on
  its channel view (:meth:`~cueing_bench.model.problem.CueingProblem.channel_problem`: the
  channel's equivalent flap, the same perception and weights), exactly as the per-channel
  MPC builds it (:func:`cueing_bench.algorithms.mpc.qp.channel_design`). The channel angles are
  deviations from the neutral angle (the preload), as the single-channel MPC's are.
- **Cost**: the sum of the three channel costs (each the single-channel horizon cost,
  :func:`cueing_bench.algorithms.mpc.qp.horizon_cost`). The decision per block is, with ``variables
  = lqr``, each channel's deviation from its finite-horizon LQR (the condensed ``lqr``
  variables), or, with ``variables = contact`` (what ``auto`` means for ``mpc_osqp``),
  the contact row values of three flaps with independent MIX rows (``seat_left``,
  ``seat_right``, ``back_left``), which couples the channel accelerations of a block
  (:func:`_contact_prediction`). One Jacobi scaling gives the stacked Hessian a unit
  diagonal.
- **Constraints per flap**, coupled through :data:`~cueing_bench.model.seat.MIX`: for each of the
  four flaps the single-channel constraint families of
  :mod:`cueing_bench.algorithms.mpc.constraints` (angle in ``[0, theta_max]``, segment rate, segment
  acceleration, contact: the patch force non-negative, braking), built with that flap's
  limits and its patch's ``c_s / k``. A family row is linear in the flap kinematics
  (angle, segment velocity, acceleration), and the flap kinematics are a linear map of
  the channel kinematics: ``theta_f = MIX[f] @ theta_ch + neutral`` (channel angles
  are deviations from the neutral angle),
  velocities and accelerations without the offset. So each flap row is the
  ``MIX[f]``-weighted sum of the same row applied to every channel's prediction, with
  the offset moved into the bounds; no constraint is derived anew. A flap whose rows
  equal an earlier flap's (``back_right``: the same MIX row, limits and patch) is stated
  once.
- **Commands**: the four flap angles at the command lead (the same linear map of the
  channel plans), clipped to the flap limits (the drive shapes them, SPEC 12.5).
- **Feedback** (SPEC 11.1): the measured flap angles in channel coordinates,
  ``UNMIX @ (theta - neutral)`` (the deviations; the per-channel wrapper hands its
  instances the same plus the neutral, which they subtract); each channel's state
  history is corrected as the single-channel MPC corrects its own.

Restrictions (a :class:`~cueing_bench.errors.ConfigError` names them): ``form='condensed'``,
no ``prediction='preview'``. With
``mimo=false`` the harness runs the MPC per channel instead
(:class:`~cueing_bench.sim.per_channel.PerChannel`: one single-channel QP per channel, allocation
and clip), the comparison row.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
import scipy.sparse as sp
from cueing_bench.algorithms.mpc.backend import QPBackend, QPResult
from cueing_bench.algorithms.mpc.constraints import ConstraintFamily, constraint_families
from cueing_bench.algorithms.mpc.qp import (
    ChannelDesign,
    QPData,
    _accel_scale,
    _lead_coefficients,
    _row_successors,
    channel_design,
    family_rows,
    horizon_cost,
    prediction_maps,
)
from cueing_bench.errors import ConfigError
from cueing_bench.model.history import HISTORY_PERIODS, FeedbackHistory
from cueing_bench.model.problem import CueingProblem
from cueing_bench.model.seat import CHANNELS, FLAP_NAMES, MIX, UNMIX
from numpy.typing import NDArray

__all__ = ["MIMOMatrices", "SeatMPC", "SeatMPCOwner", "build_mimo_mpc"]


class SeatMPCOwner(Protocol):
    """What :class:`SeatMPC` needs of the algorithm that owns it (the linear MPC; this
    module does not import it): the problem, the parameters, the backend, the failure
    counter the harness reads, and the owner's current solve function (looked up each
    step, so a study that swaps it is obeyed)."""

    problem: CueingProblem
    params: Mapping[str, Any]
    backend: QPBackend
    solver_failure_count: int

    def _solve(self, q: Array, lower: Array, upper: Array) -> QPResult:
        """Solve the QP for these vectors."""

Array = NDArray[np.float64]


@dataclass(kw_only=True)
class MIMOMatrices(QPData):
    """The MIMO QP of the four-flap seat (the shared fields: :class:`QPData`).

    Stacked state ``xs = [x_surge; x_lateral; x_heave]`` (``n`` states per channel, the
    channel's demand included), ``z = [z_surge; z_lateral; z_heave]`` (``N`` scaled
    decision variables per channel). ``lead_x @ xs + lead_z @ z + lead_c`` are the four
    absolute flap angles at the command lead; ``plan_x[c] @ xs + plan_z[c] @ z`` channel
    ``c``'s planned acceleration of each block.
    """

    designs: tuple[ChannelDesign, ...]
    lead_c: Array
    flap_offset: Array
    families: list[list[ConstraintFamily]]
    stated_flaps: tuple[str, ...] = ()

    @property
    def lengths(self) -> tuple[int, ...]:
        """Periods per block (the same for every channel)."""
        return self.designs[0].lengths


def flap_offset(neutral_rad: float) -> Array:
    """``theta_flap = MIX @ theta_channel + offset`` for channel angles that are
    deviations from the neutral angle (the preload): ``offset = neutral``. (With absolute
    channel angles the models would see the preload's static force and their angle cost
    would pull every flap back to 0; ``reports/studies/four_flap.md``, the preload
    section.)"""
    return np.full(MIX.shape[0], float(neutral_rad))


def _kinematic_columns(fm: Any) -> set[int]:
    return {fm.i_theta, fm.i_rate}


def build_mimo_mpc(problem: Any, *, horizon: int, prediction: str, form: str, model: str,
                   Q: float, r1: float, r2: float, R: float, gamma: float | None,
                   pade_order: int | None, contact: bool = False, blocking: Any = "none",
                   blocked_horizon_s: float = 1.0, variables: str = "lqr",
                   Q_sus: float = 0.0) -> MIMOMatrices:
    """Build the MIMO QP of a four-flap problem once (see the module docstring).

    Parameters as :func:`cueing_bench.algorithms.mpc.qp.build_mpc`.

    Raises
    ------
    ConfigError
        Not a four-flap problem, ``form`` not ``condensed``, ``variables='contact'``
        without the contact rows, ``prediction='preview'``, or any error of the channel
        designs.
    """
    seat = problem.seat
    if seat is None:
        raise ConfigError("mpc: the MIMO QP needs a four-flap problem")
    if prediction == "preview":
        raise ConfigError("mpc: prediction='preview' is single-channel only; on the "
                          "four-flap seat use mimo=false (per channel) or decay/hold")
    if form != "condensed":
        raise ConfigError(f"mpc: the MIMO QP of the four-flap seat is condensed only, got "
                          f"form={form!r} (mimo=false runs the sparse form per channel)")
    if variables not in ("lqr", "contact"):
        raise ConfigError(f"mpc: parameter variables must be lqr or contact, got "
                          f"{variables!r}")
    if variables == "contact" and not contact:
        raise ConfigError("mpc: variables='contact' needs contact=true")
    designs = tuple(channel_design(problem.channel_problem(ch), horizon=horizon,
                                   prediction=prediction, model=model, Q=Q, r1=r1, r2=r2,
                                   R=R, gamma=gamma, pade_order=pade_order,
                                   blocking=blocking, blocked_horizon_s=blocked_horizon_s,
                                   Q_sus=Q_sus)
                    for ch in CHANNELS)
    d0 = designs[CHANNELS.index("heave")]
    fm0, af0 = d0.model, d0.accel
    for d in designs:  # the flap rows rely on the same kinematic states in every channel
        if (d.lengths != d0.lengths or d.model.i_theta != fm0.i_theta
                or d.model.i_rate != fm0.i_rate or d.model.A_hold.shape != fm0.A_hold.shape
                or not np.array_equal(d.accel.v_end_x, af0.v_end_x)
                or d.accel.v_end_u != af0.v_end_u):
            raise ConfigError("mpc: the channel models of the seat differ in structure")
    nc, N, n = len(CHANNELS), horizon, fm0.A_hold.shape[0]
    nx, nw = nc * n, nc * N
    nz = nx + nw
    ix, iv = slice(0, nx), slice(nx, nz)

    def embed(Mc: Array, c: int) -> Array:
        """Per-channel columns ``[x0_c; w_c]`` into the stacked ``[xs; w]``."""
        out = np.zeros((*Mc.shape[:-1], nz))
        out[..., c * n:(c + 1) * n] = Mc[..., :n]
        out[..., nx + c * N:nx + (c + 1) * N] = Mc[..., n:]
        return out

    offset = flap_offset(problem.neutral_rad)
    fams: list[list[ConstraintFamily]] = []
    kin = _kinematic_columns(fm0)
    i_th = fm0.i_theta
    for flap in seat.flaps:
        c_ = flap.cushion
        tc = float(c_.damping_Nspm / c_.stiffness_Npm) if contact else None
        ff = constraint_families(fm0, af0, d0.lengths, flap.limits, tc)
        for fam in ff:
            used = set(np.flatnonzero(np.any(fam.c_x0 != 0, axis=0))) | set(
                np.flatnonzero(np.any(fam.c_x1 != 0, axis=0)))
            if not used <= kin:
                raise ConfigError(f"mpc: constraint family {fam.name} is not kinematic")
        fams.append(ff)
    if variables == "contact":
        Xst, Ust = _contact_prediction(designs, fams, nx, nz)
        Xs = [Xst[:, c * n:(c + 1) * n, :] for c in range(nc)]
        Us = [Ust[:, c, :] for c in range(nc)]
    else:
        Xs, Us = [], []
        for c, d in enumerate(designs):
            X, U, _ = prediction_maps(d.model, d.blocks, False)
            Xs.append(embed(X, c))
            Us.append(embed(U, c))
    M = np.zeros((nz, nz))
    for c, d in enumerate(designs):
        M += horizon_cost(d.blocks, Xs[c], Us[c])
    rows: list[Array] = []
    lo: list[Array] = []
    hi: list[Array] = []
    stated: list[int] = []
    for f, ff in enumerate(fams):
        key = (tuple(MIX[f]), seat.flaps[f].limits, seat.flaps[f].cushion.damping_Nspm
               / seat.flaps[f].cushion.stiffness_Npm)
        if any(key == (tuple(MIX[g]), seat.flaps[g].limits, seat.flaps[g].cushion
                       .damping_Nspm / seat.flaps[g].cushion.stiffness_Npm)
               for g in stated):
            continue  # the same rows as an earlier flap (back_right: back_left's)
        stated.append(f)
        C = sum(MIX[f, c] * family_rows(ff, Xs[c], Us[c]) for c in range(nc)
                if MIX[f, c] != 0.0)
        shift = offset[f] * np.concatenate([f_.c_x0[:, i_th] + f_.c_x1[:, i_th]
                                            for f_ in ff])
        rows.append(np.asarray(C))
        lo.append(np.concatenate([f_.lower for f_ in ff]) - shift)
        hi.append(np.concatenate([f_.upper for f_ in ff]) - shift)
    Call = np.vstack(rows)
    if variables == "contact":  # the one-entry contact rows: drop the round-off
        Cv = Call[:, iv]
        Cv[np.abs(Cv) < 1e-13 * np.max(np.abs(Cv), axis=1, keepdims=True)] = 0.0
    H = 2.0 * M[iv, iv]
    s0 = 1.0 if variables == "contact" else _accel_scale(fams[0])
    dH = np.diag(H)
    sv = s0 * np.sqrt(dH[0] / dH)
    Hs = H * np.outer(sv, sv)
    cost_scale = float(np.mean(np.diag(Hs)))
    Hs /= cost_scale
    lead = np.zeros((len(FLAP_NAMES), nz))
    chan_lead = []
    for c, d in enumerate(designs):
        lx, lu = _lead_coefficients(d.model, d.accel, d.tau)
        chan_lead.append(lx @ Xs[c][d.m] + lu * Us[c][d.m])
    for f in range(len(FLAP_NAMES)):
        for c in range(nc):
            lead[f] += MIX[f, c] * chan_lead[c]
    plan = np.stack(Us)  # (nc, N, nz)
    succ_z = np.full(nw, -1, dtype=np.int64)
    for c in range(nc):
        succ_z[c * N:(c + 1) * N - 1] = np.arange(c * N + 1, (c + 1) * N)
    ratio = np.where(succ_z >= 0, sv[np.maximum(succ_z, 0)] / sv, 0.0)
    flat = [fam for f in stated for fam in fams[f]]
    names: dict[str, int] = {}
    for fam in flat:
        names[fam.name] = names.get(fam.name, 0) + fam.n_rows
    return MIMOMatrices(
        designs=designs, n=n, horizon=N, form="condensed",
        P=sp.csc_matrix(np.triu(Hs)), A=sp.csc_matrix(Call[:, iv] * sv[None, :]),
        q_x=2.0 * sv[:, None] * M[iv, ix] / cost_scale, l0=np.concatenate(lo),
        u0=np.concatenate(hi), b_x=Call[:, ix].copy(), lead_x=lead[:, ix].copy(),
        lead_z=lead[:, iv] * sv[None, :], lead_c=offset.copy(),
        plan_x=plan[:, :, ix].copy(), plan_z=plan[:, :, iv] * sv[None, None, :],
        period_block=np.repeat(np.arange(N), d0.lengths).astype(np.int64),
        successor_z=succ_z, successor_row=_row_successors(flat), z_ratio=ratio,
        cost_scale=cost_scale, var_scale=sv, flap_offset=offset, n_rows=names,
        families=fams, stated_flaps=tuple(FLAP_NAMES[f] for f in stated))


def _independent_flaps() -> list[int]:
    """The first flaps whose MIX rows are linearly independent (one per channel):
    seat_left, seat_right, back_left (back_right's row equals back_left's)."""
    out: list[int] = []
    for f in range(MIX.shape[0]):
        if np.linalg.matrix_rank(MIX[[*out, f]]) == len(out) + 1:
            out.append(f)
    return out


def _contact_prediction(designs: tuple[ChannelDesign, ...],
                        fams: list[list[ConstraintFamily]], nx: int, nz: int
                        ) -> tuple[Array, Array]:
    """Stacked prediction maps ``X (N+1, nx, nz)``, ``U (N, nc, nz)`` with the contact
    variables: the decision of block ``i`` is the (offset-free) contact row value of each
    of three flaps with independent MIX rows at the block's end, ``g_i = Cx_i X_i + D_i
    a_i`` (``X_i`` the stacked channel states, ``a_i`` the three channel accelerations),
    so ``a_i = D_i^-1 (g_i - Cx_i X_i)``: those contact rows become one-entry rows, the
    form OSQP converges on fastest (as for one flap, :mod:`cueing_bench.algorithms.mpc.qp`). The
    accelerations of the channels are coupled through ``D_i``."""
    nc = len(designs)
    n = designs[0].model.A_hold.shape[0]
    N = len(designs[0].lengths)
    pick = _independent_flaps()
    contact = []
    for f in pick:
        fam = next(x for x in fams[f] if x.name == "contact")
        contact.append(fam)
    X = np.zeros((N + 1, nx, nz))
    U = np.zeros((N, nc, nz))
    X[0, :, :nx] = np.eye(nx)
    for i in range(N):
        Cx = np.zeros((nc, nx))
        D = np.zeros((nc, nc))
        for r, (f, fam) in enumerate(zip(pick, contact, strict=True)):
            j = int(np.flatnonzero(fam.block == i)[0])
            for c, d in enumerate(designs):
                if MIX[f, c] == 0.0:
                    continue
                bm = d.blocks
                Cx[r, c * n:(c + 1) * n] = MIX[f, c] * (fam.c_x1[j] @ bm.F[i]
                                                        + fam.c_x0[j])
                D[r, c] = MIX[f, c] * (fam.c_x1[j] @ bm.G[i] + fam.c_u[j])
        Dinv = np.linalg.inv(D)
        E = np.zeros((nc, nz))
        for r in range(nc):
            E[r, nx + r * N + i] = 1.0
        U[i] = Dinv @ (E - Cx @ X[i])
        for c, d in enumerate(designs):
            blk = slice(c * n, (c + 1) * n)
            X[i + 1, blk] = d.blocks.F[i] @ X[i, blk] + np.outer(d.blocks.G[i], U[i, c])
    return X, U


class SeatMPC:
    """The online part of the MIMO MPC: per-channel state histories with the measured
    feedback, one QP per step, the answer check, the fallback and the four drive targets.

    Built by :meth:`cueing_bench.algorithms.mpc.linear.LinearMPC.setup` on a four-flap problem; its
    :meth:`observe`, :meth:`step` and :meth:`reset` become the algorithm's.

    Parameters
    ----------
    algo : SeatMPCOwner
        The algorithm (its backend, ``_solve``, parameters and failure counter).
    mm : MIMOMatrices
        The QP.
    feas_tol : float
        Largest accepted bound violation of an answer (scaled units).
    """

    def __init__(self, algo: SeatMPCOwner, mm: MIMOMatrices, feas_tol: float) -> None:
        self.algo = algo
        self.mm = mm
        problem = algo.problem
        seat = problem.seat
        assert seat is not None
        self._feas_tol = feas_tol
        nc, n = len(CHANNELS), mm.n
        self._nc, self._n = nc, n
        nx = nc * n
        self._hist = FeedbackHistory(n + 2, n, channels=nc)  # rows [x_i; a_i; 1]
        self._hist.data[:, :, n + 1] = 1.0
        self._rows = self._hist.rows
        self._xrows = self._hist.states
        m = mm.A.shape[0]
        nz = mm.P.shape[0]
        # [q; l] = Mrow @ [xs; 1]
        self._Mrow = np.ascontiguousarray(np.hstack([
            np.vstack([mm.q_x, -mm.b_x]),
            np.concatenate([np.zeros(nz), mm.l0])[:, None]]))
        self._xs = np.zeros(nx + 1)
        self._xs[nx] = 1.0
        self._vec = np.zeros(nz + m)
        self._q = self._vec[:nz]
        self._l = self._vec[nz:]
        self._u = np.zeros(m)
        self._width = mm.u0 - mm.l0
        # W @ [xs; 1; z]: the four flap angles at the lead, the three first accelerations,
        # then per row A z - mid (mid = (l + u) / 2)
        mid0 = 0.5 * (mm.l0 + mm.u0)
        self._half = 0.5 * (mm.u0 - mm.l0)
        nf = len(FLAP_NAMES)
        self._W = np.ascontiguousarray(np.vstack([
            np.hstack([mm.lead_x, mm.lead_c[:, None], mm.lead_z]),
            np.hstack([mm.plan_x[:, 0, :], np.zeros((nc, 1)), mm.plan_z[:, 0, :]]),
            np.hstack([mm.b_x, -mid0[:, None], mm.A.toarray()]),
        ]))
        self._nf = nf
        self._o = np.zeros(self._W.shape[0])
        self._o_rows = self._o[nf + nc:]
        self._viol = np.zeros(m)
        self._buf = np.zeros(nx + 1 + nz)
        self._plan_buf = np.zeros(nx + 1 + nz)
        self._Ahb = [np.ascontiguousarray(np.hstack([d.accel.A_hold, d.accel.B[:, None],
                                                     np.zeros((n, 1))]))
                     for d in mm.designs]
        self._advance = [functools.partial(np.dot, a) for a in self._Ahb]  # the replay's step
        fm = mm.designs[0].model
        self._i_theta, self._i_demand = fm.i_theta, fm.i_demand
        self._b_theta = [float(d.accel.B[fm.i_theta]) for d in mm.designs]
        self._dt = problem.dt_s
        self._neutral = problem.neutral_rad
        self._mix = np.ascontiguousarray(MIX)
        self._unmix = np.ascontiguousarray(UNMIX)
        self._offset = mm.flap_offset.copy()
        self._fl_dev = np.zeros(nf)
        self._fb_theta = np.zeros(nc)
        self._flaps = np.zeros(nf)
        self._theta_max = seat.theta_max_rad.copy()
        self._periods = int(sum(mm.lengths))
        self._lead_steps = math.floor(problem.command_lead_s / self._dt + 1e-9)
        self._lead_tau = problem.command_lead_s - self._lead_steps * self._dt
        self._a_max = [problem.channel_problem(ch).plant.limits.accel_max_radps2
                       for ch in CHANNELS]
        self._feedback = bool(algo.params["feedback"])
        self.reset()

    # ------------------------------------------------------------------ online
    def reset(self) -> None:
        """Channel states at rest, no feedback pending, a fresh solver."""
        self._hist.reset(slice(None, -1))  # the constant 1 stays
        self._step_index = 0
        self._buf.fill(0.0)
        self._plan_buf.fill(0.0)
        self._plan_age = self._periods
        self.algo.solver_failure_count = 0
        self.algo.backend.reset()

    def observe(self, theta_rad: Any, velocity_radps: Any, age_periods: float) -> None:
        """Store the four-flap feedback sample in channel coordinates."""
        if self._feedback:
            dev = self._fl_dev
            np.subtract(theta_rad, self._neutral, out=dev)
            np.dot(self._unmix, dev, out=self._fb_theta)  # channel deviations
            self._hist.hold(age_periods)

    def _apply_feedback(self, k: int) -> None:
        """Correct each channel's state history with its feedback angle (as
        :meth:`cueing_bench.algorithms.mpc.linear.LinearMPC._apply_feedback` does for one flap)."""
        s = self._hist.take(k)
        if s is None:  # no sample, or x_(s-1) has left the ring
            return
        H = HISTORY_PERIODS
        i_th = self._i_theta
        for c in range(self._nc):
            rows = self._rows[c]
            theta_m = float(self._fb_theta[c])
            err = theta_m - float(rows[s % H][i_th])
            if err == 0.0:
                continue
            rows[(s - 1) % H][self._n] += err / self._b_theta[c]
            self._hist.replay(c, s, k, theta_m, i_th, self._i_demand, self._advance[c])

    def step(self, demand: Any, future: Array | None = None) -> Array:
        """The four flap commands for ``demand = [u_x, u_y, u_z]`` (a reused array)."""
        k = self._step_index
        if self._hist.pending_age >= 0.0:
            self._apply_feedback(k)
        H = HISTORY_PERIODS
        n = self._n
        xs = self._xs
        i_d = self._i_demand
        for c in range(self._nc):
            row = self._rows[c][k % H]
            row[i_d] = demand[c]
            xs[c * n:(c + 1) * n] = row[:n]
        np.dot(self._Mrow, xs, out=self._vec)
        np.add(self._l, self._width, out=self._u)
        res = self.algo._solve(self._q, self._l, self._u)
        if res.found:
            buf = self._buf
            nx1 = xs.size
            buf[:nx1] = xs
            buf[nx1:] = res.x
            o = self._o
            np.dot(self._W, buf, out=o)
            viol = self._viol
            np.abs(self._o_rows, out=viol)
            np.subtract(viol, self._half, out=viol)
            if viol.item(viol.argmax()) <= self._feas_tol:  # also False for NaN
                self._buf, self._plan_buf = self._plan_buf, buf
                self._plan_age = 0
                nf = self._nf
                return self._finish(o[nf:nf + self._nc], o[:nf])
        self.algo.solver_failure_count += 1
        accel, theta = self._fallback()
        return self._finish(accel, theta)

    def _finish(self, accel: Array, theta_flaps: Array) -> Array:
        """Record each channel's input, predict its next state and return the four flap
        commands (the plan clipped to the flap limits; the drive shapes them)."""
        k = self._step_index
        H = HISTORY_PERIODS
        n = self._n
        for c in range(self._nc):
            row = self._rows[c][k % H]
            row[n] = accel[c]
            np.dot(self._Ahb[c], row, out=self._xrows[c][(k + 1) % H])
        self._step_index = k + 1
        out = self._flaps
        np.clip(theta_flaps, 0.0, self._theta_max, out=out)
        return out

    def _braking_accel(self, c: int, x: Array) -> float:
        """An acceleration slowing channel ``c`` toward rest within its limit."""
        d = self.mm.designs[c]
        fm = d.model
        a_max = self._a_max[c]
        a = a_max if a_max is not None else math.inf
        w = float(x[fm.i_rate])
        if fm.kind == "segment":
            v_new = math.copysign(max(abs(w) - a * self._dt, 0.0), w)
            return (v_new - w) / self._dt
        return min(max(-w / self._dt, -a), a)

    def _fallback(self) -> tuple[Array, Array]:
        """Next move of the previous plan per channel, else braking (as the single-channel
        fallback); returns the channel accelerations and the four flap angles at the
        lead."""
        mm = self.mm
        self._plan_age += 1
        nx1 = self._xs.size
        pb = self._plan_buf
        accel = np.zeros(self._nc)
        theta_ch = np.zeros(self._nc)
        n = self._n
        for c, d in enumerate(mm.designs):
            plan = mm.plan_x[c] @ pb[:nx1 - 1] + mm.plan_z[c] @ pb[nx1:]
            x = self._xs[c * n:(c + 1) * n].copy()
            moves = []
            for j in range(self._lead_steps + 1):
                p = self._plan_age + j
                a = (float(plan[mm.period_block[p]]) if p < self._periods
                     else self._braking_accel(c, x))
                moves.append(a)
                if j < self._lead_steps:
                    x = d.accel.A_hold @ x + d.accel.B * a
            af = d.accel
            a_m, tau = moves[-1], self._lead_tau
            accel[c] = moves[0]
            theta_ch[c] = float(x[d.model.i_theta] + tau * (af.vel_x @ x + af.vel_u * a_m)
                                + af.quad_u * tau * tau * a_m)
        return accel, MIX @ theta_ch + self._offset

    def design(self) -> dict[str, Any]:
        """JSON-ready description of the MIMO QP."""
        mm = self.mm
        d0 = mm.designs[0]
        return {
            "kind": "mpc_mimo",
            "channels": list(CHANNELS),
            "flaps": list(FLAP_NAMES),
            "model": d0.model.kind,
            "states_per_channel": list(d0.model.state_labels),
            "horizon": mm.horizon,
            "block_periods": list(mm.lengths),
            "horizon_s": float(sum(mm.lengths) * self.algo.problem.dt_s),
            "form": mm.form,
            "backend": self.algo.backend.name,
            "n_variables": int(mm.P.shape[0]),
            "n_constraints": int(mm.A.shape[0]),
            "constraint_rows": mm.n_rows,
            "rows_stated_for": list(mm.stated_flaps),
            "feedback": self._feedback,
            "contact": bool(self.algo.params["contact"]),
            "coupling": "per-flap rows theta_f = MIX[f] @ theta_channel + neutral, "
                        "channel angles in deviations from the neutral angle (angle, "
                        "rate, acceleration, contact, braking)",
        }
