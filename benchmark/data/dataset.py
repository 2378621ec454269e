"""The :class:`Dataset` type: body-axis specific force at the pilot over time.

SPEC section 1: ``f = a - g`` as an accelerometer reads it, aerospace body axes (x forward,
y right, z down), m/s^2; level flight reads ``(0, 0, -9.80665)``. The G-seat cues
increments from 1 g: heave demand ``u_a = -(f_z + g0)``, surge demand ``u_x = f_x``, lateral
demand ``u_y = f_y`` (SPEC 11.6); with platform columns the seat cues the difference between
vehicle and platform.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from cueing_bench.errors import DatasetError
from cueing_bench.units import G0_MPS2
from numpy.typing import ArrayLike, NDArray

__all__ = ["MAX_RESAMPLED_SAMPLES", "Dataset"]

#: Largest dataset on the simulation grid: 2e7 samples (5.5 h at 1 kHz; each time-series
#: column then takes 160 MB). Larger ones are refused before anything is allocated.
MAX_RESAMPLED_SAMPLES = 20_000_000

FloatArray = NDArray[np.float64]
_ARRAY_FIELDS = ("t_s", "f_mps2", "platform_mps2", "heave_exact_mps2")


def _immutable(a: np.ndarray) -> bool:
    """Nobody can write ``a``'s samples through numpy: ``a`` and every array it views
    are read-only, down to an owner (or immutable ``bytes``)."""
    x: Any = a
    while isinstance(x, np.ndarray):
        if x.flags.writeable:
            return False
        x = x.base
    return x is None or isinstance(x, bytes)


def _frozen(values: ArrayLike) -> FloatArray:
    """``values`` as float samples nobody else can write: itself when it is already
    (a read-only array sharing nothing writable), else a read-only copy (the caller's
    array stays theirs, writable)."""
    a = np.asarray(values, dtype=float)
    if not _immutable(a):
        a = a.copy()
        a.setflags(write=False)
    return a


@dataclass(frozen=True)
class Dataset:
    """A specific-force time history.

    Parameters
    ----------
    name : str
        Dataset name (``thesis_step``, a file stem, ...).
    t_s : array_like, shape (N,)
        Strictly increasing, finite sample times [s].
    f_mps2 : array_like, shape (N, 3)
        Body-axis specific force ``(f_x, f_y, f_z)`` at the pilot [m/s^2].
    platform_mps2 : array_like, shape (N, 3), optional
        Specific force already delivered by a motion platform [m/s^2].
    kind : str
        ``step`` (resampled by holding the previous value; metrics add rise/overshoot/
        settling) or ``trajectory`` (resampled linearly).
    step_time_s : float, optional
        Time of the step [s], for ``kind = "step"``.
    metadata : dict
        Provenance (``source``, ``description``, ...).
    heave_exact_mps2 : array_like, shape (N,), optional
        The heave demand itself when the dataset was built from it (keeps it exact
        instead of recomputing ``-(f_z + g0)`` in floating point).
    """

    name: str
    t_s: FloatArray
    f_mps2: FloatArray
    platform_mps2: FloatArray | None = None
    kind: str = "trajectory"
    step_time_s: float | None = None
    metadata: dict[str, Any] = field(default_factory=dict)
    heave_exact_mps2: FloatArray | None = None

    def __post_init__(self) -> None:
        t = np.asarray(self.t_s, dtype=float)
        f = np.asarray(self.f_mps2, dtype=float)
        where = self.metadata.get("path", self.name)
        if t.ndim != 1 or t.size < 2:
            raise DatasetError(f"{where}: column t needs at least 2 samples")
        if f.shape != (t.size, 3):
            raise DatasetError(f"{where}: specific force must have shape ({t.size}, 3), "
                               f"got {f.shape}")
        for col, values in (("t", t), ("fx", f[:, 0]), ("fy", f[:, 1]), ("fz", f[:, 2])):
            bad = np.flatnonzero(~np.isfinite(values))
            if bad.size:
                raise DatasetError(f"{where}: column {col} row {int(bad[0]) + 1} is not finite")
        dec = np.flatnonzero(np.diff(t) <= 0)
        if dec.size:
            raise DatasetError(f"{where}: column t is not strictly increasing at row "
                               f"{int(dec[0]) + 2}")
        if self.kind not in ("step", "trajectory"):
            raise DatasetError(f"{where}: kind must be step or trajectory, got {self.kind!r}")
        p = None
        if self.platform_mps2 is not None:
            p = np.asarray(self.platform_mps2, dtype=float)
            if p.shape != f.shape or not np.all(np.isfinite(p)):
                raise DatasetError(f"{where}: platform columns must be finite, shape {f.shape}")
        if self.heave_exact_mps2 is not None:
            u = np.asarray(self.heave_exact_mps2, dtype=float)
            if u.shape != t.shape:
                raise DatasetError(f"{where}: heave demand must have shape {t.shape}")
            object.__setattr__(self, "heave_exact_mps2", _frozen(u))
        # the samples are read-only (copied from a writable input), so that the content
        # hash can be computed once per instance (the reuse key of every row)
        object.__setattr__(self, "t_s", _frozen(t))
        object.__setattr__(self, "f_mps2", _frozen(f))
        object.__setattr__(self, "platform_mps2", None if p is None else _frozen(p))

    def __setstate__(self, state: dict[str, Any]) -> None:
        """Unpickled (a row's task in a worker): the samples read-only again (numpy
        unpickles arrays writable; they own their copies)."""
        self.__dict__.update(state)
        for name in _ARRAY_FIELDS:
            value = state.get(name)
            if isinstance(value, np.ndarray):
                value.setflags(write=False)

    @classmethod
    def from_heave_demand(cls, name: str, t_s: ArrayLike, demand_mps2: ArrayLike,
                          **kwargs: Any) -> Dataset:
        """Build a dataset from a heave demand ``u_a`` [m/s^2] (``f_z = -(g0 + u_a)``)."""
        t = np.asarray(t_s, dtype=float)
        u = np.asarray(demand_mps2, dtype=float)
        f = np.zeros((t.size, 3))
        f[:, 2] = -(G0_MPS2 + u)
        return cls(name, t, f, heave_exact_mps2=u, **kwargs)

    # ------------------------------------------------------------------ derived
    @property
    def heave_demand_mps2(self) -> FloatArray:
        """Seat-pan demand ``u_a = -(f_z + g0)`` less the platform's part [m/s^2]."""
        if self.heave_exact_mps2 is not None and self.platform_mps2 is None:
            return self.heave_exact_mps2
        u = -(self.f_mps2[:, 2] + G0_MPS2)
        if self.platform_mps2 is not None:
            u = u + (self.platform_mps2[:, 2] + G0_MPS2)
        return u

    @property
    def surge_demand_mps2(self) -> FloatArray:
        """Backrest demand ``u_x = f_x`` less the platform's part [m/s^2]."""
        u = self.f_mps2[:, 0].copy()
        if self.platform_mps2 is not None:
            u = u - self.platform_mps2[:, 0]
        return u

    @property
    def lateral_demand_mps2(self) -> FloatArray:
        """Lateral demand ``u_y = f_y`` less the platform's part [m/s^2] (SPEC 11.6:
        positive presses the pilot to the left, toward the raised left pan flap)."""
        u = self.f_mps2[:, 1].copy()
        if self.platform_mps2 is not None:
            u = u - self.platform_mps2[:, 1]
        return u

    @property
    def demands_mps2(self) -> FloatArray:
        """The demand vector ``[u_x, u_y, u_z]`` of the four-flap seat, shape (N, 3)
        [m/s^2] (SPEC 11.6)."""
        return np.column_stack([self.surge_demand_mps2, self.lateral_demand_mps2,
                                self.heave_demand_mps2])

    @property
    def cue_channels(self) -> tuple[str, ...]:
        """The channels the dataset carries a signal for: a file lists the force columns it
        had (metadata ``force_columns``; a missing ``fx`` or ``fy`` is zero, not data), a
        dataset built from a heave demand only has ``heave``; otherwise all three
        (``surge``, ``lateral``, ``heave``)."""
        cols = self.metadata.get("force_columns")
        if cols is not None:
            have = {c.strip() for c in str(cols).split(",")}
            return tuple(ch for ch, col in (("surge", "fx"), ("lateral", "fy"),
                                            ("heave", "fz")) if col in have)
        if self.heave_exact_mps2 is not None:
            return ("heave",)
        return ("surge", "lateral", "heave")

    @property
    def duration_s(self) -> float:
        """``t[-1] - t[0]`` [s]."""
        return float(self.t_s[-1] - self.t_s[0])

    @property
    def sample_rate_hz(self) -> float:
        """Median sample rate [Hz]."""
        return float(1.0 / np.median(np.diff(self.t_s)))

    @property
    def source(self) -> str:
        """Provenance line (``source`` metadata, else ``arrays``)."""
        return str(self.metadata.get("source", "arrays"))

    def content_hash(self) -> str:
        """SHA-256 (16 hex digits) of the samples, kind and step time (computed once per
        instance: the samples are read-only)."""
        cached = self.__dict__.get("_content_hash")
        if cached is not None:
            return str(cached)
        h = hashlib.sha256()
        h.update(self.t_s.tobytes())
        h.update(self.f_mps2.tobytes())
        if self.platform_mps2 is not None:
            h.update(self.platform_mps2.tobytes())
        if self.heave_exact_mps2 is not None:
            h.update(self.heave_exact_mps2.tobytes())
        h.update(f"{self.kind}|{self.step_time_s!r}".encode())
        digest = h.hexdigest()[:16]
        object.__setattr__(self, "_content_hash", digest)
        return digest

    def resampled_size(self, dt_s: float) -> int:
        """Samples of the dataset on a uniform grid of ``dt_s`` [s] (computed, nothing
        allocated)."""
        return int(np.floor((float(self.t_s[-1]) - float(self.t_s[0])) / dt_s + 1e-9)) + 1

    def check_resample(self, dt_s: float) -> None:
        """Raise :class:`~cueing_bench.errors.DatasetError` when the grid of ``dt_s`` would
        exceed :data:`MAX_RESAMPLED_SAMPLES`."""
        n = self.resampled_size(dt_s)
        if n > MAX_RESAMPLED_SAMPLES:
            where = self.metadata.get("path", self.name)
            raise DatasetError(f"{where}: {self.duration_s:.6g} s at a simulation period of "
                               f"{dt_s:g} s is {n:.3g} samples, above the limit of "
                               f"{MAX_RESAMPLED_SAMPLES:.3g} (check the time column's unit "
                               "or split the record)")

    def resample(self, dt_s: float) -> Dataset:
        """Return the dataset on a uniform grid ``t0 + j dt_s`` up to ``t[-1]``.

        Step datasets hold the previous sample (a step stays a step); trajectories are
        interpolated linearly. A grid already uniform at ``dt_s`` is returned unchanged.
        """
        self.check_resample(dt_s)
        t0 = float(self.t_s[0])
        n = self.resampled_size(dt_s)
        grid = t0 + dt_s * np.arange(n, dtype=np.float64)
        if self.t_s.size == n and np.allclose(self.t_s, grid, rtol=0, atol=1e-9 * dt_s + 1e-12):
            return self
        def remap(values: FloatArray) -> FloatArray:
            if self.kind == "step":
                idx = np.searchsorted(self.t_s, grid + 1e-9 * dt_s, side="right") - 1
                return values[np.clip(idx, 0, values.shape[0] - 1)]
            if values.ndim == 1:
                return np.interp(grid, self.t_s, values)
            return np.column_stack([np.interp(grid, self.t_s, values[:, j])
                                    for j in range(values.shape[1])])
        plat = None if self.platform_mps2 is None else remap(self.platform_mps2)
        heave = None if self.heave_exact_mps2 is None else remap(self.heave_exact_mps2)
        meta = dict(self.metadata)
        meta["resampled_dt_s"] = dt_s
        return Dataset(self.name, grid, remap(self.f_mps2), plat, self.kind, self.step_time_s,
                       meta, heave)
