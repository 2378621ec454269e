"""The four-flap seat (SPEC 11.6): signs, per-channel and pooled scores, the preload
warm-up, the per-channel wrapper, flap limits on random demands."""

from __future__ import annotations

import math

import numpy as np
import pytest
from cueing_bench import ConfigError, CueingAlgorithm, CueingProblem
from cueing_bench.data.dataset import Dataset
from cueing_bench.model.flap_drive import FlapSimulator
from cueing_bench.model.seat import CHANNELS, FLAP_NAMES, MIX, UNMIX, flap_column
from cueing_bench.scoring.functions import pooled_sensed_nrmse
from cueing_bench.scoring.metrics import score
from cueing_bench.sim.algorithm_registry import get_algorithm
from cueing_bench.sim.loop import run_closed_loop
from cueing_bench.sim.per_channel import ChannelSupportError, PerChannel, build_algorithm
from cueing_bench.sim.warmup import warm_up
from cueing_bench.units import DEG, G0_MPS2
from hypothesis import given, settings
from hypothesis import strategies as st


def _dataset(fx: float, fy: float, u_z: float, duration_s: float = 12.0,
             dt_s: float = 0.01) -> Dataset:
    """Constant specific force from t = 0.5 s on (u_z the heave demand)."""
    t = np.arange(round(duration_s / dt_s) + 1) * dt_s
    on = (t >= 0.5).astype(float)
    f = np.column_stack([fx * on, fy * on, -(G0_MPS2 + u_z * on)])
    return Dataset("const", t, f)


def _scores(res) -> dict[str, float]:
    return score(res.frame, res.problem, kind=res.kind, step_time_s=res.step_time_s,
                 step_time_ns=res.step_time_ns)


def _final_flaps(res) -> np.ndarray:
    f = res.frame
    return np.array([f[flap_column("theta", n, "rad")].iloc[-1] for n in FLAP_NAMES])


# ---------------------------------------------------------------------- the seat itself
def test_mixing_is_the_spec_convention() -> None:
    # theta_L = heave + lat, theta_R = heave - lat, backrest = surge; [s, l, h] order
    s, lat, h = 0.01, 0.02, 0.03
    assert MIX @ np.array([s, lat, h]) == pytest.approx([h + lat, h - lat, s, s])
    np.testing.assert_allclose(UNMIX @ MIX, np.eye(3), atol=1e-15)


def test_preset_four_flap_halves_k_and_cs_per_patch() -> None:
    p = CueingProblem.from_preset("four_flap")
    seat = p.seat
    assert seat is not None
    assert p.plant.cushion == CueingProblem.from_preset("default").plant.cushion
    for f in seat.flaps:
        assert f.cushion.stiffness_Npm == 1.0e4 and f.cushion.damping_Nspm == 1500.0
    assert seat.channel_plant("heave").cushion.stiffness_Npm == 2.0e4
    lat = seat.channel_plant("lateral").cushion
    assert (lat.stiffness_Npm, lat.damping_Nspm, lat.mass_kg) == (1.0e4, 1500.0, 35.0)
    surge = seat.channel_plant("surge").cushion
    assert (surge.stiffness_Npm, surge.mass_kg) == (2.0e4, 35.0)


def test_seat_overrides_and_hashes() -> None:
    base = CueingProblem.from_preset("default").problem_hash
    assert CueingProblem.from_preset("default", preload_deg=0.0).problem_hash == base
    assert CueingProblem.from_preset("default", preload_deg=4.0).problem_hash != base
    with pytest.raises(ConfigError, match="four-flap seat only"):
        CueingProblem.from_preset("default", lateral_gain=2.0)
    with pytest.raises(ConfigError, match="preload_deg"):
        CueingProblem.from_preset("four_flap", preload_deg=17.0)
    p = CueingProblem.from_preset("four_flap", mass_back_kg=50.0, lateral_gain=0.5)
    assert p.seat is not None
    assert p.seat.channel("surge").mass_kg == 50.0
    assert p.seat.channel("lateral").mass_kg == pytest.approx(0.5 * 35.0)


