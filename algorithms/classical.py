"""Classical washout for the G-seat (the thesis's baseline, SPEC section 5).

``theta = limit( m / (r k) * scale * gain * LL(s) [LP(s) + HP_onset(s)] u_a )`` with the
sustained-cue low-pass ``LP = w^2 / (s^2 + 2 zeta w s + w^2)``, the optional onset
high-pass ``HP = s^2 / (s^2 + 2 zeta_h w_h s + w_h^2)`` (thesis eq. 1.2) and the optional
lead-lag stage ``LL = (1 + lead_s s) / (1 + lag_s s)`` (SPEC 12.4; the defaults ``gain =
1``, ``lead_s = lag_s = 0`` leave section 5's filter), discretised exactly (ZOH) at the
control period and run with the command lead of SPEC section 3. With a wide low-pass the
lag stage makes the filter a first-order force follower ``gain / (1 + lag_s s)``.

With a preload (SPEC 11.6) the filter's output is the deviation from the neutral angle.
On the four-flap seat one filter per channel (designed on the channel's equivalent flap,
whose static map ``m / (r k)`` is the channel's) feeds the channel clip, allocation stage
and flap clip of :class:`~cueing_bench.sim.allocation.SeatAllocation`; each channel's
anti-windup acts when its own channel clip acted (it cannot see the flap clip, where the
channels share a flap).
"""

from __future__ import annotations

from typing import Any, ClassVar

import control as ct
import numpy as np
from cueing_bench.algorithms.design import REALTIME_PRESETS, REALTIME_TUNE_FILE
from cueing_bench.algorithms.seat_channels import SeatChannels
from cueing_bench.errors import ConfigError
from cueing_bench.model.filters import LeadFilter
from cueing_bench.model.history import HISTORY_PERIODS
from cueing_bench.model.problem import CueingProblem
from cueing_bench.model.seat import CHANNELS
from cueing_bench.sim.algorithm import CueingAlgorithm, Tunable

__all__ = ["ClassicalWashout"]

#: ``observe()`` not called since the last step (age < 0).
_NO_SAMPLE = (0.0, 0.0, -1.0)


class ClassicalWashout(SeatChannels, CueingAlgorithm):
    """Classical washout: scale, low-pass sustained cue, optional onset, static map, limiter.

    Parameters
    ----------
    scale : float
        Gain on the demand (dimensionless), default 1.
    omega_radps : float
        Low-pass natural frequency ``w`` [rad/s], default 4.
    zeta : float
        Low-pass damping ratio, default 1.
    onset : bool
        Add the second-order high-pass onset branch, default False.
    omega_onset_radps : float
        Onset high-pass natural frequency ``w_h`` [rad/s], default 2.5.
    zeta_onset : float
        Onset high-pass damping ratio ``zeta_h``, default 1.
    gain : float
        Gain of the lead-lag stage (dimensionless), default 1 (SPEC 12.4).
    lead_s : float
        Lead time constant [s] of the lead-lag stage, default 0 (no lead).
    lag_s : float
        Lag time constant [s] of the lead-lag stage, default 0 (no lag).
    limit : bool
        Clip the command to the flap's angle limits, default True.
    feedback : bool
        Anti-windup on the drive's position feedback (default True, SPEC 11.1): when a
        command was clipped, the filter state at the time that command's segment ended is
        reset so that the filter's output and its rate equal the measured angle and
        segment velocity, and brought forward with the demands since. Needs ``limit``.
    """

    defaults: ClassVar[dict[str, Any]] = {
        "scale": 1.0,
        "omega_radps": 4.0,
        "zeta": 1.0,
        "onset": False,
        "omega_onset_radps": 2.5,
        "zeta_onset": 1.0,
        "gain": 1.0,
        "lead_s": 0.0,
        "lag_s": 0.0,
        "limit": True,
        "feedback": True,
    }
    # wide enough for a first-order force follower: a low-pass far above the cushion's
    # band (omega up to 2000 rad/s, beyond Nyquist at 100 Hz) with the lag stage
    #: SPEC 12.6, at 1 kHz: section 5's defaults, which no trial of the equal-budget 1 kHz
    #: tune beat on its training objective (an empty table that names the tune)
    preset_defaults: ClassVar[dict[str, dict[str, Any]]] = {p: {} for p in REALTIME_PRESETS}
    preset_defaults_source: ClassVar[dict[str, str]] = {
        p: f"kept: {REALTIME_TUNE_FILE} (no trial of 16 beat section 5's defaults on the "
           "training objective)" for p in REALTIME_PRESETS}
    tunable: ClassVar[dict[str, Tunable]] = {
        "omega_radps": Tunable(0.5, 2000.0, log=True),
        "zeta": Tunable(0.2, 50.0, log=True),
        "scale": Tunable(0.2, 3.0),
        "onset": Tunable(choices=(False, True)),
        "gain": Tunable(0.5, 2.0),
        "lead_s": Tunable(0.0, 1.0),
        "lag_s": Tunable(0.0, 2.0),
    }

    channels: ClassVar[tuple[str, ...]] = CHANNELS

    def setup(self) -> None:
        scale = self._param_float("scale")
        w = self._param_float("omega_radps", strictly_positive=True)
        zeta = self._param_float("zeta", strictly_positive=True)
        for flag in ("onset", "limit", "feedback"):
            self._param_bool(flag)
        gain = self._param_float("gain")
        lead_s, lag_s = self._param_float("lead_s"), self._param_float("lag_s")
        if lead_s < 0 or lag_s < 0:
            raise ConfigError(f"classical: lead_s and lag_s must be >= 0 [s], got lead_s = "
                              f"{lead_s}, lag_s = {lag_s}")
        onset = None
        if self.params["onset"]:
            onset = (self._param_float("omega_onset_radps", strictly_positive=True),
                     self._param_float("zeta_onset", strictly_positive=True))
        self._limit = bool(self.params["limit"])
        self._feedback = bool(self.params["feedback"]) and self._limit
        self._setup_channels(lambda v: _Channel(v, scale * gain, w, zeta, onset,
                                                (lead_s, lag_s)))
        self.transfer_function = self._cores[-1].transfer_function  # heave's
        self._filter = self._cores[-1].filter  # heave's (tests read its state)

    def step(self, demand: Any, future: np.ndarray | None = None) -> Any:
        if self._seat is None:
            core = self._cores[0]
            k = core.filter.k
            if self._feedback:
                core.anti_windup()
            theta = self._neutral + core.filter.step(demand)
            if self._limit:
                clipped = min(max(theta, 0.0), self._theta_max)
                core.clipped[k % HISTORY_PERIODS] = clipped != theta
                theta = clipped
            return theta
        seat = self._seat
        dev = self._dev
        ks = [c.filter.k for c in self._cores]
        for i, c in enumerate(self._cores):
            if self._feedback:
                c.anti_windup()
            dev[i] = c.filter.step(float(demand[i]))
        if not self._limit:  # the flap angles of the allocation, unclipped
            return seat.place(dev)
        seat.clip_channels(dev)  # the channel's own limit: what its anti-windup knows
        for i, c in enumerate(self._cores):
            c.clipped[ks[i] % HISTORY_PERIODS] = bool(seat.channel_clipped[i])
        return seat.allocate(dev)

    def design(self) -> dict[str, Any]:
        tf = self.transfer_function
        if self._seat is not None:
            return self._channels_design(
                "theta = neutral + MIX @ channel deviation, clipped to each flap's limits",
                lambda c: _tf_design(c.transfer_function), feedback=self._feedback)
        return {
            "kind": "transfer_function",
            "num": [float(v) for v in np.atleast_1d(tf.num[0][0])],
            "den": [float(v) for v in np.atleast_1d(tf.den[0][0])],
            "input": "demand_mps2",
            "output": "theta_rad",
            "dc_gain": float(np.real(tf.dcgain())),
            "feedback": self._feedback,
        }


