"""Constrained MPC cueing: the dlqr equality, backend agreement, limits, failures."""

from __future__ import annotations

import control as ct
import numpy as np
import pytest
from cueing_bench import CueingAlgorithm, CueingProblem, Dataset, load_dataset, simulate
from cueing_bench.algorithms.lqr import LQRWashout
from cueing_bench.algorithms.mpc_casadi import MPCCasadi
from cueing_bench.algorithms.mpc_daqp import MPCDaqp
from cueing_bench.algorithms.mpc_osqp import MPCOsqp
from cueing_bench.algorithms.mpc_qp import MPCQpsolvers
from cueing_bench.data.catalog import builtin_datasets
from cueing_bench.results.table import read_results
from cueing_bench.runs.runner import RunConfig, run
from cueing_bench.scoring.functions import sensed_nrmse
from helpers import make_step

Q_Z = np.diag([5.5e6, 1.25e4, 1e3])
R_U = 1e-4


class DlqrLoop(CueingAlgorithm):
    """control.dlqr on the ZOH design model, run in the MPC's loop (independent code)."""

    def setup(self) -> None:
        prob = self.problem
        model = prob.design_model()
        dsys = model.discrete(prob.dt_s)
        Ad, Bd = np.asarray(dsys.A), np.asarray(dsys.B)[:, [0]]
        Qx = model.C_z.T @ Q_Z @ model.C_z
        self.K, _, _ = ct.dlqr(Ad, Bd, 0.5 * (Qx + Qx.T), R_U)
        A_hold = model.A.copy()
        A_hold[model.i_demand] = 0.0
        hold = ct.sample_system(ct.ss(A_hold, model.B_u, np.eye(A_hold.shape[0]), 0),
                                prob.dt_s)
        self.Ah, self.Bh = np.asarray(hold.A), np.asarray(hold.B)[:, 0]
        self.i_n, self.i_th = model.i_demand, model.i_theta

    def reset(self) -> None:
        self.x = np.zeros(self.Ah.shape[0])

    def step(self, demand, future=None):
        self.x[self.i_n] = demand
        u = float(-(self.K @ self.x)[0])
        self.x = self.Ah @ self.x + self.Bh * u
        return float(self.x[self.i_th])


@pytest.fixture(scope="module")
def unconstrained():
    prob = CueingProblem.from_preset("default", theta_ddot_max=None)
    ds = make_step(0.2)
    ref = simulate(prob, DlqrLoop(prob), ds)["theta_cmd_rad"].to_numpy()
    return prob, ds, ref


def _rel(cmd: np.ndarray, ref: np.ndarray) -> float:
    return float(np.max(np.abs(cmd - ref)) / np.max(np.abs(ref)))


def test_mpc_osqp_decay_equals_dlqr(unconstrained) -> None:
    prob, ds, ref = unconstrained
    mpc = MPCOsqp(prob, prediction="decay", model="zoh", eps_abs=1e-9, eps_rel=1e-9,
                  max_iter=100000, feedback=False, contact=False)
    cmd = simulate(prob, mpc, ds)["theta_cmd_rad"].to_numpy()
    assert mpc.solver_failure_count == 0
    assert _rel(cmd, ref) < 1e-6


_BACKENDS = [
    lambda p, **kw: MPCDaqp(p, **kw),
    lambda p, **kw: MPCCasadi(p, **kw),
    lambda p, **kw: MPCCasadi(p, qp_solver="qpoases", **kw),
    lambda p, **kw: MPCQpsolvers(p, solver="daqp", **kw),
    lambda p, **kw: MPCQpsolvers(p, solver="proxqp", **kw),
    lambda p, **kw: MPCOsqp(p, form="sparse", eps_abs=1e-8, eps_rel=1e-8, max_iter=100000,
                            **kw),
]
_BACKEND_IDS = ["daqp", "casadi-daqp", "casadi-qpoases", "qpsolvers-daqp",
                "qpsolvers-proxqp", "osqp-sparse"]