# ---------------------------------------------------------------------- signs
@pytest.mark.parametrize("algorithm", ["classical", "lqr"])
def test_positive_fy_raises_the_left_pan_flap(algorithm: str) -> None:
    # classical's steady state is the static map theta = m u / (r k) of the channel:
    # lateral 35 kg / (0.1 m/rad * 1e4 N/m) * 2 m/s^2 = 0.07 rad on the left flap, -0.07 on
    # the right, around a preload of 8 deg (so neither flap reaches a limit)
    p = CueingProblem.from_preset("four_flap", preload_deg=8.0)
    res = run_closed_loop(p, build_algorithm(get_algorithm(algorithm), p.design_view()),
                          _dataset(0.0, 2.0, 0.0))
    left, right, bl, br = _final_flaps(res)
    assert left > 8 * DEG > right
    assert bl == pytest.approx(br) and bl == pytest.approx(8 * DEG, abs=2e-3)
    if algorithm == "classical":
        assert left - 8 * DEG == pytest.approx(0.07, abs=2e-3)
        assert 8 * DEG - right == pytest.approx(0.07, abs=2e-3)
    f = res.frame
    # the lateral seat force (F_L - F_R)/2 has the sign of the vehicle's m u_y
    assert f["force_seat_lateral_N"].iloc[-1] > 0 and f["force_vehicle_lateral_N"].iloc[-1] > 0


@pytest.mark.parametrize("algorithm", ["classical", "lqr"])
def test_positive_fx_extends_the_backrest_flaps(algorithm: str) -> None:
    # surge: 35 kg / (0.1 * 2e4) * 2 m/s^2 = 0.035 rad on both backrest flaps
    p = CueingProblem.from_preset("four_flap")
    res = run_closed_loop(p, build_algorithm(get_algorithm(algorithm), p.design_view()),
                          _dataset(2.0, 0.0, 0.0))
    left, right, bl, br = _final_flaps(res)
    assert bl > 0.0 and bl == pytest.approx(br)
    assert left == 0.0 and right == 0.0
    if algorithm == "classical":
        assert bl == pytest.approx(0.035, abs=2e-3)


def test_heave_moves_both_pan_flaps_by_the_static_map() -> None:
    # heave: 70 kg / (0.1 * 2e4) * 2 m/s^2 = 0.07 rad on both pan flaps
    p = CueingProblem.from_preset("four_flap")
    res = run_closed_loop(p, build_algorithm(get_algorithm("classical"), p.design_view()),
                          _dataset(0.0, 0.0, 2.0))
    left, right, bl, br = _final_flaps(res)
    assert left == pytest.approx(0.07, abs=2e-3) and left == right
    assert bl == 0.0 and br == 0.0


def test_lateral_without_preload_loses_the_right_patch() -> None:
    # without a preload a positive lateral cue can only raise the left flap (the right one
    # is clipped at 0): then the lateral force is F_L / 2 and the heave force F_L
    p = CueingProblem.from_preset("four_flap")
    res = run_closed_loop(p, build_algorithm(get_algorithm("classical"), p.design_view()),
                          _dataset(0.0, 2.0, 0.0))
    f = res.frame
    assert (f["theta_seat_right_rad"] == 0.0).all()
    late = f["t_s"] > 6.0
    np.testing.assert_allclose(f["force_seat_lateral_N"][late],
                               0.5 * f["force_seat_left_N"][late], rtol=1e-12)
    np.testing.assert_allclose(f["force_seat_N"][late], f["force_seat_left_N"][late],
                               rtol=1e-12)
    # the spurious heave cue is scored: heave's vehicle signal is zero, its error is not,
    # and is scored against one just-noticeable event (SPEC 12.2)
    s = _scores(res)
    assert math.isfinite(s["sensed_nrmse_heave"]) and s["sensed_nrmse_heave"] > 0.0
    assert s["sensed_rmse"] > 0.0


# ---------------------------------------------------------------------- scores
def test_pooled_score_by_hand() -> None:
    t = np.linspace(0.0, 1.0, 1001)
    y = np.sin(2 * np.pi * 3 * t)
    a = float(np.mean(y * y))
    # heave: half the cue; lateral idle with a spurious 0.1; surge perfect, twice as big
    got = pooled_sensed_nrmse([-0.5 * y, 0.1 * y, 0 * y], [y, 0 * y, 2 * y])
    assert got == pytest.approx(math.sqrt((0.25 * a + 0.01 * a) / (a + 4 * a)), rel=1e-12)
    assert math.isnan(pooled_sensed_nrmse([y], [0 * y]))


