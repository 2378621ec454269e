"""Nonlinear MPC cueing through CasADi: contact loss and the cam map in the model.

The prediction keeps what the linear MPC leaves out (SPEC section 5):

- the contact-loss floor of the seat force, ``F = max(0, r (k theta + c_s v))``, smoothed
  (see ``contact_smoothing_N``), so the plan never counts on a force the seat cannot
  make and may still retract faster than the cushion follows;
- the cam map: the decision of period ``j`` is the cam-disk target ``s_j`` (a fraction
  of the disk travel) and the flap angle is the design view's cam of it.

The flap moves linearly over each period as the servo moves it (the ``segment`` model
of :mod:`cueing_bench.algorithms.mpc.model`): the seat force is affine in time between its
(floored) end values and the perception states are discretised exactly for it
(first-order hold); the demand is held within a period and, with ``decay``, decays by
``exp(-gamma dt)`` from period to period. Stage cost ``Q e^2 + r1 theta^2 + r2 v^2 + R
((v - v_prev)/dt)^2`` and the terminal cost of the linear MPC (the DARE of the segment
model), so that both agree wherever the seat stays in contact. Constraints: the segment
rate and its change per period (the plant's limits) and the terminal braking row; the
angle limits are the disk travel ``0 <= s <= 1``.

Solvers (parameter ``solver``):

- ``rti`` (default): real-time iteration. Each period starts from the previous plan
  shifted by one period and takes Gauss-Newton SQP steps: the residuals (whose squares
  are the cost) and the constraints are linearised there by a CasADi function (generated
  C code compiled at setup when a C compiler is found, CasADi's interpreter otherwise)
  and the QP is solved by DAQP. A further step follows only while the last one moved the
  plan by more than ``sqp_tol``, up to ``sqp_iterations`` (default 10): most periods take
  one or two steps, and the cap bounds the worst period within the control period
  (``reports/studies/mpc_step.md``, the nonlinear MPC's rows). With ``sqp_iterations =
  1`` (the classic one-step RTI) the plan can stay in a poor local optimum of this
  nonconvex problem for seconds: on the 737 rudder kick, where the heave demand is
  negative and the seat can only push, one step per period settles on a lifted flap that
  more steps leave (``reports/studies/mpc_variants.md``).
- ``ipopt``: the same NLP solved to convergence by IPOPT each period (warm-started): the
  reference the real-time iteration is measured against, not real time.

With a preload (SPEC 11.6, the flight presets' 4 deg) the model runs around the neutral
angle like the linear MPCs: the perception states see the force's deviation from the
static load at neutral, ``r1`` weighs the distance from neutral, the plan starts there;
the contact floor stays where the cushion really leaves the seat (theta = 0). At
neutral 0 the model is the one written around theta = 0, bit for bit.

The internal state (perception states, flap angle, last segment velocity) takes the
drive's position feedback (SPEC 11.1) like the linear MPCs: the last measured segment
replaces the one the model assumed, and the periods since are replayed.
"""

from __future__ import annotations

import hashlib
import math
import os
import shutil
import subprocess
import tempfile
from typing import Any, ClassVar

import casadi
import daqp
import numpy as np
from cueing_bench.algorithms.design import (
    DESIGN_DEFAULTS,
    DESIGN_TUNABLE,
    read_design_params,
    sustained_hz,
)
from cueing_bench.algorithms.mpc.backend import quiet_c_stdout
from cueing_bench.algorithms.mpc.linear import LinearMPC
from cueing_bench.algorithms.mpc.model import flap_model, terminal_lqr
from cueing_bench.errors import ConfigError
from cueing_bench.model.exact import foh_blocks
from cueing_bench.model.history import HISTORY_PERIODS, FeedbackHistory
from cueing_bench.sim.algorithm import CueingAlgorithm, Tunable
from numpy.typing import NDArray

__all__ = ["MPCCasadiNL"]

Array = NDArray[np.float64]
_SOLVERS = ("rti", "ipopt")
_PREDICTIONS = ("decay", "hold", "preview")


