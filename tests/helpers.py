"""Test helpers shared by several test modules."""

from __future__ import annotations

import numpy as np
from cueing_bench import Dataset


def make_step(amplitude_mps2: float = 2.0, step_time_s: float = 1.0, duration_s: float = 10.0,
              dt_s: float = 0.001) -> Dataset:
    """Heave step built in the test (independent of the built-in generator)."""
    n = round(duration_s / dt_s) + 1
    t = np.arange(n) * dt_s
    u = np.where(np.arange(n) >= round(step_time_s / dt_s), amplitude_mps2, 0.0)
    return Dataset.from_heave_demand("test_step", t, u, kind="step", step_time_s=step_time_s)


def flaky_osqp_class():
    """An mpc_osqp whose iteration cap is forced to 1 on every ``fail_every``-th step."""
    from cueing_bench.algorithms.mpc_osqp import MPCOsqp

    class FlakyOsqp(MPCOsqp):
        defaults = {**MPCOsqp.defaults, "fail_every": 50}

        def reset(self):
            super().reset()
            self._k = 0
            self._force = False

        def step(self, demand, future=None):
            # every solve of a failing step fails (the QP's retry without the contact
            # rows included)
            self._k += 1
            self._force = self._k % self.params["fail_every"] == 0
            return super().step(demand, future)

        def solve(self, q, lower, upper):
            force = self._force
            if force:
                # one iteration from a start far from the optimum cannot converge (from
                # zero it can: v = 0 is the unconstrained optimum of the decay model)
                self._solver.update_settings(max_iter=1)
                self._solver.warm_start(x=np.ones(self.mpc.P.shape[0]),
                                        y=np.zeros(self.mpc.A.shape[0]))
            try:
                return super().solve(q, lower, upper)
            finally:
                if force:
                    self._solver.update_settings(max_iter=self.params["max_iter"])

    return FlakyOsqp





def __getattr__(name):
    if name == "FlakyOsqp":
        return flaky_osqp_class()
    raise AttributeError(name)