def test_run_scores_equal_an_independent_computation() -> None:
    p = CueingProblem.from_preset("four_flap")
    ds = _dataset(1.0, -1.5, 1.0, duration_s=6.0)
    res = run_closed_loop(p, build_algorithm(get_algorithm("lqr"), p.design_view()), ds)
    f = res.frame
    s = _scores(res)
    e = {c: f[n].to_numpy() for c, n in (("heave", "sensed_error"),
                                           ("lateral", "sensed_error_lateral"),
                                           ("surge", "sensed_error_surge"))}
    ya = {c: f[n].to_numpy() for c, n in (("heave", "sensed_vehicle"),
                                            ("lateral", "sensed_vehicle_lateral"),
                                            ("surge", "sensed_vehicle_surge"))}

    def rms(x: np.ndarray) -> float:
        return float(np.sqrt(np.mean(x * x)))

    for c in ("heave", "lateral", "surge"):
        assert s[f"sensed_nrmse_{c}"] == pytest.approx(rms(e[c]) / rms(ya[c]), rel=1e-12)
    pooled = math.sqrt(sum(rms(e[c]) ** 2 for c in e) / sum(rms(ya[c]) ** 2 for c in ya))
    assert s["sensed_nrmse"] == pytest.approx(pooled, rel=1e-12)
    assert s["sensed_rmse"] == pytest.approx(rms(e["heave"]), rel=1e-12)
    assert s["sensed_rmse_lateral"] == pytest.approx(rms(e["lateral"]), rel=1e-12)
    # every channel's sensed seat pressure is the force-weighted sum of the patches'
    assert 0.0 < s["sensed_nrmse"] < 1.0


def test_heave_channel_of_the_seat_is_the_single_channel() -> None:
    # two pan patches of k/2, c_s/2 moving together are today's single channel
    ds = _dataset(0.0, 0.0, 2.0, duration_s=5.0)
    single = CueingProblem.from_preset("default")
    four = CueingProblem.from_preset("four_flap")
    lqr = get_algorithm("lqr")
    a = _scores(run_closed_loop(single, lqr(single.design_view()), ds))
    b = _scores(run_closed_loop(four, build_algorithm(lqr, four.design_view()), ds))
    assert b["sensed_nrmse_heave"] == pytest.approx(a["sensed_nrmse"], rel=1e-9)
    assert b["sensed_nrmse"] == pytest.approx(a["sensed_nrmse"], rel=1e-9)
    assert a["sensed_nrmse_heave"] == a["sensed_nrmse"]
    # no lateral demand, no lateral cue: nothing against one just-noticeable event
    assert math.isnan(a["sensed_nrmse_lateral"]) and b["sensed_nrmse_lateral"] == 0.0
    assert b["sensed_nrmse_alt"] == pytest.approx(a["sensed_nrmse_alt"], rel=1e-9)


def test_none_is_exactly_one_on_every_channel_with_and_without_preload() -> None:
    ds = _dataset(1.0, 2.0, -1.0, duration_s=4.0)
    for preload in (0.0, 4.0):
        p = CueingProblem.from_preset("four_flap", preload_deg=preload)
        s = _scores(run_closed_loop(p, build_algorithm(get_algorithm("none"),
                                                       p.design_view()), ds))
        for col in ("sensed_nrmse", "sensed_nrmse_heave", "sensed_nrmse_lateral",
                    "sensed_nrmse_surge", "sensed_nrmse_alt"):
            assert s[col] == 1.0, (preload, col)


# ---------------------------------------------------------------------- preload
def test_warm_up_ends_at_rest_at_the_quantised_preload() -> None:
    p = CueingProblem.from_preset("default", preload_deg=4.0)
    plant = p.simulated_plant
    sim = FlapSimulator(plant)
    held = warm_up(sim, p.preload_rad, p.dt_s)
    assert held == plant.quantise_rad(4.0 * DEG)
    assert abs(held - 4.0 * DEG) < 0.2 * DEG
    assert sim.theta_rad == held and sim.velocity_radps == 0.0
    # the ramp itself stays inside the limits (16.5 deg / 2 s at most)
    sim.reset(0.0)
    v_max = 0.0
    for k in range(200):
        _, v, flags = sim.advance(p.preload_rad * min(1.0, (k + 1) / 200), p.dt_s)
        v_max = max(v_max, abs(v))
        assert flags == 0
    assert v_max < plant.limits.rate_max_radps


def test_preload_makes_the_unloading_cue_possible() -> None:
    t = np.arange(1001) * 0.01
    down = Dataset.from_heave_demand("down", t, np.where(t >= 1.0, -2.0, 0.0), kind="step",
                                     step_time_s=1.0)
    lqr = get_algorithm("lqr")
    out = {}
    for preload in (0.0, 4.0):
        p = CueingProblem.from_preset("default", preload_deg=preload)
        res = run_closed_loop(p, lqr(p.design_view()), down)
        out[preload] = _scores(res)["sensed_nrmse"]
        f = res.frame
        assert f["sensed_seat"].iloc[0] == 0.0  # relative to the preload's force
        if preload:
            q = p.simulated_plant.quantise_rad(preload * DEG)
            assert f["theta_neutral_rad"].iloc[0] == q
            # forces are deviations from the static load, the preload's force (SPEC 12.1)
            assert f["force_seat_N"].iloc[0] == pytest.approx(0.0, abs=1e-9)
            assert p.simulated_plant.cushion.rest_force_N(q) == pytest.approx(0.1 * 2e4 * q)
    assert out[0.0] > 0.9  # a flap at rest cannot unload the seat
    assert out[4.0] < 0.1


