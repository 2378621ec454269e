"""The simulator host of the host presets (SPEC 12.7): demand frames at the host's rate,
with latency, jitter and dropped frames.

A host at ``f_host`` delivers frame ``n`` carrying the demand at ``t_n = n / f_host``; it
arrives at ``t_n + 2 ms + U``, ``U`` uniform in ``[-2, +2] ms``, and with probability 0.01
it is dropped (the previous frame stays). The draws, per frame in this order ``U`` then
the drop, come from ``numpy.random.default_rng(seed)`` with ``seed`` the CRC-32 of the
dataset name, so every algorithm sees the same frames. The controller still runs at its
own rate and sees the latest frame received, held. Before t = 0 (the warm-up, where the
demand is held at its first sample) the held frame is that first sample.
"""

from __future__ import annotations

import zlib

import numpy as np
from numpy.typing import NDArray

__all__ = ["HOST_DROP_PROBABILITY", "HOST_JITTER_S", "HOST_LATENCY_S", "host_feed",
           "host_seed"]

#: Mean delivery latency of a frame [s].
HOST_LATENCY_S = 0.002
#: Half-width of the uniform delivery jitter [s].
HOST_JITTER_S = 0.002
#: Probability that a frame is dropped.
HOST_DROP_PROBABILITY = 0.01


def host_seed(dataset_name: str) -> int:
    """The frame generator's seed: the CRC-32 of the dataset name."""
    return zlib.crc32(dataset_name.encode("utf-8"))


def host_feed(t_sim_s: NDArray[np.float64], demand: NDArray[np.float64],
              ctrl_idx: NDArray[np.intp], host_hz: float, dataset_name: str,
              t0_s: float = 0.0) -> NDArray[np.float64]:
    """The demand each control step sees through the host.

    Parameters
    ----------
    t_sim_s : ndarray
        Simulation time [s] of every sample (the warm-up's negative times included).
    demand : ndarray, shape (n_sim, n_channels)
        The true demand at every simulation sample [m/s^2].
    ctrl_idx : ndarray of int
        Simulation sample of each control step.
    host_hz : float
        The host's frame rate [Hz].
    dataset_name : str
        Seeds the frame generator (:func:`host_seed`).
    t0_s : float
        Time of the record's first sample [s]: the frames start with the last one at or
        before it (the draws start there), and the warm-up holds that sample.

    Returns
    -------
    ndarray, shape (n_ctrl, n_channels)
        The held frame's demand at each control step.
    """
    t_end = float(t_sim_s[-1])
    # frames n with t_n = n / f_host (SPEC 12.7), from the last one at or before the
    # record's first sample (a record may start before 0 or at any time) to its end
    n_first = int(np.floor(t0_s * host_hz + 1e-9))
    n_frames = max(int(np.floor(t_end * host_hz + 1e-9)) - n_first + 1, 1)
    t_frame = (n_first + np.arange(n_frames)) / host_hz
    draws = np.random.default_rng(host_seed(dataset_name)).random((n_frames, 2))
    arrival = t_frame + HOST_LATENCY_S + (2.0 * draws[:, 0] - 1.0) * HOST_JITTER_S
    kept = draws[:, 1] >= HOST_DROP_PROBABILITY
    arrival, t_kept = arrival[kept], t_frame[kept]
    # f(t_n): the demand between simulation samples is linear (as the resampling)
    values = np.column_stack([np.interp(t_kept, t_sim_s, demand[:, c])
                              for c in range(demand.shape[1])])
    first = demand[0]  # the warm-up's held sample: the record's first
    t_ctrl = t_sim_s[ctrl_idx]
    if t_kept.size == 0:  # every frame dropped: the first sample stays
        return np.ascontiguousarray(np.repeat(first[None, :], t_ctrl.size, axis=0))
    seen = np.searchsorted(arrival, t_ctrl + 1e-12, side="right") - 1
    out = np.where((seen >= 0)[:, None], values[np.maximum(seen, 0)], first[None, :])
    return np.ascontiguousarray(out)
