"""Algorithms that each break one rule of ``benchmark.check_algorithm`` (tests only)."""

import math
import random
import time

import numpy as np
from cueing_bench import CueingAlgorithm


class Good(CueingAlgorithm):
    """A static map theta = gain * 0.035 * max(u, 0) that keeps every rule."""

    defaults = {"gain": 1.0}

    def step(self, demand, future=None):
        return self.params["gain"] * 0.035 * max(demand, 0.0)


class FailsOnThesis(Good):
    """Refuses the 1 ms control period of the thesis preset."""

    def setup(self):
        if self.problem.dt_s < 0.005:
            raise RuntimeError("control period too short")


class AcceptsAnything(Good):
    """Swallows unknown parameters."""

    def __init__(self, problem, **params):
        super().__init__(problem, **{k: v for k, v in params.items() if k in self.defaults})


class Undocumented(Good):
    """A map with a lag."""

    defaults = {"gain": 1.0, "secret_lag_s": 0.1}


class ReturnsNaNLater(Good):
    """NaN once the demand is large."""

    def step(self, demand, future=None):
        return math.nan if demand > 1.5 else 0.0


class ReturnsText(Good):
    """Returns a string for a number."""

    def step(self, demand, future=None):
        return "0.01"


class Noisy(Good):
    """Adds unseeded noise."""

    def step(self, demand, future=None):
        return 0.01 + 1e-6 * random.random()


class RemembersAcrossReset(Good):
    """Keeps a counter that reset() does not clear."""

    def setup(self):
        self._n = 0

    def step(self, demand, future=None):
        self._n += 1
        return 1e-5 * self._n


class BadDesign(Good):
    """Returns a design with a numpy array (not JSON)."""

    def design(self):
        return {"K": np.ones(3)}


class MutatesProblem(Good):
    """Changes the problem it was given."""

    def setup(self):
        object.__setattr__(self.problem, "gamma_radps", 2.0)


class ObserveRaises(Good):
    """Its observe() fails on the harness's samples."""

    def observe(self, theta_rad, velocity_radps, age_periods):
        raise ValueError("no feedback here")


class ObserveWrongSignature(Good):
    """observe() takes the wrong arguments."""

    def observe(self, theta_rad):  # type: ignore[override]
        pass


class TwiceTooSlow(Good):
    """Sleeps twice its control period in every step (the time rule)."""

    def step(self, demand, future=None):
        time.sleep(2.0 * self.problem.dt_s)
        return super().step(demand, future)
