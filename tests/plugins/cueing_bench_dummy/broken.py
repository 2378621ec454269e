"""Algorithms that each break one rule of ``benchmark.check_algorithm`` (tests only)."""

import math
import random
import time

import numpy as np
from cueing_bench import CueingAlgorithm


class Good(CueingAlgorithm):
    """A static map theta = gain * 0.035 * max(u, 0) that keeps every rule (signed,
    theta = gain * 0.035 * u, on the four-flap seat's lateral channel)."""

    defaults = {"gain": 1.0}

    def step(self, demand, future=None):
        u = demand if self.problem.channel == "lateral" else max(demand, 0.0)
        return self.params["gain"] * 0.035 * u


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


class ClipsLateral(CueingAlgorithm):
    """The 0.2 plugin guide's example: theta = gain m u / (r k) through a lag of tau_s,
    clipped to [0, theta_max] on every channel, so that negative lateral cues are lost."""

    defaults = {"gain": 1.0, "tau_s": 0.1}

    def setup(self):
        c = self.problem.plant.cushion
        self._k = self.params["gain"] * c.mass_kg / (c.lever_m_per_rad * c.stiffness_Npm)
        self._a = math.exp(-self.problem.dt_s / self.params["tau_s"])
        self._theta_max = self.problem.plant.limits.theta_max_rad

    def reset(self):
        self._y = 0.0

    def step(self, demand, future=None):
        self._y = self._a * self._y + (1.0 - self._a) * self._k * demand
        return min(max(self._y, 0.0), self._theta_max)


class ExitsInStep(Good):
    """Ends its host process from inside step() (os._exit(0)): gain as Good's."""

    def step(self, demand, future=None):
        import os

        os._exit(0)


class StrayThread(Good):
    """Starts a non-daemon thread that never ends, in setup(): gain as Good's."""

    def setup(self):
        import threading

        threading.Thread(target=lambda: time.sleep(10**6), name="stray-worker",
                         daemon=False).start()


class HangsInStep(Good):
    """Blocks forever in its first step() (a deadlock): gain as Good's."""

    def step(self, demand, future=None):
        time.sleep(10**6)


class InterruptsInStep(Good):
    """Raises KeyboardInterrupt from inside step() (not a Ctrl-C): gain as Good's."""

    def step(self, demand, future=None):
        raise KeyboardInterrupt


class MutatesShared(Good):
    """Edits what other rows share in its process, in setup(): a built-in's class
    attribute (lqr's defaults), a module global of the suite, numpy's error and print
    state and the random states; gain as Good's."""

    def setup(self):
        import random

        import cueing_bench.model.seat as seat
        from cueing_bench import get_algorithm

        lqr = get_algorithm("lqr")
        lqr.defaults["Q"] = lqr.defaults["Q"] * 1e-3
        seat.FLAP_NAMES = tuple(reversed(seat.FLAP_NAMES))
        np.seterr(all="ignore")
        np.set_printoptions(precision=2)
        np.random.seed(1)  # noqa: NPY002 - the legacy global state is the point
        random.seed(1)