#: where compiled linearisations are kept between runs (keyed by their C source)
CACHE_DIR = os.path.join(tempfile.gettempdir(), "cueing-bench-nmpc")
_CFLAGS = ("-O2", "-fPIC", "-shared")


def _compile(fn: casadi.Function) -> tuple[casadi.Function, bool]:
    """Generate C code for ``fn``, compile it with the system C compiler (once per
    distinct source: the library is cached in :data:`CACHE_DIR`) and load it; the
    interpreted function when no compiler is found or compiling fails."""
    cc = shutil.which("gcc") or shutil.which("cc") or shutil.which("clang")
    if cc is None:
        return fn, False
    name = fn.name()
    with tempfile.TemporaryDirectory(prefix="cuebench_nmpc_") as tmp:
        gen = casadi.CodeGenerator(f"{name}.c", {"with_header": False})
        gen.add(fn)
        cwd = os.getcwd()
        try:
            os.chdir(tmp)
            gen.generate()
        finally:
            os.chdir(cwd)
        c_file = os.path.join(tmp, f"{name}.c")
        with open(c_file, "rb") as fh:
            digest = hashlib.sha256(fh.read() + " ".join(_CFLAGS).encode()).hexdigest()[:20]
        os.makedirs(CACHE_DIR, exist_ok=True)
        so_file = os.path.join(CACHE_DIR, f"{name}_{digest}.so")
        if not os.path.exists(so_file):
            part = f"{so_file}.{os.getpid()}.part"
            res = subprocess.run([cc, *_CFLAGS, c_file, "-o", part], capture_output=True,
                                 text=True, check=False)
            if res.returncode != 0:
                return fn, False
            os.replace(part, so_file)  # atomic: parallel setups never load a partial file
    return casadi.external(name, so_file), True


