"""Deterministic generators of the synthetic built-in datasets (heave demand, m/s^2).

Each returns ``(t_s, demand_mps2)`` on a uniform grid ``0, dt, ..., duration``; the
manifest (``datasets/manifest.toml``) names the generator and its arguments. The
generators are registered like plugins, through the entry-point group
``cueing_bench.generators`` (:data:`GENERATORS`), so a package can add its own.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import scipy.signal
from cueing_bench.errors import DatasetError
from cueing_bench.registry import Registry
from numpy.typing import NDArray

__all__ = ["GENERATORS", "chirp", "generate", "multisine", "random_bandlimited", "sine", "square",
           "step"]

Signal = tuple[NDArray[np.float64], NDArray[np.float64]]


def _grid(duration_s: float, sample_dt_s: float) -> NDArray[np.float64]:
    n = round(duration_s / sample_dt_s) + 1
    return np.arange(n, dtype=float) * sample_dt_s


def step(*, amplitude_mps2: float, step_time_s: float, duration_s: float,
         sample_dt_s: float = 0.001) -> Signal:
    """0 before ``step_time_s``, ``amplitude_mps2`` from it on (exactly)."""
    t = _grid(duration_s, sample_dt_s)
    k0 = round(step_time_s / sample_dt_s)
    u = np.zeros_like(t)
    u[k0:] = amplitude_mps2
    return t, u


def square(*, amplitude_mps2: float, period_s: float, duration_s: float, offset_mps2: float = 0.0,
           sample_dt_s: float = 0.001) -> Signal:
    """Square wave between ``offset`` and ``offset + amplitude``, starting low."""
    t = _grid(duration_s, sample_dt_s)
    phase = np.floor(np.round(t / (period_s / 2.0), 9)) % 2
    return t, offset_mps2 + amplitude_mps2 * phase


def sine(*, amplitude_mps2: float, frequency_hz: float, duration_s: float,
         sample_dt_s: float = 0.001) -> Signal:
    """``amplitude sin(2 pi f t)``."""
    t = _grid(duration_s, sample_dt_s)
    return t, amplitude_mps2 * np.sin(2.0 * np.pi * frequency_hz * t)


def chirp(*, amplitude_mps2: float, f0_hz: float, f1_hz: float, duration_s: float,
          sample_dt_s: float = 0.001) -> Signal:
    """Logarithmic sweep from ``f0_hz`` to ``f1_hz`` over the duration."""
    t = _grid(duration_s, sample_dt_s)
    u = amplitude_mps2 * scipy.signal.chirp(t, f0_hz, duration_s, f1_hz, method="logarithmic",
                                            phi=-90.0)
    return t, u


def multisine(*, amplitude_mps2: float, frequencies_hz: list[float], duration_s: float,
              seed: int = 0, sample_dt_s: float = 0.001) -> Signal:
    """Sum of sines of equal amplitude with seeded random phases, scaled to peak
    ``amplitude_mps2``."""
    t = _grid(duration_s, sample_dt_s)
    rng = np.random.default_rng(seed)
    phases = rng.uniform(0, 2 * np.pi, len(frequencies_hz))
    u = sum(np.sin(2 * np.pi * f * t + p) for f, p in zip(frequencies_hz, phases, strict=True))
    u = np.asarray(u, dtype=float)
    return t, amplitude_mps2 * u / np.max(np.abs(u))


def random_bandlimited(*, rms_mps2: float, bandwidth_hz: float, duration_s: float,
                       seed: int = 0, sample_dt_s: float = 0.001) -> Signal:
    """Seeded white noise through a 4th-order Butterworth low-pass (zero phase), scaled
    to ``rms_mps2``, faded in over the first second."""
    t = _grid(duration_s, sample_dt_s)
    rng = np.random.default_rng(seed)
    sos = scipy.signal.butter(4, bandwidth_hz, fs=1.0 / sample_dt_s, output="sos")
    u = scipy.signal.sosfiltfilt(sos, rng.standard_normal(t.size))
    u *= rms_mps2 / np.sqrt(np.mean(u * u))
    u *= np.clip(t / 1.0, 0.0, 1.0)
    return t, u


def _check(obj: Any, what: str) -> Callable[..., Signal]:
    if not callable(obj):
        raise DatasetError(f"{what}: {obj!r} is not a callable returning (t_s, demand_mps2)")
    return obj


#: The signal generators (built-in and plugins, entry-point group
#: ``cueing_bench.generators``): name -> ``(**manifest arguments) -> (t_s, demand_mps2)``.
GENERATORS: Registry[Callable[..., Signal]] = Registry(
    "generator", "cueing_bench.generators", unknown_error=DatasetError,
    load_error=DatasetError, check=_check)


def generate(name: str, **kwargs: object) -> Signal:
    """Run the generator ``name`` with the manifest's arguments.

    Raises
    ------
    DatasetError
        Unknown generator (with a close match), one that fails to load, or arguments it
        does not take.
    """
    fn = GENERATORS.get(name)
    try:
        return fn(**kwargs)
    except TypeError as exc:
        raise DatasetError(f"manifest: generator {name!r}: {exc}") from None
