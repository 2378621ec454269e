"""Preview in the closed loop: an algorithm declares ``preview_steps`` and is given exactly
that many future demand samples on the control grid; one that sets ``needs_preview``
without a positive count is a one-line AlgorithmError (the harness reads no parameter by
name)."""

from __future__ import annotations

import numpy as np
import pytest
from cueing_bench import CueingAlgorithm, CueingProblem
from cueing_bench.errors import AlgorithmError
from cueing_bench.sim.loop import run_closed_loop
from helpers import make_step


class _Recorder(CueingAlgorithm):
    defaults = {"n": 3}

    def setup(self) -> None:
        self.needs_preview = True
        self.preview_steps = self.params["n"]
        self.seen: list[np.ndarray] = []

    def step(self, demand, future=None):
        self.seen.append(np.array(future))
        return 0.0


def test_the_future_is_the_next_preview_steps_demand_samples() -> None:
    problem = CueingProblem.from_preset("default")
    ds = make_step(duration_s=1.0)
    algo = _Recorder(problem, n=4)
    run_closed_loop(problem, algo, ds, settle_s=0.0)
    r = problem.steps_per_control
    u = ds.resample(problem.sim_dt_s).heave_demand_mps2[::r]  # the control grid
    padded = np.concatenate([u, np.full(4, u[-1])])
    assert len(algo.seen) == u.size
    for k, future in enumerate(algo.seen):
        np.testing.assert_array_equal(future, padded[k + 1:k + 5])


@pytest.mark.parametrize("n", [0, None, "3"])
def test_needs_preview_without_a_count_is_one_line(n) -> None:
    problem = CueingProblem.from_preset("default")
    with pytest.raises(AlgorithmError, match="preview_steps"):
        run_closed_loop(problem, _Recorder(problem, n=n), make_step(duration_s=0.5))


def test_the_warm_up_leaves_a_step_from_zero_unchanged() -> None:
    """Built-in steps start at u(0) = 0: 5 s of closed loop at zero demand leave every
    state at rest, so section 5's reference figures hold (SPEC 12.1)."""
    from cueing_bench import get_algorithm, load_dataset, simulate

    problem = CueingProblem.from_preset("thesis")
    ds = load_dataset("thesis_step")
    for name in ("lqr", "mpc_daqp", "classical"):
        algo = get_algorithm(name)
        warm = simulate(problem, algo(problem.design_view()), ds)
        cold = simulate(problem, algo(problem.design_view()), ds, settle_s=0.0)
        for col in ("theta_cmd_rad", "theta_rad", "sensed_seat", "sensed_vehicle"):
            np.testing.assert_allclose(warm[col], cold[col], rtol=0, atol=1e-12)


def test_a_flight_that_starts_loaded_is_not_a_step_from_rest() -> None:
    """A record whose first demand is not 0 starts in flight: the seat has settled on it
    before t = 0 and the vehicle's perception is at steady state (SPEC 12.1)."""
    from cueing_bench import get_algorithm, simulate
    from cueing_bench.data.dataset import Dataset

    problem = CueingProblem.from_preset("default")
    t = np.arange(1001) * 0.01
    ds = Dataset.from_heave_demand("loaded", t, np.full(t.size, 1.5))
    frame = simulate(problem, get_algorithm("lqr")(problem.design_view()), ds)
    assert float(np.max(np.abs(frame["sensed_vehicle"]))) == 0.0
    # the seat holds about m u from the first sample on (lqr's slow mode still moves)
    assert frame["force_seat_N"].iloc[0] == pytest.approx(70 * 1.5, rel=0.1)
