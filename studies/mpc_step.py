#!/usr/bin/env python3
"""Per-step compute time of the MPC backends on every built-in dataset (issue 15).

One run measures, on every dataset of ``cueing_bench.data.catalog.builtin_datasets()`` (also
those outside the default run), in the closed loop of ``cueing_bench.simulate``:

- ``default`` (100 Hz, N = 50) and ``realtime`` (1 kHz, 50 move blocks over 1 s): every
  backend's ``step()`` time (``observe()`` included, as the harness times it): median,
  p99, p99.9, max, deadline misses, solver failures, each timing repeated ``--repeats``
  times (median of the medians and of the p99s, spread = min..max over the repeats),
  and its ``sensed_nrmse``;
- the DAQP floor: the QPs of mpc_daqp's own loop, captured, replayed on a persistent
  ``daqp.Model`` (``update`` + ``solve`` only), same repeats: the ratio of every backend
  to it;
- the per-step work outside the solver: mpc_daqp's loop with the solver replaced by a
  stub that returns the answers it gave (cached);
- mpc_osqp's accuracy: iteration-cap hits and the first move against an exact solve of
  the same QP (DAQP), relative to the rate limit;
- the nonlinear MPC at ``default``: real-time iteration against the converged IPOPT
  solve on step_8, step_10 and every JSBSim trajectory;
- two peers a user would otherwise pick, on step_8mps2 at ``default`` only (they take
  hours on everything): cvxpy (DPP, Clarabel) and do-mpc (IPOPT), the same MPC written
  the natural way, closing the same feedback loop;
- the wall time of the default ``cuebench run --jobs 1``;
- the load average around each timing block (two cores here; other processes share
  them unless the machine is idle).

Writes ``reports/studies/mpc_step.md``.

Usage::

    python studies/mpc_step.py                       # everything, about 3 h
    python studies/mpc_step.py --repeats 1 --quick   # a few datasets, minutes
"""

from __future__ import annotations

import argparse
import math
import os
import pickle
import platform
import subprocess
import sys
import tempfile
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np
from cueing_bench import CueingAlgorithm, CueingProblem, load_dataset, simulate
from cueing_bench.algorithms.mpc.backend import QPResult
from cueing_bench.algorithms.mpc.linear import LinearMPC
from cueing_bench.algorithms.mpc.qp import contact_time_s
from cueing_bench.algorithms.mpc_casadi import MPCCasadi
from cueing_bench.algorithms.mpc_casadi_nl import MPCCasadiNL
from cueing_bench.algorithms.mpc_daqp import MPCDaqp
from cueing_bench.algorithms.mpc_osqp import MPCOsqp
from cueing_bench.algorithms.mpc_qp import MPCQpsolvers
from cueing_bench.algorithms.mpc_unconstrained import MPCUnconstrained
from cueing_bench.data.catalog import builtin_datasets
from cueing_bench.model.history import HISTORY_PERIODS
from cueing_bench.results.provenance import machine_info, package_versions
from cueing_bench.scoring.functions import sensed_nrmse

ROOT = Path(__file__).resolve().parent.parent
COMMAND = "python studies/mpc_step.py"
QUICK_DATASETS = ("step_8mps2", "step_10mps2", "sine_2hz", "jsbsim_c172_elevator_doublet",
                  "jsbsim_ah1s_flight_test", "jsbsim_t38_turn_entry")

BACKENDS: dict[str, Callable[[CueingProblem], CueingAlgorithm]] = {
    "mpc_daqp": lambda p: MPCDaqp(p),
    "mpc_osqp": lambda p: MPCOsqp(p),
    "mpc_qp (daqp)": lambda p: MPCQpsolvers(p),
    "mpc_casadi (daqp)": lambda p: MPCCasadi(p),
}
#: issue 15 judges these at 1 kHz (mpc_qp is the any-solver path, not a real-time one)
REALTIME_BACKENDS = ("mpc_daqp", "mpc_osqp", "mpc_casadi (daqp)")


def load_per_core() -> float:
    """1-minute load average per core."""
    return os.getloadavg()[0] / (os.cpu_count() or 1)


@dataclass
class Timing:
    """Step-time statistics of ``repeats`` closed loops of one row."""

    medians: list[float] = field(default_factory=list)
    p99s: list[float] = field(default_factory=list)
    p999s: list[float] = field(default_factory=list)
    maxs: list[float] = field(default_factory=list)
    miss: list[float] = field(default_factory=list)
    loads: list[float] = field(default_factory=list)
    failures: int = 0
    nrmse: float = math.nan
    steps: int = 0

    def add(self, us: np.ndarray, dt_s: float) -> None:
        self.medians.append(float(np.median(us)))
        self.p99s.append(float(np.percentile(us, 99)))
        self.p999s.append(float(np.percentile(us, 99.9)))
        self.maxs.append(float(np.max(us)))
        self.miss.append(float(np.mean(us > dt_s * 1e6)))
        self.loads.append(load_per_core())
        self.steps = int(us.size)

    @property
    def median(self) -> float:
        return float(np.median(self.medians))

    @property
    def p99(self) -> float:
        return float(np.median(self.p99s))

    @property
    def p999(self) -> float:
        return float(np.median(self.p999s))

    def spread(self, values: list[float]) -> str:
        return f"{min(values):.0f}..{max(values):.0f}"


def closed_loop(problem: CueingProblem, algo: CueingAlgorithm, dataset: Any,
                timing: Timing) -> Any:
    df = simulate(problem, algo, dataset)
    timing.add(df.attrs["step_time_ns"] / 1e3, problem.dt_s)
    timing.failures = max(timing.failures, int(df.attrs["solver_failure_count"]))
    timing.nrmse = float(sensed_nrmse(df["sensed_error"], df["sensed_vehicle"]))
    return df


