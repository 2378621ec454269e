"""The linear MPCs' MIMO QP on the four-flap seat (issue 16 item 3): the first move against
an independent flap-level QP, the per-channel comparison, the heave-only reduction, the
switch and its errors."""

from __future__ import annotations

import casadi
import daqp
import numpy as np
import pytest
from cueing_bench import ConfigError, CueingProblem
from cueing_bench.algorithms.mpc.linear import FEAS_TOL
from cueing_bench.algorithms.mpc.mimo import MIMOMatrices
from cueing_bench.algorithms.mpc_casadi import MPCCasadi
from cueing_bench.algorithms.mpc_daqp import MPCDaqp
from cueing_bench.algorithms.mpc_osqp import MPCOsqp
from cueing_bench.algorithms.mpc_qp import MPCQpsolvers
from cueing_bench.data.dataset import Dataset
from cueing_bench.model.seat import CHANNELS, FLAP_NAMES, MIX
from cueing_bench.scoring.metrics import score
from cueing_bench.sim.algorithm_registry import get_algorithm
from cueing_bench.sim.loop import run_closed_loop
from cueing_bench.sim.per_channel import PerChannel, build_algorithm
from cueing_bench.units import G0_MPS2


def _scores(res) -> dict[str, float]:
    return score(res.frame, res.problem, kind=res.kind, step_time_s=res.step_time_s,
                 step_time_ns=res.step_time_ns)


def _levels(levels: np.ndarray, hold_s: float, dt_s: float = 0.01, name: str = "levels"
            ) -> Dataset:
    """Piecewise-constant demands ``[u_x, u_y, u_z]`` (one row per level)."""
    t = np.arange(round(len(levels) * hold_s / dt_s) + 1) * dt_s
    idx = np.minimum((t / hold_s + 1e-9).astype(int), len(levels) - 1)
    f = np.asarray(levels, dtype=float)[idx].copy()
    f[:, 2] = -(G0_MPS2 + f[:, 2])
    return Dataset(name, t, f)


# ---------------------------------------------------------------- the independent QP
def _flap_level_qp(problem: CueingProblem, mm: MIMOMatrices, xs: np.ndarray
                   ) -> tuple[np.ndarray, ...]:
    """``H, g, A, lo, hi, lead``: the QP ``min 1/2 v'Hv + g'v, lo <= A v <= hi`` in the raw
    channel accelerations ``v`` and the affine rows ``lead @ [v; 1]`` of the four flap
    angles one period ahead (see :func:`_flap_level_reference`)."""
    return _flap_level_reference(problem, mm, xs, build_only=True)  # type: ignore[return-value]


