"""The G-seat plant: flap kinematics, limits, cam map, quantisation and cushion force.

One equivalent heave flap by default (the two seat-pan flaps acting together); the
thesis's four-flap seat is a :class:`SeatConfig` of the same classes. SPEC section 3.

The moving flap of a run (the drive's shaping, quantiser and limits, in the order of
operations of SPEC 3 and 12.5) is :class:`cueing_bench.model.flap_drive.FlapSimulator`.
"""

from __future__ import annotations

import bisect
import csv
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from cueing_bench.errors import ConfigError
from cueing_bench.model.exact import AffineSegments
from cueing_bench.units import DEG
from numpy.typing import NDArray

__all__ = [
    "LIMIT_ACCEL",
    "LIMIT_ANGLE",
    "LIMIT_RATE",
    "CamMap",
    "CushionParams",
    "Flap",
    "FlapLimits",
    "GSeatPlant",
    "SeatConfig",
    "drive_target_rad",
]

#: Flag bit: the command was clamped to the angle limits.
LIMIT_ANGLE = 1
#: Flag bit: the rate limit shortened the move.
LIMIT_RATE = 2
#: Flag bit: the acceleration limit (or braking before a position limit) changed the move.
LIMIT_ACCEL = 4

#: Maximum flap angle [rad] (16.5 deg).
THETA_MAX_RAD = 16.5 * DEG
#: Maximum flap rate [rad/s]: 600 rad/s of motor through 3675 deg per 16.5 deg of flap.
RATE_MAX_RADPS = 600.0 * 16.5 / 3675.0
#: Full cam-disk travel [deg] for the full flap travel.
DISK_MAX_DEG = 136.5
#: EtherCAT target resolution [deg of disk].
DISK_STEP_DEG = 0.1


