"""Shared fixtures: presets, the thesis step, a tiny closed-loop runner."""

from __future__ import annotations

import os

import pytest
from cueing_bench import CueingProblem, Dataset
from helpers import make_step


@pytest.fixture
def thesis_problem() -> CueingProblem:
    return CueingProblem.from_preset("thesis")


@pytest.fixture
def default_problem() -> CueingProblem:
    return CueingProblem.from_preset("default")


@pytest.fixture
def thesis_step() -> Dataset:
    return make_step()


def pytest_xdist_auto_num_workers(config) -> int:
    """``pytest -n auto``: one worker per core plus one. Many tests wait on the suite's
    own worker processes, on sleeps and on timeouts; a third worker on the 2-core machine
    fills those waits (measured: 11.6 min with 2 workers, 10.4 min with 3)."""
    return (os.cpu_count() or 1) + 1