def _flap_level_reference(problem: CueingProblem, mm: MIMOMatrices, xs: np.ndarray,
                          build_only: bool = False) -> np.ndarray | None:
    """The four flap angles after the first period of the optimal plan, from the QP
    written directly on the flap-level definitions (SPEC 11.6 and section 3): decision =
    each channel's held acceleration per block (raw, not the LQR deviations), channel
    states simulated block by block, cost = the sum of the channel costs, and per flap
    ``f`` and knot ``j``: ``theta_f = neutral + MIX[f] @ theta_ch`` (channel angles are
    deviations from the neutral angle) in ``[0,
    theta_max]``, its segment velocity ``MIX[f] @ v_ch`` within the rate limit, its
    acceleration ``MIX[f] @ a_ch`` within the acceleration limit, its patch force
    ``theta_f + (c_s / k) v_f >= 0``, and the braking row at the last knot. Solved by a
    one-shot DAQP and certified by its KKT conditions (this raw form is too ill-conditioned
    for Clarabel: measured, it stops at ``AlmostSolved``); None when infeasible."""
    seat = problem.seat
    assert seat is not None
    nc, n, N = len(CHANNELS), mm.n, mm.horizon
    n0 = problem.neutral_rad
    nv = nc * N
    fm = mm.designs[0].model
    i_th, i_w = fm.i_theta, fm.i_rate
    H = np.zeros((nv, nv))
    g = np.zeros(nv)
    # affine maps [coefficients on v | constant] of theta_c, v_c at the knots 1..N
    th = np.zeros((nc, N + 1, nv + 1))
    vel = np.zeros((nc, N + 1, nv + 1))
    for c, d in enumerate(mm.designs):
        bm = d.blocks
        lin = np.zeros((n, nv))
        const = xs[c * n:(c + 1) * n].copy()
        th[c, 0, nv], vel[c, 0, nv] = const[i_th], const[i_w]
        for i in range(N):
            ea = np.zeros(nv)
            ea[c * N + i] = 1.0
            nb = lin.T @ bm.Nb[i]
            H += 2.0 * (lin.T @ bm.Qb[i] @ lin + np.outer(nb, ea) + np.outer(ea, nb)
                        + bm.Rb[i] * np.outer(ea, ea))
            g += 2.0 * (lin.T @ bm.Qb[i] @ const + ea * (bm.Nb[i] @ const))
            lin = bm.F[i] @ lin + np.outer(bm.G[i], ea)
            const = bm.F[i] @ const
            th[c, i + 1, :nv], th[c, i + 1, nv] = lin[i_th], const[i_th]
            vel[c, i + 1, :nv], vel[c, i + 1, nv] = lin[i_w], const[i_w]
        H += 2.0 * lin.T @ bm.P_terminal @ lin
        g += 2.0 * lin.T @ bm.P_terminal @ const
    rows, lo, hi = [], [], []

    def bound(row: np.ndarray, low: float, high: float) -> None:
        rows.append(row[:nv])
        lo.append(low - row[nv])
        hi.append(high - row[nv])

    dt = problem.dt_s
    for f, flap in enumerate(seat.flaps):
        lim = flap.limits
        tc = flap.cushion.damping_Nspm / flap.cushion.stiffness_Npm
        for j in range(1, N + 1):
            th_f = sum(MIX[f, c] * th[c, j] for c in range(nc))
            th_f = th_f.copy()
            th_f[nv] += n0
            v_f = sum(MIX[f, c] * vel[c, j] for c in range(nc))
            a_f = np.zeros(nv + 1)
            for c in range(nc):
                a_f[c * N + j - 1] = MIX[f, c]
            bound(th_f, 0.0, lim.theta_max_rad)
            bound(v_f, -lim.rate_max_radps, lim.rate_max_radps)
            bound(a_f, -lim.accel_max_radps2, lim.accel_max_radps2)
            bound(th_f + tc * v_f, 0.0, np.inf)
            if j == N:
                c_b = lim.rate_max_radps / lim.accel_max_radps2 + dt
                bound(th_f + c_b * v_f, 0.0, lim.theta_max_rad)
    A = np.array(rows)
    lo_, hi_ = np.array(lo), np.array(hi)
    lead = np.zeros((len(FLAP_NAMES), nv + 1))
    for f in range(len(FLAP_NAMES)):
        lead[f] = sum(MIX[f, c] * th[c, 1] for c in range(nc))
        lead[f, nv] += n0
    if build_only:
        return H, g, A, lo_, hi_, lead  # type: ignore[return-value]
    # Jacobi scaling of the variables (the raw Hessian's diagonal spans decades)
    s = 1.0 / np.sqrt(np.diag(H))
    Hs = H * np.outer(s, s)
    gs = g * s
    As = A * s[None, :]
    norm = np.max(np.abs(As), axis=1)
    As, lo_, hi_ = As / norm[:, None], lo_ / norm, hi_ / norm
    hi_c = np.minimum(hi_, 1e6)
    x, _, flag, info = daqp.solve(Hs, gs, As, hi_c.copy(), lo_.copy(),
                                  np.zeros(As.shape[0], dtype=np.int32))
    if flag != 1:
        return None
    # certificate of the optimum (strictly convex: it is unique), independent of the
    # solver: stationarity, and each multiplier's row active at its own bound
    lam = info["lam"]
    assert np.max(np.abs(Hs @ x + gs + As.T @ lam)) < 1e-8 * max(1.0, np.max(np.abs(gs)))
    Ax = As @ x
    assert np.all(Ax <= hi_c + 1e-9) and np.all(Ax >= lo_ - 1e-9)
    up, down = lam > 0, lam < 0
    assert np.all(np.abs(Ax[up] - hi_c[up]) < 1e-8)
    assert np.all(np.abs(Ax[down] - lo_[down]) < 1e-8)
    return lead[:, :nv] @ (s * x) + lead[:, nv]