@dataclass(frozen=True)
class CushionParams:
    """Occupant and cushion parameters of one flap channel.

    Attributes
    ----------
    mass_kg : float
        Occupant mass carried by the channel [kg] (vehicle force ``F_a = m u_a``).
    stiffness_Npm : float
        Cushion stiffness ``k`` [N/m].
    damping_Nspm : float
        Cushion damping ``c_s`` [N s/m].
    lever_m_per_rad : float
        Lever arm ``r`` [m/rad]: cushion compression ``x = r theta``.
    """

    mass_kg: float = 70.0
    stiffness_Npm: float = 2.0e4
    damping_Nspm: float = 3000.0
    lever_m_per_rad: float = 0.10

    def __post_init__(self) -> None:
        for name in ("mass_kg", "stiffness_Npm", "lever_m_per_rad"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ConfigError(f"cushion {name} must be a positive finite number, got {value}")
        if not (math.isfinite(self.damping_Nspm) and self.damping_Nspm >= 0):
            raise ConfigError(f"cushion damping_Nspm must be >= 0, got {self.damping_Nspm}")

    @classmethod
    def preset(cls, name: str) -> CushionParams:
        """``default`` (c_s = 3000 N s/m) or ``soft_cushion`` (c_s = 500 N s/m)."""
        if name == "default":
            return cls()
        if name == "soft_cushion":
            return cls(damping_Nspm=500.0)
        raise ConfigError(f"unknown cushion {name!r}; allowed: default, soft_cushion")

    def force_raw_N(self, theta_rad: NDArray[np.float64] | float,
                    theta_dot_radps: NDArray[np.float64] | float) -> NDArray[np.float64]:
        """The cushion force law ``r (k theta + c_s theta_dot)`` [N] before the contact-loss
        floor: the one place the law is written (the closed loop, the scoring and
        :meth:`force_N` use it)."""
        return self.lever_m_per_rad * (self.stiffness_Npm * np.asarray(theta_rad)
                                       + self.damping_Nspm * np.asarray(theta_dot_radps))

    def force_N(self, theta_rad: NDArray[np.float64] | float,
                theta_dot_radps: NDArray[np.float64] | float) -> NDArray[np.float64]:
        """Seat force ``max(0, r (k theta + c_s theta_dot))`` [N] (contact loss floor)."""
        return np.maximum(self.force_raw_N(theta_rad, theta_dot_radps), 0.0)

    def force_segments(self, theta_rad: NDArray[np.float64], theta_dot_radps: NDArray[np.float64],
                       h_s: float) -> AffineSegments:
        """The force (before the floor) of a flap moving linearly between samples of period
        ``h_s`` [s]: affine inside sample ``i``, from the law at ``theta[i]`` to the law at
        ``theta[i + 1]`` with the segment's rate ``theta_dot[i]`` (the last sample holds)."""
        theta_next = np.concatenate([theta_rad[1:], theta_rad[-1:]])
        return AffineSegments(self.force_raw_N(theta_rad, theta_dot_radps),
                              self.force_raw_N(theta_next, theta_dot_radps), h_s)

    def rest_force_N(self, neutral_rad: float) -> float:
        """Force [N] of the patch at rest at ``neutral_rad`` (the preload's force, SPEC 11.6;
        0 without a preload)."""
        return max(0.0, self.lever_m_per_rad * self.stiffness_Npm * neutral_rad) \
            if neutral_rad else 0.0


@dataclass(frozen=True)
class FlapLimits:
    """Hard limits at the flap.

    Attributes
    ----------
    theta_max_rad : float
        Upper angle limit [rad]; the lower one is 0 (flap retracted).
    rate_max_radps : float
        ``|theta_dot|`` limit [rad/s].
    accel_max_radps2 : float or None
        ``|theta_ddot|`` limit [rad/s^2] between control segments, or None for none.
    """

    theta_max_rad: float = THETA_MAX_RAD
    rate_max_radps: float = RATE_MAX_RADPS
    accel_max_radps2: float | None = 100.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.theta_max_rad) and self.theta_max_rad > 0):
            raise ConfigError(f"theta_max_rad must be > 0, got {self.theta_max_rad}")
        if not (math.isfinite(self.rate_max_radps) and self.rate_max_radps > 0):
            raise ConfigError(f"rate_max_radps must be > 0, got {self.rate_max_radps}")
        a = self.accel_max_radps2
        if a is not None and not (math.isfinite(a) and a > 0):
            raise ConfigError(f"theta_ddot_max must be > 0 rad/s^2 or None, got {a}")


