"""The MPC's QP: block model, constraint families in both forms, every backend against an
exact solve on random feasible states, and the command interface."""

from __future__ import annotations

import warnings

import casadi
import numpy as np
import pytest
import qpsolvers
from cueing_bench import CueingProblem
from cueing_bench.algorithms.design import DESIGN_DEFAULTS
from cueing_bench.algorithms.mpc.linear import FEAS_TOL
from cueing_bench.algorithms.mpc.model import accel_form, block_model, flap_model, terminal_lqr
from cueing_bench.algorithms.mpc.qp import build_mpc, contact_time_s
from cueing_bench.algorithms.mpc_casadi import PLUGINS, MPCCasadi
from cueing_bench.algorithms.mpc_daqp import MPCDaqp
from cueing_bench.algorithms.mpc_osqp import MPCOsqp
from cueing_bench.algorithms.mpc_qp import MPCQpsolvers

WEIGHTS = {"Q": 5.5e6, "r1": 1.25e4, "r2": 1e3, "R": 1e-4, "gamma": None, "pade_order": None}


@pytest.fixture(scope="module")
def default_problem_qp():
    return CueingProblem.from_preset("default")


@pytest.fixture(scope="module")
def realtime_problem_qp():
    return CueingProblem.from_preset("realtime")


# ---------------------------------------------------------------- brute-force simulation
def _simulate(fm, x0, accel_per_period, decay, demand=None):
    """Per-period simulation in the model's *natural* input (segment velocity for the
    segment model, flap acceleration for zoh), independent of the acceleration form.
    Returns the states x_0..x_T, the segment velocities and the stage costs."""
    A = fm.A_decay if decay else fm.A_hold
    dt = fm.dt_s
    x = x0.copy()
    xs, vs, cost = [x.copy()], [], 0.0
    for j, a in enumerate(accel_per_period):
        if fm.kind == "segment":
            u = x[fm.i_rate] + dt * a  # v = v_prev + dt a
            v = u
        else:
            u = a
            v = x[fm.i_rate] + 0.5 * dt * a  # the period's mean rate
        cost += x @ fm.Qx @ x + 2.0 * (x @ fm.N) * u + fm.R * u * u
        x = A @ x + fm.B * u
        if demand is not None:
            x[fm.i_demand] = demand[min(j + 1, len(demand) - 1)]
        xs.append(x.copy())
        vs.append(v)
    return np.array(xs), np.array(vs), cost


def _random_state(mm, rng, problem):
    fm = mm.model
    lim = problem.plant.limits
    x0 = rng.normal(size=mm.n) * mm.state_scale * 0.5
    x0[fm.i_theta] = rng.uniform(0.0, lim.theta_max_rad)
    x0[fm.i_rate] = rng.uniform(-0.5, 0.5) * lim.rate_max_radps
    x0[fm.i_demand] = rng.uniform(-6.0, 10.0)
    return x0


@pytest.mark.parametrize("model", ["segment", "zoh"])
@pytest.mark.parametrize("decay", [True, False])
def test_block_model_is_exact(default_problem_qp, model, decay) -> None:
    """A block of n periods holding an acceleration equals n periods of the natural
    model (dynamics and the sum of stage costs)."""
    prob = default_problem_qp
    fm = flap_model(prob, model, **WEIGHTS)
    af = accel_form(fm)
    _, P = terminal_lqr(fm)
    lengths = (1, 2, 5, 3)
    bm = block_model(af, lengths, P, prediction_hold=not decay)
    rng = np.random.default_rng(3)
    x = rng.normal(size=fm.A_hold.shape[0])
    for i, n_per in enumerate(lengths):
        a = rng.normal() * 20.0
        xs, _, cost = _simulate(fm, x, [a] * n_per, decay)
        x_next = bm.F[i] @ x + bm.G[i] * a
        assert np.allclose(x_next, xs[-1], rtol=1e-9, atol=1e-12)
        if decay:  # the block cost is stated on the decay model
            block_cost = x @ bm.Qb[i] @ x + 2.0 * (x @ bm.Nb[i]) * a + bm.Rb[i] * a * a
            assert block_cost == pytest.approx(cost, rel=1e-9)
        x = xs[-1]


