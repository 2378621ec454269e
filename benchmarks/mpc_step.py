#!/usr/bin/env python3
"""Per-step compute time of the MPC backends against two peers, measured in one run.

For each horizon N the same closed loop (``benchmark.simulate``, ``default`` preset,
``step_8mps2``: binds the rate and acceleration limits) is run with every backend of this
suite and with two peers a user would otherwise pick, solving the same MPC (same
segment-model prediction, cost, hard constraints and terminal cost):

- cvxpy, parameterised (DPP), OSQP backend, the model written the natural cvxpy way;
- do-mpc, discrete-time model, IPOPT through CasADi.

Reported per (solver, N): median, p99 and max of ``step()`` wall time [us], iteration-cap
hits (solver failures), the first move's largest deviation from a high-accuracy solve
(DAQP on the same QP) and the largest command deviation from mpc_osqp; then the ratios
peer / mpc_osqp and the fitted exponent of median time vs N. Writes
``reports/benchmarks/mpc_step.md``.

Usage::

    python benchmarks/mpc_step.py                # all N, about 10 minutes on 2 cores
    python benchmarks/mpc_step.py --quick        # N in {10, 50}, peers at N = 10 and 50
"""

from __future__ import annotations

import argparse
import copy
import platform
import time
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from algorithms._mpc import build_mpc
from algorithms.mpc_casadi import MPCCasadi
from algorithms.mpc_osqp import MPCOsqp
from algorithms.mpc_qp import MPCQpsolvers
from benchmark import CueingAlgorithm, CueingProblem, load_dataset, simulate
from benchmark.provenance import machine_info, package_versions

ROOT = Path(__file__).resolve().parent.parent


def _common(problem: CueingProblem, horizon: int) -> dict[str, Any]:
    """The segment model, weights and limits every peer uses (from our builder)."""
    mm = build_mpc(problem, horizon=horizon, prediction="decay", form="condensed",
                   model="segment", Q=5.5e6, r1=1.25e4, r2=1e3, R=1e-4, gamma=None,
                   pade_order=None)
    lim = problem.plant.limits
    return {"fm": mm.model, "P": mm.P_terminal, "lim": lim, "dt": problem.dt_s,
            "S": mm.state_scale}


class _Peer(CueingAlgorithm):
    """A peer's closed loop: the same internal model, servo feedback and command as ours;
    subclasses solve the MPC for the first segment velocity in ``first_move``."""

    defaults = {"horizon": 50}

    def setup(self) -> None:
        self.c = _common(self.problem, self.params["horizon"])
        self.fm = self.c["fm"]
        self.servo = copy.deepcopy(self.problem.plant)
        self.build()

    def build(self) -> None:
        raise NotImplementedError

    def first_move(self, x: np.ndarray) -> float:
        raise NotImplementedError

    def reset(self) -> None:
        self.x_state = np.zeros(self.fm.A_hold.shape[0])
        self.servo.reset()

    def step(self, demand: float, future: np.ndarray | None = None) -> float:
        fm, dt = self.fm, self.c["dt"]
        x = self.x_state
        x[fm.i_demand] = demand
        v = self.first_move(x)
        theta0 = float(x[fm.i_theta])
        command = min(max(theta0 + v * dt, 0.0), self.c["lim"].theta_max_rad)
        reached, _, _ = self.servo.advance(command, dt)  # the servo's real motion
        self.x_state = fm.A_hold @ x + fm.B * ((reached - theta0) / dt)
        return command


