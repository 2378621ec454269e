"""The shared cueing problem: plant + perception + timing + the LTI design model.

Every model-based algorithm designs on :meth:`CueingProblem.design_model` (SPEC section 4):

.. code-block:: text

    x = [x_p, theta, theta_dot, x_n]            u = theta_ddot  (inputs [u, w])
    x_p' = A_p x_p + B_p (r k theta + r c_s theta_dot - m x_n)
    theta'' = u
    x_n' = -gamma x_n + gamma w                 (u_a = x_n, shaping filter)
    z = [e, theta, theta_dot],  e = C_p x_p     (sensed error)

with ``P(s) = C_p (sI - A_p)^-1 B_p`` the perception model's design transfer function (Pade
delay) in controllable companion form.
"""

from __future__ import annotations

import copy
import hashlib
import json
import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any

import numpy as np
import scipy.signal
from cueing_bench.errors import ConfigError
from cueing_bench.model.overrides import (
    SEAT_PRESETS,
    canonical_overrides,
    preset_base,
    validate_override,
)
from cueing_bench.model.perception import PerceptionModel, get_perception
from cueing_bench.model.plant import CamMap, CushionParams, FlapLimits, GSeatPlant
from cueing_bench.model.seat import CHANNELS, SeatPlant
from cueing_bench.units import DEG
from numpy.typing import NDArray

if TYPE_CHECKING:  # pragma: no cover
    import control as ct

__all__ = ["CueingProblem", "DesignModel"]


@dataclass(frozen=True)
class DesignModel:
    """The LTI design model of SPEC section 4 and its index bookkeeping.

    Attributes
    ----------
    continuous : control.StateSpace
        Inputs ``[u, w]`` (flap acceleration [rad/s^2], shaping-filter noise [m/s^2]);
        outputs ``z = [e, theta, theta_dot]``.
    n_perception : int
        Number of perception states ``x_p``.
    i_theta, i_theta_dot, i_demand : int
        State indices of theta, theta_dot and the demand state ``x_n``.
    gamma_radps : float
        Shaping-filter break frequency [rad/s].
    i_sustained : int or None
        State index of the sustained-force state ``z_sus`` (SPEC 12.4; the last state of
        the perception block), None without it.
    """

    continuous: ct.StateSpace
    n_perception: int
    i_theta: int
    i_theta_dot: int
    i_demand: int
    gamma_radps: float
    i_sustained: int | None = None

    def sustained_weight(self, Q_sus: float) -> NDArray[np.float64]:
        """The state weight ``Q_sus e_s e_s'`` of the sustained-force cost ``Q_sus
        z_sus^2`` [1/N^2] (zeros without the state)."""
        n = self.A.shape[0]
        W = np.zeros((n, n))
        if self.i_sustained is not None:
            W[self.i_sustained, self.i_sustained] = Q_sus
        return W

    @property
    def A(self) -> NDArray[np.float64]:
        """State matrix."""
        return np.asarray(self.continuous.A)

    @property
    def B_u(self) -> NDArray[np.float64]:
        """Input matrix of the control ``u`` (flap acceleration), shape (n, 1)."""
        return np.asarray(self.continuous.B)[:, [0]]

    @property
    def C_z(self) -> NDArray[np.float64]:
        """Output matrix of ``z = [e, theta, theta_dot]`` (without ``z_sus``)."""
        return np.asarray(self.continuous.C)[:3]

    def discrete(self, dt_s: float) -> ct.StateSpace:
        """Exact zero-order-hold discretisation at ``dt_s`` [s]."""
        import control as ct
        return ct.sample_system(self.continuous, dt_s, method="zoh")