def test_none_holds_the_preload() -> None:
    p = CueingProblem.from_preset("default", preload_deg=4.0)
    res = run_closed_loop(p, get_algorithm("none")(p.design_view()),
                          _dataset(0.0, 0.0, 1.0, duration_s=2.0))
    q = p.simulated_plant.quantise_rad(4.0 * DEG)
    assert (res.frame["theta_rad"] == q).all()
    assert (res.frame["theta_cmd_rad"] == 4.0 * DEG).all()
    assert _scores(res)["sensed_nrmse"] == 1.0


# ---------------------------------------------------------------------- wrapper
class _Static(CueingAlgorithm):
    """theta = neutral + gain m u / (r k) of its own (channel) flap, recording feedback.

    gain : float
    """

    defaults = {"gain": 1.0}

    def setup(self) -> None:
        c = self.problem.plant.cushion
        self.k = self.params["gain"] * c.mass_kg / (c.lever_m_per_rad * c.stiffness_Npm)
        self.seen: list[tuple[float, float, float]] = []

    def observe(self, theta_rad, velocity_radps, age_periods) -> None:
        self.seen.append((theta_rad, velocity_radps, age_periods))

    def step(self, demand, future=None):
        return self.problem.neutral_rad + self.k * demand


class _HeaveOnly(_Static):
    """Heave-only plugin. gain : float"""

    per_channel = False


def test_wrapper_runs_one_instance_per_channel() -> None:
    p = CueingProblem.from_preset("four_flap", preload_deg=8.0)
    algo = build_algorithm(_Static, p.design_view())
    assert isinstance(algo, PerChannel)
    assert [a.problem.channel for a in algo.instances] == list(CHANNELS)
    res = run_closed_loop(p, algo, _dataset(1.0, 1.0, 1.0, duration_s=3.0), settle_s=0.0)
    left, right, bl, br = _final_flaps(res)
    n = 8 * DEG
    # surge 0.0175 rad, lateral 0.035 rad, heave 0.035 rad per m/s^2 (static maps)
    assert left == pytest.approx(n + 0.035 + 0.035, abs=2e-3)
    assert right == pytest.approx(n + 0.035 - 0.035, abs=2e-3)
    assert bl == pytest.approx(n + 0.0175, abs=2e-3) and br == bl
    # each instance saw its channel's coordinates of the measured flaps
    f = res.frame
    k = 200  # control step 200: the sample is segment 199's end
    th = np.array([f[flap_column("theta", nm, "rad")].iloc[k * 10] for nm in FLAP_NAMES])
    want = UNMIX @ (th - n) + n
    for i, inst in enumerate(algo.instances):
        assert inst.seen[k][0] == pytest.approx(want[i], abs=1e-12)
        assert inst.seen[k][2] == 0.0


def test_wrapper_clips_each_flap() -> None:
    p = CueingProblem.from_preset("four_flap")
    res = run_closed_loop(p, build_algorithm(_Static, p.design_view()),
                          _dataset(0.0, 0.0, 20.0, duration_s=2.0))
    assert res.command_violation_count == 0
    assert res.frame["theta_cmd_seat_left_rad"].max() == pytest.approx(16.5 * DEG)


def test_heave_only_plugin_is_skipped_with_a_message() -> None:
    p = CueingProblem.from_preset("four_flap")
    with pytest.raises(ChannelSupportError, match="skipped.*per_channel = False"):
        build_algorithm(_HeaveOnly, p.design_view())
    single = CueingProblem.from_preset("default")
    assert isinstance(build_algorithm(_HeaveOnly, single.design_view()), _HeaveOnly)


def test_skipped_row_status(tmp_path) -> None:
    from cueing_bench.runs.runner import run

    summary = run(algorithms=["tests.sim.test_four_flap:_HeaveOnly", "none"],
                  datasets=["thesis_step"], preset="four_flap", out=tmp_path,
                  report=False, timeseries="none", progress=False)
    import pandas as pd

    rows = pd.read_csv(tmp_path / "results.csv")
    st_ = dict(zip(rows["algorithm"], rows["status"], strict=True))
    assert st_["tests.sim.test_four_flap:_HeaveOnly"] == "skipped"
    msg = rows.set_index("algorithm").loc["none", "message"]
    assert "cues heave only" in msg
    assert summary.exit_code == 0


