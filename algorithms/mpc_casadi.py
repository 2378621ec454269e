"""MPC cueing through CasADi (SPEC section 5): the linear QP and a nonlinear variant.

Linear (default): the QP of :mod:`algorithms._mpc` through ``casadi.conic`` (qpOASES by
default, or CasADi's OSQP plugin), built once as a ``casadi.Function``; per step only the
numeric vectors change and the previous solution warm-starts the next.

Nonlinear (``nonlinear=True``): the prediction model keeps the contact-loss floor of the
seat force (``F_s = max(0, r (k theta + c_s theta_dot))``, smoothed by a softplus of
width ``contact_smoothing_N``) and the cam map (the decision is the cam-disk target; the
flap angle is the stand-in cam map of it), integrated by an exact-discretised linear
perception model with the nonlinear force as its input; solved by IPOPT from
``casadi.nlpsol``, warm-started, built once.
"""

from __future__ import annotations

import math
from typing import Any, ClassVar

import casadi
import control as ct
import numpy as np

from algorithms._mpc import LinearMPC, quiet_c_stdout
from benchmark.errors import ConfigError

__all__ = ["MPCCasadi"]


class MPCCasadi(LinearMPC):
    """MPC on the shared design model through CasADi (linear QP or nonlinear NLP).

    Parameters
    ----------
    qp_solver : str
        ``qpoases`` (default) or ``osqp``: the CasADi conic plugin of the linear variant.
    nonlinear : bool
        Model contact loss and the cam map and solve with IPOPT (default False).
    contact_smoothing_N : float
        Width [N] of the softplus that smooths the contact-loss floor (default 5).
    max_iter : int
        Iteration cap of the solver (default 1000 for qpOASES working-set recalculations,
        100 for IPOPT); hitting it is a solver failure.
    (plus the common MPC parameters of :class:`algorithms._mpc.LinearMPC`)
    """

    defaults: ClassVar[dict[str, Any]] = {
        **LinearMPC.defaults,
        "qp_solver": "qpoases",
        "nonlinear": False,
        "contact_smoothing_N": 5.0,
        "max_iter": None,
    }

    def setup_solver(self) -> None:
        if self._param_bool("nonlinear"):
            self._setup_nonlinear()
            return
        name = self.params["qp_solver"]
        if name not in ("qpoases", "osqp"):
            raise ConfigError(f"{self.algorithm_name()}: parameter qp_solver must be qpoases "
                              f"or osqp, got {name!r}")
        mm = self.mpc
        H = mm.P + mm.P.T - _diag(mm.P)
        self._H = casadi.DM(H)
        self._A = casadi.DM(mm.A)
        max_iter = self.params["max_iter"]
        if name == "qpoases":
            opts: dict[str, Any] = {"printLevel": "none", "error_on_fail": False,
                                    "nWSR": int(max_iter or 1000), "sparse": False}
        else:
            opts = {"error_on_fail": False, "warm_start_primal": True, "warm_start_dual": True,
                    "osqp": {"verbose": False, "eps_abs": 1e-6, "eps_rel": 1e-6,
                             "max_iter": int(max_iter or 4000), "polish": False}}
        self._z_prev = casadi.DM.zeros(mm.P.shape[0])
        self._lam_prev = casadi.DM.zeros(mm.A.shape[0])
        with quiet_c_stdout():  # qpOASES prints its licence banner when first used
            self._conic = casadi.conic("cueing_mpc", name, {"h": self._H.sparsity(),
                                                            "a": self._A.sparsity()}, opts)
            self._conic(h=self._H, g=casadi.DM.zeros(mm.P.shape[0]), a=self._A, lba=mm.l0,
                        uba=mm.u0)

    def reset_solver(self) -> None:
        if hasattr(self, "_z_prev"):
            # a fresh conic solver: qpOASES keeps its working set from earlier calls
            self.setup_solver()
        if hasattr(self, "_nl_w0"):
            self._nl_w0[:] = 0.0

    def solve(self, q: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> np.ndarray | None:
        if self.params["nonlinear"]:
            raise AssertionError("nonlinear variant uses its own step")  # pragma: no cover
        res = self._conic(h=self._H, g=q, a=self._A, lba=lower, uba=upper, x0=self._z_prev,
                          lam_a0=self._lam_prev)
        if not self._conic.stats()["success"]:
            return None
        self._z_prev = res["x"]
        self._lam_prev = res["lam_a"]
        return np.asarray(res["x"]).ravel()

    # ------------------------------------------------------------------ nonlinear
    def _setup_nonlinear(self) -> None:
        """Build the nonlinear MPC once as an IPOPT ``nlpsol``."""
        prob = self.problem
        mm = self.mpc
        N = mm.horizon
        dt = prob.dt_s
        c = prob.plant.cushion
        lim = prob.plant.limits
        cam = prob.plant.cam
        model = prob.design_model(gamma_radps=self.params["gamma_radps"],
                                  pade_order=self.params["pade_order"])
        i_n = model.i_demand
        npc = model.n_perception
        Ap = model.A[:npc, :npc]
        Bp = -model.A[:npc, [i_n]] / c.mass_kg  # input: (F_s - m u_a)
        Cp = model.C_z[0, :npc]
        dsys = ct.sample_system(ct.ss(Ap, Bp, Cp[None, :], 0.0), dt, method="zoh")
        Apd, Bpd = np.asarray(dsys.A), np.asarray(dsys.B)[:, 0]
        a_max = lim.accel_max_radps2
        Q, r1, r2, R = (float(self.params[k]) for k in ("Q", "r1", "r2", "R"))
        width = self._param_float("contact_smoothing_N", strictly_positive=True)
        disk_max = cam.disk_max_deg

        def flap_of_disk(disk_frac: Any) -> Any:  # stand-in cam map, flap [rad]
            return lim.theta_max_rad * (disk_frac + 0.15 * casadi.sin(math.pi * disk_frac))

        if cam.source != "stand-in":
            raise ConfigError(f"{self.algorithm_name()}: nonlinear=True models the stand-in "
                              "cam map only")
        # decision variables per step j: disk fraction s_j in [0, 1] at knots 1..N
        S = casadi.SX.sym("s", N)
        par = casadi.SX.sym("p", npc + 2 + N)  # x_p, theta_0, v_prev, demand_0 .. demand_N-1
        xp = par[:npc]
        th_prev = par[npc]
        v_prev = par[npc + 1]
        dem = par[npc + 2:npc + 2 + N]
        J = 0
        g = []
        lbg: list[float] = []
        ubg: list[float] = []
        for j in range(N):
            th = flap_of_disk(S[j])
            v = (th - th_prev) / dt  # segment velocity of the linearly moving flap
            raw = c.lever_m_per_rad * (c.stiffness_Npm * th_prev + c.damping_Nspm * v)
            force = width * casadi.log1p(casadi.exp(raw / width))  # smooth max(0, raw)
            xp = casadi.mtimes(casadi.DM(Apd), xp) + casadi.DM(Bpd) * (force
                                                                      - c.mass_kg * dem[j])
            e = casadi.dot(casadi.DM(Cp), xp)
            J += Q * e * e + r1 * th * th + r2 * v * v + R * ((v - v_prev) / dt) ** 2
            g.append(v)
            lbg.append(-lim.rate_max_radps)
            ubg.append(lim.rate_max_radps)
            if a_max is not None:
                g.append(v - v_prev)
                lbg.append(-a_max * dt)
                ubg.append(a_max * dt)
            th_prev, v_prev = th, v
        scale = float(Q) * 1e-4 + 1.0
        nlp = {"x": S, "p": par, "f": J / scale, "g": casadi.vertcat(*g)}
        max_iter = int(self.params["max_iter"] or 100)
        opts: dict[str, Any] = {"ipopt": {"print_level": 0, "max_iter": max_iter, "tol": 1e-8,
                          "warm_start_init_point": "yes", "sb": "yes"},
                "print_time": False, "error_on_fail": False}
        self._nlp = casadi.nlpsol("cueing_nmpc", "ipopt", nlp, opts)
        self._nl_lbg = np.array(lbg)
        self._nl_ubg = np.array(ubg)
        self._nl_w0 = np.zeros(N)
        self._nl_par = np.zeros(npc + 2 + N)
        self._nl_npc = npc
        self._nl_xp = np.zeros(npc)
        self._nl_theta = 0.0
        self._nl_v = 0.0
        self._nl_Apd, self._nl_Bpd = Apd, Bpd
        self._nl_disk_max = disk_max
        self._nl_flap = lambda s: lim.theta_max_rad * (s + 0.15 * math.sin(math.pi * s))

    def reset(self) -> None:
        super().reset()
        if self.params["nonlinear"]:
            self._nl_xp[:] = 0.0
            self._nl_theta = 0.0
            self._nl_v = 0.0
            self._nl_last: tuple[float, float] | None = None  # (command, demand) of k - 1

    def _nl_advance_model(self) -> None:
        """Move the internal model over the last period: perception states under the seat
        force of the flap's motion, the measured one with feedback (an interpolating
        servo's sample, age 0, is the angle at t_k), else the commanded one."""
        if self._nl_last is None:
            return
        command, demand = self._nl_last
        theta_m, _, age = self._sample
        theta_model = theta_m if (self._feedback and age == 0.0) else command
        self._sample = (0.0, 0.0, -1.0)
        dt = self.problem.dt_s
        cu = self.problem.plant.cushion
        v = (theta_model - self._nl_theta) / dt
        raw = cu.lever_m_per_rad * (cu.stiffness_Npm * self._nl_theta + cu.damping_Nspm * v)
        force = max(raw, 0.0)
        self._nl_xp = self._nl_Apd @ self._nl_xp + self._nl_Bpd * (force - cu.mass_kg * demand)
        self._nl_theta, self._nl_v = theta_model, v

    def step(self, demand: float, future: np.ndarray | None = None) -> float:
        if not self.params["nonlinear"]:
            return super().step(demand, future)
        self._nl_advance_model()
        N = self.mpc.horizon
        npc = self._nl_npc
        par = self._nl_par
        par[:npc] = self._nl_xp
        par[npc] = self._nl_theta
        par[npc + 1] = self._nl_v
        if future is not None and self.params["prediction"] == "preview":
            par[npc + 2] = demand
            par[npc + 3:] = future[: N - 1]
        elif self.params["prediction"] == "decay":
            decay = math.exp(-self.problem.gamma_radps * self.problem.dt_s)
            par[npc + 2:] = demand * decay ** np.arange(N)
        else:
            par[npc + 2:] = demand
        res = self._nlp(x0=self._nl_w0, p=par, lbx=0.0, ubx=1.0, lbg=self._nl_lbg,
                        ubg=self._nl_ubg)
        ok = self._nlp.stats()["success"]
        if ok:
            s = np.asarray(res["x"]).ravel()
            self._nl_plan = s
            self._nl_age = 0
        else:
            self.solver_failure_count += 1
            age = getattr(self, "_nl_age", N) + 1
            self._nl_age = age
            plan = getattr(self, "_nl_plan", None)
            s = np.full(N, self._nl_w0[0]) if plan is None or age >= N else np.concatenate(
                [plan[age:], np.full(age, plan[-1])])
        # warm start: shift the plan
        self._nl_w0[:-1] = s[1:]
        self._nl_w0[-1] = s[-1]
        # IPOPT relaxes bounds by ~1e-8: the disk target is clipped to its travel
        theta_next = self._nl_flap(min(max(float(s[0]), 0.0), 1.0))
        self._nl_last = (theta_next, demand)
        return theta_next


def _diag(M: Any) -> Any:
    import scipy.sparse as sp

    return sp.diags(M.diagonal())