@dataclass(frozen=True)
class CueingProblem:
    """Plant, perception model, control period and simulation period, shared by all.

    Immutable (SPEC 11.1): algorithms read it, nobody changes it; the closed loop builds a
    :class:`~cueing_bench.model.flap_drive.FlapSimulator` from it for each run.

    Parameters
    ----------
    plant : GSeatPlant
        The design view of the flap channel: what algorithms see and design on.
    perception : PerceptionModel
        Force -> sensed pressure model used for design and evaluation.
    dt_s : float
        Control period [s]: ``step()`` is called every ``dt_s``.
    sim_dt_s : float
        Simulation and evaluation period [s]; ``dt_s`` must be a whole multiple.
    servo : str
        ``ideal`` (flap at ``t_k`` is the command, ``thesis``) or ``interpolating`` (the
        drive moves linearly to the new command over the next control period).
    delay_s : float
        Extra transport delay [s], a whole multiple of ``sim_dt_s``.
    pade_order : int
        Pade order for the design model of a delayed perception model.
    gamma_radps : float
        Shaping-filter break frequency [rad/s] of the demand model.
    preset : str
        Name of the preset this problem came from (for reports).
    overrides : Mapping
        The canonical overrides applied to the preset (read-only).
    feedback_delay_periods : int
        Extra age [control periods] of the position feedback sample (SPEC 11.1).
    true_plant : GSeatPlant or None
        The plant the harness simulates when it differs from the design view (``design.*``
        overrides, SPEC 11.3); algorithms never read it. None: the design view is exact.
    preload_rad : float
        Neutral angle of every flap [rad] (SPEC 11.6, override ``preload_deg``): the
        harness ramps the flaps to it in an unscored warm-up before t = 0, algorithms
        start at it, and its force is the t = 0 reference of the scores.
    seat : SeatPlant or None
        The four-flap seat (design view) of a multi-channel problem (preset
        ``four_flap``); None for the single equivalent heave channel. ``plant`` is then the
        heave channel's equivalent flap.
    true_seat : SeatPlant or None
        The seat the harness simulates when it differs from ``seat``; never read by
        algorithms.
    channel : str
        The channel a single-channel problem cues: ``heave`` (default) or, for a channel
        view of a seat (:meth:`channel_problem`), ``lateral`` or ``surge``.
    host_hz : float
        Rate [Hz] of the simulator host that delivers the demand frames (SPEC 12.7,
        presets ``host50``/``host60``): the controller sees only delivered frames, with
        jitter and drops; 0: the controller reads the demand at every control period.
    """

    plant: GSeatPlant
    perception: PerceptionModel
    dt_s: float
    sim_dt_s: float
    servo: str = "interpolating"
    delay_s: float = 0.0
    pade_order: int = 3
    gamma_radps: float = 1.0
    preset: str = "custom"
    overrides: Mapping[str, Any] = field(default_factory=dict)
    feedback_delay_periods: int = 0
    true_plant: GSeatPlant | None = field(default=None, repr=False)
    preload_rad: float = 0.0
    seat: SeatPlant | None = None
    true_seat: SeatPlant | None = field(default=None, repr=False)
    channel: str = "heave"
    host_hz: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "overrides", FrozenDict(self.overrides))
        hz = self.host_hz
        if isinstance(hz, bool) or not (isinstance(hz, (int, float)) and math.isfinite(hz)
                                        and (hz == 0 or 1.0 <= hz <= 250.0)):
            # above 250 Hz the +-2 ms jitter could reorder frames (SPEC 12.7)
            raise ConfigError(f"problem host_hz must be 0 (no host) or a rate in [1, 250] "
                              f"Hz, got {hz!r}")
        p = self.preload_rad
        theta_max = self.plant.limits.theta_max_rad
        if isinstance(p, bool) or not (isinstance(p, (int, float)) and math.isfinite(p)
                                       and 0.0 <= p <= theta_max):
            raise ConfigError(f"problem preload_rad must lie in [0, {theta_max:.6g}] rad (the "
                              f"flap's angle range), got {p!r}")
        if self.channel not in CHANNELS:
            raise ConfigError(f"problem channel must be one of {', '.join(CHANNELS)}, got "
                              f"{self.channel!r}")
        if self.seat is not None and self.channel != "heave":
            raise ConfigError("a channel view is single-channel: it has no seat")
        for name in ("dt_s", "sim_dt_s"):
            value = getattr(self, name)
            if isinstance(value, bool) or not (isinstance(value, (int, float))
                                               and math.isfinite(value) and value > 0):
                raise ConfigError(f"problem {name} must be a positive number of seconds, "
                                  f"got {value!r}")
        ratio = self.dt_s / self.sim_dt_s
        if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
            raise ConfigError(f"problem dt_s ({self.dt_s} s) must be a whole multiple of "
                              f"sim_dt_s ({self.sim_dt_s} s)")
        if self.servo not in ("ideal", "interpolating"):
            raise ConfigError(f"problem servo must be ideal or interpolating, got {self.servo!r}")
        d = self.delay_s / self.sim_dt_s
        if self.delay_s < 0 or abs(d - round(d)) > 1e-9:
            raise ConfigError(f"problem delay_s ({self.delay_s} s) must be >= 0 and a whole "
                              f"multiple of sim_dt_s ({self.sim_dt_s} s)")
        if not (isinstance(self.pade_order, int) and self.pade_order >= 1):
            raise ConfigError(f"problem pade_order must be a positive integer, "
                              f"got {self.pade_order!r}")
        if not (math.isfinite(self.gamma_radps) and self.gamma_radps > 0):
            raise ConfigError(f"gamma_radps must be > 0, got {self.gamma_radps}")
        f = self.feedback_delay_periods
        if isinstance(f, bool) or not isinstance(f, int) or f < 0:
            raise ConfigError(f"problem feedback_delay_periods must be an integer >= 0, "
                              f"got {f!r}")

    # ------------------------------------------------------------------ presets
    @classmethod
    def from_preset(cls, name: str = "default", **overrides: Any) -> CueingProblem:
        """Build a problem from a named preset (SPEC sections 4 and 11.3).

        Parameters
        ----------
        name : str
            ``thesis``, ``default``, ``realtime``, ``four_flap`` (``default`` with the
            four-flap seat, SPEC 11.6), ``flight`` and ``flight_realtime`` (``default`` and
            ``realtime`` with the flaps' common neutral ``preload_deg = 4``, SPEC 12.6),
            ``host60`` and ``host50`` (``flight`` fed by a 60 / 50 Hz host with jitter and
            dropped frames, SPEC 12.7).
        **overrides
            Keys of :data:`OVERRIDES`: ``perception`` (name), ``cushion`` (``default`` |
            ``soft_cushion``), ``dt_s``, ``sim_dt_s``, ``theta_ddot_max`` (rad/s^2 or
            None), ``delay_s``, ``quantize``, ``quantum_deg``, ``quantum_at`` (``disk`` |
            ``motor`` | ``off``), ``pade_order``, ``cam_csv`` (a measured cam table),
            ``mass_kg``, ``stiffness_Npm``, ``damping_Nspm``, ``lever_m_per_rad``,
            ``feedback_delay_periods``, ``preload_deg`` (neutral angle of every flap,
            0..16.5 deg), ``drive_shaping`` (the drive's command shaping, SPEC 12.5;
            true by default), and for ``four_flap`` ``lateral_gain`` and ``mass_back_kg``;
            ``design.<key>`` for the plant keys and
            ``cam_csv`` changes only the design view (the plant the harness simulates
            stays as the other keys say). Dotted keys are passed as
            ``**{"design.stiffness_Npm": 2.4e4}``.

        Raises
        ------
        ConfigError
            Unknown preset or override, or an invalid value.

        Examples
        --------
        >>> p = CueingProblem.from_preset("thesis")
        >>> p.dt_s, p.command_lead_s
        (0.001, 0.0)
        """
        canon = canonical_overrides(name, overrides)
        base = preset_base(name)
        raw = {k: validate_override(k, v) for k, v in overrides.items()}
        values = dict(base)
        values.update({k: v for k, v in canon.items() if not k.startswith("design.")})
        cam_path = raw.get("cam_csv")
        cam = CamMap.from_csv(cam_path) if cam_path else CamMap.standin()
        a_max = values["theta_ddot_max"]
        limits = FlapLimits(accel_max_radps2=None if a_max is None else float(a_max))

        def cushion(vals: Mapping[str, Any]) -> CushionParams:
            return CushionParams(mass_kg=vals["mass_kg"], stiffness_Npm=vals["stiffness_Npm"],
                                 damping_Nspm=vals["damping_Nspm"],
                                 lever_m_per_rad=vals["lever_m_per_rad"])

        true_plant = GSeatPlant(cushion=cushion(values), limits=limits, cam=cam,
                                quantum_deg=values["quantum_deg"],
                                quantum_at=values["quantum_at"],
                                drive_shaping=bool(values["drive_shaping"]))
        design_keys = {k.removeprefix("design."): v for k, v in canon.items()
                       if k.startswith("design.")}
        plant = true_plant
        if design_keys:
            dvals = dict(values)
            dvals.update({k: v for k, v in design_keys.items() if k != "cam_csv"})
            design_cam = (CamMap.from_csv(raw["design.cam_csv"]) if "cam_csv" in design_keys
                          else cam)
            plant = replace(true_plant, cushion=cushion(dvals), cam=design_cam)
            if design_cam is not cam:  # the drive inverts commands through the design cam
                true_plant = replace(true_plant, drive_cam=design_cam)
        seat = true_seat = None
        if name in SEAT_PRESETS:
            kw = dict(mass_back_kg=float(values["mass_back_kg"]),
                      lateral_gain=float(values["lateral_gain"]))
            seat = SeatPlant.from_channel_plant(plant, **kw)
            if plant is not true_plant:
                true_seat = SeatPlant.from_channel_plant(true_plant, **kw)
        return cls(plant=plant, perception=get_perception(str(values["perception"])),
                   dt_s=float(values["dt_s"]), sim_dt_s=float(values["sim_dt_s"]),
                   servo=str(values["servo"]), delay_s=float(values["delay_s"]),
                   pade_order=int(values["pade_order"]), preset=name, overrides=canon,
                   feedback_delay_periods=int(values["feedback_delay_periods"]),
                   true_plant=None if plant is true_plant else true_plant,
                   preload_rad=float(values["preload_deg"]) * DEG, seat=seat,
                   true_seat=true_seat, host_hz=float(values["host_hz"]))

    @property
    def simulated_plant(self) -> GSeatPlant:
        """The plant the harness simulates (the true plant; the design view when equal)."""
        return self.true_plant if self.true_plant is not None else self.plant

    @property
    def simulated_seat(self) -> SeatPlant | None:
        """The seat the harness simulates (the true seat; the design view when equal)."""
        return self.true_seat if self.true_seat is not None else self.seat

    @property
    def neutral_rad(self) -> float:
        """Neutral angle of every flap [rad]: the preload (0 without one)."""
        return self.preload_rad

    @property
    def channels(self) -> tuple[str, ...]:
        """The channels the problem cues: all of :data:`~cueing_bench.model.seat.CHANNELS` (in
        demand order) for a seat, else the one channel."""
        return CHANNELS if self.seat is not None else (self.channel,)

    def design_view(self) -> CueingProblem:
        """A private copy for an algorithm: the design view only (SPEC 11.1, 11.3)."""
        return copy.deepcopy(replace(self, true_plant=None, true_seat=None))

    def channel_problem(self, name: str) -> CueingProblem:
        """The single-channel view of one channel of the seat (design view only): its
        equivalent flap (:meth:`~cueing_bench.model.seat.SeatPlant.channel_plant`) as ``plant``,
        the same timing, perception and preload; an algorithm built on it cues that
        channel's demand as if it were a single flap.

        Raises
        ------
        ConfigError
            The problem has no seat, or ``name`` is not a channel.
        """
        if self.seat is None:
            raise ConfigError("channel_problem() needs a four-flap problem (preset "
                              "four_flap)")
        plant = self.seat.channel_plant(name)
        return copy.deepcopy(replace(self, plant=plant, seat=None, true_seat=None,
                                     true_plant=None, channel=name))

    @property
    def problem_hash(self) -> str:
        """Stable hash of the preset and the canonical overrides (SPEC 11.4)."""
        text = json.dumps({"preset": self.preset, "overrides": dict(self.overrides)},
                          sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()[:16]

    # ------------------------------------------------------------------ timing
    @property
    def steps_per_control(self) -> int:
        """Simulation samples per control period."""
        return round(self.dt_s / self.sim_dt_s)

    @property
    def command_lead_s(self) -> float:
        """Time [s] from a ``step()`` call until the flap should be at its command."""
        servo_lag = self.dt_s if self.servo == "interpolating" else 0.0
        return servo_lag + self.delay_s

    @property
    def feedback_age_periods(self) -> float:
        """Age [control periods] of the position feedback sample at each step (SPEC 11.1):
        0 with an interpolating servo and no extra delay, 1 with the ideal servo, plus
        ``feedback_delay_periods``. The sample is the last servo segment that ended at or
        before ``t_k`` (segments end one command lead after their ``step()`` call)."""
        lead = self.command_lead_s / self.dt_s
        since = max(1, math.ceil(lead - 1e-9))  # periods since that segment's step() call
        return round(self.feedback_delay_periods + since - lead, 9)

    def describe(self) -> dict[str, Any]:
        """JSON-ready summary of the problem (for provenance and reports)."""
        out = {
            "preset": self.preset,
            "problem_hash": self.problem_hash,
            "overrides": dict(self.overrides),
            "perception": self.perception.name,
            "dt_s": self.dt_s,
            "sim_dt_s": self.sim_dt_s,
            "servo": self.servo,
            "delay_s": self.delay_s,
            "command_lead_s": self.command_lead_s,
            "feedback_delay_periods": self.feedback_delay_periods,
            "pade_order": self.pade_order,
            "gamma_radps": self.gamma_radps,
            "preload_rad": self.preload_rad,
            "channel": self.channel,
            "host_hz": self.host_hz,
            **_plant_description(self.plant),
        }
        if self.true_plant is not None:
            out["true_plant"] = _plant_description(self.true_plant)
        if self.seat is not None:
            out["seat"] = self.seat.describe()
        if self.true_seat is not None:
            out["true_seat"] = self.true_seat.describe()
        return out

    # ------------------------------------------------------------------ design model
    def design_model(self, *, gamma_radps: float | None = None,
                     pade_order: int | None = None,
                     sustained_hz: float | None = None) -> DesignModel:
        """The LTI design model of SPEC section 4 (continuous, python-control).

        Parameters
        ----------
        gamma_radps : float, optional
            Shaping-filter break frequency [rad/s]; default the problem's.
        pade_order : int, optional
            Pade order of the perception delay; default the problem's.
        sustained_hz : float, optional
            Add the sustained-force state of SPEC 12.4, ``z_sus = LP1(F_seat - m u)`` with
            a first-order low-pass of this corner [Hz], as the last state of the
            perception block (it is driven by the same force ``r k theta + r c_s
            theta_dot - m x_n``), and the output ``z_sus`` [N] after ``theta_dot``. None
            (default): the model of section 4, unchanged.
        """
        import control as ct
        gamma = self.gamma_radps if gamma_radps is None else float(gamma_radps)
        if not (math.isfinite(gamma) and gamma > 0):
            raise ConfigError(f"gamma_radps must be > 0, got {gamma}")
        order = self.pade_order if pade_order is None else int(pade_order)
        P = self.perception.design_tf(order)
        num = np.asarray(P.num[0][0], dtype=float)
        den = np.asarray(P.den[0][0], dtype=float)
        Ap, Bp, Cp, Dp = scipy.signal.tf2ss(num, den)  # controllable companion form
        if np.any(np.abs(Dp) > 0):
            raise ConfigError("the perception design model must be strictly proper")
        if sustained_hz is not None:
            if not (math.isfinite(sustained_hz) and sustained_hz > 0):
                raise ConfigError(f"sustained_hz must be > 0, got {sustained_hz}")
            w = 2.0 * math.pi * sustained_hz
            k_p = Ap.shape[0]
            Ap = np.block([[Ap, np.zeros((k_p, 1))], [np.zeros((1, k_p)), np.array([[-w]])]])
            Bp = np.vstack([Bp, [[w]]])
            Cp = np.hstack([Cp, [[0.0]]])
        npc = Ap.shape[0]
        c = self.plant.cushion
        r, k, cs, m = c.lever_m_per_rad, c.stiffness_Npm, c.damping_Nspm, c.mass_kg
        n = npc + 3
        i_th, i_thd, i_n = npc, npc + 1, npc + 2
        A = np.zeros((n, n))
        A[:npc, :npc] = Ap
        A[:npc, i_th] = Bp[:, 0] * r * k
        A[:npc, i_thd] = Bp[:, 0] * r * cs
        A[:npc, i_n] = -Bp[:, 0] * m
        A[i_th, i_thd] = 1.0
        A[i_n, i_n] = -gamma
        B = np.zeros((n, 2))
        B[i_thd, 0] = 1.0
        B[i_n, 1] = gamma
        n_out = 3 if sustained_hz is None else 4
        C = np.zeros((n_out, n))
        C[0, :npc] = Cp[0]
        C[1, i_th] = 1.0
        C[2, i_thd] = 1.0
        states = [f"x_p{j}" for j in range(npc)] + ["theta", "theta_dot", "x_n"]
        outputs = ["e", "theta", "theta_dot"]
        i_sus = None
        if sustained_hz is not None:
            i_sus = npc - 1
            C[3, i_sus] = 1.0
            states[i_sus] = "z_sus"
            outputs.append("z_sus")
        sys = ct.ss(A, B, C, np.zeros((n_out, 2)), inputs=["u", "w"], outputs=outputs,
                    states=states, name="cueing_design_model")
        return DesignModel(sys, npc, i_th, i_thd, i_n, gamma, i_sus)


class FrozenDict(dict[str, Any]):
    """A read-only dict that pickles and deep-copies (unlike ``MappingProxyType``)."""

    def _read_only(self, *args: Any, **kwargs: Any) -> Any:
        raise TypeError("the problem's overrides are read-only")

    __setitem__ = __delitem__ = _read_only
    clear = pop = popitem = setdefault = update = __ior__ = _read_only

    def __reduce__(self) -> tuple[Any, ...]:
        return (FrozenDict, (dict(self),))


def _plant_description(plant: GSeatPlant) -> dict[str, Any]:
    lim = plant.limits
    c = plant.cushion
    return {
        "quantize": plant.quantize,
        "quantum_deg": plant.quantum_deg,
        "quantum_at": plant.quantum_at,
        "drive_shaping": plant.drive_shaping,
        "cam": plant.cam.source,
        **({"drive_cam": plant.drive_cam.source} if plant.drive_cam is not None else {}),
        "mass_kg": c.mass_kg,
        "stiffness_Npm": c.stiffness_Npm,
        "damping_Nspm": c.damping_Nspm,
        "lever_m_per_rad": c.lever_m_per_rad,
        "theta_max_rad": lim.theta_max_rad,
        "rate_max_radps": lim.rate_max_radps,
        "accel_max_radps2": lim.accel_max_radps2,
    }
