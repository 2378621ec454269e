"""LQR optimal washout (Sivan; Telban & Cardullo; the thesis's chapter 2, SPEC section 5).

Offline: the CARE of the shared design model (python-control) with the cost
``J = E int (Q e^2 + r1 theta^2 + r2 theta_dot^2 + R u^2) dt`` gives ``u = -K x``. With the
demand state ``x_n`` replaced by the measured demand ``u_a``, the closed loop is a filter
from ``u_a`` to ``theta``; it is discretised exactly (ZOH) at ``dt_s`` and run online as a
plain state update that returns the command one ``command_lead_s`` ahead.

The filter's states are deviations from the neutral angle (the preload, SPEC 11.6): the
design is around the preloaded operating point, and ``r1`` weighs the distance from it.
On the four-flap seat one filter per channel (designed on the channel's equivalent flap)
feeds the allocation stage and clip of :class:`~cueing_bench.sim.allocation.SeatAllocation`,
with each channel's feedback in channel coordinates.
"""

from __future__ import annotations

from typing import Any, ClassVar

import control as ct
import numpy as np
from cueing_bench.algorithms.design import (
    DESIGN_DEFAULTS,
    DESIGN_TUNABLE,
    read_design_params,
    realtime_defaults,
    sustained_hz,
)
from cueing_bench.algorithms.seat_channels import SeatChannels
from cueing_bench.errors import ConfigError
from cueing_bench.model import packed
from cueing_bench.model.exact import foh_blocks
from cueing_bench.model.filter_kernel import correction_buffer, correction_state, entries
from cueing_bench.model.filters import LeadFilter
from cueing_bench.model.history import HISTORY_PERIODS
from cueing_bench.model.problem import CueingProblem
from cueing_bench.model.seat import CHANNELS
from cueing_bench.sim.algorithm import CueingAlgorithm, Tunable

__all__ = ["LQRWashout", "design_lqr"]

#: ``observe()`` not called since the last step (age < 0).
_NO_SAMPLE = (0.0, 0.0, -1.0)


def design_lqr(design_model: Any, Q: float, r1: float, r2: float, R: float,
               Q_sus: float = 0.0) -> dict[str, Any]:
    """Solve the LQR of the optimal washout on a :class:`~cueing_bench.model.problem.DesignModel`.

    Parameters
    ----------
    design_model : DesignModel
        The shared LTI design model (states ``[x_p, theta, theta_dot, x_n]``).
    Q, r1, r2, R : float
        Weights on the sensed error ``e``, ``theta`` [1/rad^2], ``theta_dot`` [s^2/rad^2]
        and the flap acceleration ``u`` [s^4/rad^2].
    Q_sus : float
        Weight on the sustained force error ``z_sus`` [1/N^2] (SPEC 12.4; needs a design
        model with the ``z_sus`` state when > 0).

    Returns
    -------
    dict
        ``K`` (1 x n), ``P`` (CARE solution), ``filter`` (continuous ``StateSpace`` from
        demand [m/s^2] to theta [rad]), ``care_residual`` (relative).
    """
    A = design_model.A
    B = design_model.B_u
    Cz = design_model.C_z
    Qx = Cz.T @ np.diag([Q, r1, r2]) @ Cz
    if Q_sus:
        Qx = Qx + design_model.sustained_weight(Q_sus)
    Qx = 0.5 * (Qx + Qx.T)  # python-control rejects round-off asymmetry
    Rm = np.array([[R]])
    try:
        K, P, _ = ct.lqr(A, B, Qx, Rm)
    except Exception as exc:  # slycot/scipy raise various types for a failed CARE
        raise ConfigError(f"lqr: the CARE has no stabilising solution for Q={Q}, r1={r1}, "
                          f"r2={r2}, R={R} ({exc})") from None
    K = np.asarray(K)
    P = np.asarray(P)
    res = A.T @ P + P @ A - P @ B @ np.linalg.solve(Rm, B.T @ P) + Qx
    scale = (np.linalg.norm(A.T @ P) + np.linalg.norm(P @ A)
             + np.linalg.norm(P @ B @ np.linalg.solve(Rm, B.T @ P)) + np.linalg.norm(Qx))
    i_n = design_model.i_demand
    keep = [i for i in range(A.shape[0]) if i != i_n]
    Acl = A - B @ K
    Af = Acl[np.ix_(keep, keep)]
    Bf = Acl[keep, i_n][:, None]  # x_n = u_a enters as an input
    Cf = np.zeros((1, len(keep)))
    Cf[0, keep.index(design_model.i_theta)] = 1.0
    filt = ct.ss(Af, Bf, Cf, 0.0, inputs=["demand"], outputs=["theta"])
    return {"K": K, "P": P, "filter": filt, "care_residual": float(np.linalg.norm(res) / scale)}