_SPEC_LOOP = {"feedback": False, "contact": False}


@pytest.mark.parametrize("make", _BACKENDS, ids=_BACKEND_IDS)
@pytest.mark.parametrize("model", ["zoh", "segment"])
def test_backends_match_mpc_osqp(unconstrained, make, model) -> None:
    """SPEC section 5's case (the loop of the dlqr equality, no servo feedback)."""
    prob, ds, ref = unconstrained
    osqp_cmd = simulate(prob, MPCOsqp(prob, model=model, **_SPEC_LOOP),
                        ds)["theta_cmd_rad"].to_numpy()
    algo = make(prob, model=model, **_SPEC_LOOP)
    cmd = simulate(prob, algo, ds)["theta_cmd_rad"].to_numpy()
    assert algo.solver_failure_count == 0
    assert _rel(cmd, osqp_cmd) < 1e-4
    if model == "zoh":
        assert _rel(osqp_cmd, ref) < 1e-4  # default tolerances still give the dlqr


def test_segment_model_equals_its_own_dlqr(unconstrained) -> None:
    """Unconstrained, the segment-model MPC is the dlqr of the segment model."""
    prob, ds, _ = unconstrained
    mpc = MPCOsqp(prob, eps_abs=1e-9, eps_rel=1e-9, max_iter=100000, **_SPEC_LOOP)
    fm = mpc.mpc.model

    class SegmentDlqr(CueingAlgorithm):
        def reset(self):
            self.x = np.zeros(fm.A_hold.shape[0])

        def step(self, demand, future=None):
            self.x[fm.i_demand] = demand
            v = float(-(mpc.mpc.K @ self.x)[0])
            self.x = fm.A_hold @ self.x + fm.B * v
            return float(self.x[fm.i_theta])

    ref = simulate(prob, SegmentDlqr(prob), ds)["theta_cmd_rad"].to_numpy()
    cmd = simulate(prob, mpc, ds)["theta_cmd_rad"].to_numpy()
    assert _rel(cmd, ref) < 1e-6
    K, _, _ = ct.dlqr(fm.A_decay, fm.B[:, None], fm.Qx, fm.R, fm.N[:, None])
    assert np.allclose(K, mpc.mpc.K)


def test_segment_model_is_the_exact_discretisation() -> None:
    """One period of the segment model equals the plant + exact perception evaluation."""
    from cueing_bench.model.exact import AffineSegments, affine_response

    prob = CueingProblem.from_preset("default", theta_ddot_max=None, quantize=False)
    fm = MPCOsqp(prob).mpc.model
    dm = prob.design_model()
    npc = dm.n_perception
    rng = np.random.default_rng(4)
    v = rng.normal(size=40) * 0.5
    theta = np.concatenate([[0.0], np.cumsum(v * prob.dt_s)])
    c = prob.plant.cushion
    force_start = c.lever_m_per_rad * (c.stiffness_Npm * theta[:-1] + c.damping_Nspm * v)
    force_end = c.lever_m_per_rad * (c.stiffness_Npm * theta[1:] + c.damping_Nspm * v)
    Pd = prob.perception.design_tf(prob.pade_order)
    A, B, C, _ = (np.asarray(m) for m in ct.ssdata(ct.tf2ss(Pd)))
    e_ref = affine_response(A, B, C, 0.0, AffineSegments(force_start, force_end, prob.dt_s))
    x = np.zeros(fm.A_hold.shape[0])
    e_model = []
    for k in range(40):
        e_model.append(float(dm.C_z[0, :npc] @ x[:npc]))
        x = fm.A_hold @ x + fm.B * v[k]  # zero demand
    err = np.max(np.abs(np.array(e_model) - e_ref)) / np.max(np.abs(e_ref))
    # the order-6 companion form has cond(A) ~ 4e10: agreement is limited to ~1e-7
    assert err < 1e-5, err