class CvxpyMPC(_Peer):
    """Peer: the same MPC in cvxpy (DPP parameters, OSQP), written the cvxpy way."""

    def build(self) -> None:
        import cvxpy as cp

        c, fm = self.c, self.fm
        lim, dt, N = c["lim"], c["dt"], self.params["horizon"]
        n = fm.A_decay.shape[0]
        # the same state scaling as ours (x = S xs): without it OSQP hits its iteration cap
        # on this problem and returns inaccurate answers (measured: 4000 iterations, 180 ms)
        S = c["S"]
        self.S = S
        x = cp.Variable((N + 1, n))  # scaled states
        u = cp.Variable(N)
        self.x0 = cp.Parameter(n)
        A_s = (1.0 / S)[:, None] * fm.A_decay * S[None, :]
        B_s = fm.B / S
        q_only = fm.Qx.copy()
        acc = -float(fm.N[fm.i_vprev])
        q_only[fm.i_vprev, fm.i_vprev] -= acc
        Q_s = S[:, None] * q_only * S[None, :]
        P_s = S[:, None] * c["P"] * S[None, :]
        s_th, s_v = S[fm.i_theta], S[fm.i_vprev]
        cost = 0
        cons = [x[0] == self.x0]
        for j in range(N):
            # x'Qx + 2 x'N u + R u^2; N acts on v_prev only: the acceleration penalty
            # R_a (u - v_prev)^2 is written as such (it equals those cross terms)
            cost += (cp.quad_form(x[j], cp.psd_wrap(Q_s)) + (fm.R - acc) * cp.square(u[j])
                     + acc * cp.square(u[j] - s_v * x[j, fm.i_vprev]))
            cons += [x[j + 1] == A_s @ x[j] + B_s * u[j],
                     s_th * x[j + 1, fm.i_theta] >= 0,
                     s_th * x[j + 1, fm.i_theta] <= lim.theta_max_rad,
                     cp.abs(u[j]) <= lim.rate_max_radps]
            if lim.accel_max_radps2 is not None:
                prev = s_v * x[0, fm.i_vprev] if j == 0 else u[j - 1]
                cons.append(cp.abs(u[j] - prev) <= lim.accel_max_radps2 * dt)
        if lim.accel_max_radps2 is not None:
            cb = lim.rate_max_radps / lim.accel_max_radps2 + dt
            term = s_th * x[N, fm.i_theta] + cb * s_v * x[N, fm.i_vprev]
            cons += [term >= 0, term <= lim.theta_max_rad]
        cost += cp.quad_form(x[N], cp.psd_wrap(P_s))
        self.prob = cp.Problem(cp.Minimize(cost), cons)
        assert self.prob.is_dpp()
        self.u = u

    def first_move(self, x: np.ndarray) -> float:
        import cvxpy as cp

        self.x0.value = x / self.S
        try:
            self.prob.solve(solver=cp.OSQP, warm_start=True, eps_abs=1e-6, eps_rel=1e-6,
                            max_iter=4000)
            return float(self.u.value[0])
        except Exception:
            self.solver_failure_count += 1
            return float(x[self.fm.i_vprev])


class DoMpcMPC(_Peer):
    """Peer: the same MPC in do-mpc (discrete model, IPOPT)."""

    def build(self) -> None:
        import do_mpc

        c, fm = self.c, self.fm
        lim, dt, N = c["lim"], c["dt"], self.params["horizon"]
        n = fm.A_decay.shape[0]
        model = do_mpc.model.Model("discrete")
        x = model.set_variable("_x", "x", shape=(n, 1))
        u = model.set_variable("_u", "v", shape=(1, 1))
        model.set_rhs("x", fm.A_decay @ x + fm.B.reshape(-1, 1) @ u)
        model.setup()
        mpc = do_mpc.controller.MPC(model)
        mpc.settings.n_horizon = N
        mpc.settings.t_step = dt
        mpc.settings.store_full_solution = False
        mpc.settings.nlpsol_opts = {"ipopt.print_level": 0, "print_time": 0, "ipopt.sb": "yes",
                                    "ipopt.tol": 1e-8}
        lterm = (x.T @ fm.Qx @ x + 2 * (fm.N.reshape(1, -1) @ x) * u + fm.R * u ** 2)
        mpc.set_objective(lterm=lterm, mterm=x.T @ c["P"] @ x)
        mpc.bounds["lower", "_u", "v"] = -lim.rate_max_radps
        mpc.bounds["upper", "_u", "v"] = lim.rate_max_radps
        lo = -np.inf * np.ones((n, 1))
        hi = np.inf * np.ones((n, 1))
        lo[fm.i_theta] = 0.0
        hi[fm.i_theta] = lim.theta_max_rad
        mpc.bounds["lower", "_x", "x"] = lo
        mpc.bounds["upper", "_x", "x"] = hi
        if lim.accel_max_radps2 is not None:
            dv = u - x[fm.i_vprev]
            mpc.set_nl_cons("dv_up", dv, ub=lim.accel_max_radps2 * dt)
            mpc.set_nl_cons("dv_lo", -dv, ub=lim.accel_max_radps2 * dt)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            mpc.setup()
        self.mpc = mpc

    def reset(self) -> None:
        super().reset()
        self.mpc.x0 = self.x_state.reshape(-1, 1)
        self.mpc.set_initial_guess()

    def first_move(self, x: np.ndarray) -> float:
        v = float(np.asarray(self.mpc.make_step(x.reshape(-1, 1))).ravel()[0])
        if not self.mpc.solver_stats["success"]:
            self.solver_failure_count += 1
        return v


