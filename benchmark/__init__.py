"""cueing-bench: an open benchmark suite for G-seat force cueing algorithms.

Public API (SPEC sections 10 and 12.8), imported from ``cueing_bench``:
:func:`get_perception`, :class:`CueingProblem`, :class:`CueingAlgorithm`, :class:`Tunable`,
:class:`PerceptionModel`, :func:`get_algorithm`, :func:`load_dataset`, :class:`Dataset`,
:func:`simulate`, :func:`simulate_result` (a :class:`SimulationResult` with ``.frame``,
``.score()``, ``.plot()`` and the counters), :func:`run`, :func:`check_algorithm` and the
error classes. The names
are imported on first use, so ``import cueing_bench`` (and the command line's start)
stays light.

The package is layered (the import-linter contract in ``pyproject.toml``, lowest first):
``registry``/``errors``/``units``/``tomlfile`` < ``model`` < ``data`` < ``sim`` <
``algorithms`` < ``scoring`` < ``results`` < ``report`` < ``runs`` < ``cli``. This facade
is for users and plugins; no module of the package imports it.
"""

from __future__ import annotations

import importlib
from importlib import metadata as _metadata
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # pragma: no cover
    from cueing_bench.data.catalog import load_dataset
    from cueing_bench.data.dataset import Dataset
    from cueing_bench.errors import (
        AlgorithmError,
        ConfigError,
        CueingBenchError,
        DatasetError,
        ResultsError,
    )
    from cueing_bench.model.perception import PerceptionModel, get_perception
    from cueing_bench.model.problem import CueingProblem
    from cueing_bench.runs.runner import run
    from cueing_bench.runs.simulation import SimulationResult, simulate_result
    from cueing_bench.sim.algorithm import CueingAlgorithm, Tunable
    from cueing_bench.sim.algorithm_registry import get_algorithm
    from cueing_bench.sim.checker import check_algorithm
    from cueing_bench.sim.loop import simulate

try:  # one version string: the installed distribution's (pyproject.toml)
    __version__: str = _metadata.version("cueing-bench")
except _metadata.PackageNotFoundError:  # pragma: no cover - a bare source tree
    __version__ = "0+unknown"

#: Public name -> the module that defines it (imported on first use).
_LAZY: dict[str, str] = {
    "AlgorithmError": "cueing_bench.errors",
    "ConfigError": "cueing_bench.errors",
    "CueingBenchError": "cueing_bench.errors",
    "DatasetError": "cueing_bench.errors",
    "ResultsError": "cueing_bench.errors",
    "PerceptionModel": "cueing_bench.model.perception",
    "get_perception": "cueing_bench.model.perception",
    "CueingProblem": "cueing_bench.model.problem",
    "Dataset": "cueing_bench.data.dataset",
    "load_dataset": "cueing_bench.data.catalog",
    "CueingAlgorithm": "cueing_bench.sim.algorithm",
    "Tunable": "cueing_bench.sim.algorithm",
    "get_algorithm": "cueing_bench.sim.algorithm_registry",
    "check_algorithm": "cueing_bench.sim.checker",
    "simulate": "cueing_bench.sim.loop",
    "run": "cueing_bench.runs.runner",
    "SimulationResult": "cueing_bench.runs.simulation",
    "simulate_result": "cueing_bench.runs.simulation",
}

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
    "SimulationResult",
    "Tunable",
    "__version__",
    "check_algorithm",
    "get_algorithm",
    "get_perception",
    "load_dataset",
    "run",
    "simulate",
    "simulate_result",
]


def __getattr__(name: str) -> Any:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'cueing_bench' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))
