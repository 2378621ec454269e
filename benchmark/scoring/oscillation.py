"""A sustained flap-velocity oscillation (a limit cycle), found in the spectrum.

Saturated high-gain feedback on the flap's double integrator can fall into a limit cycle
(issue 23: ``lqr`` at 1 kHz, 9 Hz, wherever the acceleration limit binds). Such a cycle
puts most of the flap velocity's power into one narrow line above the frequencies a
cueing demand asks for. :func:`flap_oscillation` reads that from Welch's power spectral
density of ``theta_dot`` (scipy) and, given the demand, checks that the demand does not
hold the line itself, so a study or a test can tell a cycle from a fast cue.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

__all__ = ["DEMAND_SHARE_MAX", "LIMIT_CYCLE_ABOVE_HZ", "LIMIT_CYCLE_AMPLITUDE_RAD",
           "LIMIT_CYCLE_SHARE", "Oscillation", "flap_oscillation"]

#: Lower edge [Hz] of the band a limit cycle lives in (cueing demands sit below it).
LIMIT_CYCLE_ABOVE_HZ = 5.0
#: Share of the flap velocity's power in the peak line (+- 1 Hz) above which the motion
#: is called a sustained oscillation.
LIMIT_CYCLE_SHARE = 0.5
#: Smallest angle amplitude [rad] of the line that counts (1 mrad, about 2 N of cushion
#: force): ten times the drive's 0.1 mrad position quantum, whose dither between two
#: levels (a 250-500 Hz line of half a quantum) is not a cycle the pilot feels.
LIMIT_CYCLE_AMPLITUDE_RAD = 1e-3
#: A line that holds more than this share of the demand's rate of change (the demand
#: weighed as the flap velocity weighs the angle, by frequency) is a cue the demand asks
#: for (a 5 Hz sine), not a cycle of the loop.
DEMAND_SHARE_MAX = 0.1


@dataclass(frozen=True)
class Oscillation:
    """The dominant line of the flap velocity's spectrum above a frequency.

    Attributes
    ----------
    peak_hz : float
        Frequency of the largest PSD value above ``above_hz`` [Hz].
    share : float
        Power within +- 1 Hz of the peak (Welch, 1 s segments) over the variance of the
        whole ``theta_dot`` record (at most 1).
    amplitude_rad : float
        Angle amplitude of that line, ``sqrt(2 P_line) / (2 pi peak_hz)`` [rad].
    demand_share : float
        The same line's share of the variance of the demand's rate of change (0 when no
        demand was given).
    sustained : bool
        ``share >= share_limit``, ``amplitude_rad >= amplitude_limit_rad`` and
        ``demand_share <= DEMAND_SHARE_MAX``: a limit cycle.
    """

    peak_hz: float
    share: float
    amplitude_rad: float
    demand_share: float
    sustained: bool


def flap_oscillation(theta_dot_radps: ArrayLike, dt_s: float, *,
                     demand: ArrayLike | None = None,
                     above_hz: float = LIMIT_CYCLE_ABOVE_HZ,
                     share_limit: float = LIMIT_CYCLE_SHARE,
                     amplitude_limit_rad: float = LIMIT_CYCLE_AMPLITUDE_RAD) -> Oscillation:
    """The dominant spectral line of a flap velocity above ``above_hz``.

    Parameters
    ----------
    theta_dot_radps : array_like
        Flap velocity [rad/s] sampled every ``dt_s`` (at least 2 s of it).
    dt_s : float
        Sample period [s].
    demand : array_like, optional
        The demand [m/s^2] on the same samples: a line it holds is not a cycle.
    above_hz : float
        Lower edge [Hz] of the searched band.
    share_limit : float
        The share of power in the peak line that counts as sustained.
    amplitude_limit_rad : float
        The smallest angle amplitude [rad] of the line that counts as sustained.

    Returns
    -------
    Oscillation
        Peak frequency, its power share and the verdict.

    Notes
    -----
    The spectra are Welch's (1 s Hann segments, half overlap: 1 Hz bins); the line is the
    peak bin and its two neighbours, its share is taken over the variance of the whole
    record. The demand is compared by its rate of change, the weighting a flap that
    follows it gives its velocity: a 9 Hz component of a slow demand holds most of that
    rate and is a cue, while a step's or a square wave's rate is spread over every
    frequency and holds almost none of a 9 Hz line.

    Raises
    ------
    ValueError
        Fewer than 2 s of samples, a non-finite sample, a band above the Nyquist
        frequency, or a demand of another length.
    """
    from scipy.signal import welch

    v = np.asarray(theta_dot_radps, dtype=float)
    if not np.all(np.isfinite(v)):
        raise ValueError("flap_oscillation: theta_dot has a non-finite sample")
    fs = 1.0 / dt_s
    if v.size * dt_s < 2.0:
        raise ValueError(f"flap_oscillation needs at least 2 s of samples, got "
                         f"{v.size * dt_s:.3g} s")
    if above_hz >= 0.5 * fs:
        raise ValueError(f"above_hz = {above_hz} Hz is not below the Nyquist frequency "
                         f"{0.5 * fs:g} Hz")
    # 1 s segments: 1 Hz resolution, so a +-1 Hz line holds a cycle's power
    nperseg = min(v.size, round(fs))
    f, p = welch(v, fs=fs, nperseg=nperseg, detrend="constant")
    # the total from the whole record: Welch's 1 s segments drop a slow cue's power
    total = float(np.var(v))
    band = f > above_hz
    if total <= 0.0 or not np.any(band):
        return Oscillation(peak_hz=float("nan"), share=0.0, amplitude_rad=0.0,
                           demand_share=0.0, sustained=False)
    k = int(np.flatnonzero(band)[np.argmax(p[band])])
    line = slice(max(k - 1, 0), k + 2)  # the peak bin and its neighbours
    power = float(np.sum(p[line]) * (f[1] - f[0]))  # [rad^2/s^2]
    share = min(1.0, power / total)
    amplitude = float(np.sqrt(2.0 * power) / (2.0 * np.pi * f[k]))
    demand_share = 0.0
    if demand is not None:
        d = np.asarray(demand, dtype=float)
        if d.shape != v.shape:
            raise ValueError(f"demand has {d.size} samples for {v.size} of theta_dot")
        rate = np.diff(d, prepend=d[0]) / dt_s
        r_var = float(np.var(rate))
        if r_var > 0.0:
            _, pr = welch(rate, fs=fs, nperseg=nperseg, detrend="constant")
            demand_share = min(1.0, float(np.sum(pr[line]) * (f[1] - f[0]) / r_var))
    sustained = (share >= share_limit and amplitude >= amplitude_limit_rad
                 and demand_share <= DEMAND_SHARE_MAX)
    return Oscillation(peak_hz=float(f[k]), share=share, amplitude_rad=amplitude,
                       demand_share=demand_share, sustained=sustained)
