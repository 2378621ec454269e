"""A self-made preload is no longer free (SPEC 12.2, issue "a score that cannot be gamed").

On a zero-mean sine a seat that can only push cannot follow the negative half-waves; it
can, around a held offset. The DC-blind onset pathway does not see the offset, so it
rewards it; the headline must not.
"""

from __future__ import annotations

import math

import pytest
from cueing_bench import CueingProblem, load_dataset, simulate
from cueing_bench.scoring.metrics import score
from cueing_bench.sim.algorithm import CueingAlgorithm

OFFSET_N = 130.0


class StaticFollower(CueingAlgorithm):
    """The seat force m u by static inversion of the cushion law, plus a held offset."""

    defaults = {"offset_N": 0.0}

    def setup(self) -> None:
        c = self.problem.plant.cushion
        self._per_N = 1.0 / (c.lever_m_per_rad * c.stiffness_Npm)
        self._mass = c.mass_kg
        self._max = self.problem.plant.limits.theta_max_rad
        self._offset = float(self.params["offset_N"])

    def step(self, demand, future=None):
        theta = (self._mass * demand + self._offset) * self._per_N
        return min(max(theta, 0.0), self._max)


def _row(dataset: str, offset_N: float) -> dict[str, float]:
    problem = CueingProblem.from_preset("default")
    ds = load_dataset(dataset)
    frame = simulate(problem, StaticFollower(problem.design_view(), offset_N=offset_N), ds)
    return score(frame, problem.describe(), kind=ds.kind, step_time_s=None,
                 step_time_ns=frame.attrs["step_time_ns"])


@pytest.mark.parametrize("dataset", ["sine_0p1hz", "sine_0p5hz"])
def test_a_held_130_N_on_a_zero_mean_sine_scores_worse(dataset: str) -> None:
    plain, held = _row(dataset, 0.0), _row(dataset, OFFSET_N)
    assert math.isfinite(plain["cue_nrmse"]) and math.isfinite(held["cue_nrmse"])
    # the onset pathway alone is fooled: around the offset the seat follows the whole
    # sine, without it the seat (which can only push) loses the negative half-waves
    assert held["sensed_nrmse"] < 0.6 * plain["sensed_nrmse"]
    # the sustained pathway sees the held force, and the headline is worse with it
    assert held["sustained_force_nrmse"] > 1.5 * plain["sustained_force_nrmse"]
    assert held["cue_nrmse"] > plain["cue_nrmse"]
