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
    report = check_algorithm(name, raise_on_failure=False)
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
