"""A complete third-party cueing algorithm: a static map with a first-order lag."""

import math

from cueing_bench import CueingAlgorithm


class StaticGain(CueingAlgorithm):
    """Static map theta = neutral + gain m u / (r k) through a first-order lag of tau_s
    seconds, clipped to the channel's range."""

    defaults = {"gain": 1.0, "tau_s": 0.1}

    def setup(self):
        c = self.problem.plant.cushion
        self._k = self.params["gain"] * c.mass_kg / (c.lever_m_per_rad * c.stiffness_Npm)
        self._a = math.exp(-self.problem.dt_s / self.params["tau_s"])
        theta_max = self.problem.plant.limits.theta_max_rad
        self._neutral = self.problem.preload_rad  # the flap at rest [rad]
        if self.problem.channel == "lateral":  # signed: left = heave + lateral, right = -
            self._lo, self._hi = self._neutral - theta_max, self._neutral + theta_max
        else:
            self._lo, self._hi = 0.0, theta_max

    def reset(self):
        self._y = 0.0

    def step(self, demand, future=None):
        self._y = self._a * self._y + (1.0 - self._a) * self._k * demand
        return min(max(self._neutral + self._y, self._lo), self._hi)