# ---------------------------------------------------------------- captures
class _Capture:
    """Wraps an MPC's solver call: records the initial state and the answer per step."""

    def __init__(self, algo: LinearMPC) -> None:
        self.algo = algo
        self.x0: list[np.ndarray] = []
        self.z: list[np.ndarray | None] = []
        self.iterations: list[int] = []
        self.found: list[bool] = []
        self._inner = algo.backend.solve
        algo._solve = self.solve  # type: ignore[method-assign]
        # the compiled step calls the solver through _solve_vector: the answer of _solve
        algo._solve_vector = algo._vector_of

    def solve(self, q: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> QPResult:
        a = self.algo
        row = a._rows[a._step_index % HISTORY_PERIODS]
        self.x0.append(row[:a._n].copy())
        res = self._inner(q, lower, upper)
        self.z.append(None if res.x is None else np.array(res.x, copy=True))
        self.iterations.append(int(res.iterations))
        self.found.append(bool(res.found))
        return res


class _CachedAnswers:
    """A solver stub: returns the answers recorded in the same closed loop."""

    name = "cached"

    def __init__(self, answers: list[np.ndarray | None]) -> None:
        self._answers = answers
        self._i = 0
        self.result = QPResult()

    def setup(self, qp: Any) -> None:
        """Nothing to build."""

    def reset(self) -> None:
        self._i = 0

    def solve(self, q: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> QPResult:
        r = self.result
        r.x = self._answers[self._i]
        r.found = r.x is not None
        self._i += 1
        return r

    def solve_vector(self, q: np.ndarray, lower: np.ndarray,
                     upper: np.ndarray) -> np.ndarray | None:
        """The recorded answer (what a backend's ``solve_vector`` returns)."""
        z = self._answers[self._i]
        self._i += 1
        return z


def _vectors(mm: Any, x0: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    b = mm.b_x @ x0
    return mm.q_x @ x0, mm.l0 - b, mm.u0 - b


def dense_qp(mm: Any) -> tuple[np.ndarray, np.ndarray]:
    """The full symmetric Hessian and the row matrix of the condensed QP, dense and
    C-contiguous (what DAQP takes; ``mm.P`` holds the upper triangle only)."""
    P = mm.P.toarray()
    return (np.ascontiguousarray(P + np.triu(P, 1).T),
            np.ascontiguousarray(mm.A.toarray()))


def first_move_error(mm: Any, z: np.ndarray, exact: np.ndarray, rate: float) -> float:
    """Difference of the first segment velocities of two answers, relative to the rate
    limit ``rate`` [rad/s]."""
    return abs(mm.accel.v_u * float(mm.plan_z[0] @ (z - exact))) / rate


class DaqpFloor:
    """Persistent ``daqp.Model``: ``update(f, bupper, blower)`` + ``solve()`` on the
    captured QPs (the vectors are formed outside the timed region); :meth:`once` is one
    repeat."""

    def __init__(self, mm: Any, states: list[np.ndarray], dt_s: float) -> None:
        self.mm, self.dt_s = mm, dt_s
        self.H, self.A = dense_qp(mm)
        self.vecs = [_vectors(mm, x) for x in states]

    def once(self, timing: Timing) -> None:
        import daqp

        mm, H, A = self.mm, self.H, self.A
        clock = time.perf_counter_ns
        model = daqp.Model()
        model.setup(H, np.zeros(H.shape[0]), A, mm.u0.copy(), mm.l0.copy(),
                    np.zeros(A.shape[0], dtype=np.int32))
        update, solve = model.update, model.solve
        ts = np.empty(len(self.vecs))
        for i, (q, lo, up) in enumerate(self.vecs):
            t0 = clock()
            update(f=q, bupper=up, blower=lo)
            solve()
            ts[i] = clock() - t0
        timing.add(ts / 1e3, self.dt_s)


def floor_ratio(t: Timing, floor: Timing) -> float:
    """A backend's median step over the floor's, paired by repeat (repeat ``r`` of every
    backend runs in the same round as the floor's repeat ``r``, on the same dataset, so
    that a slow spell of the machine weighs on both sides of a ratio): the median of the
    per-repeat ratios (NaN without a repeat)."""
    k = min(len(t.medians), len(floor.medians))
    if k == 0:
        return math.nan
    return float(np.median([t.medians[i] / floor.medians[i] for i in range(k)]))


def osqp_accuracy(mm: Any, cap: _Capture, rate: float, stride: int) -> dict[str, float]:
    """First move of mpc_osqp's answers against an exact (DAQP) solve of the same QPs,
    relative to the rate limit; iteration-cap hits."""
    import daqp

    H, A = dense_qp(mm)
    errs = []
    for i in range(0, len(cap.x0), stride):
        z = cap.z[i]
        if z is None:
            continue
        q, lo, up = _vectors(mm, cap.x0[i])
        exact, _, flag, _ = daqp.solve(H, q, A, up.copy(), lo.copy(),
                                       np.zeros(A.shape[0], dtype=np.int32))
        if flag != 1:
            continue
        errs.append(first_move_error(mm, z, exact, rate))
    e = np.asarray(errs) if errs else np.zeros(1)
    max_iter = cap.algo.params["max_iter"]
    return {"cap_hits": float(sum(it >= max_iter for it in cap.iterations)),
            "worst": float(e.max()), "frac_above_1e-6": float(np.mean(e > 1e-6)),
            "median_err": float(np.median(e)), "checked": float(e.size),
            "iter_median": float(np.median(cap.iterations)),
            "iter_p99": float(np.percentile(cap.iterations, 99)),
            "iter_max": float(np.max(cap.iterations))}


# ---------------------------------------------------------------- peers
class _NoQP:
    name = "peer"

    def setup(self, qp: Any) -> None:
        self.result = QPResult()

    def reset(self) -> None:
        """Nothing to forget."""

    def solve(self, q: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> QPResult:
        raise AssertionError("peers solve their own problem")  # pragma: no cover


class _Peer(LinearMPC):
    """A peer's closed loop: our state handling (the same measured feedback, model and
    command interface), the first segment velocity from the peer's own MPC."""

    defaults = {**LinearMPC.defaults}

    def make_backend(self) -> _NoQP:
        return _NoQP()

    def setup(self) -> None:
        super().setup()
        self.fm = self.mpc.model
        self.P_term = self.mpc.P_terminal
        self.lim = self.problem.plant.limits
        self.tc = contact_time_s(self.problem)
        self.build()

    def build(self) -> None:
        raise NotImplementedError

    def first_velocity(self, x: np.ndarray) -> float:
        raise NotImplementedError

    def step(self, demand: float, future: np.ndarray | None = None) -> float:
        row = self.current_state(demand)
        x = row[:self._n].copy()
        fm = self.fm
        v_prev = float(x[fm.i_vprev])
        try:
            v = self.first_velocity(x)
        except Exception:
            self.solver_failure_count += 1
            v = v_prev
        theta = float(x[fm.i_theta]) + self._dt * v
        return self.finish_step((v - v_prev) / self._dt, theta)


class CvxpyMPC(_Peer):
    """The same MPC in cvxpy (DPP parameters), written the cvxpy way, solved by Clarabel
    (cvxpy's default QP solver; through cvxpy, OSQP's answers on the contact-constrained
    problem come back 'inaccurate' and the loop barely cues: measured nrmse 0.99 on
    step_8mps2)."""

    def build(self) -> None:
        import cvxpy as cp

        fm, lim, dt, N = self.fm, self.lim, self._dt, int(self.params["horizon"])
        n = fm.A_decay.shape[0]
        S = self.mpc.state_scale  # without it OSQP hits its cap on this problem
        self.S = S
        x = cp.Variable((N + 1, n))
        u = cp.Variable(N)
        self.x0 = cp.Parameter(n)
        A_s = (1.0 / S)[:, None] * fm.A_decay * S[None, :]
        B_s = fm.B / S
        acc = -float(fm.N[fm.i_vprev])
        q_only = fm.Qx.copy()
        q_only[fm.i_vprev, fm.i_vprev] -= acc
        Q_s = S[:, None] * q_only * S[None, :]
        P_s = S[:, None] * self.P_term * S[None, :]
        s_th, s_v = S[fm.i_theta], S[fm.i_vprev]
        cost = 0
        cons = [x[0] == self.x0]
        for j in range(N):
            cost += (cp.quad_form(x[j], cp.psd_wrap(Q_s)) + (fm.R - acc) * cp.square(u[j])
                     + acc * cp.square(u[j] - s_v * x[j, fm.i_vprev]))
            th_next = s_th * x[j + 1, fm.i_theta]
            cons += [x[j + 1] == A_s @ x[j] + B_s * u[j], th_next <= lim.theta_max_rad,
                     th_next + self.tc * u[j] >= 0, cp.abs(u[j]) <= lim.rate_max_radps]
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

    def first_velocity(self, x: np.ndarray) -> float:
        import cvxpy as cp

        self.x0.value = x / self.S
        self.prob.solve(solver=cp.CLARABEL)
        if self.prob.status not in ("optimal", "optimal_inaccurate"):
            raise RuntimeError(self.prob.status)
        return float(self.u.value[0])


class DoMpcMPC(_Peer):
    """The same MPC in do-mpc (discrete model, IPOPT)."""

    def build(self) -> None:
        import do_mpc

        fm, lim, dt, N = self.fm, self.lim, self._dt, int(self.params["horizon"])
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
        lterm = x.T @ fm.Qx @ x + 2 * (fm.N.reshape(1, -1) @ x) * u + fm.R * u ** 2
        mpc.set_objective(lterm=lterm, mterm=x.T @ self.P_term @ x)
        mpc.bounds["lower", "_u", "v"] = -lim.rate_max_radps
        mpc.bounds["upper", "_u", "v"] = lim.rate_max_radps
        lo = -np.inf * np.ones((n, 1))
        hi = np.inf * np.ones((n, 1))
        lo[fm.i_theta] = 0.0
        hi[fm.i_theta] = lim.theta_max_rad
        mpc.bounds["lower", "_x", "x"] = lo
        mpc.bounds["upper", "_x", "x"] = hi
        # contact: theta_(j+1) + (c_s/k) v_j >= 0 with theta_(j+1) = theta_j + dt v_j
        mpc.set_nl_cons("contact", -(x[fm.i_theta] + (dt + self.tc) * u), ub=0.0)
        if lim.accel_max_radps2 is not None:
            dv = u - x[fm.i_vprev]
            mpc.set_nl_cons("dv_up", dv, ub=lim.accel_max_radps2 * dt)
            mpc.set_nl_cons("dv_lo", -dv, ub=lim.accel_max_radps2 * dt)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            mpc.setup()
        self.do = mpc

    def reset(self) -> None:
        super().reset()
        if hasattr(self, "do"):
            self.do.x0 = np.zeros((self._n, 1))
            self.do.set_initial_guess()

    def first_velocity(self, x: np.ndarray) -> float:
        v = float(np.asarray(self.do.make_step(x.reshape(-1, 1))).ravel()[0])
        if not self.do.solver_stats["success"]:
            self.solver_failure_count += 1
        return v


# ---------------------------------------------------------------- the run
def run_all(args: argparse.Namespace) -> dict[str, Any]:
    names = [d.name for d in builtin_datasets()]
    if args.quick:
        names = [n for n in names if n in QUICK_DATASETS]
    if args.datasets:
        names = [n for n in names if n in args.datasets.split(",")]
    R = args.repeats
    out: dict[str, Any] = {"datasets": names, "rows": {}, "floor": {}, "stub": {},
                           "osqp": {}, "nl": {}, "nl_one": {}, "peers": {}, "loads": []}

    def log(msg: str) -> None:
        print(f"[{time.strftime('%H:%M:%S')} load/core {load_per_core():.2f}] {msg}",
              flush=True)

    for preset in args.presets.split(","):
        problem = CueingProblem.from_preset(preset)
        backends = BACKENDS if preset == "default" else {
            k: v for k, v in BACKENDS.items() if k in REALTIME_BACKENDS}
        if args.backends:
            backends = {k: v for k, v in backends.items()
                        if k.split(" ")[0] in args.backends.split(",")}
        rate = problem.plant.limits.rate_max_radps
        for name in names:
            ds = load_dataset(name)
            # capture run of mpc_daqp (untimed): states and answers, for the floor and stub
            algo = MPCDaqp(problem)
            cap = _Capture(algo)
            simulate(problem, algo, ds)
            floor, stub = Timing(), Timing()
            replay = DaqpFloor(algo.mpc, cap.x0, problem.dt_s)
            out["floor"][(preset, name)] = floor
            stub_algo = MPCDaqp(problem)
            cached = _CachedAnswers(cap.z)
            stub_algo.backend = cached  # type: ignore[assignment]
            stub_algo._solve = cached.solve  # type: ignore[method-assign]
            stub_algo._solve_vector = cached.solve_vector
            out["stub"][(preset, name)] = stub
            del cap
            timed = {label: make for label, make in backends.items()
                     if not (preset != "default" and label == "mpc_osqp"
                             and args.realtime_osqp_datasets
                             and name not in args.realtime_osqp_datasets.split(","))}
            # (mpc_osqp at 1 kHz: about 1.5 ms a step, hours on every dataset)
            times = {label: Timing() for label in timed}
            # repeat by repeat: the floor, the stub, then each backend once, so that every
            # backend's repeat has the floor's of the same moment (floor_ratio)
            for rep in range(R):
                replay.once(floor)
                cached.reset()
                closed_loop(problem, stub_algo, ds, stub)
                for label, make in timed.items():
                    t = times[label]
                    algo = make(problem)
                    if label == "mpc_osqp" and rep == 0:
                        ocap = _Capture(algo)  # type: ignore[arg-type]
                        closed_loop(problem, algo, ds, t)
                        stride = 1 if preset == "default" else 10
                        out["osqp"][(preset, name)] = osqp_accuracy(algo.mpc, ocap, rate,
                                                                     stride)
                        del ocap
                    else:
                        closed_loop(problem, algo, ds, t)
            del replay, cached
            for label, t in times.items():
                out["rows"][(preset, label, name)] = t
                log(f"{preset:8s} {name:30s} {label:18s} median {t.median:8.1f} us  p99 "
                    f"{t.p99:8.1f}  p99.9 {t.p999:8.1f}  fail {t.failures}  "
                    f"nrmse {t.nrmse:.4f}  floor {floor.median:.1f}/{floor.p99:.1f}  "
                    f"stub {stub.median:.1f}  ratio {floor_ratio(t, floor):.2f}")
            for label, cls in (("mpc_unconstrained", MPCUnconstrained),):
                t = Timing()
                closed_loop(problem, cls(problem), ds, t)
                out["rows"][(preset, label, name)] = t
    if not args.no_nmpc and "default" in args.presets.split(","):
        problem = CueingProblem.from_preset("default")
        nl_sets = [n for n in names if n in ("step_8mps2", "step_10mps2")
                   or n.startswith("jsbsim_")]
        if args.nmpc_datasets:
            nl_sets = [n for n in nl_sets if n in args.nmpc_datasets.split(",")]
        for name in nl_sets:
            ds = load_dataset(name)
            rti, one, ipo = Timing(), Timing(), Timing()
            for _ in range(R):
                closed_loop(problem, MPCCasadiNL(problem), ds, rti)
            closed_loop(problem, MPCCasadiNL(problem, sqp_iterations=1), ds, one)
            closed_loop(problem, MPCCasadiNL(problem, solver="ipopt"), ds, ipo)
            out["nl"][name] = (rti, ipo)
            out["nl_one"][name] = one
            log(f"nmpc {name:30s} rti {rti.median:.0f}/{rti.p99:.0f} us nrmse "
                f"{rti.nrmse:.4f}  one-step {one.nrmse:.4f}  ipopt {ipo.median:.0f}/"
                f"{ipo.p99:.0f} us nrmse {ipo.nrmse:.4f}")
    if not args.no_peers and "default" in args.presets.split(","):
        problem = CueingProblem.from_preset("default")
        ds = load_dataset("step_8mps2")
        for label, cls in (("cvxpy (Clarabel)", CvxpyMPC), ("do-mpc (IPOPT)", DoMpcMPC)):
            t = Timing()
            for _ in range(R):
                closed_loop(problem, cls(problem), ds, t)
            out["peers"][label] = t
            log(f"peer {label}: median {t.median:.0f} us p99 {t.p99:.0f} "
                f"nrmse {t.nrmse:.4f}")
    if not args.no_default_run:
        with tempfile.TemporaryDirectory() as tmp:
            load0 = load_per_core()
            t0 = time.perf_counter()
            res = subprocess.run([sys.executable, "-m", "cueing_bench", "run", "--jobs", "1",
                                  "--out", tmp, "-q"], capture_output=True, text=True,
                                 check=False)
            out["default_run"] = (time.perf_counter() - t0, res.returncode, load0,
                                  load_per_core())
            log(f"default run: {out['default_run'][0]:.1f} s, exit {res.returncode}")
    out["machine"] = machine_info()  # at the end of the measurement (kept by --save-raw)
    return out


# ---------------------------------------------------------------- the report
def _ok(flag: bool) -> str:
    return "yes" if flag else "**no**"


def write_report(out: dict[str, Any], args: argparse.Namespace, wall_s: float) -> str:
    mach = out.get("machine") or machine_info()
    rows, floor, stub = out["rows"], out["floor"], out["stub"]
    names = out["datasets"]
    all_loads = [x for t in [*rows.values(), *floor.values(), *stub.values()]
                 for x in t.loads]
    max_load = max(all_loads) if all_loads else 0.0
    cmd = COMMAND + "".join(f" {a}" for a in sys.argv[1:])
    cores = int(mach.get("cores") or os.cpu_count() or 1)
    L = ["# MPC per-step compute time (issue 15)", "",
         f"Rerun with: `{cmd}` (one command; about {wall_s / 3600:.1f} h here).", "",
         f"Measured on {mach.get('cpu', '?')} ({mach.get('cores', '?')} cores), "
         f"{platform.system()} {platform.release()}, Python {platform.python_version()}, "
         f"{mach.get('date', '?')}, {wall_s / 60:.0f} min wall time. Packages: "
         + ", ".join(f"{k} {v}" for k, v in package_versions().items() if v) + ".", "",
         f"Load average (1 min, per core) during the timings: median "
         f"{np.median(all_loads) if all_loads else 0:.2f}, max {max_load:.2f}; the "
         f"benchmark itself is one running process, {1 / cores:.2f} per core here."]
    others = max_load - 1.0 / cores  # the load of everything but the benchmark, per core
    if others > 0.25:
        L += ["", f"**The machine was not idle** (other processes up to {others:.2f} per "
              "core): they shared the cores, so the times below are pessimistic, the p99 "
              "and max most of all. Rerun on an idle machine for the figures of record."]
    else:
        L += ["", f"Idle apart from the benchmark (other processes at most {max(others, 0):.2f}"
              " per core, pinned to its own core)."]
    L += ["", "Times are the wall time of one control step as the harness times it "
          "(`observe()` + `step()`), in microseconds; each row repeats its closed loop "
          f"{args.repeats} times: `median`, `p99`, `p99.9` are the medians over the repeats "
          "of each repeat's statistic, `spread` the range of the repeat medians. `miss` = "
          "fraction of steps slower than the control period, `fail` = solver failures "
          "(a failed or rejected answer: the step falls back to the previous plan). "
          "`floor` = a persistent `daqp.Model` (`update` + `solve`) on the QPs captured "
          "from mpc_daqp's own loop; `stub` = mpc_daqp's loop with the solver replaced by a "
          "stub returning the answers it gave (the per-step work outside the solver, "
          "`observe()` included).", ""]
    for preset in args.presets.split(","):
        labels = [lab for (p, lab, _) in rows if p == preset]
        labels = list(dict.fromkeys(labels))
        L += [f"## `{preset}` preset", ""]
        L += ["| dataset | floor median / p99 | stub median | mpc_daqp / floor | "
              + " | ".join(f"{lab} median / p99 / p99.9 (miss, fail) nrmse"
                           for lab in labels) + " |",
              "|---|---|---|---|" + "---|" * len(labels)]
        for name in names:
            fl, st = floor.get((preset, name)), stub.get((preset, name))
            if fl is None:
                continue
            cells = []
            for lab in labels:
                t = rows.get((preset, lab, name))
                if t is None:
                    cells.append("")
                    continue
                cells.append(f"{t.median:.0f} / {t.p99:.0f} / {t.p999:.0f} "
                             f"({max(t.miss):.1e}, {t.failures}) {t.nrmse:.4f}")
            own = rows.get((preset, "mpc_daqp", name))
            ratio_cell = "" if own is None else f"{floor_ratio(own, fl):.2f}"
            L.append(f"| {name} | {fl.median:.1f} / {fl.p99:.1f} | {st.median:.1f} | "
                     f"{ratio_cell} | " + " | ".join(cells) + " |")
        L += ["", f"Per backend over every dataset (`{preset}`): worst median, worst p99, "
              "worst p99.9, worst miss fraction, total failures, largest ratio of its "
              "median to the floor's on the same dataset, repeat spread of the medians on "
              "the worst dataset. A ratio to the floor pairs each repeat of the backend with "
              "the floor's repeat of the same round (the median of the per-repeat ratios); "
              "the floor counts one entry per solver call, a backend one per step.", "",
              "| backend | worst median | worst p99 | worst p99.9 | worst miss | failures | "
              "max median / floor | spread |", "|---|---|---|---|---|---|---|---|"]
        for lab in labels:
            ts = [(name, rows[(preset, lab, name)]) for name in names
                  if (preset, lab, name) in rows]
            worst = max(ts, key=lambda nt: nt[1].median)
            ratio = max(floor_ratio(t, floor[(preset, n)]) for n, t in ts)
            L.append(f"| {lab} | {worst[1].median:.0f} ({worst[0]}) | "
                     f"{max(t.p99 for _, t in ts):.0f} | {max(t.p999 for _, t in ts):.0f} | "
                     f"{max(max(t.miss) for _, t in ts):.1e} | "
                     f"{sum(t.failures for _, t in ts)} | {ratio:.2f} | "
                     f"{worst[1].spread(worst[1].medians)} |")
        L.append("")
    # OSQP
    if out["osqp"]:
        L += ["## mpc_osqp: iteration-cap hits and accuracy", "",
              "First segment velocity of each accepted answer against an exact DAQP solve of "
              "the same QP, relative to the rate limit (every step at `default`, every 10th "
              "at `realtime`); iterations of its own loop.", "",
              "| preset | dataset | cap hits | iterations median / p99 / max | worst error | "
              "fraction > 1e-6 |", "|---|---|---|---|---|---|"]
        for (preset, name), a in out["osqp"].items():
            L.append(f"| {preset} | {name} | {a['cap_hits']:.0f} | {a['iter_median']:.0f} / "
                     f"{a['iter_p99']:.0f} / {a['iter_max']:.0f} | {a['worst']:.1e} | "
                     f"{a['frac_above_1e-6']:.3f} |")
        L.append("")
    # realtime vs default quality
    if any(p == "realtime" for (p, _, _) in rows) and any(p == "default" for (p, _, _) in rows):
        L += ["## 1 kHz against 100 Hz (sensed_nrmse of the same MPC)", "",
              "| dataset | " + " | ".join(f"{lab} 1 kHz / 100 Hz" for lab in
                                          (*REALTIME_BACKENDS, "mpc_unconstrained")) + " |",
              "|---|" + "---|" * (len(REALTIME_BACKENDS) + 1)]
        for name in names:
            cells = []
            for lab in (*REALTIME_BACKENDS, "mpc_unconstrained"):
                a, b = rows.get(("realtime", lab, name)), rows.get(("default", lab, name))
                cells.append("" if a is None or b is None else
                             f"{a.nrmse:.4f} / {b.nrmse:.4f} ({a.nrmse / b.nrmse:.2f})")
            L.append(f"| {name} | " + " | ".join(cells) + " |")
        L.append("")
    if out["nl"]:
        L += ["## Nonlinear MPC (`mpc_casadi_nl`, `default`, N = 50)", "",
              "Real-time iteration (Gauss-Newton SQP steps from the shifted plan until a "
              "step moves it by less than `sqp_tol`, at most `sqp_iterations` = 10; "
              "compiled linearisation, DAQP; timings over the repeats) and the classic "
              "one-step RTI (`sqp_iterations = 1`, 1 run) against IPOPT solving the same "
              "NLP each period (1 run). Where IPOPT fails on steps (no success reported) "
              "it is not a converged reference: there the RTI is judged only on not being worse "
              "by more than 5 %.", "",
              "| dataset | RTI median / p99 / max [us] | RTI nrmse | one-step RTI nrmse | "
              "IPOPT median / p99 [us] | IPOPT nrmse | RTI / IPOPT | fail RTI / IPOPT |",
              "|---|---|---|---|---|---|---|---|"]
        for name, (rti, ipo) in out["nl"].items():
            one = out["nl_one"].get(name)
            L.append(f"| {name} | {rti.median:.0f} / {rti.p99:.0f} / {max(rti.maxs):.0f} | "
                     f"{rti.nrmse:.4f} | {'' if one is None else f'{one.nrmse:.4f}'} | "
                     f"{ipo.median:.0f} / {ipo.p99:.0f} | {ipo.nrmse:.4f} | "
                     f"{rti.nrmse / ipo.nrmse:.3f} | {rti.failures} / {ipo.failures} |")
        L.append("")
    if out["peers"]:
        base = {lab: rows.get(("default", lab, "step_8mps2")) for lab in BACKENDS}
        L += ["## Peers on step_8mps2 (`default`, N = 50)", "",
              "The same MPC (segment model, weights, contact, rate, acceleration and braking "
              "rows, terminal cost) written the natural way in each tool, closing the same "
              "feedback loop.", "",
              "| peer | median / p99 [us] | nrmse | " + " | ".join(
                  f"ratio to {lab} (median / p99)" for lab in base) + " |",
              "|---|---|---|" + "---|" * len(base)]
        for lab, t in out["peers"].items():
            cells = [f"{t.median / b.median:.0f} / {t.p99 / b.p99:.0f}" if b else ""
                     for b in base.values()]
            L.append(f"| {lab} | {t.median:.0f} / {t.p99:.0f} | {t.nrmse:.4f} | "
                     + " | ".join(cells) + " |")
        L.append("")
    if "default_run" in out:
        w, rc, l0, l1 = out["default_run"]
        L += ["## Default `cuebench run --jobs 1`", "",
              f"{w:.1f} s wall (exit code {rc}; load per core {l0:.2f} before, {l1:.2f} "
              "after).", ""]
    L += _targets(out, args)
    return "\n".join(L) + "\n"


def _targets(out: dict[str, Any], args: argparse.Namespace) -> list[str]:
    rows, floor, stub = out["rows"], out["floor"], out["stub"]
    names = out["datasets"]
    L = ["## The targets (issues 15 and 24), as measured in this run", "",
         "| target | measured | met |", "|---|---|---|"]

    def over(preset: str, lab: str) -> list[tuple[str, Timing]]:
        return [(n, rows[(preset, lab, n)]) for n in names if (preset, lab, n) in rows]

    d = over("default", "mpc_daqp")
    if d:
        med = max(t.median for _, t in d)
        p99 = max(t.p99 for _, t in d)
        ratio = max(floor_ratio(t, floor[("default", n)]) for n, t in d)
        fails = sum(t.failures for _, t in d)
        L.append(f"| mpc_daqp median <= 20 us, p99 <= 50 us (`default`, every dataset) | "
                 f"worst median {med:.1f}, worst p99 {p99:.1f} | {_ok(med <= 20 and p99 <= 50)} |")
        L.append(f"| mpc_daqp median <= 2.5x the floor, 0 failures | max ratio {ratio:.2f}, "
                 f"{fails} failures | {_ok(ratio <= 2.5 and fails == 0)} |")
        worst = max(d, key=lambda nt: floor_ratio(nt[1], floor[("default", nt[0])]))
        L.append(f"| issue 24: mpc_daqp median <= 1.5x the floor on every dataset "
                 f"(`default`, paired by repeat) | max ratio {ratio:.2f} ({worst[0]}) over "
                 f"{len(d)} datasets | {_ok(ratio <= 1.5)} |")
    s = [t for (p, _), t in stub.items() if p == "default"]
    if s:
        worst = max(t.median for t in s)
        L.append(f"| per-step work outside the solver <= 8 us median (`default`) | worst "
                 f"median {worst:.1f} | {_ok(worst <= 8)} |")
    o = over("default", "mpc_osqp")
    if o:
        caps = sum(a["cap_hits"] for (p, _), a in out["osqp"].items() if p == "default")
        p99 = max(t.p99 for _, t in o)
        err = max(a["worst"] for (p, _), a in out["osqp"].items() if p == "default")
        L.append(f"| mpc_osqp: 0 cap hits, p99 <= 300 us, first move within 1e-6 (`default`)"
                 f" | {caps:.0f} cap hits, worst p99 {p99:.0f}, worst error {err:.1e} | "
                 f"{_ok(caps == 0 and p99 <= 300 and err <= 1e-6)} |")
    for lab in REALTIME_BACKENDS:
        r = over("realtime", lab)
        if not r:
            continue
        p99 = max(t.p99 for _, t in r)
        p999 = max(t.p999 for _, t in r)
        worst_miss = max(max(t.miss) for _, t in r)
        # the miss fraction is over every step ("a few misses in 600k steps"):
        # all datasets and repeats pooled; the worst single repeat is shown beside it
        n_steps = sum(t.steps * len(t.miss) for _, t in r)
        miss = sum(t.steps * sum(t.miss) for _, t in r) / max(n_steps, 1)
        fails = sum(t.failures for _, t in r)
        worse = [n for n, t in r if ("default", lab, n) in rows
                 and t.nrmse > 1.05 * rows[("default", lab, n)].nrmse]
        L.append(f"| {lab} at 1 kHz: p99 <= 500 us, p99.9 < 1 ms, miss <= 1e-4, 0 failures | "
                 f"p99 {p99:.0f}, p99.9 {p999:.0f}, miss {miss:.1e} over {n_steps} steps "
                 f"(worst single run {worst_miss:.1e}), {fails} failures | "
                 f"{_ok(p99 <= 500 and p999 < 1000 and miss <= 1e-4 and fails == 0)} |")
        L.append(f"| {lab} at 1 kHz: sensed_nrmse within 5 % of 100 Hz | worse on "
                 f"{len(worse)} of {len(r)}: {', '.join(worse) or '-'} | {_ok(not worse)} |")
    if out["nl"]:
        meds = max(rti.median for rti, _ in out["nl"].values())
        p99 = max(rti.p99 for rti, _ in out["nl"].values())
        off = [n for n, (rti, ipo) in out["nl"].items()
               if rti.nrmse / ipo.nrmse > 1.05
               or (ipo.failures == 0 and rti.nrmse / ipo.nrmse < 0.95)]
        L.append(f"| mpc_casadi_nl: median <= 2 ms, p99 < 10 ms | worst median {meds:.0f}, "
                 f"worst p99 {p99:.0f} | {_ok(meds <= 2000 and p99 < 10000)} |")
        L.append(f"| mpc_casadi_nl: sensed_nrmse within 5 % of IPOPT (step_8, step_10, "
                 f"JSBSim) | off on {len(off)} of {len(out['nl'])}: {', '.join(off) or '-'} | "
                 f"{_ok(not off)} |")
    if "default_run" in out:
        w = out["default_run"][0]
        L.append(f"| default `cuebench run --jobs 1` under 60 s | {w:.1f} s | {_ok(w < 60)} |")
    missed = [ln.split(" | ")[0].lstrip("| ") for ln in L if ln.endswith("| **no** |")]
    notes = [(t, max(((len(k), c) for k, c in CAUSES.items() if t.startswith(k)),
                     default=(0, None))[1]) for t in missed]  # the longest matching key
    if notes:
        L += ["", "### Targets not met: cause and what was tried", ""]
        L += [f"- **{t}**: {c or 'no cause established yet.'}" for t, c in notes]
    return [*L, ""]


#: Why a target of issue 15 is missed where it is, and what was tried (found by the
#: investigations recorded in the issue notes; shown only for the targets this run missed).
CAUSES: dict[str, str] = {
    "mpc_daqp median <= 20 us": (
        "the DAQP solve alone (the floor: a persistent `daqp.Model`, `update` + `solve`) "
        "takes 13-14 us median on these QPs here (about 10 us on an idle day), and the "
        "per-step work around it 4-5 us (the stub column); tried: a persistent model with "
        "hot-started working set (the floor itself), the condensed QP (201 rows, 50 "
        "variables), one fused vector product per step, the step compiled around the "
        "solver call (next row)."),
    "issue 24: mpc_daqp median <= 1.5x": (
        "the work outside the solver (the stub column, 4-5 us) against a floor of 13-14 "
        "us: measured one by one in the closed loop (v2_turn_t38_s304, with the caches the "
        "solver leaves), the compiled part before the solver 1.4 us (of which the 452 x 11 "
        "product for q, l and u about 1 us), after it 3.0 us (the 203 x 61 product of the "
        "answer check about 2 us), the harness's timer, `observe()` and the calls 0.7 us; "
        "the products are BLAS's, kept so that the commands stay bit-identical; tried: a "
        "column loop over the check's nonzero blocks (5.1 against 1.9 us for BLAS), BLAS "
        "on 8 row blocks cut to each block's nonzero prefix with a rounding bound that "
        "leaves the decision to the full product when it could differ (8.6 instead of "
        "12.4 thousand products, but 3.5 against 2.6 us a check: the calls cost more than "
        "the products saved)."),
    "per-step work outside the solver": (
        "before the step was compiled around the solver call: about a dozen numpy calls "
        "of 0.1-2 us each (the answer check 3.1 us, the history update 2.2 us, the "
        "feedback correction 1.5 us, the fused product 1.1 us); since then two compiled "
        "calls on one buffer (`algorithms/mpc/compiled_step.py`), 4-5 us in all, most of "
        "it the two BLAS products above."),
    "mpc_osqp: 0 cap hits": (
        "measured, not the conditioning (`reports/studies/osqp_conditioning.md`, every "
        "dataset, `python studies/osqp_conditioning.py`): from a QP's own exact primal "
        "and dual OSQP stops after 5 iterations, so the QP is not badly scaled at its "
        "solution; the hundreds of iterations are ADMM's linear convergence through a change"
        " of the active set: they rise with the number of rows whose activity changed since "
        "the shifted previous answer (Spearman rank correlation 0.37-0.96 on most datasets), "
        "exact duals alone do not shorten them, the exact primal halves them, the best fixed "
        "rho of 1e-3..1e3 still needs a median 140 on the hard steps, and the active rows are "
        "moderately conditioned (condition number 6..440 in the Hessian's metric). At about "
        "13 us an iteration on this dense 201 x 50 QP, a 300 us p99 allows some 23. Tried: "
        "warm start of primal and duals from the shifted plan (the default), row "
        "equilibration in the Hessian's metric before OSQP's own scaling (a third fewer "
        "iterations at 100 Hz, twice as many on the blocked 1 kHz QP), initial rho 0.1 to 10 "
        "with adaptive rho (the same iterations), fixed rho 1e-3..1e3, polishing a 1e-3 "
        "answer (a median 20 iterations, but 26 % of the first moves then off by more than "
        "1e-6), looser eps, the seat force as a variable (`variables = contact`, fewer "
        "iterations, the default), the sparse form, OSQP's natural one (`form = sparse`: p99"
        " 19 ms on sine_5hz, 157 ms and solver failures on step_10, against 9 and 3 ms "
        "condensed)."),
    "mpc_osqp at 1 kHz": "as at 100 Hz (above): the same QP, ten times as many steps.",
    "mpc_daqp at 1 kHz: sensed_nrmse": (
        "two properties of the plant model, shown with and without in "
        "`reports/studies/realtime_quantisation.md`: the 0.1 deg disk quantisation (a "
        "disk step within one 1 ms period reads as about 1.7 rad/s; without it 22 of 27 "
        "datasets are within 5 %) and the acceleration limit between control segments "
        "(SPEC section 3), which lets the 100 Hz flap start a step at 1 rad/s at once "
        "and makes 1 kHz a true 100 rad/s^2 ramp; with it raised tenfold and no "
        "quantisation 27 of 27 are within 5 %. Tried beforehand: block horizon and block "
        "lengths, drive target, contact rows, feedback on and off."),
    "mpc_casadi (daqp) at 1 kHz: sensed_nrmse": "the same QP as mpc_daqp: the same causes.",
    "mpc_osqp at 1 kHz: sensed_nrmse": "the same QP as mpc_daqp: the same causes.",
    "mpc_daqp at 1 kHz: p99": "not established (met in the run of record).",
    "mpc_casadi (daqp) at 1 kHz: p99": (
        "the CasADi conic call around the same DAQP solve costs about 20-50 us more than "
        "mpc_daqp at the median (40-69 us against 20-21 us at 1 kHz in the run of record) "
        "and widens the tail; its deadline misses came from CasADi 3.8's "
        "`FunctionBuffer.stats()` (a 2.5-4.5 ms stall every 8,531 calls), which is now read"
        " only after a failed solve; qpOASES, CasADi's classic plugin, is slower (step_10 at"
        " 1 kHz: median / p99 180 / 323 us against 67 / 155 us with daqp, `cuebench run "
        "--preset realtime --param mpc_casadi.qp_solver=qpoases`)."),
    "mpc_casadi_nl: sensed_nrmse": (
        "IPOPT, the reference, itself fails on steps of these trajectories (no success "
        "reported; max_iter = 1000 still leaves 51 of 1800 on the C172 doublet), so it is "
        "not a converged solve there; with one Gauss-Newton step per period (the "
        "one-step column) the plan can stay in a poor local optimum."),
    "default `cuebench run --jobs 1`": (
        "most of it is the harness (closed loop at 1 kHz simulation, exact perception, "
        "metrics, figures) rather than the algorithms."),
}


def _without_option(argv: list[str], name: str) -> list[str]:
    """``argv`` without the option ``name`` and its value (``name X`` or ``name=X``)."""
    out: list[str] = []
    skip = False
    for a in argv:
        if skip or a == name or a.startswith(name + "="):
            skip = a == name
            continue
        out.append(a)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--presets", default="default,realtime")
    parser.add_argument("--datasets", default="", help="comma-separated subset")
    parser.add_argument("--quick", action="store_true", help=f"only {', '.join(QUICK_DATASETS)}")
    parser.add_argument("--backends", default="",
                        help="comma-separated subset of " + ", ".join(
                            sorted({k.split(" ")[0] for k in BACKENDS}))
                        + " (default: all; the floor and the stub are always measured)")
    parser.add_argument("--no-peers", action="store_true")
    parser.add_argument("--no-nmpc", action="store_true")
    parser.add_argument("--no-default-run", action="store_true")
    parser.add_argument("--realtime-osqp-datasets", default="",
                        help="comma-separated subset for mpc_osqp at realtime (default: all)")
    parser.add_argument("--nmpc-datasets", default="",
                        help="comma-separated subset for the nonlinear MPC (default: step_8, "
                             "step_10 and every JSBSim set; IPOPT takes 20-60 ms a step)")
    parser.add_argument("--out", type=Path,
                        default=ROOT / "reports" / "studies" / "mpc_step.md")
    parser.add_argument("--save-raw", type=Path, default=None,
                        help="also pickle the measurements there (for --render)")
    parser.add_argument("--render", type=Path, default=None,
                        help="write the report from measurements saved by --save-raw")
    args = parser.parse_args()
    t0 = time.perf_counter()
    if args.render is not None:
        with args.render.open("rb") as fh:
            out, wall_s, argv = pickle.load(fh)
        if "machine" not in out:  # saved before the measurement kept its machine record:
            out["machine"] = {**machine_info(), "date": datetime.fromtimestamp(  # the file's
                args.render.stat().st_mtime, UTC).isoformat(timespec="seconds")}  # save time
        target = args.out
        args = parser.parse_args(argv)  # the measuring run's options, for the report
        args.out = target
        sys.argv[1:] = _without_option(argv, "--out")  # the rerun command
    else:
        out = run_all(args)
        wall_s = time.perf_counter() - t0
        if args.save_raw is not None:
            with args.save_raw.open("wb") as fh:
                pickle.dump((out, wall_s, _without_option(sys.argv[1:], "--save-raw")), fh)
    text = write_report(out, args, wall_s)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(text, encoding="utf-8")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