def _sine(amplitude_mps2: float, frequency_hz: float, duration_s: float) -> Dataset:
    """Heave sine built in the test (independent of the built-in generator)."""
    t = np.arange(round(duration_s / 1e-3) + 1) * 1e-3
    u = amplitude_mps2 * np.sin(2.0 * np.pi * frequency_hz * t)
    return Dataset.from_heave_demand("test_sine", t, u)


def _model_angle_vs_flap(prob, ds, **params):
    """The MPC's internal flap angle at each t_k (the state its QP starts from) and the
    simulated flap at that time."""

    class Recording(MPCDaqp):
        def reset(self):
            super().reset()
            self.seen = []

        def finish_step(self, accel, theta):
            row = self._rows[self._step_index % len(self._rows)]
            self.seen.append(float(row[self.mpc.model.i_theta]))
            return super().finish_step(accel, theta)

    algo = Recording(prob, **params)
    df = simulate(prob, algo, ds, settle_s=0.0)  # seen[k] is step k of the frame
    r = prob.steps_per_control
    flap = df["theta_rad"].to_numpy()[::r]  # the flap at t_k
    n = min(len(flap), len(algo.seen))
    return np.array(algo.seen[:n]), flap[:n], df


def test_feedback_keeps_the_model_on_the_quantised_flap(default_problem_module) -> None:
    prob = default_problem_module
    ds = make_step(2.0)
    model_fb, flap_fb, df_fb = _model_angle_vs_flap(prob, ds)
    model_open, flap_open, df_open = _model_angle_vs_flap(prob, ds, feedback=False)
    disk_step_rad = np.radians(0.1 * 16.5 / 136.5)  # one disk step at the cam's mean slope
    # with feedback the model's flap is the plant's flap (the measured sample); without
    # it, it drifts by up to about half a disk step (the quantisation)
    assert np.max(np.abs(model_fb - flap_fb)) < 1e-12
    assert np.max(np.abs(model_open - flap_open)) > 0.1 * disk_step_rad
    e_fb = sensed_nrmse(df_fb["sensed_error"], df_fb["sensed_vehicle"])
    e_open = sensed_nrmse(df_open["sensed_error"], df_open["sensed_vehicle"])
    assert e_fb < 0.5 * e_open  # measured 0.0088 vs 0.0478 on thesis_step
    assert df_fb.attrs["command_violation_count"] == 0


def _raw_seat_force_N(prob, df) -> np.ndarray:
    c = prob.plant.cushion
    return c.lever_m_per_rad * (c.stiffness_Npm * df["theta_rad"].to_numpy()
                                + c.damping_Nspm * df["theta_dot_radps"].to_numpy())


def test_contact_rows_keep_the_seat_force_non_negative() -> None:
    prob = CueingProblem.from_preset("default", quantize=False)
    ds = _sine(2.0, 1.0, 6.0)  # half of each cycle unloads the seat
    free = simulate(prob, MPCDaqp(prob, contact=False), ds)
    kept = simulate(prob, MPCDaqp(prob), ds)  # contact rows: the default
    assert _raw_seat_force_N(prob, free).min() < -10.0  # plans on forces the seat lacks
    # the rows hold at the knots and the force is affine in between; tolerance: the
    # answer check's 1e-4 of the angle limit, as a force
    c = prob.plant.cushion
    tol_N = 1e-4 * prob.plant.limits.theta_max_rad * c.lever_m_per_rad * c.stiffness_Npm
    assert _raw_seat_force_N(prob, kept).min() > -tol_N
    e_free = sensed_nrmse(free["sensed_error"], free["sensed_vehicle"])
    e_kept = sensed_nrmse(kept["sensed_error"], kept["sensed_vehicle"])
    assert e_kept < e_free
    assert kept.attrs["command_violation_count"] == 0


