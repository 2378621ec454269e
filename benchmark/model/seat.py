"""The four-flap seat (SPEC 11.6): flaps, channels, mixing and the channel views.

Four section-3 plants (``seat_left``, ``seat_right``, ``back_left``, ``back_right``, the
order of :meth:`~cueing_bench.model.plant.SeatConfig.thesis_four_flap`), each on its own cushion
patch with half of section 3's ``k`` and ``c_s``, so that the two pan patches together
equal the single heave channel. Three channels, in the order of the demand vector
``[u_x, u_y, u_z]``:

============  ==================  ===========================  =========================
channel       demand              flap angles (deviations)     force compared with
============  ==================  ===========================  =========================
``surge``     ``u_x = f_x``       back_left = back_right = s   ``F_BL + F_BR`` vs
                                                               ``m_back u_x``
``lateral``   ``u_y = f_y``       seat_left = +l,              ``(F_L - F_R) / 2`` vs
                                  seat_right = -l              ``g_lat (m_pan / 2) u_y``
``heave``     ``u_z = -(f_z+g0)`` seat_left = seat_right = h   ``F_L + F_R`` vs
                                                               ``m_pan u_z``
============  ==================  ===========================  =========================

Flap angles are absolute: ``theta_flap = neutral + M @ [s, l, h]`` with the mixing matrix
:data:`MIX` (``theta_L = theta_heave + theta_lat``, ``theta_R = theta_heave - theta_lat``),
each flap in ``[0, theta_max]``. :data:`UNMIX` is its left inverse (channel coordinates of
measured flap angles) and :data:`FORCE_WEIGHTS` maps the patch forces to the channel forces.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np
from cueing_bench.errors import ConfigError
from cueing_bench.model.plant import CushionParams, GSeatPlant, SeatConfig
from numpy.typing import NDArray

__all__ = [
    "CHANNELS",
    "DEMAND_AXES",
    "FLAP_NAMES",
    "FORCE_WEIGHTS",
    "MIX",
    "SCORE_CHANNELS",
    "UNMIX",
    "ChannelSpec",
    "SeatPlant",
    "channel_column",
    "flap_column",
]

#: Channels in the order of the demand vector ``[u_x, u_y, u_z]`` (SPEC 11.6).
CHANNELS: tuple[str, ...] = ("surge", "lateral", "heave")
#: Body axis of each channel's demand, in :data:`CHANNELS` order.
DEMAND_AXES: tuple[str, ...] = ("x", "y", "z")
#: Channels in the order of the score columns (heave first: the unsuffixed columns).
SCORE_CHANNELS: tuple[str, ...] = ("heave", "lateral", "surge")
#: Flap names in command order (``SeatConfig.thesis_four_flap()``).
FLAP_NAMES: tuple[str, ...] = ("seat_left", "seat_right", "back_left", "back_right")

#: Flap angle deviations from channel commands ``[s, l, h]`` (4 x 3).
MIX: NDArray[np.float64] = np.array([[0.0, 1.0, 1.0],
                                     [0.0, -1.0, 1.0],
                                     [1.0, 0.0, 0.0],
                                     [1.0, 0.0, 0.0]])
#: Channel coordinates ``[s, l, h]`` of flap angle deviations (3 x 4), ``UNMIX @ MIX = I``.
UNMIX: NDArray[np.float64] = np.array([[0.0, 0.0, 0.5, 0.5],
                                       [0.5, -0.5, 0.0, 0.0],
                                       [0.5, 0.5, 0.0, 0.0]])
#: Channel forces ``[F_surge, F_lateral, F_heave]`` from the patch forces (3 x 4).
FORCE_WEIGHTS: NDArray[np.float64] = np.array([[0.0, 0.0, 1.0, 1.0],
                                               [0.5, -0.5, 0.0, 0.0],
                                               [1.0, 1.0, 0.0, 0.0]])
for _a in (MIX, UNMIX, FORCE_WEIGHTS):
    _a.setflags(write=False)


@dataclass(frozen=True)
class ChannelSpec:
    """One cueing channel of the seat.

    Attributes
    ----------
    name : str
        ``surge``, ``lateral`` or ``heave``.
    index : int
        Position in the demand vector (:data:`CHANNELS`).
    mass_kg : float
        Mass of the target force: the channel's force is compared with ``mass_kg * u``.
    flaps : tuple of int
        Indices (:data:`FLAP_NAMES`) of the flaps it moves.
    """

    name: str
    index: int
    mass_kg: float
    flaps: tuple[int, ...]


@dataclass(frozen=True)
class SeatPlant:
    """Parameters of the four-flap seat: one :class:`~cueing_bench.model.plant.GSeatPlant` per flap
    and the channel targets (a description only; the closed loop simulates it).

    Attributes
    ----------
    flaps : tuple of GSeatPlant
        The four flaps in :data:`FLAP_NAMES` order (own limits, cam, quantisation and
        cushion patch).
    mass_pan_kg : float
        Occupant mass on the seat pan (heave target ``m_pan u_z``).
    mass_back_kg : float
        Mass of the surge target ``m_back u_x``.
    lateral_gain : float
        Lateral target ``lateral_gain (m_pan / 2) u_y``.
    layout : SeatConfig
        Flap geometry (thesis Fig. 1.6).
    """

    flaps: tuple[GSeatPlant, ...]
    mass_pan_kg: float = 70.0
    mass_back_kg: float = 35.0
    lateral_gain: float = 1.0
    layout: SeatConfig = field(default_factory=SeatConfig.thesis_four_flap)

    def __post_init__(self) -> None:
        if len(self.flaps) != len(FLAP_NAMES):
            raise ConfigError(f"a four-flap seat needs {len(FLAP_NAMES)} flaps, got "
                              f"{len(self.flaps)}")
        for name in ("mass_pan_kg", "mass_back_kg", "lateral_gain"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ConfigError(f"seat {name} must be a positive finite number, got {v}")

    @classmethod
    def from_channel_plant(cls, plant: GSeatPlant, *, mass_back_kg: float = 35.0,
                           lateral_gain: float = 1.0) -> SeatPlant:
        """The seat whose two pan patches together equal ``plant`` (SPEC 11.6): every flap
        has ``plant``'s limits, cam and quantisation and half its ``k`` and ``c_s``; the
        pan mass is ``plant``'s occupant mass."""
        c = plant.cushion

        def patch(mass_kg: float) -> GSeatPlant:
            return replace(plant, cushion=CushionParams(
                mass_kg=mass_kg, stiffness_Npm=0.5 * c.stiffness_Npm,
                damping_Nspm=0.5 * c.damping_Nspm, lever_m_per_rad=c.lever_m_per_rad))

        pan, back = patch(0.5 * c.mass_kg), patch(0.5 * mass_back_kg)
        return cls((pan, pan, back, back), mass_pan_kg=c.mass_kg, mass_back_kg=mass_back_kg,
                   lateral_gain=lateral_gain)

    # ------------------------------------------------------------------ channels
    @property
    def channels(self) -> tuple[ChannelSpec, ...]:
        """The three channels in demand order (:data:`CHANNELS`)."""
        masses = {"surge": self.mass_back_kg, "lateral": 0.5 * self.lateral_gain
                  * self.mass_pan_kg, "heave": self.mass_pan_kg}
        return tuple(ChannelSpec(name, i, masses[name],
                                 tuple(int(j) for j in np.flatnonzero(MIX[:, i])))
                     for i, name in enumerate(CHANNELS))

    def channel(self, name: str) -> ChannelSpec:
        """The channel called ``name``.

        Raises
        ------
        ConfigError
            Not one of :data:`CHANNELS`.
        """
        if name not in CHANNELS:
            raise ConfigError(f"unknown channel {name!r}; allowed: {', '.join(CHANNELS)}")
        return self.channels[CHANNELS.index(name)]

    def channel_plant(self, name: str) -> GSeatPlant:
        """The equivalent single flap of a channel: the channel force per channel angle
        ``sum_i W_ci k_i M_ic`` (and the same for ``c_s``), the channel's target mass, and
        the limits, cam and quantisation of its first flap. Heave and surge: ``k``,
        ``c_s``; lateral: ``k / 2``, ``c_s / 2``."""
        ch = self.channel(name)
        i = ch.index
        k = sum(FORCE_WEIGHTS[i, j] * self.flaps[j].cushion.stiffness_Npm * MIX[j, i]
                for j in range(len(FLAP_NAMES)))
        cs = sum(FORCE_WEIGHTS[i, j] * self.flaps[j].cushion.damping_Nspm * MIX[j, i]
                 for j in range(len(FLAP_NAMES)))
        first = self.flaps[ch.flaps[0]]
        return replace(first, cushion=CushionParams(
            mass_kg=ch.mass_kg, stiffness_Npm=float(k), damping_Nspm=float(cs),
            lever_m_per_rad=first.cushion.lever_m_per_rad))

    @property
    def theta_max_rad(self) -> NDArray[np.float64]:
        """Upper angle limit of each flap [rad] (the lower one is 0)."""
        return np.array([f.limits.theta_max_rad for f in self.flaps])

    def describe(self) -> dict[str, object]:
        """JSON-ready description (stored with the results; metrics read it)."""
        return {
            "flaps": [{"name": n, "mass_kg": f.cushion.mass_kg,
                       "stiffness_Npm": f.cushion.stiffness_Npm,
                       "damping_Nspm": f.cushion.damping_Nspm,
                       "lever_m_per_rad": f.cushion.lever_m_per_rad,
                       "theta_max_rad": f.limits.theta_max_rad,
                       "rate_max_radps": f.limits.rate_max_radps,
                       "accel_max_radps2": f.limits.accel_max_radps2}
                      for n, f in zip(FLAP_NAMES, self.flaps, strict=True)],
            "channels": {c.name: {"mass_kg": c.mass_kg,
                                  "force_weights": FORCE_WEIGHTS[c.index].tolist(),
                                  "flaps": [FLAP_NAMES[j] for j in c.flaps]}
                         for c in self.channels},
            "mass_pan_kg": self.mass_pan_kg,
            "mass_back_kg": self.mass_back_kg,
            "lateral_gain": self.lateral_gain,
        }


_UNITS = ("N", "mps2", "rad", "radps", "radps2")


def channel_column(base: str, channel: str) -> str:
    """Time-series column of a channel: ``base`` for heave, else the channel inserted
    before the unit (``force_seat_N`` -> ``force_seat_lateral_N``, ``sensed_seat`` ->
    ``sensed_seat_lateral``)."""
    if channel == "heave":
        return base
    stem, _, unit = base.rpartition("_")
    if unit in _UNITS:
        return f"{stem}_{channel}_{unit}"
    return f"{base}_{channel}"


def flap_column(quantity: str, flap: str, unit: str = "") -> str:
    """Per-flap column ``<quantity>_<flap>[_<unit>]`` (``theta``, ``seat_left``, ``rad`` ->
    ``theta_seat_left_rad``)."""
    return f"{quantity}_{flap}" + (f"_{unit}" if unit else "")
