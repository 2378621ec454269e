"""Shared fixtures: presets, the thesis step, a tiny closed-loop runner."""

from __future__ import annotations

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
