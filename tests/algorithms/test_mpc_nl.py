"""The nonlinear CasADi MPC: its real-time iteration against the converged IPOPT solve."""

from __future__ import annotations

import numpy as np
import pytest
from cueing_bench import CueingProblem, load_dataset, simulate
from cueing_bench.algorithms.mpc_casadi_nl import MPCCasadiNL
from cueing_bench.scoring.functions import sensed_nrmse

HORIZON = 12  # small: the compiled linearisation is cached per horizon and problem


@pytest.fixture(scope="module")
def problem_nl():
    return CueingProblem.from_preset("default")


@pytest.fixture(scope="module")
def pair(problem_nl):
    rti = MPCCasadiNL(problem_nl, horizon=HORIZON)
    ipopt = MPCCasadiNL(problem_nl, horizon=HORIZON, solver="ipopt")
    return rti, ipopt


def _random_parameters(algo, rng, problem):
    """Random feasible initial states: the perception states at rest under a random seat
    force and demand, a random flap angle and last velocity, a decaying demand."""
    npc, N = algo._npc, algo._N
    par = np.zeros(npc + 3 + N)
    d0 = rng.uniform(-4.0, 9.0)
    force = rng.uniform(0.0, 600.0)
    par[:npc] = np.linalg.solve(np.eye(npc) - algo._Phi,
                                algo._G0 * (force - algo._mass * d0))
    par[npc] = rng.uniform(0.0, 0.8) * problem.plant.limits.theta_max_rad
    par[npc + 1] = rng.uniform(-0.3, 0.3)
    par[npc + 3:] = d0 * algo._decay ** np.arange(N)
    return par


def test_rti_iterated_converges_to_the_ipopt_solution(pair, problem_nl) -> None:
    """Repeating the Gauss-Newton step at fixed parameters reaches IPOPT's optimum (its
    fixed point is a KKT point of the same NLP); one step from a nearby guess is already
    close (what the real-time iteration relies on)."""
    _, ipopt = pair
    rti = MPCCasadiNL(problem_nl, horizon=HORIZON, sqp_iterations=1)  # one step a call
    rng = np.random.default_rng(8)
    checked = 0
    for _ in range(12):
        par = _random_parameters(rti, rng, problem_nl)
        start = np.full(HORIZON, par[rti._npc] / problem_nl.plant.limits.theta_max_rad)
        ok, s_ref = ipopt.solve_nlp(par, start)
        if not ok:
            continue
        s = start
        for _ in range(30):
            ok_r, s_new = rti.solve_nlp(par, s)
            assert ok_r
            if np.max(np.abs(s_new - s)) < 1e-10:
                break
            s = s_new
        assert np.max(np.abs(s_new - s_ref)) < 1e-5
        # one step from a guess near the optimum moves toward it (what the real-time
        # iteration relies on from the shifted plan)
        near = np.clip(s_ref + rng.normal(size=HORIZON) * 1e-3, 0.0, 1.0)
        ok_1, s_1 = rti.solve_nlp(par, near)
        assert ok_1
        assert np.max(np.abs(s_1 - s_ref)) < 0.5 * np.max(np.abs(near - s_ref))
        checked += 1
    assert checked >= 6


@pytest.mark.parametrize("name", ["step_8mps2", "step_10mps2"])
def test_rti_closed_loop_matches_ipopt_and_respects_limits(pair, problem_nl, name) -> None:
    rti, ipopt = pair
    ds = load_dataset(name)
    a = simulate(problem_nl, rti, ds)
    b = simulate(problem_nl, ipopt, ds)
    for df in (a, b):
        assert df.attrs["command_violation_count"] == 0
        assert df["theta_cmd_rad"].max() <= problem_nl.plant.limits.theta_max_rad
    assert rti.solver_failure_count == 0
    e_a = sensed_nrmse(a["sensed_error"], a["sensed_vehicle"])
    e_b = sensed_nrmse(b["sensed_error"], b["sensed_vehicle"])
    assert e_a == pytest.approx(e_b, rel=0.05)


def test_nonlinear_model_needs_no_contact_rows(problem_nl) -> None:
    """The smoothed floor in the model: on the unloading step the (converged) nonlinear
    MPC does not plan the harmful fast retraction the linear MPC without contact rows
    plans (1.084, worse than no cue); measured 0.93."""
    algo = MPCCasadiNL(problem_nl, horizon=HORIZON, solver="ipopt")
    df = simulate(problem_nl, algo, load_dataset("step_neg_2mps2"))
    assert sensed_nrmse(df["sensed_error"], df["sensed_vehicle"]) <= 1.0


def test_unknown_solver_is_a_config_error(problem_nl) -> None:
    from cueing_bench.errors import ConfigError

    with pytest.raises(ConfigError, match="solver"):
        MPCCasadiNL(problem_nl, solver="snopt")


@pytest.fixture(scope="module")
def problem_flight():
    return CueingProblem.from_preset("flight")  # every flap preloaded to 4 deg


def test_the_preloaded_neutral_is_a_rest_state(problem_flight) -> None:
    """At the flight preload with no demand the model's neutral is a steady state: the
    plan holds the flap at 4 deg (within one drive quantum) from the first period on."""
    algo = MPCCasadiNL(problem_flight, horizon=HORIZON)
    neutral = problem_flight.neutral_rad
    assert neutral == pytest.approx(np.radians(4.0))
    cmds = [algo.step(0.0) for _ in range(50)]
    assert np.max(np.abs(np.asarray(cmds) - neutral)) < 2e-4
    assert algo.solver_failure_count == 0


@pytest.mark.parametrize("name", ["step_8mps2", "step_neg_2mps2"])
def test_rti_matches_ipopt_at_the_preload(problem_flight, name) -> None:
    """Around the preload the real-time iteration tracks the converged solve on the
    loading step, and both cue the unloading step, which the preload makes cueable
    (IPOPT 0.014; the real-time iteration settles in a poorer local optimum, 0.32,
    as the module's docstring warns for this nonconvex problem)."""
    rti = MPCCasadiNL(problem_flight, horizon=HORIZON)
    ipopt = MPCCasadiNL(problem_flight, horizon=HORIZON, solver="ipopt")
    ds = load_dataset(name)
    a, b = simulate(problem_flight, rti, ds), simulate(problem_flight, ipopt, ds)
    e_a = sensed_nrmse(a["sensed_error"], a["sensed_vehicle"])
    e_b = sensed_nrmse(b["sensed_error"], b["sensed_vehicle"])
    if name == "step_8mps2":
        assert e_a == pytest.approx(e_b, rel=0.05)
    else:
        assert e_b < 0.05 and e_b < e_a
    assert e_a < 0.5  # far better than no cue (1.0)
    assert a.attrs["command_violation_count"] == 0