class _Recording(MPCDaqp):
    """mpc_daqp recording the stacked channel state of every step."""

    def solve(self, q, lower, upper):
        self.__dict__.setdefault("states", []).append(self.seat_mpc._xs[:-1].copy())
        return self.backend.solve(q, lower, upper)


def _feasible_states(problem: CueingProblem, n: int, seed: int):
    """States of a closed-loop run on random three-axis demands (a pan flap at its
    limits often), with random demand entries: the constraints do not depend on the
    demand, so they stay feasible."""
    rng = np.random.default_rng(seed)
    rec = _Recording(problem.design_view())
    dt = problem.dt_s
    levels = rng.uniform(-10.0, 10.0, size=(10, 3))
    run_closed_loop(problem, rec, _levels(levels, 0.25, dt_s=min(dt, 0.01)))
    mm = rec.mpc
    i_d = mm.designs[0].model.i_demand
    picks = rng.choice(np.arange(5, len(rec.states)), size=n, replace=False)
    out = []
    for k in picks:
        xs = rec.states[k].copy()
        for c in range(len(CHANNELS)):
            xs[c * mm.n + i_d] = rng.uniform(-6.0, 8.0)
        out.append(xs)
    return out


def _backends():
    out = [("mpc_daqp", lambda p: MPCDaqp(p), 1e-7),
           ("mpc_osqp tight", lambda p: MPCOsqp(p, eps_abs=1e-10, eps_rel=1e-10,
                                                max_iter=400000), 1e-5),
           ("mpc_osqp tight lqr-variables", lambda p: MPCOsqp(
               p, variables="lqr", eps_abs=1e-10, eps_rel=1e-10, max_iter=400000), 1e-5),
           # the defaults (eps 1e-6, contact variables), as for one flap
           ("mpc_osqp default", lambda p: MPCOsqp(p, max_iter=400000), 2e-3),
           ("mpc_qp daqp", lambda p: MPCQpsolvers(p, solver="daqp"), 1e-7),
           # interior point at its default tolerances (measured: a few 1e-4 here)
           ("mpc_qp clarabel", lambda p: MPCQpsolvers(p, solver="clarabel"), 2e-3)]
    if casadi.has_conic("daqp"):
        out.append(("mpc_casadi daqp", lambda p: MPCCasadi(p, qp_solver="daqp"), 1e-7))
    return out


_PROBLEMS = {"four_flap": {}, "four_flap preload 4": {"preload_deg": 4.0},
             "four_flap 1 kHz": {"dt_s": 0.001}}


@pytest.fixture(scope="module")
def mimo_states():
    out = {}
    for key, over in _PROBLEMS.items():
        p = CueingProblem.from_preset("four_flap", **over)
        out[key] = (p, _feasible_states(p, 6, seed=7))
    return out