@dataclass(frozen=True, eq=False)
class CamMap:
    """Monotone map between cam-disk angle and flap angle, from a table of points.

    Between points the map is linear (as for measured points); the inverse is the same
    piecewise-linear map read the other way.

    Attributes
    ----------
    disk_deg, flap_deg : ndarray
        Strictly increasing tables [deg], starting at (0, 0).
    source : str
        ``stand-in`` or the path of the measured CSV.
    """

    disk_deg: NDArray[np.float64]
    flap_deg: NDArray[np.float64]
    source: str = "stand-in"

    def __post_init__(self) -> None:
        d = np.array(self.disk_deg, dtype=float)  # a private, read-only copy
        f = np.array(self.flap_deg, dtype=float)
        where = self.source
        if d.ndim != 1 or d.shape != f.shape or d.size < 2:
            raise ConfigError(f"{where}: cam table needs >= 2 rows of disk_deg, flap_deg")
        if not (np.all(np.isfinite(d)) and np.all(np.isfinite(f))):
            raise ConfigError(f"{where}: cam table has non-finite values")
        for col, values in (("disk_deg", d), ("flap_deg", f)):
            bad = np.flatnonzero(np.diff(values) <= 0)
            if bad.size:
                raise ConfigError(f"{where}: column {col} is not strictly increasing at row "
                                  f"{int(bad[0]) + 2}; the cam map must be monotone")
        d.setflags(write=False)
        f.setflags(write=False)
        object.__setattr__(self, "disk_deg", d)
        object.__setattr__(self, "flap_deg", f)
        # plain lists for scalar look-ups in the closed loop (bisect on a list is about an
        # order of magnitude cheaper than np.interp on a scalar)
        object.__setattr__(self, "_d", d.tolist())
        object.__setattr__(self, "_f", f.tolist())

    def __deepcopy__(self, memo: dict[int, Any]) -> CamMap:
        """The map itself: it is immutable (frozen, read-only tables), and copying a
        measured table of tens of thousands of points would dominate every deep copy of
        a problem."""
        return self

    @classmethod
    def standin(cls, theta_max_rad: float = THETA_MAX_RAD,
                disk_max_deg: float = DISK_MAX_DEG) -> CamMap:
        """Stand-in table ``flap/flap_max = u + 0.15 sin(pi u)``, ``u = disk/disk_max``,
        tabulated every 0.01 deg of disk."""
        disk = np.linspace(0.0, disk_max_deg, round(disk_max_deg / 0.01) + 1)
        u = disk / disk_max_deg
        flap = (u + 0.15 * np.sin(np.pi * u)) / 1.0 * (theta_max_rad / DEG)
        return cls(disk, flap, "stand-in")

    @classmethod
    def from_csv(cls, path: str | Path) -> CamMap:
        """Load a measured cam table with columns ``disk_deg, flap_deg``.

        Raises
        ------
        ConfigError
            Missing file or column, non-numeric cell, or a table that is not monotone.
        """
        p = Path(path)
        if p.exists() and not p.is_file():  # a FIFO or a device would block or never end
            raise ConfigError(f"{p}: not a regular file (a cam table is a CSV file)")
        if p.is_file() and p.stat().st_size > 16 * 2**20:
            raise ConfigError(f"{p}: {p.stat().st_size / 2**20:.0f} MiB is too large for a "
                              "cam table (16 MiB at most)")
        try:
            with p.open(newline="", encoding="utf-8-sig") as fh:
                rows = [r for r in csv.reader(line for line in fh if not line.startswith("#"))]
        except OSError as exc:
            raise ConfigError(f"{p}: cannot read cam table ({exc.strerror})") from None
        except UnicodeDecodeError:
            raise ConfigError(f"{p}: not a text CSV cam table") from None
        if not rows:
            raise ConfigError(f"{p}: empty cam table")
        header = [h.strip() for h in rows[0]]
        for col in ("disk_deg", "flap_deg"):
            if col not in header:
                raise ConfigError(f"{p}: missing column {col!r} (have {', '.join(header)})")
        i_d, i_f = header.index("disk_deg"), header.index("flap_deg")
        disk, flap = [], []
        for n, row in enumerate(rows[1:], start=2):
            try:
                disk.append(float(row[i_d]))
                flap.append(float(row[i_f]))
            except (ValueError, IndexError):
                raise ConfigError(f"{p}: row {n} has a non-numeric disk_deg/flap_deg") from None
        return cls(np.array(disk), np.array(flap), str(p))

    def content_hash(self) -> str:
        """SHA-256 (16 hex digits) of the table (the cam's identity in problem hashes)."""
        import hashlib

        h = hashlib.sha256(self.disk_deg.tobytes())
        h.update(self.flap_deg.tobytes())
        return h.hexdigest()[:16]

    @property
    def disk_max_deg(self) -> float:
        """Full disk travel [deg]."""
        return float(self.disk_deg[-1])

    def flap_to_disk_deg(self, flap_deg: float) -> float:
        """Inverse map: flap angle [deg] -> disk angle [deg] (clamped to the table)."""
        return _interp(flap_deg, self._f, self._d)  # type: ignore[attr-defined]

    def disk_to_flap_deg(self, disk_deg: float) -> float:
        """Forward map: disk angle [deg] -> flap angle [deg] (clamped to the table)."""
        return _interp(disk_deg, self._d, self._f)  # type: ignore[attr-defined]

    def quantise_rad(self, theta_rad: float, disk_quantum_deg: float = DISK_STEP_DEG) -> float:
        """Flap -> disk -> rounded to ``disk_quantum_deg`` of disk (half away from zero)
        -> flap [rad]."""
        disk = self.flap_to_disk_deg(theta_rad / DEG)
        steps = math.floor(abs(disk) / disk_quantum_deg + 0.5)
        disk_q = math.copysign(steps * disk_quantum_deg, disk)
        disk_q = min(max(disk_q, 0.0), self.disk_max_deg)
        return self.disk_to_flap_deg(disk_q) * DEG

    def disk_command_tenths(self, theta_rad: float) -> int:
        """Hardware command: disk target in tenths of a degree (EtherCAT unit)."""
        disk = self.flap_to_disk_deg(theta_rad / DEG)
        return math.floor(abs(disk) / DISK_STEP_DEG + 0.5)