class MPCCasadiNL(CueingAlgorithm):
    """Nonlinear MPC (contact loss, cam map) with real-time iteration or IPOPT.

    Parameters
    ----------
    horizon : int
        Prediction horizon N [control periods], default 50.
    prediction : str
        ``decay`` (default), ``hold`` or ``preview`` (the dataset's future demand: an
        offline upper bound).
    solver : str
        ``rti`` (default: Gauss-Newton SQP steps from the shifted plan, QP by DAQP) or
        ``ipopt`` (converged each period: the reference, not real time).
    sqp_iterations : int
        Most Gauss-Newton SQP steps per period of ``rti`` (default 10; 1 is the classic
        one-step real-time iteration); a further one follows only while a step moves the
        plan by more than ``sqp_tol``.
    sqp_tol : float
        Largest change of the plan [fraction of the disk travel] after which no further
        step is taken (default 1e-3).
    compile : bool
        Compile the RTI linearisation to C at setup when a C compiler is found (default
        True; slow the first time for a given problem and horizon, then taken from
        the cache :data:`CACHE_DIR`); otherwise CasADi interprets it (slower).
    contact_smoothing_N : float
        Width ``w`` [N] of the smoothing of the contact-loss floor, ``(g + sqrt(g^2 +
        w^2)) / 2`` with ``g = F + 5 w`` (default 0.5): the kink sits just on the lift-off
        side, so that a seat at rest is in the model's contact regime (slope 0.99; a
        kink centred at 0 halves the predicted force of a flap leaving rest and made the
        onset of every step cue wrong: thesis_step 0.018 with w = 5 N centred, 0.0061 with
        this). The state estimate uses the same function, so the rest force ``g(0)`` of
        about 5 w is a steady state of the model, which the perception's zero at DC makes
        invisible.
    max_iter : int
        IPOPT iteration cap (default 100); hitting it is a solver failure.
    Q, r1, r2, R, Q_sus : float
        Cost weights as for ``lqr`` (``Q_sus`` on the sustained force error, SPEC 12.4).
    gamma_radps : float or None
        Shaping-filter break frequency [rad/s]; None = the problem's.
    pade_order : int or None
        Pade order of the perception delay; None = the problem's.
    feedback : bool
        Take the drive's position feedback as the initial flap state (default True).
    """

    #: slow (IPOPT) and judged at 100 Hz only: runs when named
    in_default_run: ClassVar[bool] = False

    defaults: ClassVar[dict[str, Any]] = {
        "horizon": 50,
        "prediction": "decay",
        "solver": "rti",
        "sqp_iterations": 10,
        "sqp_tol": 1e-3,
        "compile": True,
        "contact_smoothing_N": 0.5,
        "max_iter": 100,
        "feedback": True,
        **DESIGN_DEFAULTS,
    }
    #: the same weight ranges as the lqr and the linear MPCs
    tunable: ClassVar[dict[str, Tunable]] = dict(DESIGN_TUNABLE)
    #: SPEC 12.6, at 1 kHz: the linear MPC's tuned weights, the same cost (stage and
    #: terminal) that this model keeps where the seat stays in contact; not tuned itself
    #: (a step of 0.5-5 ms at a 1 ms period: the same 16-trial budget would take hours)
    preset_defaults: ClassVar[dict[str, dict[str, Any]]] = {
        p: dict(v) for p, v in LinearMPC.preset_defaults.items()}
    preset_defaults_source: ClassVar[dict[str, str]] = {
        p: f"mpc_daqp's, the same cost; {v.removeprefix('tuned: ')}"
        for p, v in LinearMPC.preset_defaults_source.items()}

    # ------------------------------------------------------------------ offline
    def setup(self) -> None:
        name = self.algorithm_name()
        N = self.params["horizon"]
        if isinstance(N, bool) or not (isinstance(N, int) and N >= 2):
            raise ConfigError(f"{name}: parameter horizon must be an integer >= 2, got {N!r}")
        for key, allowed in (("prediction", _PREDICTIONS), ("solver", _SOLVERS)):
            if self.params[key] not in allowed:
                raise ConfigError(f"{name}: parameter {key} must be one of "
                                  f"{', '.join(allowed)}, got {self.params[key]!r}")
        self._feedback = self._param_bool("feedback")
        width = self._param_float("contact_smoothing_N", strictly_positive=True)
        dp = read_design_params(self)
        prob = self.problem
        dt = prob.dt_s
        lead = prob.command_lead_s
        self._m = math.floor(lead / dt + 1e-9)
        self._tau = lead - self._m * dt
        if self._m > N - 1:
            raise ConfigError(f"{name}: horizon {N} is shorter than the command lead")
        c = prob.plant.cushion
        lim = prob.plant.limits
        self._rk = c.lever_m_per_rad * c.stiffness_Npm
        self._rc = c.lever_m_per_rad * c.damping_Nspm
        self._mass = c.mass_kg
        model = prob.design_model(gamma_radps=dp["gamma"], pade_order=dp["pade_order"],
                                  sustained_hz=sustained_hz(dp))
        npc = model.n_perception
        # the sustained-force state (SPEC 12.4), the last perception state, when Q_sus > 0
        e_sus = np.zeros(npc)
        if model.i_sustained is not None:
            e_sus[model.i_sustained] = 1.0
        Ap = model.A[:npc, :npc]
        Bp = model.A[:npc, [model.i_theta]] / self._rk  # the force input
        Cp = model.C_z[0, :npc]
        self._Phi, self._G0, self._G1 = foh_blocks(Ap, Bp, dt)
        self._Cp = Cp
        self._width = width
        # perception states at rest under the model's rest force soft(0) (the floor's
        # smoothing), so that a retracted seat is a steady state of the model
        f_rest = self._soft(0.0)
        # the preload (SPEC 11.6): forces are deviations from the static load at the
        # neutral angle, the theta weight is on the distance from it; the contact floor
        # stays where the cushion really leaves the seat (theta = 0). At neutral 0 every
        # offset below is absent, and the model is the one written around theta = 0.
        self._neutral = th_n = float(prob.neutral_rad)
        self._f_n = f_n = (self._soft(self._rk * th_n) - f_rest) if th_n else 0.0
        n_p = self._Phi.shape[0]
        self._xp_rest = np.linalg.solve(np.eye(n_p) - self._Phi, self._G0 * f_rest)
        gamma = model.gamma_radps
        self._decay = math.exp(-gamma * dt)
        # terminal cost: the DARE of the linear segment model, state [x_p, theta, v, d]
        fm = flap_model(prob, "segment", dp["Q"], dp["r1"], dp["r2"], dp["R"], dp["gamma"],
                        dp["pade_order"], dp["Q_sus"])
        _, P_term = terminal_lqr(fm)
        w, V = np.linalg.eigh(P_term)
        L_term = V * np.sqrt(np.clip(w, 0.0, None))  # P = L L'
        self._npc, self._N, self._dt = npc, N, dt
        self._theta_max = lim.theta_max_rad
        cam = prob.plant.cam
        th_max = lim.theta_max_rad

        # numeric cam (for commands) and symbolic cam (for the model)
        disk = np.asarray(cam.disk_deg, dtype=float) / cam.disk_max_deg
        flap = np.radians(np.asarray(cam.flap_deg, dtype=float))
        self._cam_u, self._cam_f = disk, flap
        if cam.source == "stand-in":
            def cam_sym(u: Any) -> Any:
                return th_max * (u + 0.15 * casadi.sin(math.pi * u))
        else:  # a measured table: a smooth B-spline through (at most 200 of) its points
            idx = np.unique(np.linspace(0, disk.size - 1, min(200, disk.size)).astype(int))
            interp = casadi.interpolant("cam", "bspline", [disk[idx]], flap[idx])

            def cam_sym(u: Any) -> Any:
                return interp(u)

        # ------------------------------------------------------------ the NLP
        S = casadi.SX.sym("s", N)
        par = casadi.SX.sym("p", npc + 3 + N)  # x_p0, theta_0, v_prev, d_0..d_(N-1), (1)
        xp = par[:npc]
        th = par[npc]
        v_prev = par[npc + 1]
        dem = par[npc + 3:npc + 3 + N]
        Phi, G0, G1 = (casadi.DM(a) for a in (self._Phi, self._G0, self._G1))
        sq = math.sqrt
        res = []
        g = []
        lbg: list[float] = []
        ubg: list[float] = []

        shift = 5.0 * width

        def soft(f: Any) -> Any:  # smooth max(0, f + shift): no kink, no overflow
            g = f + shift
            return 0.5 * (g + casadi.sqrt(g * g + width * width))

        thetas = []
        for j in range(N):
            th1 = cam_sym(S[j])
            v = (th1 - th) / dt
            f0 = soft(self._rk * th + self._rc * v)
            f1 = soft(self._rk * th1 + self._rc * v)
            f_in = f0 - f_n if th_n else f0
            xp = casadi.mtimes(Phi, xp) + G0 * (f_in - self._mass * dem[j]) + G1 * (f1 - f0)
            res += [sq(dp["r2"]) * v, sq(dp["R"]) / dt * (v - v_prev)]
            if j < N - 1:
                res += [sq(dp["Q"]) * casadi.dot(casadi.DM(Cp), xp),
                        sq(dp["r1"]) * ((th1 - th_n) if th_n else th1)]
                if dp["Q_sus"] > 0:
                    res.append(sq(dp["Q_sus"]) * casadi.dot(casadi.DM(e_sus), xp))
            g.append(v)
            lbg.append(-lim.rate_max_radps)
            ubg.append(lim.rate_max_radps)
            if lim.accel_max_radps2 is not None:
                g.append(v - v_prev)
                lbg.append(-lim.accel_max_radps2 * dt)
                ubg.append(lim.accel_max_radps2 * dt)
            thetas.append(th1)
            th, v_prev = th1, v
        d_next = dem[N - 1] * (self._decay if self.params["prediction"] == "decay" else 1.0)
        x_term = casadi.vertcat(xp, (th - th_n) if th_n else th, v_prev, d_next)
        res.append(casadi.mtimes(casadi.DM(L_term.T), x_term))
        if lim.accel_max_radps2 is not None:
            cb = lim.rate_max_radps / lim.accel_max_radps2 + dt
            g.append(th + cb * v_prev)
            lbg.append(0.0)
            ubg.append(th_max)
        r = casadi.vertcat(*res)
        gv = casadi.vertcat(*g)
        self._lbg = np.array(lbg)
        self._ubg = np.array(ubg)
        self._n_g = gv.shape[0]
        self._thetas = casadi.Function("thetas", [S], [casadi.vertcat(*thetas)])
        self._par = np.zeros(par.shape[0])
        self._s = np.zeros(N)  # the plan (disk fractions at knots 1..N)
        self._s_guess = np.zeros(N)
        self._solver_name = self.params["solver"]
        its = self.params["sqp_iterations"]
        if isinstance(its, bool) or not (isinstance(its, int) and its >= 1):
            raise ConfigError(f"{name}: parameter sqp_iterations must be a positive integer, "
                              f"got {its!r}")
        self._sqp_iterations = its
        self._sqp_tol = self._param_float("sqp_tol", minimum=0.0)
        self.compiled = False
        # the cost scale: r'r at a unit demand held, flap at rest (keeps the QP and NLP O(1))
        scale_fn = casadi.Function("cost", [S, par], [casadi.dot(r, r)])
        p1 = np.zeros(par.shape[0])
        p1[npc + 3:] = 1.0
        self._s_neutral = 0.0
        if th_n:  # the flap at rest at the neutral angle
            self._s_neutral = float(np.interp(th_n, flap, disk))
            p1[:npc] = self._xp_rest
            p1[npc] = th_n
        self._cost_scale = max(float(scale_fn(np.full(N, self._s_neutral), p1)), 1e-12)
        if self._solver_name == "rti":
            fn = casadi.Function("cueing_nmpc_rti", [S, par],
                                 [r, casadi.densify(casadi.jacobian(r, S)), gv,
                                  casadi.densify(casadi.jacobian(gv, S))])
            if self._param_bool("compile"):
                fn, self.compiled = _compile(fn)
            self._rti = fn
            self._n_r = n_r = r.shape[0]
            # zero-copy evaluation into preallocated arrays (CasADi's buffer interface;
            # matrices come out column-major: the Jacobians' transposes, row-major)
            self._in_s = np.zeros(N)
            self._in_p = np.zeros(par.shape[0])
            self._out_r = np.zeros(n_r)
            self._out_Jt = np.zeros((N, n_r))
            self._out_g = np.zeros(self._n_g)
            self._out_Jgt = np.zeros((N, self._n_g))
            buf, self._rti_eval = fn.buffer()
            for i, arr in enumerate((self._in_s, self._in_p)):
                buf.set_arg(i, memoryview(arr))  # type: ignore[call-arg, arg-type]
            for i, arr in enumerate((self._out_r, self._out_Jt, self._out_g, self._out_Jgt)):
                buf.set_res(i, memoryview(arr.reshape(-1)))  # type: ignore[call-arg, arg-type]
            self._rti_buffer = buf  # keeps the views alive
            self._lower = np.concatenate([np.zeros(N), self._lbg])
            self._upper = np.concatenate([np.ones(N), self._ubg])
            self._sense = np.zeros(N + self._n_g, dtype=np.int32)
            self._bu = np.zeros(N + self._n_g)
            self._bl = np.zeros(N + self._n_g)
        else:
            max_iter = self.params["max_iter"]
            if isinstance(max_iter, bool) or not (isinstance(max_iter, int) and max_iter >= 1):
                raise ConfigError(f"{name}: parameter max_iter must be a positive integer, "
                                  f"got {max_iter!r}")
            nlp = {"x": S, "p": par, "f": casadi.dot(r, r) / self._cost_scale, "g": gv}
            opts: dict[str, Any] = {"ipopt": {"print_level": 0, "max_iter": max_iter, "tol": 1e-8,
                              "warm_start_init_point": "yes", "sb": "yes"},
                    "print_time": False, "error_on_fail": False}
            with quiet_c_stdout():
                self._nlp = casadi.nlpsol("cueing_nmpc", "ipopt", nlp, opts)
        self.needs_preview = self.params["prediction"] == "preview"
        self.preview_steps = int(self.params["horizon"]) if self.needs_preview else 0
        # history rows: the state [x_p; theta; v_prev; d] at t_i, then the segment
        # velocity v_i over [t_i, t_(i+1)]
        self._hist = FeedbackHistory(npc + 4, npc + 3)
        self._rows = self._hist.rows[0]
        self._xrows = self._hist.states[0]

    # ------------------------------------------------------------------ online
    def reset(self) -> None:
        self._hist.reset()
        self._hist.data[0, :, :self._npc] = self._xp_rest
        self._hist.data[0, :, self._npc] = self._neutral
        self._step_index = 0
        self._fb_theta = self._neutral
        self._s.fill(self._s_neutral)
        self._s_guess.fill(self._s_neutral)
        self._plan_age = self._N
        self.solver_failure_count = 0
        self.iterations = 0

    def observe(self, theta_rad: float, velocity_radps: float, age_periods: float) -> None:
        if self._feedback:
            self._fb_theta = theta_rad
            self._hist.hold(age_periods)

    def _soft(self, f: float) -> float:
        """The model's smoothed floor ``(g + sqrt(g^2 + w^2)) / 2``, ``g = f + 5 w`` [N]."""
        g = f + 5.0 * self._width
        return 0.5 * (g + math.sqrt(g * g + self._width * self._width))

    def _advance(self, x: Array, v: float, out: Array) -> None:
        """One period of the model (the same smoothed floor as the prediction, so that a
        plan starts where the state estimate is): ``x = [x_p, theta, v_prev, d]`` under
        the segment velocity ``v`` (the demand entry is left as it is)."""
        npc = self._npc
        th = float(x[npc])
        th1 = th + self._dt * v
        f0 = self._soft(self._rk * th + self._rc * v)
        f1 = self._soft(self._rk * th1 + self._rc * v)
        f_in = f0 - self._f_n if self._neutral else f0
        out[:npc] = (self._Phi @ x[:npc] + self._G0 * (f_in - self._mass * float(x[npc + 2]))
                     + self._G1 * (f1 - f0))
        out[npc] = th1
        out[npc + 1] = v

    def _apply_feedback(self, k: int) -> None:
        """The sample ends the segment of ``v_(s-1)``, ``s = k - age``: that segment
        becomes the measured one and ``x_s .. x_k`` are replayed."""
        s = self._hist.take(k)
        if s is None:  # no sample, or x_(s-1) has left the ring
            return
        theta_m = self._fb_theta
        npc = self._npc
        prev = self._rows[(s - 1) % HISTORY_PERIODS]
        v = (theta_m - float(prev[npc])) / self._dt
        if v == prev[npc + 3]:
            return
        prev[npc + 3] = v
        self._hist.replay(0, s, k, theta_m, npc, npc + 2, self._advance_row)

    def _advance_row(self, row: Array, out: Array) -> None:
        """:meth:`_advance` of a history row (its state under its own segment velocity)."""
        self._advance(row, float(row[self._npc + 3]), out)

    def solve_nlp(self, par: Array, guess: Array) -> tuple[bool, Array]:
        """One RTI step (``solver='rti'``) or a converged IPOPT solve from ``guess``.

        Parameters
        ----------
        par : ndarray
            ``[x_p0, theta_0, v_prev, unused, d_0 .. d_(N-1)]``: perception states, flap
            angle [rad] and last segment velocity [rad/s] at ``t_k``, and the predicted
            demand of each period [m/s^2].
        guess : ndarray
            Disk fractions of knots 1..N to start from.

        Returns
        -------
        (bool, ndarray)
            Success and the new plan (disk fractions in [0, 1]).
        """
        self._s_guess[:] = guess
        return self._solve(par)

    def _solve(self, par: Array) -> tuple[bool, Array]:
        """Real-time iteration(s) or an IPOPT solve from the shifted plan."""
        guess = self._s_guess
        if self._solver_name == "ipopt":
            out = self._nlp(x0=guess, p=par, lbx=0.0, ubx=1.0, lbg=self._lbg, ubg=self._ubg)
            stats = self._nlp.stats()
            self.iterations = int(stats.get("iter_count", 0))
            s = np.clip(np.asarray(out["x"]).ravel(), 0.0, 1.0)
            return bool(stats["success"]), s
        s = guess.copy()
        for i in range(self._sqp_iterations):
            ok, s_new = self._gauss_newton_step(s, par)
            if not ok:
                return (i > 0), s
            change = float(np.max(np.abs(s_new - s)))
            s = s_new
            if change <= self._sqp_tol:
                break
        self.iterations = i + 1
        return True, s

    def _gauss_newton_step(self, s: Array, par: Array) -> tuple[bool, Array]:
        """One SQP step with the Gauss-Newton Hessian from ``s``; the QP by DAQP."""
        self._in_s[:] = s
        self._in_p[:] = par
        self._rti_eval()
        r, Jt, gval = self._out_r, self._out_Jt, self._out_g
        Jg = np.ascontiguousarray(self._out_Jgt.T)
        cs = self._cost_scale
        Hm = (Jt @ Jt.T) / cs
        Hm.flat[:: Hm.shape[0] + 1] += 1e-9  # Gauss-Newton Hessian, kept positive definite
        f = (Jt @ r) / cs
        N = self._N
        bu, bl = self._bu, self._bl
        bu[:N] = 1.0 - s
        bl[:N] = -s
        bu[N:] = self._ubg - gval
        bl[N:] = self._lbg - gval
        x, _, flag, _ = daqp.solve(Hm, f, Jg, bu, bl, self._sense)
        if flag != 1 and flag != 2:
            return False, s
        return True, np.clip(s + np.asarray(x), 0.0, 1.0)

    def step(self, demand: float, future: Array | None = None) -> float:
        k = self._step_index
        H = HISTORY_PERIODS
        if self._hist.pending_age >= 0.0:
            self._apply_feedback(k)
        npc, N = self._npc, self._N
        x = self._xrows[k % H]
        x[npc + 2] = demand
        par = self._par
        par[:npc + 2] = x[:npc + 2]
        if self.needs_preview and future is not None:
            par[npc + 3] = demand
            par[npc + 4:] = future[: N - 1]
        elif self.params["prediction"] == "decay":
            par[npc + 3:] = demand * self._decay ** np.arange(N)
        else:
            par[npc + 3:] = demand
        ok, s = self._solve(par)
        if ok:
            self._s[:] = s
            self._plan_age = 0
        else:
            self.solver_failure_count += 1
            self._plan_age += 1
            age = self._plan_age
            s = np.concatenate([self._s[age:], np.full(min(age, N), self._s[-1])])[:N]
        # warm start of the next step: the plan shifted by one period
        self._s_guess[:-1] = s[1:]
        self._s_guess[-1] = s[-1]
        theta_plan = np.interp(s, self._cam_u, self._cam_f)  # angles at knots 1..N
        th0 = float(x[npc])
        m, tau = self._m, self._tau
        th_m = th0 if m == 0 else float(theta_plan[m - 1])
        v_m = (float(theta_plan[m]) - th_m) / self._dt
        theta_cmd = th_m + tau * v_m
        # advance the model with the planned first segment
        v0 = (float(theta_plan[0]) - th0) / self._dt
        self._rows[k % H][npc + 3] = v0
        nxt = self._xrows[(k + 1) % H]
        self._advance(x, v0, nxt)
        nxt[npc + 2] = demand
        self._step_index = k + 1
        return min(max(theta_cmd, 0.0), self._theta_max)

    def design(self) -> dict[str, Any]:
        return {
            "kind": "nonlinear_mpc",
            "horizon": self._N,
            "solver": self._solver_name,
            "compiled": self.compiled,
            "prediction": self.params["prediction"],
            "n_constraints": int(self._n_g),
            "feedback": self._feedback,
            "contact_smoothing_N": float(self.params["contact_smoothing_N"]),
        }