@pytest.mark.parametrize("key", list(_PROBLEMS))
@pytest.mark.parametrize("label, make, tol", _backends(), ids=[b[0] for b in _backends()])
def test_first_move_matches_the_flap_level_qp(key, label, make, tol, mimo_states,
                                              request) -> None:
    """Each backend's MIMO answer: feasible to the answer check, and the four flap angles
    one period ahead within ``tol`` (relative to one period at the rate limit) of the
    independent flap-level QP's, on states where the shared limits bind."""
    if key == "four_flap 1 kHz" and label == "mpc_osqp tight lqr-variables":
        request.applymarker(pytest.mark.xfail(strict=True, reason=(
            "OSQP on the blocked 1 kHz lqr-variable QP: measured, it does not converge "
            "(as for one flap, tests/algorithms/test_mpc_qp.py)")))
    problem, states = mimo_states[key]
    algo = make(problem.design_view())
    mm = algo.mpc
    assert isinstance(mm, MIMOMatrices)
    if key == "four_flap 1 kHz":
        assert sum(mm.lengths) * problem.dt_s >= 1.0 and mm.horizon == 50
    scale = problem.seat.flaps[0].limits.rate_max_radps * problem.dt_s
    checked, worst = 0, 0.0
    for xs in states:
        ref = _flap_level_reference(problem, mm, xs)
        if ref is None:
            continue
        q = mm.q_x @ xs
        lo, up = mm.l0 - mm.b_x @ xs, mm.u0 - mm.b_x @ xs
        algo.backend.reset()
        res = algo.backend.solve(q, lo, up)
        assert res.found, (label, res.status)
        Az = mm.A @ res.x
        assert max(np.max(Az - up), np.max(lo - Az)) <= FEAS_TOL
        got = mm.lead_x @ xs + mm.lead_z @ res.x + mm.lead_c
        worst = max(worst, float(np.max(np.abs(got - ref))) / scale)
        checked += 1
    assert checked >= 4, "too few feasible states"
    assert worst < tol, (label, worst)


def test_the_reference_sees_the_coupling(mimo_states) -> None:
    """The comparison above can fail: the same states with the flaps decoupled (each
    channel against its own single-flap rows, what the per-channel MPC solves) give other
    first moves on some of them."""
    problem, states = mimo_states["four_flap"]
    mimo = MPCDaqp(problem.design_view())
    per = [MPCDaqp(problem.channel_problem(ch)) for ch in CHANNELS]
    differs = 0
    for xs in states:
        ref = _flap_level_reference(problem, mimo.mpc, xs)
        if ref is None:
            continue
        theta = np.zeros(len(CHANNELS))
        for c, a in enumerate(per):
            mm = a.mpc
            x = xs[c * mm.n:(c + 1) * mm.n]
            a.backend.reset()
            r = a.backend.solve(mm.q_x @ x, mm.l0 - mm.b_x @ x, mm.u0 - mm.b_x @ x)
            if not r.found:
                theta[c] = np.nan
                continue
            theta[c] = mm.lead_x @ x + mm.lead_z @ r.x
        flaps = MIX @ theta + mimo.mpc.lead_c
        if not np.allclose(flaps, ref, atol=1e-6, equal_nan=False):
            differs += 1
    assert differs >= 1


# ---------------------------------------------------------------- the switch
def test_mimo_is_the_default_and_mimo_false_runs_per_channel() -> None:
    p = CueingProblem.from_preset("four_flap").design_view()
    for name in ("mpc_daqp", "mpc_osqp", "mpc_qp", "mpc_casadi"):
        cls = get_algorithm(name)
        a = build_algorithm(cls, p)
        assert isinstance(a, cls) and isinstance(a.mpc, MIMOMatrices)
        assert a.design()["kind"] == "mpc_mimo"
        b = build_algorithm(cls, p, mimo=False)
        assert isinstance(b, PerChannel) and b.design()["kind"] == "per_channel"
    # mpc_unconstrained has no QP to couple the channels: per channel as before
    assert isinstance(build_algorithm(get_algorithm("mpc_unconstrained"), p), PerChannel)
    # single-channel presets ignore the switch
    single = CueingProblem.from_preset("default").design_view()
    assert isinstance(build_algorithm(MPCDaqp, single, mimo=False), MPCDaqp)


def test_mimo_restrictions_are_config_errors() -> None:
    p = CueingProblem.from_preset("four_flap").design_view()
    daqp_, osqp_ = get_algorithm("mpc_daqp"), get_algorithm("mpc_osqp")
    with pytest.raises(ConfigError, match="mpc_osqp: .*condensed only"):
        osqp_(p, form="sparse")
    with pytest.raises(ConfigError, match="mpc_osqp: variables='contact' needs contact"):
        osqp_(p, variables="contact", contact=False)
    with pytest.raises(ConfigError, match="mpc_daqp: prediction='preview'"):
        daqp_(p, prediction="preview")
    with pytest.raises(ConfigError, match="mimo=false"):
        daqp_(p, mimo=False)  # the wrapper's job: build_algorithm
    # the sparse form still runs per channel
    assert isinstance(build_algorithm(osqp_, p, mimo=False, form="sparse"), PerChannel)