@pytest.mark.parametrize("model", ["segment", "zoh"])
def test_contact_rows_agree_across_forms_and_backends(model) -> None:
    """The contact rows through both forms, both variable sets and three solvers give the
    same closed loop (without quantisation, so that commands are continuous)."""
    prob = CueingProblem.from_preset("default", quantize=False)
    ds = _sine(2.0, 1.0, 3.0)
    tight = {"eps_abs": 1e-7, "eps_rel": 1e-7, "max_iter": 20000}
    ref_algo = MPCQpsolvers(prob, contact=True, model=model)
    ref = simulate(prob, ref_algo, ds)["theta_cmd_rad"].to_numpy()
    assert ref_algo.mpc.n_rows["contact"] == ref_algo.params["horizon"]
    for algo in (MPCOsqp(prob, contact=True, model=model, form="sparse", **tight),
                 MPCOsqp(prob, contact=True, model=model, **tight),
                 MPCOsqp(prob, contact=True, model=model, variables="lqr", **tight),
                 MPCDaqp(prob, contact=True, model=model, variables="contact")):
        cmd = simulate(prob, algo, ds)["theta_cmd_rad"].to_numpy()
        assert algo.solver_failure_count == 0
        assert _rel(cmd, ref) < 1e-4, (type(algo).__name__, algo.params["form"])


def _limit_datasets() -> list[str]:
    # the default run's sets; the MPC on the newer trajectories (in_default_run = false)
    # is measured by studies/mpc_step.py and the ablation
    names = [d.name for d in builtin_datasets(default_run_only=True)]
    return ["step_8mps2", "step_10mps2", *(n for n in names if n.startswith("jsbsim_"))]


@pytest.fixture(scope="module")
def default_problem_module():
    return CueingProblem.from_preset("default")


_QUANTISATION = pytest.mark.xfail(strict=True, reason=(
    "quantisation: on the small AH-1S loads (std 0.09 m/s^2, a static cue of ~15 disk "
    "steps) the MPC's flap climbs and dithers between quantum levels, while the slow "
    "feedback LQR's command stays inside one level and its flap never moves after 5 s; "
    "measured sensed_nrmse 1.025 vs 0.927, and 0.885 vs 0.885 with quantize=false "
    "(test_mpc_equals_feedback_lqr_without_quantisation)"))


def _mpc_vs_lqr(prob, name):
    ds = load_dataset(name)
    lqr = simulate(prob, LQRWashout(prob), ds)
    mpc = simulate(prob, MPCDaqp(prob), ds)
    e_lqr = sensed_nrmse(lqr["sensed_error"], lqr["sensed_vehicle"])
    e_mpc = sensed_nrmse(mpc["sensed_error"], mpc["sensed_vehicle"])
    return e_mpc, e_lqr, lqr, mpc


@pytest.mark.parametrize("name", [pytest.param(n, marks=_QUANTISATION)
                                  if n == "jsbsim_ah1s_flight_test" else n
                                  for n in _limit_datasets()])
def test_mpc_respects_limits_and_beats_feedback_lqr(default_problem_module, name) -> None:
    """Both with the same measured feedback and a clip; where a limit binds the MPC wins."""
    e_mpc, e_lqr, lqr, mpc = _mpc_vs_lqr(default_problem_module, name)
    assert mpc.attrs["command_violation_count"] == 0
    assert e_mpc <= 1.01 * e_lqr
    if lqr["limit_rate"].any() or lqr["limit_accel"].any():
        assert e_mpc < e_lqr


def test_mpc_equals_feedback_lqr_without_quantisation() -> None:
    """The AH-1S gap of the default preset is quantisation: without it the MPC (contact
    rows on) is no worse than the feedback LQR (measured 0.8851 vs 0.8853)."""
    prob = CueingProblem.from_preset("default", quantize=False)
    e_mpc, e_lqr, _, _ = _mpc_vs_lqr(prob, "jsbsim_ah1s_flight_test")
    assert e_mpc <= 1.001 * e_lqr


