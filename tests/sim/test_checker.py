"""cueing_bench.check_algorithm: every registered algorithm passes, each rule catches its
purpose-built broken plugin."""

from __future__ import annotations

import subprocess
import sys

import pytest
from cueing_bench import check_algorithm
from cueing_bench.sim.algorithm_registry import available_algorithms
from cueing_bench.sim.checker import AlgorithmCheckError


@pytest.mark.parametrize("name", [s.name for s in available_algorithms()])
def test_every_registered_algorithm_keeps_the_contract(name) -> None:
    # the time rule measures this machine under the test suite's load: a performance
    # claim, not a unit test (tested below on a plugin far too slow for any machine)
    report = check_algorithm(name, raise_on_failure=False, timing=False,
                             time_limit_s=float("inf"))
    assert report.ok, report.summary()


@pytest.mark.parametrize("cls, rule", [
    ("FailsOnThesis", "constructs"),
    ("AcceptsAnything", "rejects_unknown_parameters"),
    ("Undocumented", "documents_parameters"),
    ("ReturnsNaNLater", "finite_commands"),
    ("ReturnsText", "finite_commands"),
    ("Noisy", "deterministic"),
    ("RemembersAcrossReset", "deterministic"),
    ("BadDesign", "json_design"),
    ("MutatesProblem", "problem_untouched"),
    ("ObserveRaises", "feedback_interface"),
    ("ObserveWrongSignature", "feedback_interface"),
    ("ClipsLateral", "lateral_both_ways"),
])
def test_each_rule_catches_its_broken_plugin(cls, rule) -> None:
    report = check_algorithm(f"cueing_bench_dummy.broken:{cls}", raise_on_failure=False)
    assert rule in report.failures, report.summary()
    with pytest.raises(AlgorithmCheckError, match=rule):
        check_algorithm(f"cueing_bench_dummy.broken:{cls}")


def test_the_good_plugin_passes_and_the_cli_says_so() -> None:
    assert check_algorithm("cueing_bench_dummy.broken:Good").ok
    ok = subprocess.run([sys.executable, "-m", "cueing_bench", "check",
                         "cueing_bench_dummy.broken:Good"], capture_output=True, text=True)
    assert ok.returncode == 0 and "OK" in ok.stdout
    bad = subprocess.run([sys.executable, "-m", "cueing_bench", "check",
                          "cueing_bench_dummy.broken:Noisy"], capture_output=True, text=True)
    assert bad.returncode == 1 and "deterministic" in bad.stdout


def test_a_plugin_twice_too_slow_fails_the_time_rule_within_the_limit() -> None:
    import time

    from cueing_bench.sim.checker import RULES, TIME_LIMIT_S

    t0 = time.perf_counter()
    report = check_algorithm("cueing_bench_dummy.broken:TwiceTooSlow", raise_on_failure=False,
                             presets=("default", "thesis"))
    elapsed = time.perf_counter() - t0
    assert "fits_control_period" in report.failures, report.summary()
    assert "median observe() + step()" in report.failures["fits_control_period"][0]
    assert elapsed < 30.0 < TIME_LIMIT_S  # it stops early: the loop rules are not run
    assert "finite_commands" in report.not_run
    # the time limit: reached, the running rule fails and the rest are listed as not run
    short = check_algorithm("cueing_bench_dummy.broken:Good", raise_on_failure=False,
                            presets=("default",), time_limit_s=1e-3)
    assert not short.ok and short.not_run and set(short.not_run) < set(RULES)
    assert any("time limit of 0.001 s" in m for msgs in short.failures.values() for m in msgs)


def test_check_verbose_lists_every_rule() -> None:
    from cueing_bench.sim.checker import RULES

    proc = subprocess.run([sys.executable, "-m", "cueing_bench", "check", "-v",
                           "cueing_bench_dummy.broken:Good"], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    for rule in RULES:
        assert f"PASS  {rule}" in proc.stdout, (rule, proc.stdout)
    assert "rules passed" in proc.stdout


def test_the_plugin_guide_example_is_the_tested_plugin_and_keeps_lateral_cues() -> None:
    """docs/plugins.md's example is tests/plugins' StaticGain, word for word; on the
    four-flap seat's lateral channel it commands below its neutral for a negative demand
    (the 0.2 guide's clip to [0, theta_max] could not)."""
    import re
    from pathlib import Path

    from cueing_bench import CueingProblem, get_algorithm

    root = Path(__file__).resolve().parents[2]
    guide = (root / "docs" / "plugins.md").read_text()
    example = re.search(r"```python\n# my_cueing/__init__.py\n(.*?)```", guide, re.S).group(1)
    plugin = (root / "tests" / "plugins" / "cueing_bench_dummy" / "__init__.py").read_text()
    body = plugin.split("from cueing_bench import CueingAlgorithm\n", 1)[1]
    assert re.sub(r"\s+", " ", body).strip() in re.sub(r"\s+", " ", example)
    lateral = CueingProblem.from_preset("four_flap", preload_deg=4.0).channel_problem(
        "lateral")
    algo = get_algorithm("dummy_static")(lateral)
    for _ in range(200):
        theta = algo.step(-3.0)
    assert theta < lateral.preload_rad - 0.01


@pytest.mark.parametrize("cls, limit, message", [
    ("ExitsInStep", "300", "ended with exit code 0 during rule"),
    ("StrayThread", "300", "non-daemon thread(s) still running after the check (stray-worker"),
    ("HangsInStep", "4", "did not finish within its time limit of 4 s"),
])
def test_check_fails_a_plugin_that_ends_or_blocks_its_host(cls, limit, message) -> None:
    """Issue 25, class 5: cuebench check runs the plugin in a child process; a child that
    exits early, hangs or leaves threads behind is the failed rule host_survives (exit 1,
    one line), and the check ends within its time limit plus the start-up grace."""
    import time

    from cueing_bench.sim.check_child import STARTUP_GRACE_S

    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "cueing_bench", "check", "--time-limit",
                           limit, f"cueing_bench_dummy.broken:{cls}"], capture_output=True,
                          text=True, timeout=600)
    elapsed = time.perf_counter() - t0
    assert proc.returncode == 1, (proc.stdout, proc.stderr)
    assert "Traceback" not in proc.stderr
    line = next(ln for ln in proc.stdout.splitlines() if "host_survives" in ln)
    assert message in line, proc.stdout
    assert elapsed < float(limit) + STARTUP_GRACE_S + 15.0
