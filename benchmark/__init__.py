"""cueing-bench: an open benchmark suite for G-seat force cueing algorithms.

Public API (SPEC section 10): :func:`get_perception`, :class:`CueingProblem`,
:class:`CueingAlgorithm`, :func:`get_algorithm`, :func:`load_dataset`, :func:`simulate`,
:func:`run`. The names are imported on first use, so ``import benchmark`` (and the
command line's start) stays light.
"""

from __future__ import annotations

import importlib
from importlib import metadata as _metadata
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # pragma: no cover
    from benchmark.algorithm import CueingAlgorithm
    from benchmark.closed_loop import simulate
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

try:  # one version string: the installed distribution's (pyproject.toml)
    __version__: str = _metadata.version("cueing-bench")
except _metadata.PackageNotFoundError:  # pragma: no cover - a bare source tree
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
    "check_algorithm",
    "get_algorithm",
    "get_perception",
    "load_dataset",
    "run",
    "simulate",
]

_LAZY = {
    "CueingAlgorithm": "benchmark.algorithm",
    "Dataset": "benchmark.dataset",
    "AlgorithmError": "benchmark.errors",
    "ConfigError": "benchmark.errors",
    "CueingBenchError": "benchmark.errors",
    "DatasetError": "benchmark.errors",
    "ResultsError": "benchmark.errors",
    "PerceptionModel": "benchmark.perception",
    "get_perception": "benchmark.perception",
    "CueingProblem": "benchmark.problem",
    "simulate": "benchmark.closed_loop",
}


def __getattr__(name: str) -> Any:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'benchmark' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))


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


def check_algorithm(cls: Any, **kwargs: Any) -> Any:
    """Check an algorithm class against the interface contract (see
    :func:`benchmark.checker.check_algorithm`)."""
    from benchmark.checker import check_algorithm as _check

    return _check(cls, **kwargs)