def test_contact_rows_fix_the_unloading_step(default_problem_module) -> None:
    """step_neg_2mps2: without the contact rows the MPC plans a fast retraction whose
    negative force the seat floors at 0 and scores worse than no cue (measured 1.084);
    with them it equals the unconstrained twin and the feedback LQR (0.920)."""
    from cueing_bench.algorithms.mpc_unconstrained import MPCUnconstrained

    prob = default_problem_module
    ds = load_dataset("step_neg_2mps2")
    scores = {}
    for label, algo in (("free", MPCDaqp(prob, contact=False)), ("contact", MPCDaqp(prob)),
                        ("twin", MPCUnconstrained(prob)), ("lqr", LQRWashout(prob))):
        df = simulate(prob, algo, ds)
        scores[label] = sensed_nrmse(df["sensed_error"], df["sensed_vehicle"])
    assert scores["free"] > 1.0
    assert scores["contact"] <= 1.001 * min(scores["twin"], scores["lqr"])


@pytest.mark.parametrize("name", _limit_datasets())
def test_linear_mpc_variants_never_violate(default_problem_module, name) -> None:
    prob = default_problem_module
    ds = load_dataset(name)
    for algo in (MPCDaqp(prob), MPCQpsolvers(prob), MPCCasadi(prob)):
        df = simulate(prob, algo, ds)
        assert df.attrs["command_violation_count"] == 0, type(algo).__name__
        assert algo.solver_failure_count == 0, type(algo).__name__


def test_osqp_on_step_8_no_cap_hits_and_accurate_first_move(default_problem_module) -> None:
    """mpc_osqp's default settings on its benchmark case: no iteration-cap hit, every
    answer accepted, and the first move close to an exact (DAQP) solve of the same QP."""
    import daqp

    prob = default_problem_module
    algo = MPCOsqp(prob, horizon=50)
    records = []
    solve = algo.backend.solve

    def recording(q, lower, upper):
        res = solve(q, lower, upper)
        records.append((q.copy(), lower.copy(), upper.copy(), res.iterations,
                        None if res.x is None else res.x.copy()))
        return res

    algo._solve = recording
    simulate(prob, algo, load_dataset("step_8mps2"))
    assert algo.solver_failure_count == 0
    assert max(r[3] for r in records) < algo.params["max_iter"]
    mm = algo.mpc
    Pd = mm.P.toarray()
    H = Pd + Pd.T - np.diag(np.diag(Pd))
    A = mm.A.toarray()
    worst = 0.0
    for q, lo, up, _, z in records[::5]:
        exact, _, flag, _ = daqp.solve(H, q, A, up.copy(), lo.copy(),
                                       np.zeros(A.shape[0], dtype=np.int32))
        assert flag == 1
        # first segment velocity [rad/s] relative to the rate limit (x0 terms cancel)
        dv = mm.accel.v_u * float(mm.plan_z[0] @ (z - exact))
        worst = max(worst, abs(dv) / prob.plant.limits.rate_max_radps)
    assert worst < 1e-4


def test_preview_is_given_the_future(default_problem_module) -> None:
    prob = default_problem_module
    ds = load_dataset("thesis_step")
    hold = simulate(prob, MPCQpsolvers(prob, prediction="hold", horizon=30), ds)
    algo = MPCQpsolvers(prob, prediction="preview", horizon=30)
    assert algo.needs_preview
    prev = simulate(prob, algo, ds)
    t = prev["t_s"].to_numpy()
    before = (t > 0.9) & (t < 1.0)
    # only the preview moves before the step arrives (it sees it coming)
    assert hold["theta_cmd_rad"][before].max() == 0.0
    assert prev["theta_cmd_rad"][before].max() > 1e-6
    assert prev.attrs["command_violation_count"] == 0


