"""A complete third-party cueing algorithm: a static map with a first-order lag."""

import math

from cueing_bench import CueingAlgorithm


class StaticGain(CueingAlgorithm):
    """Static map theta = gain m u / (r k) through a first-order lag of tau_s seconds."""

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