def test_unblocked_riccati_gains_are_the_dare_gain(default_problem_qp) -> None:
    """Without blocks the finite-horizon gains from the DARE cost are stationary: the
    acceleration form of the DARE gain, K_a = (K_v + e_v') / dt."""
    prob = default_problem_qp
    mm = build_mpc(prob, horizon=20, prediction="decay", form="condensed", model="segment",
                   **WEIGHTS)
    fm = mm.model
    e_v = np.zeros(mm.n)
    e_v[fm.i_rate] = 1.0
    K_a = (mm.K[0] + e_v) / prob.dt_s
    assert np.allclose(mm.blocks.K, K_a[None, :], rtol=1e-8, atol=1e-8 * np.abs(K_a).max())
    # and the decay prediction's Hessian is diagonal (completing the square)
    H = mm.P.toarray()
    assert np.max(np.abs(np.triu(H, 1))) < 1e-8 * np.max(np.diag(H))


_CASES = [
    # (preset, model, prediction, blocking, variables, contact)
    ("default", "segment", "decay", "none", "lqr", True),
    ("default", "segment", "hold", "none", "lqr", True),
    ("default", "zoh", "decay", "none", "lqr", True),
    ("default", "segment", "decay", "none", "contact", True),
    ("default", "zoh", "hold", "none", "contact", True),
    ("default", "segment", "preview", "none", "lqr", False),
    ("realtime", "segment", "decay", "geometric", "lqr", True),
    ("realtime", "segment", "hold", "geometric", "contact", True),
    ("realtime", "zoh", "decay", "geometric", "lqr", True),
]


@pytest.mark.parametrize("case", _CASES, ids=["-".join(map(str, c)) for c in _CASES])
def test_condensed_qp_equals_brute_force(case, default_problem_qp, realtime_problem_qp
                                          ) -> None:
    """Cost, planned accelerations and every constraint row of the condensed QP equal a
    period-by-period simulation of the natural model under the plan."""
    preset, model, prediction, blocking, variables, contact = case
    prob = default_problem_qp if preset == "default" else realtime_problem_qp
    N = 8
    mm = build_mpc(prob, horizon=N, prediction=prediction, form="condensed", model=model,
                   contact=contact, blocking=blocking, blocked_horizon_s=0.05,
                   variables=variables, **WEIGHTS)
    fm = mm.model
    lengths = mm.lengths
    assert (sum(lengths) > N) == (blocking == "geometric")
    rng = np.random.default_rng(7)
    x0 = _random_state(mm, rng, prob)
    d = rng.normal(size=N) * 3.0 if prediction == "preview" else np.zeros(0)
    xq = x0.copy()
    if prediction == "preview":
        x0[fm.i_demand] = d[0]
        xq[fm.i_demand] = 0.0
    lim = prob.plant.limits
    tc = contact_time_s(prob)
    P = mm.P.toarray()
    P = P + P.T - np.diag(np.diag(P))
    A = mm.A.toarray()
    q = mm.q_x @ xq + mm.q_d @ d
    b = mm.b_x @ xq + mm.b_d @ d

    def brute(z):
        plan = mm.plan_x @ xq + mm.plan_z @ z + mm.plan_d @ d
        per_period = np.repeat(plan, lengths)
        xs, vs, cost = _simulate(fm, x0, per_period, prediction == "decay",
                                 demand=d if prediction == "preview" else None)
        cost += xs[-1] @ mm.P_terminal @ xs[-1]
        return plan, xs, vs, cost

    _, _, _, J0 = brute(np.zeros(mm.horizon))
    knots = np.cumsum(lengths)
    for _ in range(3):
        z = rng.normal(size=mm.horizon)
        plan, xs, vs, J = brute(z)
        assert (0.5 * z @ P @ z + q @ z) * mm.cost_scale + J0 == pytest.approx(J, rel=1e-8)
        rows = A @ z + b
        expected = {
            "theta": xs[knots, fm.i_theta] / lim.theta_max_rad,
            "segment_rate": vs[knots - 1] / lim.rate_max_radps,
            "segment_accel": plan / lim.accel_max_radps2,
            "braking": [(xs[-1, fm.i_theta] + (lim.rate_max_radps / lim.accel_max_radps2
                                               + prob.dt_s) * xs[-1, fm.i_rate])
                        / lim.theta_max_rad],
        }
        if contact:
            w = vs[knots - 1] if model == "segment" else xs[knots, fm.i_rate]
            expected["contact"] = (xs[knots, fm.i_theta] + tc * w) / lim.theta_max_rad
        start = 0
        for fam in mm.families:
            got = rows[start:start + fam.n_rows]
            assert np.allclose(got, expected[fam.name], rtol=1e-7, atol=1e-9), fam.name
            start += fam.n_rows
        # the command: the angle one lead (one period) ahead
        theta_cmd = mm.lead_x @ xq + mm.lead_z @ z + mm.lead_d @ d
        assert theta_cmd == pytest.approx(xs[1, fm.i_theta], rel=1e-9, abs=1e-12)
    if variables == "contact":  # contact rows are one-entry rows: a scaled decision each
        start = sum(f.n_rows for f in mm.families[:[f.name for f in mm.families
                                                    ].index("contact")])
        block = A[start:start + mm.horizon]
        diag = np.diag(block)
        assert np.all(diag > 0)
        assert np.allclose(block, np.diag(diag), atol=1e-9 * diag.max())
        assert np.allclose(b[start:start + mm.horizon], 0.0, atol=1e-9)


