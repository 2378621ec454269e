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

import math
from dataclasses import dataclass, field
from typing import Any

import control as ct
import numpy as np
import scipy.signal
from numpy.typing import NDArray

from benchmark.errors import ConfigError
from benchmark.perception import PerceptionModel, get_perception
from benchmark.plant import CamMap, CushionParams, FlapLimits, GSeatPlant

__all__ = ["PRESETS", "CueingProblem", "DesignModel"]

#: Names of the presets (part of the contract).
PRESETS: tuple[str, ...] = ("thesis", "default", "realtime")

_OVERRIDES = ("perception", "cushion", "dt_s", "sim_dt_s", "theta_ddot_max", "delay_s",
              "quantize", "pade_order", "cam_csv")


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
    """

    continuous: ct.StateSpace
    n_perception: int
    i_theta: int
    i_theta_dot: int
    i_demand: int
    gamma_radps: float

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
        """Output matrix of ``z = [e, theta, theta_dot]``."""
        return np.asarray(self.continuous.C)

    def discrete(self, dt_s: float) -> ct.StateSpace:
        """Exact zero-order-hold discretisation at ``dt_s`` [s]."""
        return ct.sample_system(self.continuous, dt_s, method="zoh")


@dataclass
class CueingProblem:
    """Plant, perception model, control period and simulation period, shared by all.

    Parameters
    ----------
    plant : GSeatPlant
        The flap channel being cued (heave by default).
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
    overrides : dict
        The overrides applied to the preset.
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
    overrides: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for name in ("dt_s", "sim_dt_s"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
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

    # ------------------------------------------------------------------ presets
    @classmethod
    def from_preset(cls, name: str = "default", **overrides: Any) -> CueingProblem:
        """Build a problem from a named preset (SPEC section 4).

        Parameters
        ----------
        name : str
            ``thesis``, ``default`` or ``realtime``.
        **overrides
            ``perception`` (name), ``cushion`` (``default`` | ``soft_cushion``), ``dt_s``,
            ``sim_dt_s``, ``theta_ddot_max`` (rad/s^2 or None), ``delay_s``, ``quantize``,
            ``pade_order``, ``cam_csv`` (path of a measured cam table).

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
        if name not in PRESETS:
            raise ConfigError(f"unknown preset {name!r}; allowed: {', '.join(PRESETS)}")
        unknown = sorted(set(overrides) - set(_OVERRIDES))
        if unknown:
            raise ConfigError(f"unknown problem override(s) {', '.join(unknown)}; allowed: "
                              f"{', '.join(_OVERRIDES)}")
        if name == "thesis":
            base: dict[str, Any] = dict(perception="thesis_reduced", cushion="default",
                                        dt_s=0.001, sim_dt_s=0.001, theta_ddot_max=None,
                                        delay_s=0.0, quantize=False, pade_order=3,
                                        servo="ideal")
        else:
            base = dict(perception="modified_borah", cushion="default",
                        dt_s=0.01 if name == "default" else 0.001, sim_dt_s=0.001,
                        theta_ddot_max=100.0, delay_s=0.0, quantize=True, pade_order=3,
                        servo="interpolating")
        base.update(overrides)
        try:
            cam = CamMap.from_csv(base["cam_csv"]) if base.get("cam_csv") else CamMap.standin()
            a_max = base["theta_ddot_max"]
            if isinstance(a_max, str):
                a_max = None if a_max.lower() in ("none", "") else float(a_max)
            plant = GSeatPlant(
                cushion=CushionParams.preset(str(base["cushion"])),
                limits=FlapLimits(accel_max_radps2=None if a_max is None else float(a_max)),
                cam=cam,
                quantize=_as_bool(base["quantize"], "quantize"),
            )
            return cls(plant=plant, perception=get_perception(str(base["perception"])),
                       dt_s=float(base["dt_s"]), sim_dt_s=float(base["sim_dt_s"]),
                       servo=str(base["servo"]), delay_s=float(base["delay_s"]),
                       pade_order=int(base["pade_order"]), preset=name,
                       overrides=dict(overrides))
        except (TypeError, ValueError) as exc:
            if isinstance(exc, ConfigError):
                raise
            raise ConfigError(f"preset {name!r}: invalid override value ({exc})") from None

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

    def describe(self) -> dict[str, Any]:
        """JSON-ready summary of the problem (for provenance and reports)."""
        lim = self.plant.limits
        c = self.plant.cushion
        return {
            "preset": self.preset,
            "overrides": {k: v for k, v in self.overrides.items()},
            "perception": self.perception.name,
            "dt_s": self.dt_s,
            "sim_dt_s": self.sim_dt_s,
            "servo": self.servo,
            "delay_s": self.delay_s,
            "command_lead_s": self.command_lead_s,
            "pade_order": self.pade_order,
            "gamma_radps": self.gamma_radps,
            "quantize": self.plant.quantize,
            "cam": self.plant.cam.source,
            "mass_kg": c.mass_kg,
            "stiffness_Npm": c.stiffness_Npm,
            "damping_Nspm": c.damping_Nspm,
            "lever_m_per_rad": c.lever_m_per_rad,
            "theta_max_rad": lim.theta_max_rad,
            "rate_max_radps": lim.rate_max_radps,
            "accel_max_radps2": lim.accel_max_radps2,
        }

    # ------------------------------------------------------------------ design model
    def design_model(self, *, gamma_radps: float | None = None,
                     pade_order: int | None = None) -> DesignModel:
        """The LTI design model of SPEC section 4 (continuous, python-control).

        Parameters
        ----------
        gamma_radps : float, optional
            Shaping-filter break frequency [rad/s]; default the problem's.
        pade_order : int, optional
            Pade order of the perception delay; default the problem's.
        """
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
        C = np.zeros((3, n))
        C[0, :npc] = Cp[0]
        C[1, i_th] = 1.0
        C[2, i_thd] = 1.0
        states = [f"x_p{j}" for j in range(npc)] + ["theta", "theta_dot", "x_n"]
        sys = ct.ss(A, B, C, np.zeros((3, 2)), inputs=["u", "w"], outputs=["e", "theta",
                    "theta_dot"], states=states, name="cueing_design_model")
        return DesignModel(sys, npc, i_th, i_thd, i_n, gamma)


def _as_bool(value: Any, name: str) -> bool:
    if isinstance(value, bool):
        return value
    if isinstance(value, str) and value.lower() in ("true", "1", "yes", "on"):
        return True
    if isinstance(value, str) and value.lower() in ("false", "0", "no", "off"):
        return False
    if isinstance(value, int) and value in (0, 1):
        return bool(value)
    raise ConfigError(f"problem override {name} must be true or false, got {value!r}")
