"""Test helpers shared by several test modules."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
from cueing_bench import Dataset

#: A small, fast run (two algorithms, two datasets, no report).
FAST = dict(algorithms=["lqr", "classical"], datasets=["thesis_step", "sine_2hz"],
            report=False, progress=False)


def run_cli(*args: str, cwd=None, env=None, exe=None) -> subprocess.CompletedProcess:
    """Run ``python -m cueing_bench ARGS`` (or ``exe ARGS``) and capture its output."""
    cmd = [exe] if exe else [sys.executable, "-m", "cueing_bench"]
    return subprocess.run([*cmd, *args], capture_output=True, text=True, cwd=cwd, env=env,
                          timeout=900)


def assert_one_line_error(proc: subprocess.CompletedProcess, pattern: str) -> None:
    """Exit 2, no traceback, and a last line ``cuebench ...`` containing ``pattern``."""
    assert proc.returncode == 2, (proc.returncode, proc.stderr)
    assert "Traceback" not in proc.stderr, proc.stderr
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert lines and pattern in lines[-1], proc.stderr
    assert lines[-1].startswith("cuebench"), proc.stderr


def assert_only_line_error(proc: subprocess.CompletedProcess, pattern: str) -> None:
    """Exit 2, no traceback, and stderr is exactly one line containing ``pattern``."""
    assert proc.returncode == 2, (proc.returncode, proc.stdout, proc.stderr)
    assert "Traceback" not in proc.stderr
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and pattern in lines[0], proc.stderr


#: A plugin module's text (format it with ``what`` and ``gain``).
PLUGIN = '''
from cueing_bench import CueingAlgorithm

class Gain(CueingAlgorithm):
    """A static gain, {what}."""

    def step(self, demand, future=None):
        return {gain} * max(demand, 0.0)
'''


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


def headless_chromium(tmp_path) -> tuple[str, list[str]]:
    """The headless chromium of the browser tests and its flags (a profile in
    ``tmp_path``): a failure in CI when it is missing (.ci/run installs it), a skip
    elsewhere."""
    import os
    import shutil

    import pytest

    browser = next((shutil.which(n) for n in (os.environ.get("CHROMIUM"), "chromium",
                                               "chromium-browser") if n and shutil.which(n)),
                   None)
    if browser is None:
        if os.environ.get("CI"):
            pytest.fail("chromium is missing in CI (.ci/run installs it)")
        pytest.skip("chromium not installed (CI installs Debian's chromium)")
    flags = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
             "--disable-background-networking", "--disable-component-update",
             "--disable-sync", f"--user-data-dir={tmp_path / 'profile'}",
             "--virtual-time-budget=10000", "--enable-logging=stderr", "--v=0"]
    return browser, flags