def _tf_design(tf: ct.TransferFunction) -> dict[str, Any]:
    return {"num": [float(v) for v in np.atleast_1d(tf.num[0][0])],
            "den": [float(v) for v in np.atleast_1d(tf.den[0][0])],
            "dc_gain": float(np.real(tf.dcgain()))}


class _Channel:
    """The washout filter of one channel (one flap, or one channel view of the seat) and
    its anti-windup on the drive's feedback, in deviations from the neutral angle."""

    def __init__(self, problem: CueingProblem, scale: float, w: float, zeta: float,
                 onset: tuple[float, float] | None, lead_lag: tuple[float, float] = (0.0, 0.0)
                 ) -> None:
        c = problem.plant.cushion
        static_rad_per_mps2 = c.mass_kg / (c.lever_m_per_rad * c.stiffness_Npm)
        tf = ct.tf([w * w], [1.0, 2.0 * zeta * w, w * w])
        if onset is not None:
            wh, zh = onset
            tf = tf + ct.tf([1.0, 0.0, 0.0], [1.0, 2.0 * zh * wh, wh * wh])
        lead_s, lag_s = lead_lag
        if lead_s or lag_s:
            if onset is not None and lead_s > 0 and lag_s == 0:
                raise ConfigError("classical: a lead (lead_s > 0) without a lag (lag_s = 0) "
                                  "on the onset branch is improper; set lag_s > 0")
            tf = tf * ct.tf([lead_s, 1.0], [lag_s, 1.0])
        self.transfer_function = tf * (scale * static_rad_per_mps2)
        sys = ct.ss(self.transfer_function)
        self.filter = LeadFilter(sys, problem.dt_s, problem.command_lead_s)
        f = self.filter
        # output and output rate at a sample time: [y, y'] = O x + o u (input held)
        A = np.asarray(sys.A, dtype=float)
        B = np.asarray(sys.B, dtype=float)[:, 0]
        obs = np.vstack([f.C, f.C @ A])
        self._o = np.array([f.D, float(f.C @ B)])
        self._O = obs
        self._O_pinv = np.linalg.pinv(obs)  # minimum-norm state correction
        self._lead_periods = problem.command_lead_s / problem.dt_s
        self.clipped = np.zeros(HISTORY_PERIODS, dtype=bool)
        self._target = np.zeros(2)
        self._dx = np.zeros(f.n)
        self._ox = np.zeros(2)
        self.sample = _NO_SAMPLE

    def reset(self) -> None:
        self.filter.reset()
        self.clipped.fill(False)
        self.sample = _NO_SAMPLE

    def anti_windup(self) -> None:
        """When the command whose segment the sample ends was clipped, reset the state at
        the sample's time so that the output and its rate equal the measured deviation
        and velocity, and bring it forward with the demands since."""
        f = self.filter
        k = f.k
        theta_m, v_m, age = self.sample
        if age < 0.0:
            return
        j = k - round(age + self._lead_periods)  # the command whose segment it ends
        if j >= 0 and self.clipped[j % HISTORY_PERIODS]:
            s = k - round(age)
            x = f.state_at(s)
            u = f.input_at(j)
            t = self._target
            t[0] = theta_m - self._o[0] * u
            t[1] = v_m - self._o[1] * u
            np.dot(self._O, x, out=self._ox)
            t -= self._ox
            np.dot(self._O_pinv, t, out=self._dx)
            x += self._dx
            f.replay_from(s)
        self.sample = _NO_SAMPLE