# ---------------------------------------------------------------- exact reference
def _exact(mm, q, lower, upper):
    """Exact solve of the same QP by DAQP one-shot (a fresh active-set solve, not the
    persistent model of mpc_daqp), cross-checked by Clarabel (interior point, through
    qpsolvers); None when infeasible."""
    P = mm.P.toarray()
    H = P + P.T - np.diag(np.diag(P))
    A = mm.A.toarray()
    G = np.vstack([A, -A])
    h = np.concatenate([upper, -lower])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # qpsolvers' conversion notes, infeasible states
        x = qpsolvers.solve_qp(H, q, G, h, solver="clarabel", tol_gap_abs=1e-12,
                               tol_gap_rel=1e-12, tol_feas=1e-12)
    if x is None:
        return None
    import daqp

    xd, _, flag, _ = daqp.solve(H, q, A, upper.copy(), lower.copy(),
                                np.zeros(A.shape[0], dtype=np.int32))
    if flag != 1:
        return None
    # two independent methods agree (interior point: to its own accuracy); DAQP's
    # active-set answer is exact and is the reference
    assert np.max(np.abs(A @ (x - xd))) < 1e-5
    return xd


def _first_velocity(mm, x0, z):
    """Segment velocity of the first period [rad/s] under the plan z."""
    a0 = float(mm.plan_x[0] @ x0 + mm.plan_z[0] @ z)
    return float(mm.accel.v_x @ x0 + mm.accel.v_u * a0)


def _feasible_states(mm, problem, n, seed):
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(20 * n):
        x0 = _random_state(mm, rng, problem)
        q = mm.q_x @ x0
        lo, up = mm.l0 - mm.b_x @ x0, mm.u0 - mm.b_x @ x0
        z = _exact(mm, q, lo, up)
        if z is not None:
            out.append((x0, q, lo, up, z))
        if len(out) == n:
            break
    assert len(out) == n, "too few feasible random states"
    return out


