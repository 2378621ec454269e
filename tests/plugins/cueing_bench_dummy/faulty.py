"""Algorithms that misbehave on purpose (loaded by module:Class only, never registered)."""

import math

from cueing_bench import CueingAlgorithm


class RaisesInStep(CueingAlgorithm):
    """Raises RuntimeError at the 10th control step."""

    def reset(self):
        self._k = 0

    def step(self, demand, future=None):
        self._k += 1
        if self._k >= 10:
            raise RuntimeError("dummy plugin failure at step 10")
        return 0.0


class ReturnsNaN(CueingAlgorithm):
    """Returns NaN from the first step."""

    def step(self, demand, future=None):
        return math.nan


class Sleeper(CueingAlgorithm):
    """Busy-waits 2 ms per step (to exercise the row time budget)."""

    def step(self, demand, future=None):
        import time

        t_end = time.perf_counter() + 0.002
        while time.perf_counter() < t_end:
            pass
        return 0.0


class NotAnAlgorithm:
    """Not a CueingAlgorithm subclass."""
