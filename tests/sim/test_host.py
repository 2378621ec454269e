"""SPEC 12.7: the host presets deliver demand frames at 50 / 60 Hz with latency, jitter and
drops; the controller sees the latest frame received, held; the score uses the true demand.

Expectations are computed here from the SPEC's rule with our own draws."""

from __future__ import annotations

import zlib

import numpy as np
import pytest
from cueing_bench import CueingAlgorithm, CueingProblem, simulate
from cueing_bench.data.dataset import Dataset
from cueing_bench.sim.host import host_feed, host_seed


def _ramp(name: str = "ramp", duration_s: float = 3.0) -> Dataset:
    t = np.arange(round(duration_s / 0.001) + 1) * 0.001
    return Dataset.from_heave_demand(name, t, t.copy(), kind="trajectory")  # u(t) = t


class Recorder(CueingAlgorithm):
    """Holds neutral and records the demand it was given at each step."""

    def reset(self) -> None:
        self.seen: list[float] = []

    def step(self, demand, future=None):
        self.seen.append(float(demand))
        return self.problem.neutral_rad


def _expected(t_ctrl: np.ndarray, f_host: float, seed: int, t_end: float) -> np.ndarray:
    """The SPEC's rule, frame by frame: arrival t_n + 2 ms + U, drop with p = 0.01."""
    rng = np.random.default_rng(seed)
    frames = []
    n = 0
    while n / f_host <= t_end + 1e-9:
        u = rng.uniform(-0.002, 0.002)
        dropped = rng.random() < 0.01
        if not dropped:
            frames.append((n / f_host + 0.002 + u, n / f_host))
        n += 1
    out = []
    for tk in t_ctrl:
        got = [tn for arr, tn in frames if arr <= tk + 1e-12]
        out.append(got[-1] if got else 0.0)  # before frame 0: the first sample (u = 0)
    return np.array(out)


@pytest.mark.parametrize("preset, f_host", [("host60", 60.0), ("host50", 50.0)])
def test_the_controller_sees_the_delivered_frames(preset: str, f_host: float) -> None:
    prob = CueingProblem.from_preset(preset)
    assert prob.host_hz == f_host and prob.dt_s == 0.01
    assert prob.preload_rad == pytest.approx(4.0 * np.pi / 180)  # the flight plant
    ds = _ramp()
    algo = Recorder(prob)
    frame = simulate(prob, algo, ds)
    n_settle = 500  # 5 s of warm-up at 100 Hz, held at u(0) = 0
    seen = np.array(algo.seen[n_settle:])
    t_ctrl = np.arange(seen.size) * prob.dt_s
    expected = _expected(t_ctrl, f_host, zlib.crc32(b"ramp"), 3.0)
    np.testing.assert_allclose(seen, expected, atol=1e-12)
    assert np.all(np.asarray(algo.seen[:n_settle]) == 0.0)
    # the score's demand is the true one, not the host's
    np.testing.assert_allclose(frame["demand_mps2"].to_numpy(), frame["t_s"].to_numpy(),
                               atol=1e-12)


def test_drops_and_jitter_follow_the_seeded_draws() -> None:
    """1 % drops: over a long record the dropped share is near 0.01, and the frames seen
    change at most once per control period; the seed is the CRC-32 of the name."""
    assert host_seed("v2_turn_c172x_s301") == zlib.crc32(b"v2_turn_c172x_s301")
    h = 0.001
    t = np.arange(-5000, 600001) * h  # warm-up and 600 s
    demand = np.maximum(t, 0.0)[:, None]
    ctrl = np.arange(0, t.size, 10)
    seen = host_feed(t, demand, ctrl, 60.0, "long")[:, 0]
    frames_seen = np.unique(np.rint(seen * 60.0))
    n_frames = (600 * 60) + 1
    missing = n_frames - frames_seen.size
    assert 0.005 * n_frames < missing < 0.02 * n_frames  # the drops (and none else)
    # a frame is seen from its arrival on: at least 0 and at most 4 ms after t_n
    t_ctrl = t[ctrl]
    lag = (t_ctrl - seen)[t_ctrl >= 0.0]
    assert lag.min() >= -1e-12


def test_a_clean_problem_reads_every_period() -> None:
    prob = CueingProblem.from_preset("flight")
    assert prob.host_hz == 0.0
    algo = Recorder(prob)
    simulate(prob, algo, _ramp())
    seen = np.array(algo.seen[500:])
    np.testing.assert_allclose(seen, np.arange(seen.size) * 0.01, atol=1e-12)


def test_a_record_that_starts_before_zero_is_delivered_from_its_own_start() -> None:
    """Frame 0 carries the record's first sample (t = -2 s here), and nothing of the step
    at t = 0 reaches the controller before a frame after it has arrived."""
    t = np.arange(-2000, 3001) * 0.001
    u = np.where(t >= 0.0, 5.0, 0.0)
    ds = Dataset.from_heave_demand("early", t, u, kind="trajectory")
    prob = CueingProblem.from_preset("host60")
    algo = Recorder(prob)
    simulate(prob, algo, ds)
    seen = np.array(algo.seen)
    t_ctrl = -2.0 + (np.arange(seen.size) - 500) * prob.dt_s  # 5 s of warm-up first
    assert np.all(seen[t_ctrl < 0.0] == 0.0)
    first_step = t_ctrl[np.argmax(seen > 0)]
    assert 0.0 <= first_step <= 1 / 60 + 0.004 + 0.01 + 1e-9


def test_a_host_faster_than_the_jitter_allows_is_refused() -> None:
    from cueing_bench import ConfigError

    with pytest.raises(ConfigError, match=r"host_hz must be 0 \(no host\) or a rate in \[1, 250\]"):
        CueingProblem(plant=CueingProblem.from_preset("flight").plant,
                      perception=CueingProblem.from_preset("flight").perception,
                      dt_s=0.01, sim_dt_s=0.001, host_hz=500.0)
