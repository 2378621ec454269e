"""Test helpers shared by several test modules."""

from __future__ import annotations

import numpy as np

from benchmark import Dataset


def make_step(amplitude_mps2: float = 2.0, step_time_s: float = 1.0, duration_s: float = 10.0,
              dt_s: float = 0.001) -> Dataset:
    """Heave step built in the test (independent of the built-in generator)."""
    n = round(duration_s / dt_s) + 1
    t = np.arange(n) * dt_s
    u = np.where(np.arange(n) >= round(step_time_s / dt_s), amplitude_mps2, 0.0)
    return Dataset.from_heave_demand("test_step", t, u, kind="step", step_time_s=step_time_s)