def _measure(problem: CueingProblem, algo: CueingAlgorithm, dataset: Any
             ) -> tuple[dict[str, float], np.ndarray]:
    df = simulate(problem, algo, dataset)
    us = df.attrs["step_time_ns"] / 1e3
    return {"median_us": float(np.median(us)), "p99_us": float(np.percentile(us, 99)),
            "max_us": float(np.max(us)), "failures": int(algo.solver_failure_count),
            "setup_s": 0.0}, df["theta_cmd_rad"].to_numpy()


def _first_move_error(problem: CueingProblem, N: int, dataset: Any) -> tuple[float, int]:
    """Largest |first move - DAQP high-accuracy first move| / rate limit, and cap hits."""
    import qpsolvers

    algo = MPCOsqp(problem, horizon=N)
    rec: list[tuple[np.ndarray, ...]] = []
    solve = algo.solve

    def recording(q: np.ndarray, lo: np.ndarray, up: np.ndarray) -> np.ndarray | None:
        z = solve(q, lo, up)
        rec.append((q.copy(), lo.copy(), up.copy(), np.array([algo.iterations]),
                    np.zeros(0) if z is None else z.copy()))
        return z

    algo.solve = recording  # type: ignore[method-assign]
    simulate(problem, algo, dataset)
    mm = algo.mpc
    P = mm.P.toarray()
    H = P + P.T - np.diag(np.diag(P))
    A = mm.A.toarray()
    G = np.vstack([A, -A])
    worst = 0.0
    for q, lo, up, _, z in rec:
        if z.size == 0:
            continue
        exact = qpsolvers.solve_qp(H, q, G, np.concatenate([up, -lo]), solver="daqp")
        worst = max(worst, abs(z[0] - exact[0]))
    cap_hits = sum(int(r[3][0]) >= algo.params["max_iter"] for r in rec)
    return worst, cap_hits  # z is scaled by the rate limit: this is a fraction of it


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--out", type=Path, default=ROOT / "reports" / "benchmarks" /
                        "mpc_step.md")
    args = parser.parse_args()
    horizons = [10, 50] if args.quick else [10, 25, 50, 100, 200]
    peer_horizons = {"cvxpy-osqp": [10, 50] if args.quick else [10, 25, 50, 100],
                     "do-mpc-ipopt": [10, 50] if args.quick else [10, 25, 50]}
    problem = CueingProblem.from_preset("default")
    dataset = load_dataset("step_8mps2")
    ours = {
        "mpc_osqp (condensed)": lambda N: MPCOsqp(problem, horizon=N),
        "mpc_osqp (sparse)": lambda N: MPCOsqp(problem, horizon=N, form="sparse"),
        "mpc_qp (daqp)": lambda N: MPCQpsolvers(problem, horizon=N, solver="daqp"),
        "mpc_qp (proxqp)": lambda N: MPCQpsolvers(problem, horizon=N, solver="proxqp"),
        "mpc_casadi (qpoases)": lambda N: MPCCasadi(problem, horizon=N),
    }
    peers = {"cvxpy-osqp": lambda N: CvxpyMPC(problem, horizon=N),
             "do-mpc-ipopt": lambda N: DoMpcMPC(problem, horizon=N)}
    rows: list[dict[str, Any]] = []
    reference: dict[int, np.ndarray] = {}
    for N in horizons:
        for label, make in {**ours, **peers}.items():
            if label in peers and N not in peer_horizons[label]:
                continue
            t0 = time.perf_counter()
            algo = make(N)
            setup = time.perf_counter() - t0
            stats, cmd = _measure(problem, algo, dataset)
            stats["setup_s"] = setup
            if label == "mpc_osqp (condensed)":
                reference[N] = cmd
            stats["dev_vs_osqp"] = float(np.max(np.abs(cmd - reference[N]))
                                         / np.max(np.abs(reference[N])))
            rows.append({"solver": label, "N": N, **stats})
            print(f"N={N:4d} {label:24s} median {stats['median_us']:9.1f} us  p99 "
                  f"{stats['p99_us']:9.1f} us  max {stats['max_us']:9.1f} us  failures "
                  f"{stats['failures']}  dev {stats['dev_vs_osqp']:.1e}", flush=True)
    err50, caps50 = _first_move_error(problem, 50, dataset)

    def med(solver: str, N: int) -> float | None:
        for r in rows:
            if r["solver"] == solver and r["N"] == N:
                return float(r["median_us"])
        return None

    def p99(solver: str, N: int) -> float | None:
        for r in rows:
            if r["solver"] == solver and r["N"] == N:
                return float(r["p99_us"])
        return None

    lines = ["# MPC per-step compute time vs peers", "",
             f"Measured by `python benchmarks/mpc_step.py{' --quick' if args.quick else ''}`"
             f" on {machine_info()['cpu']} ({machine_info()['cores']} cores), "
             f"{platform.system()} {platform.release()}, Python {platform.python_version()},"
             f" {machine_info()['date']}.", "",
             "Closed loop of `benchmark.simulate` on `step_8mps2` (binds the rate and "
             "acceleration limits), preset `default` (dt = 10 ms, modified_borah with Pade 3, "
             "segment model, decay prediction). Times are the wall time of one `step()` "
             "call, Python overhead included, one process, the other core idle.", "",
             "Packages: " + ", ".join(f"{k} {v}" for k, v in package_versions().items() if v)
             + ".", "",
             "| solver | N | median [us] | p99 [us] | max [us] | failures | max dev vs "
             "mpc_osqp | setup [s] |", "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['solver']} | {r['N']} | {r['median_us']:.0f} | {r['p99_us']:.0f}"
                     f" | {r['max_us']:.0f} | {r['failures']} | {r['dev_vs_osqp']:.1e} | "
                     f"{r['setup_s']:.2f} |")
    lines += ["", "## Ratios peer / mpc_osqp (condensed)", "",
              "| peer | N | median ratio | p99 ratio |", "|---|---|---|---|"]
    for peer in peers:
        for N in peer_horizons[peer]:
            m_p, m_o = med(peer, N), med("mpc_osqp (condensed)", N)
            q_p, q_o = p99(peer, N), p99("mpc_osqp (condensed)", N)
            if m_p and m_o and q_p and q_o:
                lines.append(f"| {peer} | {N} | {m_p / m_o:.1f} | {q_p / q_o:.1f} |")
    lines += ["", "## Scaling with N (fitted exponent of median time ~ N^k)", ""]
    for label in ours:
        pts = [(r["N"], r["median_us"]) for r in rows if r["solver"] == label]
        if len(pts) >= 2:
            k = np.polyfit(np.log([p[0] for p in pts]), np.log([p[1] for p in pts]), 1)[0]
            lines.append(f"- {label}: k = {k:.2f} over N = "
                         f"{', '.join(str(p[0]) for p in pts)}")
    lines += ["", "## Accuracy of mpc_osqp at N = 50 (default tolerances eps 1e-6)", "",
              f"- iteration-cap hits: {caps50} of 1001 steps",
              f"- largest first-move deviation from a DAQP high-accuracy solve of the same QP:"
              f" {err50:.2e} of the rate limit ({err50 * problem.plant.limits.rate_max_radps:.2e}"
              " rad/s of segment velocity)", ""]
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text("\n".join(lines) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
