"""cueing-bench: an open benchmark suite for G-seat force cueing algorithms.

Public API (SPEC section 10): :func:`get_perception`, :class:`CueingProblem`,
:class:`CueingAlgorithm`, :func:`get_algorithm`, :func:`load_dataset`, :func:`simulate`,
:func:`run`.
"""

from __future__ import annotations

from importlib import metadata as _metadata
from typing import Any

from benchmark.algorithm import CueingAlgorithm
from benchmark.dataset import Dataset
from benchmark.errors import (
    AlgorithmError,
    ConfigError,
    CueingBenchError,
    DatasetError,
    ResultsError,
)
from benchmark.perception import PerceptionModel, get_perception
from benchmark.problem import CueingProblem
from benchmark.simulate import simulate

try:  # the one version string is the distribution's (pyproject.toml)
    __version__ = _metadata.version("cueing-bench")
except _metadata.PackageNotFoundError:  # a source tree that was never installed
    __version__ = "0+unknown"

__all__ = [
    "AlgorithmError",
    "ConfigError",
    "CueingAlgorithm",
    "CueingBenchError",
    "CueingProblem",
    "Dataset",
    "DatasetError",
    "PerceptionModel",
    "ResultsError",
    "__version__",
    "get_algorithm",
    "get_perception",
    "load_dataset",
    "run",
    "simulate",
]


def get_algorithm(name: str) -> type[CueingAlgorithm]:
    """Return the algorithm class registered as ``name`` or given as ``"module:Class"``."""
    from benchmark.registry import get_algorithm as _get

    return _get(name)


def load_dataset(name_or_path: str, **kwargs: Any) -> Dataset:
    """Load a built-in dataset by name, or a CSV/Parquet file by path."""
    from benchmark.datasets import load_dataset as _load

    return _load(name_or_path, **kwargs)


def run(*args: Any, **kwargs: Any) -> Any:
    """Run algorithms x datasets and write a results directory (what ``cuebench run`` does)."""
    from benchmark.runner import run as _run

    return _run(*args, **kwargs)