class LQRWashout(SeatChannels, CueingAlgorithm):
    """LQR optimal washout filter from heave demand to flap angle.

    Parameters
    ----------
    Q : float
        Weight on the sensed pressure error ``e`` (model units^-2), default 5.5e6.
    r1 : float
        Weight on the flap angle [1/rad^2], default 1.25e4.
    r2 : float
        Weight on the flap rate [s^2/rad^2], default 1e3.
    R : float
        Weight on the flap acceleration (control) [s^4/rad^2], default 1e-4; > 0.
    Q_sus : float
        Weight on the sustained force error ``z_sus = LP1(F_seat - m u)`` [1/N^2] (SPEC
        12.4, a 0.5 Hz first-order low-pass), default 0: the design of section 5.
    gamma_radps : float or None
        Shaping-filter break frequency of the demand model [rad/s]; None = the problem's
        (1 rad/s).
    pade_order : int or None
        Pade order of the perception delay in the design model; None = the problem's (3).
    feedback : bool
        Close the loop on the drive's position feedback (default True, SPEC 11.1): at each
        step the filter's flap states are set to the measured angle and segment velocity
        (brought forward to ``t_k`` with the demands since), its perception states are
        driven by the measured flap motion, and the command is clipped to the angle
        limits. False is the thesis's open-loop filter (no clip: commands outside the
        limits are clipped by the plant and counted as violations).
    """

    defaults: ClassVar[dict[str, Any]] = {**DESIGN_DEFAULTS, "feedback": True}
    variants: ClassVar[dict[str, dict[str, Any]]] = {"open_loop": {"feedback": False}}
    tunable: ClassVar[dict[str, Tunable]] = dict(DESIGN_TUNABLE)
    #: SPEC 12.6, at 1 kHz (the section 5 weights fall into a 9 Hz limit cycle there)
    preset_defaults, preset_defaults_source = realtime_defaults(
        "lqr", {"Q": 1715378.9738835057, "r1": 403.3982393377585,
                 "r2": 19736.8216735162,
                 "R": 0.0061467873490242434,
                 "Q_sus": 2.9479895782413643})

    channels: ClassVar[tuple[str, ...]] = CHANNELS

    def setup(self) -> None:
        p = read_design_params(self)
        self._feedback = self._param_bool("feedback")
        self._setup_channels(lambda v: _Channel(v, self.channel_weights(v, p), self._feedback))
        heave = self._cores[-1]
        self.K = heave.K
        self.care_solution = heave.care_solution
        self.care_residual = heave.care_residual
        self.filter = heave.filter
        self.poles = heave.poles
        self.dc_gain = heave.dc_gain

    def channel_weights(self, view: CueingProblem, p: dict[str, Any]) -> dict[str, Any]:
        """The design weights of one channel view: the given ones (``lqr_aw`` lowers the
        gain here)."""
        return p

    def step(self, demand: Any, future: np.ndarray | None = None) -> Any:
        if self._seat is None:
            core = self._cores[0]
            if not self._feedback:
                return self._neutral + core.lead.step(demand)
            theta = self._neutral + core.step(demand)
            return min(max(theta, 0.0), self._theta_max)
        dev = self._dev
        for i, c in enumerate(self._cores):
            dev[i] = c.step(float(demand[i])) if self._feedback else c.lead.step(
                float(demand[i]))
        if not self._feedback:  # the thesis's open loop: no clip
            return self._seat.place(dev)
        self._seat.clip_channels(dev)
        return self._seat.allocate(dev)

    def design(self) -> dict[str, Any]:
        if self._seat is not None:
            return self._channels_design(
                "theta = neutral + MIX @ channel deviation, clipped to each flap's limits "
                "(feedback only)", lambda c: c.summary(), feedback=self._feedback)
        tf = ct.ss2tf(self.filter)
        poles = sorted(self.poles, key=lambda p: (p.real, p.imag))
        return {
            "kind": "state_feedback",
            "K": [float(v) for v in self.K.ravel()],
            "poles": [[float(p.real), float(p.imag)] for p in poles],
            "dc_gain": self.dc_gain,
            "num": [float(v) for v in np.atleast_1d(tf.num[0][0])],
            "den": [float(v) for v in np.atleast_1d(tf.den[0][0])],
            "care_residual": self.care_residual,
            "feedback": self._feedback,
            "input": "demand_mps2",
            "output": "theta_rad",
            "states": list(self.problem.design_model(
                sustained_hz=sustained_hz(read_design_params(self))).continuous.state_labels),
        }