# ---------------------------------------------------------------------- limits
_demands = st.lists(st.tuples(*[st.floats(-40.0, 40.0, allow_nan=False)] * 3),
                    min_size=2, max_size=12)


@settings(max_examples=16, deadline=None)
@given(levels=_demands, name=st.sampled_from(["classical", "lqr", "none",
                                              "mpc_unconstrained", "mpc_osqp", "mpc_daqp",
                                              "mpc_daqp[per_channel]"]),
       preload=st.sampled_from([0.0, 4.0, 12.0]))
def test_commands_stay_inside_every_flap_limit(levels, name: str, preload: float) -> None:
    # mpc_osqp and mpc_daqp: the MIMO QP (its plan inside every flap's limits, then each
    # flap's drive target); mpc_daqp[per_channel]: mimo=false, the wrapper's clip
    p = CueingProblem.from_preset("four_flap", preload_deg=preload)
    t = np.arange(len(levels) * 20 + 1) * 0.01
    f = np.array([levels[min(i // 20, len(levels) - 1)] for i in range(t.size)])
    f[:, 2] = -(G0_MPS2 + f[:, 2])
    base, _, variant = name.partition("[")
    params = {"mimo": False} if variant else {}
    res = run_closed_loop(p, build_algorithm(get_algorithm(base), p.design_view(),
                                             **params), Dataset("random", t, f))
    assert res.command_violation_count == 0
    for n in FLAP_NAMES:
        cmd = res.frame[flap_column("theta_cmd", n, "rad")]
        assert cmd.min() >= 0.0 and cmd.max() <= 16.5 * DEG + 1e-12


def test_shared_flap_limit_frac_by_hand() -> None:
    from cueing_bench.scoring.functions import shared_flap_limit_frac

    tm = 16.5 * DEG
    left = np.array([0.0, 0.1, tm, 0.1, 0.0])
    right = np.array([0.1, 0.1, 0.1, 0.0, 0.0])
    # samples 0 (left at 0, differing), 2 (left at max), 3 (right at 0): 3 of 5; sample 4
    # has both at 0 but no lateral cue
    assert shared_flap_limit_frac(left, right, tm) == pytest.approx(0.6)


def test_a_file_without_fx_fy_cues_heave_only(tmp_path) -> None:
    from cueing_bench.data.catalog import load_file

    heave = tmp_path / "heave.csv"
    heave.write_text("t,fz\n0,-9.80665\n0.01,-10.8\n0.02,-10.8\n")
    assert load_file(heave).cue_channels == ("heave",)
    full = tmp_path / "full.csv"
    full.write_text("t,fx,fy,fz\n0,0,0,-9.80665\n0.01,1,2,-10.8\n0.02,1,2,-10.8\n")
    ds = load_file(full)
    assert ds.cue_channels == ("surge", "lateral", "heave")
    # SPEC 11.6 signs: u_x = f_x, u_y = f_y, u_z = -(f_z + g0)
    np.testing.assert_allclose(ds.demands_mps2[1], [1.0, 2.0, 10.8 - G0_MPS2])
    # a z-up file is flipped in y and z: f_y = -2 to the left in z-up is u_y = +2
    up = tmp_path / "up.csv"
    up.write_text("# axes: z-up\nt,fx,fy,fz\n0,0,0,9.80665\n0.01,1,-2,10.8\n0.02,1,-2,10.8\n")
    np.testing.assert_allclose(load_file(up).demands_mps2[1], [1.0, 2.0, 10.8 - G0_MPS2])


@pytest.mark.parametrize("preset", ["default", "four_flap"])
def test_the_mpc_designs_around_the_preload(preset: str) -> None:
    """The MPC's model works in deviations from the neutral angle: with the preload it
    unloads the seat as the lqr does (before, its angle cost pulled the flap back to 0
    and its model saw the preload's static force: step_neg_2mps2 scored 1.82 on default
    and 2.78 on four_flap at 4 deg). Without a preload nothing changes."""
    from cueing_bench.algorithms.mpc_daqp import MPCDaqp
    from cueing_bench.data.catalog import load_dataset

    ds = load_dataset("step_neg_2mps2")
    out = {}
    for preload in (0.0, 4.0):
        p = CueingProblem.from_preset(preset, preload_deg=preload)
        res = run_closed_loop(p, build_algorithm(MPCDaqp, p.design_view()), ds)
        out[preload] = _scores(res)["sensed_nrmse"]
        assert res.command_violation_count == 0
    assert out[0.0] > 0.9
    assert out[4.0] < 0.1  # issue 16 asks for <= 0.7