def test_injected_failures_are_safe_and_counted(tmp_path) -> None:
    from helpers import flaky_osqp_class

    prob = CueingProblem.from_preset("default")
    cls = flaky_osqp_class()
    algo = cls(prob, fail_every=25)
    df = simulate(prob, algo, load_dataset("step_8mps2"))
    assert algo.solver_failure_count >= 30
    assert df.attrs["command_violation_count"] == 0
    assert df["theta_cmd_rad"].between(0, prob.plant.limits.theta_max_rad).all()
    # status through the harness: below 1 % of steps ok, above it solver_failure
    few = run(RunConfig(out=tmp_path / "few", algorithms=["helpers:FlakyOsqp"],
                        datasets=["thesis_step"], params={"helpers:FlakyOsqp": {"fail_every": 200}},
                        report=False, progress=False))
    row = read_results(tmp_path / "few").iloc[0]
    assert row["solver_failure_count"] > 0 and row["status"] == "ok"
    assert few.exit_code == 0
    many = run(RunConfig(out=tmp_path / "many", algorithms=["helpers:FlakyOsqp"],
                         datasets=["thesis_step"], params={"helpers:FlakyOsqp": {"fail_every": 20}},
                         report=False, progress=False))
    row = read_results(tmp_path / "many").iloc[0]
    assert row["status"] == "solver_failure" and many.exit_code == 1


def test_infeasible_contact_rows_are_relaxed_not_failed() -> None:
    """At 1 kHz the quantised feedback (a disk step in one period reads as a velocity of
    rad/s) can leave no plan that keeps the seat force >= 0 within the acceleration
    limit. Without the retry those steps are solver failures; with it, none are, every
    command stays inside the angle limits and the cue is better than with no contact
    rows at all."""
    prob = CueingProblem.from_preset("realtime")
    ds = load_dataset("sine_1hz")
    # section 5's weights, given (the case was measured on them, before the 1 kHz table)
    s5 = {k: MPCDaqp.defaults[k] for k in ("Q", "r1", "r2", "R", "Q_sus")}

    class NoRetry(MPCDaqp):
        def setup(self) -> None:
            super().setup()
            self._relaxable = False

    strict = NoRetry(prob, **s5)
    simulate(prob, strict, ds)
    assert strict.solver_failure_count > 0  # the cause exists on this data

    algo = MPCDaqp(prob, **s5)
    df = simulate(prob, algo, ds)
    assert algo.solver_failure_count == 0
    assert algo.contact_relaxed_count > 0  # (fewer: the loops part after the first one)
    assert df.attrs["command_violation_count"] == 0
    no_contact = simulate(prob, MPCDaqp(prob, contact=False, **s5), ds)
    assert (sensed_nrmse(df["sensed_error"], df["sensed_vehicle"])
            < sensed_nrmse(no_contact["sensed_error"], no_contact["sensed_vehicle"]))


@pytest.mark.parametrize("preload_deg, form", [(0.0, "condensed"), (4.0, "condensed"),
                                               (4.0, "sparse")])
def test_the_relaxed_retry_keeps_the_absolute_angle_floor(preload_deg: float,
                                                          form: str) -> None:
    """Without the contact rows the retry still bounds every knot's absolute angle by
    0 (the unit blocks' angle rows, which the contact rows made redundant, get their
    floor back), with and without a preload (the rows are in deviations from it); the
    sparse form's dynamics rows are left alone."""
    prob = CueingProblem.from_preset("default" if form == "sparse" else "realtime",
                                     preload_deg=preload_deg)
    algo = MPCOsqp(prob, form="sparse") if form == "sparse" else MPCDaqp(prob)
    mm = algo.mpc
    th_max = prob.plant.limits.theta_max_rad
    start = mm.A.shape[0] - sum(f.n_rows for f in mm.families)
    assert not np.any(algo._relax_dl[:start]) and not np.any(algo._relax_du[:start])
    assert np.all(mm.l0 + algo._relax_dl <= mm.u0 + algo._relax_du)  # never l > u
    for fam in mm.families:
        rows = slice(start, start + fam.n_rows)
        if fam.name == "theta":
            relaxed = fam.lower + algo._relax_dl[rows]
            assert np.allclose(relaxed, -prob.neutral_rad / th_max)  # theta_abs >= 0
            if form == "condensed":  # the unit blocks' floors restored
                assert np.any(algo._relax_dl[rows] > 0)
        if fam.name == "contact":
            assert np.all(algo._relax_dl[rows] < -1e8)  # dropped
        start += fam.n_rows