class _Channel:
    """The LQR washout filter of one channel (one flap, or one channel view of the seat)
    and its measured-feedback state handling, in deviations from the neutral angle."""

    def __init__(self, problem: CueingProblem, p: dict[str, Any], feedback: bool) -> None:
        Q, r1, r2, R = p["Q"], p["r1"], p["r2"], p["R"]
        model = problem.design_model(gamma_radps=p["gamma"], pade_order=p["pade_order"],
                                     sustained_hz=sustained_hz(p))
        d = design_lqr(model, Q, r1, r2, R, p["Q_sus"])
        self.R = R
        poles = np.asarray(d["filter"].poles())
        if np.max(poles.real) >= -1e-9 * max(1.0, float(np.max(np.abs(poles)))):
            raise ConfigError(f"lqr: unstable or marginal design (filter pole "
                              f"{poles[np.argmax(poles.real)]:.4g}) for Q={Q}, r1={r1}, "
                              f"r2={r2}, R={R}; raise r1 (theta weight) above 0")
        self.K = d["K"]
        self.care_solution = d["P"]
        self.care_residual = d["care_residual"]
        self.filter = d["filter"]
        self.poles = poles
        self.dc_gain = float(np.real(self.filter.dcgain()))
        self.lead = LeadFilter(self.filter, problem.dt_s, problem.command_lead_s)
        # perception states under a measured (linear) flap segment: x_p' = A_p x_p + B_p F,
        # F = r k theta + r c_s v - m u_a affine over the period (exact first-order hold)
        npc = model.n_perception
        c = problem.plant.cushion
        self._rk = c.lever_m_per_rad * c.stiffness_Npm
        self._rc = c.lever_m_per_rad * c.damping_Nspm
        self._m = c.mass_kg
        Ap = model.A[:npc, :npc]
        Bp = model.A[:npc, [model.i_theta]] / self._rk
        self._phi, self._g0, self._g1 = foh_blocks(Ap, Bp, problem.dt_s)
        self._npc = npc
        # x_p and its update in one buffer, stepped with the filter by compiled code
        # (step_numpy is the same arithmetic in numpy, bit for bit)
        self._corr = correction_buffer(self._phi, self._g0, self._g1)
        self._bind()
        self.sample = _NO_SAMPLE
        self.reset()

    def _bind(self) -> None:
        self._xp = correction_state(self._corr)
        self._xp_tmp = np.zeros(self._npc)
        self._corr_address = packed.address_of(self._corr)
        self._kstep = entries()["lqr"]

    def __getstate__(self) -> dict[str, Any]:
        """Pickled and deep-copied without the views (rebuilt on the new buffer)."""
        state = self.__dict__.copy()
        for name in ("_xp", "_xp_tmp", "_corr_address", "_kstep"):
            state.pop(name, None)
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._bind()

    def reset(self) -> None:
        self.lead.reset()
        self._xp.fill(0.0)
        self._sample_index = 0  # time index of the last sample used
        self._theta_sample = 0.0
        self.sample = _NO_SAMPLE

    def step(self, demand: float) -> float:
        """The filter's deviation for ``demand`` after taking the feedback sample."""
        filt = self.lead
        theta_m, v_m, age = self.sample
        k = filt.k
        if age < 0.0:
            y = self._kstep(filt.address, self._corr_address, k, 0, False, False, 0.0, 0.0,
                            0.0, 0.0, demand)
        else:
            s = k - round(age)  # time index of the sample
            if not k - HISTORY_PERIODS < s <= k:
                raise ValueError(f"state x_{s} is not in the history (now k = {k})")
            update = s > self._sample_index  # the measured segment [t_(s-1), t_s]
            f0 = df = 0.0
            if update:
                u = filt.input_at(s - 1)
                f0 = self._rk * self._theta_sample + self._rc * v_m - self._m * u
                df = self._rk * (theta_m - self._theta_sample)
            self._sample_index = s
            self._theta_sample = theta_m
            self.sample = _NO_SAMPLE
            y = self._kstep(filt.address, self._corr_address, k, s, True, update, f0, df,
                            theta_m, v_m, demand)
        filt.k = k + 1
        return y

    def step_numpy(self, demand: float) -> float:
        """:meth:`step` in numpy (the reference the compiled step reproduces)."""
        filt = self.lead
        theta_m, v_m, age = self.sample
        if age >= 0.0:
            s = filt.k - round(age)  # time index of the sample
            if s > self._sample_index:  # the measured segment [t_(s-1), t_s]
                u = filt.input_at(s - 1)
                f0 = self._rk * self._theta_sample + self._rc * v_m - self._m * u
                xp, tmp = self._xp, self._xp_tmp
                np.dot(self._phi, xp, out=tmp)
                tmp += self._g0 * f0
                tmp += self._g1 * (self._rk * (theta_m - self._theta_sample))
                xp[:] = tmp
            self._sample_index = s
            self._theta_sample = theta_m
            x = filt.state_at(s)
            npc = self._npc
            x[:npc] = self._xp
            x[npc] = theta_m
            x[npc + 1] = v_m
            filt.replay_from_numpy(s)
            self.sample = _NO_SAMPLE
        return filt.step_numpy(demand)

    def summary(self) -> dict[str, Any]:
        """Gain, poles and DC gain (JSON-ready)."""
        poles = sorted(self.poles, key=lambda p: (p.real, p.imag))
        return {"K": [float(v) for v in self.K.ravel()],
                "poles": [[float(p.real), float(p.imag)] for p in poles],
                "dc_gain": self.dc_gain, "care_residual": self.care_residual}
