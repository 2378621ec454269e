"""Plant limits (property tests), cam map and quantisation, cushion force, seat configs."""

from __future__ import annotations

import math

import numpy as np
import pytest
from cueing_bench import AlgorithmError, ConfigError, CueingAlgorithm, CueingProblem, simulate
from cueing_bench.data.dataset import Dataset
from cueing_bench.model.plant import DISK_STEP_DEG, CamMap, CushionParams, SeatConfig
from cueing_bench.units import DEG
from hypothesis import given, settings
from hypothesis import strategies as st

commands = st.lists(st.one_of(
    st.floats(min_value=-1e6, max_value=1e6, allow_nan=False),
    st.sampled_from([0.0, 0.288, 1e300, -1e300, 16.5 * DEG]),
), min_size=1, max_size=120)


class Replay(CueingAlgorithm):
    """Replays a fixed command list."""

    defaults = {"commands": ()}

    def reset(self) -> None:
        self._i = 0

    def step(self, demand, future=None):
        seq = self.params["commands"]
        cmd = seq[self._i % len(seq)]
        self._i += 1
        return cmd


def _run(preset: str, cmds: list[float], **overrides) -> object:
    prob = CueingProblem.from_preset(preset, **overrides)
    n = len(cmds) * prob.steps_per_control + 1
    t = np.arange(n) * prob.sim_dt_s
    ds = Dataset.from_heave_demand("zero", t, np.zeros(n))
    return prob, simulate(prob, Replay(prob, commands=tuple(cmds)), ds, settle_s=0.0)


@settings(max_examples=60, deadline=None)
@given(cmds=commands, preset=st.sampled_from(["default", "thesis", "realtime"]))
def test_flap_never_leaves_its_limits(cmds: list[float], preset: str) -> None:
    prob, df = _run(preset, cmds)
    lim = prob.plant.limits
    theta = df["theta_rad"].to_numpy()
    assert theta.min() >= 0.0 and theta.max() <= lim.theta_max_rad
    rate = np.diff(theta) / prob.sim_dt_s
    assert np.max(np.abs(rate)) <= lim.rate_max_radps * (1 + 1e-9)
    if lim.accel_max_radps2 is not None:
        # velocity per control segment, SPEC: |v_k - v_(k-1)| / dt_s <= theta_ddot_max
        r = prob.steps_per_control
        lead = round(prob.command_lead_s / prob.sim_dt_s)
        start = lead - r
        seg_v = np.concatenate([[0.0], [
            (theta[min(start + (k + 1) * r, theta.size - 1)]
             - theta[max(start + k * r, 0)]) / prob.dt_s
            for k in range(len(cmds)) if start + (k + 1) * r < theta.size]])
        acc = np.abs(np.diff(seg_v)) / prob.dt_s
        assert np.max(acc) <= lim.accel_max_radps2 * (1 + 1e-6) + 1e-6
    assert np.all(np.isfinite(df.to_numpy(dtype=float)[:, :10]))


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_command_is_algorithm_error(bad: float) -> None:
    with pytest.raises(AlgorithmError, match="non-finite"):
        _run("default", [0.01, bad, 0.02])


def test_limit_flags_are_recorded() -> None:
    _, df = _run("default", [1.0] * 50)
    assert df["limit_angle"].all() or df["limit_angle"].mean() > 0.9
    assert df["limit_rate"].any() and df["limit_accel"].any()
    assert df.attrs["command_violation_count"] == df.attrs["n_steps"] == 51


def test_timing_thesis_and_default() -> None:
    # thesis: the flap at t_k is the command (ideal servo, no lead)
    _, df = _run("thesis", [0.001 * k for k in range(1, 40)])
    assert df["theta_rad"].iloc[5] == pytest.approx(0.006)
    # default: reached one control period later, linear in between
    _, df = _run("default", [0.001, 0.002, 0.003, 0.003], theta_ddot_max=None,
                    quantize=False)
    th = df["theta_rad"].to_numpy()
    assert th[10] == pytest.approx(0.001) and th[5] == pytest.approx(0.0005)
    assert th[20] == pytest.approx(0.002)


def test_cam_round_trip_and_quantisation() -> None:
    cam = CamMap.standin()
    for flap_deg in np.linspace(0, 16.5, 97):
        disk = cam.flap_to_disk_deg(flap_deg)
        assert cam.disk_to_flap_deg(disk) == pytest.approx(flap_deg, abs=1e-9)
        q = cam.quantise_rad(flap_deg * DEG) / DEG
        disk_q = cam.flap_to_disk_deg(q)
        assert abs(disk_q / DISK_STEP_DEG - round(disk_q / DISK_STEP_DEG)) < 1e-6
        # quantised flap within half a disk step of the target
        slope = (1 + 0.15 * np.pi) * 16.5 / 136.5
        assert abs(q - flap_deg) <= 0.5 * DISK_STEP_DEG * slope + 1e-9
    assert cam.disk_command_tenths(16.5 * DEG) == 1365
    assert cam.disk_to_flap_deg(136.5) == pytest.approx(16.5)
    assert cam.disk_to_flap_deg(68.25) == pytest.approx(16.5 * (0.5 + 0.15))


def test_measured_cam_csv(tmp_path) -> None:
    good = tmp_path / "cam.csv"
    good.write_text("disk_deg,flap_deg\n0,0\n60,8\n136.5,16.5\n")
    cam = CamMap.from_csv(good)
    assert cam.disk_to_flap_deg(30) == pytest.approx(4.0)
    bad = tmp_path / "bad_cam.csv"
    bad.write_text("disk_deg,flap_deg\n0,0\n60,9\n90,8\n136.5,16.5\n")
    with pytest.raises(ConfigError, match=r"bad_cam\.csv.*flap_deg.*not strictly increasing"):
        CamMap.from_csv(bad)
    prob = CueingProblem.from_preset("default", cam_csv=str(good))
    assert prob.plant.cam.source == str(good)


def test_cushion_force_contact_loss() -> None:
    c = CushionParams()
    assert c.force_N(0.1, 0.0) == pytest.approx(0.1 * 2e4 * 0.1)
    assert c.force_N(0.01, -1.0) == 0.0  # retracting faster than the cushion follows
    assert CushionParams.preset("soft_cushion").damping_Nspm == 500.0


def test_seat_configs() -> None:
    assert SeatConfig().channels() == ["heave"]
    four = SeatConfig.thesis_four_flap()
    assert len(four.flaps) == 4 and four.channels() == ["heave", "surge"]
    with pytest.raises(ConfigError, match="channel"):
        from cueing_bench.model.plant import Flap

        Flap("x", "sway")