# ---------------------------------------------------------------- closed loop
def _run(problem: CueingProblem, ds: Dataset, **params) -> dict[str, float]:
    res = run_closed_loop(problem, build_algorithm(MPCDaqp, problem.design_view(),
                                                   **params), ds)
    assert res.command_violation_count == 0
    out = _scores(res)
    out["solver_failures"] = res.solver_failure_count
    return out


#: heave 6 m/s^2 (0.21 rad on both pan flaps, static map 0.035 rad per m/s^2) with
#: lateral 4 m/s^2 (0.14 rad, differential): the left flap would need 0.35 rad > 16.5 deg
_OVER = np.array([[0.0, 0.0, 0.0], [0.0, 4.0, 6.0], [0.0, 4.0, 6.0], [0.0, -3.0, 7.0],
                  [0.0, 0.0, 0.0]])


def test_mimo_trades_heave_and_lateral_off_on_a_shared_pan_flap() -> None:
    """Heave and lateral together exceed the left pan flap's range: the MIMO QP plans
    within the shared limit and its pooled sensed error is no worse than the per-channel
    MPC's (whose clip only sees the excess after the fact)."""
    p = CueingProblem.from_preset("four_flap")
    ds = _levels(_OVER, 1.5, name="over")
    mimo = _run(p, ds)
    per = _run(p, ds, mimo=False)
    assert mimo["solver_failures"] == 0
    # the shared limit binds for both rows (above the 1 % of studies/four_flap.py)
    assert per["shared_flap_limit_frac"] > 0.01 and mimo["shared_flap_limit_frac"] > 0.01
    assert mimo["sensed_nrmse"] <= per["sensed_nrmse"]


def test_heave_only_mimo_equals_the_single_channel_mpc() -> None:
    """Heave-only demands (no f_x, f_y): the lateral and surge channels stay at rest (any
    lateral or surge motion only tightens the pan flaps' rows, and costs), so the MIMO QP's
    optimum is the single-channel one and the heave channel runs the single-channel MPC on
    the two patches that make today's single channel. The QPs differ in variable scaling
    (one Jacobi scaling over the stacked variables) and in the order of the sums, so the
    commands agree to round-off (measured: 2e-16 rad), not bit for bit; that is far below
    the position quantum, so the flaps make the same motion and the scores agree to
    round-off too (1e-9 relative, as the lqr's seat test)."""
    t = np.arange(801) * 0.01
    u = np.where(t >= 0.5, 2.0, 0.0) + 3.0 * np.sin(2 * np.pi * 0.4 * t) * (t >= 3.0)
    ds = Dataset.from_heave_demand("heave_only", t, u)
    single = CueingProblem.from_preset("default")
    four = CueingProblem.from_preset("four_flap")
    one = run_closed_loop(single, MPCDaqp(single.design_view()), ds)
    res = run_closed_loop(four, build_algorithm(MPCDaqp, four.design_view()), ds)
    a, b = _scores(one), _scores(res)
    assert b["sensed_nrmse_heave"] == pytest.approx(a["sensed_nrmse"], rel=1e-9)
    assert b["sensed_nrmse"] == pytest.approx(a["sensed_nrmse"], rel=1e-9)
    f = res.frame
    for flap in ("seat_left", "seat_right"):
        np.testing.assert_allclose(f[f"theta_cmd_{flap}_rad"], one.frame["theta_cmd_rad"],
                                   rtol=0.0, atol=1e-12)
    assert np.max(np.abs(f["theta_seat_left_rad"] - f["theta_seat_right_rad"])) == 0.0
    assert np.max(np.abs(f["theta_back_left_rad"])) == 0.0