#: section 5's weights, given: the QPs these backends were measured on (at ``realtime`` the
#: per-preset defaults of SPEC 12.6 would give another, better-conditioned QP)
S5 = {k: DESIGN_DEFAULTS[k] for k in ("Q", "r1", "r2", "R", "Q_sus")}


def _backends():
    out = [
        ("mpc_daqp", lambda p: MPCDaqp(p, **S5), 1e-7),
        ("mpc_osqp tight", lambda p: MPCOsqp(p, **S5, eps_abs=1e-10, eps_rel=1e-10,
                                             max_iter=200000), 1e-6),
        ("mpc_osqp tight lqr-variables", lambda p: MPCOsqp(
            p, **S5, variables="lqr", eps_abs=1e-10, eps_rel=1e-10, max_iter=200000), 1e-6),
        # the defaults (eps 1e-6): the benchmark reports their accuracy (about 1e-4)
        ("mpc_osqp default", lambda p: MPCOsqp(p, **S5, max_iter=200000), 2e-3),
        ("mpc_qp daqp", lambda p: MPCQpsolvers(p, **S5, solver="daqp"), 1e-7),
        ("mpc_qp proxqp", lambda p: MPCQpsolvers(p, **S5, solver="proxqp", solver_options={
            "eps_abs": 1e-10, "eps_rel": 0.0}), 1e-6),
        ("mpc_qp clarabel", lambda p: MPCQpsolvers(p, **S5, solver="clarabel"), 1e-6),
    ]
    for plugin in PLUGINS:
        if casadi.has_conic(plugin):
            tol = 1e-3 if plugin == "osqp" else 1e-6
            out.append((f"mpc_casadi {plugin}",
                        lambda p, plugin=plugin: MPCCasadi(p, **S5, qp_solver=plugin), tol))
    return out


#: measured: these do not converge on the blocked 1 kHz QP (Hessian diagonal spans
#: 1e-3..5 even after scaling); the backends' defaults there are the contact variables
_BLOCKED_FAILS = {"mpc_osqp tight lqr-variables": "OSQP hits 200000 iterations",
                  "mpc_qp proxqp": "ProxQP reports no solution",
                  "mpc_casadi osqp": "CasADi's OSQP plugin hits its iteration cap"}


def _cases():
    out = []
    for preset in ("default", "realtime"):
        for label, make, tol in _backends():
            marks = []
            if preset == "realtime" and label in _BLOCKED_FAILS:
                marks = [pytest.mark.xfail(strict=True, reason=_BLOCKED_FAILS[label])]
            out.append(pytest.param(preset, label, make, tol, marks=marks,
                                    id=f"{label}-{preset}"))
    return out


@pytest.mark.parametrize("preset, label, make, tol", _cases())
def test_backend_first_move_matches_an_exact_solve(preset, label, make, tol,
                                                   default_problem_qp,
                                                   realtime_problem_qp) -> None:
    """Each backend's answer on random feasible states: feasible to the answer check and
    its first segment velocity within ``tol`` of the exact one, relative to the rate
    limit (``realtime`` uses the default move blocks: 50 blocks over 1 s)."""
    prob = default_problem_qp if preset == "default" else realtime_problem_qp
    algo = make(prob)
    mm = algo.mpc
    if preset == "realtime":
        assert sum(mm.lengths) * prob.dt_s >= 1.0 and mm.horizon == 50
    rate = prob.plant.limits.rate_max_radps
    algo.reset()
    worst = 0.0
    for x0, q, lo, up, z_exact in _feasible_states(mm, prob, 8, seed=11):
        algo.backend.reset()
        res = algo.backend.solve(q, lo, up)
        assert res.found, (label, res.status)
        Az = mm.A @ res.x
        assert max(np.max(Az - up), np.max(lo - Az)) <= FEAS_TOL
        err = abs(_first_velocity(mm, x0, res.x) - _first_velocity(mm, x0, z_exact)) / rate
        worst = max(worst, err)
    assert worst < tol, (label, worst)


