"""The trim rule of SPEC 12.1: no record opens with a step.

With the flight in progress at t = 0 (perception at steady state for the first sample's
force), the share of a record's sensed vehicle energy (the integral of ``y_a^2``, heave,
the problem's perception model) in its first second must be at most
``max(2 / T, 2 x the median share of the record's 1-s windows)``. A recorded file that
breaks it declares a ``trim_s`` (found by ``studies/onset_share.py --find-trim``); every
flight of the v2 corpus satisfies it as recorded (its recording starts after the trim's
initialisation transient and before the manoeuvre).
"""

from __future__ import annotations

import numpy as np
from cueing_bench.data.dataset import Dataset
from cueing_bench.model.exact import hold_segments
from cueing_bench.model.problem import CueingProblem

__all__ = ["onset_share", "passes_trim_rule"]


def onset_share(problem: CueingProblem, dataset: Dataset) -> tuple[float, float, float]:
    """The first second's share of a dataset's sensed vehicle energy.

    Parameters
    ----------
    problem : CueingProblem
        Sets the perception model, the mass and the simulation step.
    dataset : Dataset
        The record (its heave demand).

    Returns
    -------
    share, bound, duration_s : float
        The share of ``[0, 1 s)``, the rule's bound and the record's duration [s].
    """
    ds = dataset.resample(problem.sim_dt_s)
    h = problem.sim_dt_s
    f = problem.plant.cushion.mass_kg * ds.heave_demand_mps2
    y = problem.perception.sensed_from_steady(hold_segments(f, h), float(f[0]))
    energy = y * y * h
    total = float(energy.sum())
    n1 = round(1.0 / h)
    duration = energy.size * h
    if total == 0.0:
        return 0.0, 1.0, duration
    windows = [float(energy[i:i + n1].sum()) / total for i in range(0, energy.size - n1 + 1, n1)]
    share = float(energy[:n1].sum()) / total
    bound = max(2.0 / duration, 2.0 * float(np.median(windows)) if windows else 1.0)
    return share, bound, duration


def passes_trim_rule(problem: CueingProblem, dataset: Dataset) -> bool:
    """True when the record's first second holds at most the rule's share."""
    share, bound, _ = onset_share(problem, dataset)
    return share <= bound
