"""No limit cycle at 1 kHz (issue 23): the linear baselines with feedback, with their
per-preset defaults, on the three sets where the acceleration limit binds; and the
detector finds the cycle section 5's weights fall into there (the positive control)."""

from __future__ import annotations

import functools

import pytest
from cueing_bench import CueingProblem, get_algorithm, load_dataset, simulate
from cueing_bench.scoring.metrics import score
from cueing_bench.scoring.oscillation import Oscillation, flap_oscillation

DATASETS = ("step_8mps2", "square_0p2hz", "jsbsim_737_runway_roll")
#: the flap follows this demand at 5 Hz: a cue, not a cycle (the detector's negative control)
FAST_CUE = "sine_5hz"
BASELINES = ("classical", "lqr", "lqr_aw", "mpc_unconstrained")


@functools.cache
def _run(preset: str, name: str, dataset: str, section5: bool) -> tuple[Oscillation, float]:
    problem = CueingProblem.from_preset(preset)
    cls = get_algorithm(name)
    algo = cls(problem, **(dict(cls.defaults) if section5 else {}))
    ds = load_dataset(dataset)
    frame = simulate(problem, algo, ds)
    row = score(frame, problem.describe(), kind=ds.kind, step_time_s=ds.step_time_s,
                step_time_ns=frame.attrs["step_time_ns"])
    osc = flap_oscillation(frame["theta_dot_radps"].to_numpy(), problem.sim_dt_s,
                           demand=frame["demand_mps2"].to_numpy())
    return osc, float(row["sensed_nrmse"])


@pytest.mark.parametrize("dataset", DATASETS)
@pytest.mark.parametrize("name", BASELINES)
@pytest.mark.parametrize("preset", ["realtime", "flight_realtime"])
def test_no_sustained_oscillation_with_the_presets_defaults(preset, name, dataset) -> None:
    osc, sensed = _run(preset, name, dataset, False)
    assert not osc.sustained, osc
    assert sensed < 1.5


@pytest.mark.parametrize("dataset", DATASETS)
@pytest.mark.parametrize("name", ["lqr", "mpc_unconstrained"])
def test_section5_weights_cycle_at_1khz_and_the_detector_sees_it(name, dataset) -> None:
    osc, sensed = _run("realtime", name, dataset, True)
    assert osc.sustained and 5.0 < osc.peak_hz < 15.0, osc  # the 9 Hz cycle
    assert osc.amplitude_rad > 0.01  # tens of mrad: far above the 1 mrad floor
    assert sensed > 1.5


@pytest.mark.parametrize("name", BASELINES)
def test_a_flap_that_follows_a_5hz_demand_is_not_a_cycle(name) -> None:
    osc, _ = _run("realtime", name, FAST_CUE, False)
    assert not osc.sustained and osc.demand_share > 0.5, osc