@pytest.mark.parametrize("model", ["segment", "zoh"])
def test_sparse_and_condensed_forms_have_the_same_optimum(default_problem_qp, model) -> None:
    """The same constraint families assembled two ways: equal optimal first moves."""
    prob = default_problem_qp
    kw = {"horizon": 12, "prediction": "decay", "model": model, "contact": True, **WEIGHTS}
    cond = build_mpc(prob, form="condensed", **kw)
    sparse = build_mpc(prob, form="sparse", **kw)
    assert cond.n_rows == sparse.n_rows
    rate = prob.plant.limits.rate_max_radps
    n_active = 0
    for x0, _, _, _, z in _feasible_states(cond, prob, 6, seed=5):
        zs = _exact(sparse, sparse.q_x @ x0, sparse.l0 - sparse.b_x @ x0,
                    sparse.u0 - sparse.b_x @ x0)
        assert zs is not None
        v_c = _first_velocity(cond, x0, z)
        v_s = _first_velocity(sparse, x0, zs)
        assert abs(v_c - v_s) / rate < 1e-6
        n_active += bool(np.any(np.abs(z) > 1e-9))
    assert n_active > 0  # some states bind a constraint (else z = 0 everywhere)


@pytest.mark.skipif(not casadi.has_conic("daqp"), reason="CasADi built without daqp")
def test_casadi_reads_stats_only_when_a_solve_fails(default_problem_qp) -> None:
    """A successful solve never calls the buffer's ``stats()`` (it leaks and stalls for
    milliseconds every 8.5k calls in CasADi 3.8); an iteration-capped or infeasible solve
    is still reported as a failure with its status, and the same buffer solves again
    right after it."""
    prob = default_problem_qp
    ok = MPCCasadi(prob, qp_solver="daqp")
    capped = MPCCasadi(prob, qp_solver="daqp", max_iter=1)
    states = _feasible_states(ok.mpc, prob, 8, seed=3)

    def forbidden():
        raise AssertionError("stats() read on a successful solve")

    ok.reset()
    real_stats = ok.backend._stats
    ok.backend._stats = forbidden
    for _, q, lo, up, z_exact in states:
        res = ok.backend.solve(q, lo, up)
        assert res.found and np.max(np.abs(res.x - z_exact)) < 1e-6
    ok.backend._stats = real_stats
    # the iteration cap: failures carry the plugin's status, a found answer is exact
    capped.reset()
    failed = 0
    for _, q, lo, up, z_exact in states:
        res = capped.backend.solve(q, lo, up)
        if res.found:
            assert np.max(np.abs(res.x - z_exact)) < 1e-6
        else:
            failed += 1
            assert res.x is None and res.status not in ("", "solved"), res.status
    assert failed
    # an infeasible QP (theta at knot 1 near its top, at knot 2 at its floor: further
    # apart than the rate limit allows in one period), checked exactly first
    mm = ok.mpc
    _, q, lo, up, z_exact = states[0]
    lo_bad, up_bad = lo.copy(), up.copy()
    lo_bad[0] = up_bad[0] - 1e-3
    up_bad[1] = lo_bad[1] + 1e-3
    assert _exact(mm, q, lo_bad, up_bad) is None
    res = ok.backend.solve(q, lo_bad, up_bad)
    assert not res.found and res.x is None
    assert res.status not in ("", "solved") and not res.status.startswith("input rejected")
    res = ok.backend.solve(q, lo, up)  # no reset in between
    assert res.found and np.max(np.abs(res.x - z_exact)) < 1e-6
    # bounds CasADi refuses before the plugin runs (crossed on one row): not found, and
    # the status says so instead of repeating the last solve's
    crossed = lo.copy()
    crossed[0] = up[0] + 1.0
    res = ok.backend.solve(q, crossed, up)
    assert not res.found and res.status.startswith("input rejected")
    res = ok.backend.solve(q, lo, up)
    assert res.found and np.max(np.abs(res.x - z_exact)) < 1e-6
