"""Per-(dataset, problem) reuse in a worker: the same results, nothing shared that a row
can change (issue: harness speed; the isolation guarantee)."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.signal
from cueing_bench.algorithms.lqr import LQRWashout
from cueing_bench.data.catalog import load_dataset
from cueing_bench.model.problem import CueingProblem
from cueing_bench.scoring import functions
from cueing_bench.sim import reuse
from cueing_bench.sim.loop import simulate


def test_reused_and_fresh_runs_are_bit_identical() -> None:
    prob = CueingProblem.from_preset("default")
    ds = load_dataset("step_8mps2")
    reuse.clear()
    fresh = simulate(prob, LQRWashout(prob.design_view()), ds)
    again = simulate(prob, LQRWashout(prob.design_view()), ds)  # every cache hit
    reuse.clear()
    third = simulate(prob, LQRWashout(prob.design_view()), ds)
    for col in fresh.columns:
        if col != "step_time_us":
            np.testing.assert_array_equal(fresh[col].to_numpy(), again[col].to_numpy(), col)
            np.testing.assert_array_equal(fresh[col].to_numpy(), third[col].to_numpy(), col)


def test_shared_values_are_read_only_and_frames_are_not() -> None:
    prob = CueingProblem.from_preset("default")
    ds = load_dataset("sine_1hz")
    reuse.clear()
    a = reuse.resampled(ds, prob.sim_dt_s)
    b = reuse.resampled(ds, prob.sim_dt_s)
    assert a is not b and a.metadata is not b.metadata
    assert a.t_s is b.t_s  # one copy of the samples
    with pytest.raises(ValueError, match="read-only"):
        a.f_mps2[0, 2] = 0.0
    a.metadata["mine"] = 1
    assert "mine" not in b.metadata
    np.testing.assert_array_equal(a.f_mps2, ds.resample(prob.sim_dt_s).f_mps2)
    frame = simulate(prob, LQRWashout(prob.design_view()), ds)
    frame.loc[0, "sensed_vehicle"] = 1.0  # a user's frame is theirs to edit
    again = simulate(prob, LQRWashout(prob.design_view()), ds)
    assert again["sensed_vehicle"].iloc[0] != 1.0


def test_a_different_dataset_or_problem_is_not_a_hit() -> None:
    reuse.clear()
    ds = load_dataset("step_8mps2")
    other = load_dataset("sine_1hz")
    assert reuse.dataset_key(ds) != reuse.dataset_key(other)
    p1 = CueingProblem.from_preset("default")
    p2 = CueingProblem.from_preset("default", stiffness_Npm=3e4)
    assert reuse.problem_key(p1) != reuse.problem_key(p2)
    lqr1 = simulate(p1, LQRWashout(p1.design_view()), ds)
    lqr2 = simulate(p2, LQRWashout(p2.design_view()), ds)
    reuse.clear()
    fresh2 = simulate(p2, LQRWashout(p2.design_view()), ds)
    np.testing.assert_array_equal(lqr2["sensed_error"], fresh2["sensed_error"])
    assert not np.array_equal(lqr1["sensed_seat"], lqr2["sensed_seat"])


def test_low_pass_memo_matches_scipy_and_never_confuses_inputs() -> None:
    rng = np.random.default_rng(0)
    x = rng.normal(size=5000)
    sos = scipy.signal.butter(2, functions.LP_CUTOFF_HZ, btype="low", output="sos", fs=1000.0)
    padlen = round(functions.LP_PAD_CUTOFF_PERIODS / (functions.LP_CUTOFF_HZ * 1e-3))
    want = scipy.signal.sosfiltfilt(sos, x, padtype="odd", padlen=padlen)
    np.testing.assert_array_equal(functions.low_pass(x, 1e-3), want)
    first = functions.low_pass(x, 1e-3)
    first[:] = 0.0  # the caller's copy
    np.testing.assert_array_equal(functions.low_pass(x, 1e-3), want)
    y = x.copy()
    y[2500] += 1.0  # same size, first and last sample: not the same input
    np.testing.assert_array_equal(functions.low_pass(y, 1e-3),
                                  scipy.signal.sosfiltfilt(sos, y, padtype="odd",
                                                           padlen=padlen))


def test_the_problem_key_sees_model_parameters_and_cam_tables() -> None:
    import dataclasses

    from cueing_bench.model.plant import CamMap

    p1 = CueingProblem.from_preset("default")
    p2 = dataclasses.replace(p1, perception=dataclasses.replace(p1.perception,
                                                                delay_s=0.0))
    assert reuse.problem_key(p1) != reuse.problem_key(p2)
    cam = p1.plant.cam
    other = CamMap(cam.disk_deg, cam.flap_deg * 0.9)  # same default source string
    plant3 = dataclasses.replace(p1.plant, cam=other)
    p3 = dataclasses.replace(p1, plant=plant3)
    assert p3.simulated_plant.cam is other and p3.describe() == p1.describe()
    assert reuse.problem_key(p1) != reuse.problem_key(p3)  # the table tells them apart
    ds = load_dataset("sine_1hz")
    reuse.clear()
    simulate(p1, LQRWashout(p1.design_view()), ds)
    warm = simulate(p2, LQRWashout(p2.design_view()), ds)  # after p1 in this process
    reuse.clear()
    fresh = simulate(p2, LQRWashout(p2.design_view()), ds)
    np.testing.assert_array_equal(warm["sensed_vehicle"], fresh["sensed_vehicle"])
    np.testing.assert_array_equal(warm["sensed_error"], fresh["sensed_error"])


def test_low_pass_memo_tells_signed_zeros_apart() -> None:
    zeros, negative = np.zeros(5000), -np.zeros(5000)
    a = functions.low_pass(negative, 1e-3)
    b = functions.low_pass(zeros, 1e-3)
    sos = scipy.signal.butter(2, functions.LP_CUTOFF_HZ, btype="low", output="sos", fs=1000.0)
    padlen = round(functions.LP_PAD_CUTOFF_PERIODS / (functions.LP_CUTOFF_HZ * 1e-3))
    want = scipy.signal.sosfiltfilt(sos, zeros, padtype="odd", padlen=padlen)
    assert b.tobytes() == want.tobytes()
    assert a.tobytes() == scipy.signal.sosfiltfilt(sos, negative, padtype="odd",
                                                   padlen=padlen).tobytes()