def drive_target_rad(theta_rad: float, drive_cam: CamMap, true_cam: CamMap,
                     disk_quantum_deg: float | None) -> float:
    """The flap angle [rad] a drive that inverts commands through ``drive_cam`` reaches
    when ``true_cam`` moves the flap (SPEC 11.3): flap -> disk through ``drive_cam`` ->
    rounded to the quantum (when given) -> flap through ``true_cam``."""
    disk = drive_cam.flap_to_disk_deg(theta_rad / DEG)
    if disk_quantum_deg is not None:
        disk = math.copysign(math.floor(abs(disk) / disk_quantum_deg + 0.5)
                             * disk_quantum_deg, disk)
    disk = min(max(disk, 0.0), true_cam.disk_max_deg)
    return true_cam.disk_to_flap_deg(disk) * DEG


def _interp(x: float, xs: list[float], ys: list[float]) -> float:
    """Piecewise-linear interpolation of a scalar in increasing ``xs``, as np.interp."""
    if x <= xs[0]:
        return ys[0]
    if x >= xs[-1]:
        return ys[-1]
    i = bisect.bisect_right(xs, x)
    x0, x1 = xs[i - 1], xs[i]
    return ys[i - 1] + (ys[i] - ys[i - 1]) * (x - x0) / (x1 - x0)


@dataclass(frozen=True)
class Flap:
    """One flap actuator of a G-seat.

    Attributes
    ----------
    name : str
        Label, e.g. ``seat_left``.
    channel : str
        ``heave`` (seat pan, cues ``u_a = -(f_z + g0)``) or ``surge`` (backrest, ``f_x``).
    position_m : tuple of float
        Flap pivot in the seat frame (x forward, y right, z down) [m].
    normal : tuple of float
        Unit direction of the force the flap applies to the pilot.
    """

    name: str
    channel: str
    position_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    normal: tuple[float, float, float] = (0.0, 0.0, -1.0)

    def __post_init__(self) -> None:
        if self.channel not in ("heave", "surge"):
            raise ConfigError(f"flap {self.name!r}: channel must be heave or surge, "
                              f"got {self.channel!r}")
        n = np.asarray(self.normal, dtype=float)
        if n.shape != (3,) or not math.isclose(float(np.linalg.norm(n)), 1.0, rel_tol=1e-6):
            raise ConfigError(f"flap {self.name!r}: normal must be a unit 3-vector")


@dataclass(frozen=True)
class SeatConfig:
    """A G-seat as a set of flaps; channels with several flaps act as one equivalent flap.

    The default is the single equivalent heave flap (the two seat-pan flaps together).
    """

    flaps: tuple[Flap, ...] = (Flap("seat_pan", "heave"),)

    @classmethod
    def thesis_four_flap(cls) -> SeatConfig:
        """The thesis's seat (Fig. 1.6): two seat-pan and two backrest flaps."""
        return cls((
            Flap("seat_left", "heave", (0.10, -0.10, 0.0), (0.0, 0.0, -1.0)),
            Flap("seat_right", "heave", (0.10, 0.10, 0.0), (0.0, 0.0, -1.0)),
            Flap("back_left", "surge", (-0.05, -0.10, -0.30), (1.0, 0.0, 0.0)),
            Flap("back_right", "surge", (-0.05, 0.10, -0.30), (1.0, 0.0, 0.0)),
        ))

    def channels(self) -> list[str]:
        """Distinct channels, in first-appearance order."""
        seen: list[str] = []
        for f in self.flaps:
            if f.channel not in seen:
                seen.append(f.channel)
        return seen


#: Motor-to-disk ratio: the motor turns 3675 deg while the disk turns 136.5 deg over the
#: full flap travel (thesis section 1.3).
MOTOR_PER_DISK = 3675.0 / DISK_MAX_DEG
#: Where the position quantum applies (SPEC 11.3).
QUANTUM_AT = ("disk", "motor", "off")


@dataclass(frozen=True)
class GSeatPlant:
    """Parameters of one flap channel: cushion, limits, cam map and quantisation.

    A description only (python-control's idiom: systems hold no run state); the closed
    loop moves a :class:`FlapSimulator` built from it for each run.

    Parameters
    ----------
    cushion : CushionParams
        Occupant mass and cushion parameters.
    limits : FlapLimits
        Angle, rate and optional acceleration limits.
    cam : CamMap
        Disk/flap map (stand-in by default).
    quantum_deg : float
        Position quantum [deg] of the drive's target (0.1 deg: the EtherCAT unit).
    quantum_at : str
        ``disk`` (the quantum is a cam-disk angle, default), ``motor`` (a motor-shaft
        angle, :data:`MOTOR_PER_DISK` times finer at the disk) or ``off``.
    drive_cam : CamMap or None
        The cam the drive inverts commands through when it is not ``cam`` (SPEC 11.3:
        ``design.cam_csv``, the drive believes the design cam while ``cam`` moves the
        flap); None: the drive knows the true cam.
    drive_shaping : bool
        The drive's command shaping (SPEC 12.5): every command, whichever algorithm sent
        it, is clipped to the angles reachable in the next period and realised by the
        quantum level whose limited motion ends nearest it. False: the drive rounds the
        command to the nearest level and the limits act on that (the first release).
    """

    cushion: CushionParams = field(default_factory=CushionParams)
    limits: FlapLimits = field(default_factory=FlapLimits)
    cam: CamMap = field(default_factory=CamMap.standin)
    quantum_deg: float = DISK_STEP_DEG
    quantum_at: str = "disk"
    drive_cam: CamMap | None = None
    drive_shaping: bool = True

    def __post_init__(self) -> None:
        if not isinstance(self.drive_shaping, bool):
            raise ConfigError(f"drive_shaping must be true or false, got {self.drive_shaping!r}")
        if self.quantum_at not in QUANTUM_AT:
            raise ConfigError(f"quantum_at must be one of {', '.join(QUANTUM_AT)}, "
                              f"got {self.quantum_at!r}")
        q = self.quantum_deg
        if isinstance(q, bool) or not isinstance(q, (int, float)) or not (
                math.isfinite(q) and 0 < q <= 10.0):
            raise ConfigError(f"quantum_deg must be a number of degrees in (0, 10], got {q!r}")

    @property
    def quantize(self) -> bool:
        """True when commands are rounded to the position quantum."""
        return self.quantum_at != "off"

    @property
    def disk_quantum_deg(self) -> float | None:
        """The quantum expressed as a cam-disk angle [deg], or None without quantisation."""
        if self.quantum_at == "off":
            return None
        return self.quantum_deg if self.quantum_at == "disk" else (
            self.quantum_deg / MOTOR_PER_DISK)

    def quantise_rad(self, theta_rad: float) -> float:
        """The flap angle [rad] the drive reaches for a target: flap -> disk (through the
        drive's cam) -> rounded to the quantum (half away from zero) -> flap (through the
        true cam); unchanged without quantisation and a mismatched drive cam."""
        q = self.disk_quantum_deg
        if self.drive_cam is not None:
            return drive_target_rad(theta_rad, self.drive_cam, self.cam, q)
        if q is None:
            return theta_rad
        return self.cam.quantise_rad(theta_rad, q)

