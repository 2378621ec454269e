"""What a worker computes once per (dataset, problem) and reuses for every algorithm and
variant: the dataset on the simulation grid, the packed flap drives and the vehicle's
sensed pressure.

None of it depends on the algorithm. Only immutable data is kept: every cached array is
read-only and a cached dataset is handed out as a shallow copy with its own metadata, so
no row can change what the next one reads (a row that tries gets a ``ValueError`` from
numpy). The cache is small (:data:`MAX_ENTRIES` per kind, least recently used out) and
keyed by content: the dataset's samples (:meth:`Dataset.content_hash
<cueing_bench.data.dataset.Dataset.content_hash>`) and name, the problem's full
description.
"""

from __future__ import annotations

import copy
import json
from collections import OrderedDict
from collections.abc import Callable, Hashable
from typing import Any, TypeVar

import numpy as np
from cueing_bench.data.dataset import Dataset
from cueing_bench.model import flap_kernel
from cueing_bench.model.problem import CueingProblem
from numpy.typing import NDArray

__all__ = ["MAX_ENTRIES", "clear", "dataset_key", "packed_drives", "problem_key",
           "resampled", "vehicle_sensed"]

#: Entries kept per kind of value.
MAX_ENTRIES = 8

T = TypeVar("T")
_CACHES: dict[str, OrderedDict[Hashable, Any]] = {}


def clear() -> None:
    """Forget everything (tests; a worker never needs it)."""
    _CACHES.clear()


def _memo(kind: str, key: Hashable, make: Callable[[], T]) -> T:
    cache = _CACHES.setdefault(kind, OrderedDict())
    if key in cache:
        cache.move_to_end(key)
        return cache[key]
    value = make()
    cache[key] = value
    if len(cache) > MAX_ENTRIES:
        cache.popitem(last=False)
    return value


def _frozen(a: NDArray[Any] | None) -> NDArray[Any] | None:
    if a is None:
        return None
    a = np.array(a)  # a private copy, then read-only
    a.setflags(write=False)
    return a


def dataset_key(ds: Dataset) -> tuple[str, str, str]:
    """A dataset's identity for reuse: name, kind and sample content hash."""
    return ds.name, ds.kind, ds.content_hash()


def problem_key(problem: CueingProblem) -> str:
    """A problem's identity for reuse: its full description (every parameter)."""
    return json.dumps(problem.describe(), sort_keys=True, default=str)


def resampled(ds: Dataset, dt_s: float, key: Hashable | None = None) -> Dataset:
    """``ds.resample(dt_s)``, computed once: a shallow copy of the cached result with its
    own metadata dict and read-only sample arrays. ``key``: ``dataset_key(ds)`` when the
    caller has it."""
    def make() -> Dataset:
        out = ds.resample(dt_s)
        if out is ds:
            out = copy.copy(ds)
        for name in ("t_s", "f_mps2", "platform_mps2", "heave_exact_mps2"):
            object.__setattr__(out, name, _frozen(getattr(out, name)))
        return out

    shared = _memo("resampled", (dataset_key(ds) if key is None else key, float(dt_s)), make)
    mine = copy.copy(shared)
    object.__setattr__(mine, "metadata", dict(shared.metadata))
    return mine


def packed_drives(problem_id: str, plants: tuple[Any, ...],
                  dt_s: float) -> NDArray[np.float64]:
    """:func:`~cueing_bench.model.flap_kernel.pack_plant` of a problem's plants
    (read-only; a run copies it into its own buffer); ``problem_id``: its
    :func:`problem_key`."""
    def make() -> NDArray[np.float64]:
        packed = flap_kernel.pack_plant(list(plants), dt_s)
        packed.setflags(write=False)
        return packed

    return _memo("packed", (problem_id, float(dt_s)), make)


def vehicle_sensed(key: Hashable, make: Callable[[], NDArray[np.float64]]
                   ) -> NDArray[np.float64]:
    """A vehicle's sensed pressure under one model, computed once per ``key`` (the
    dataset, problem, channel, model and warm-up length it depends on); read-only."""
    def frozen() -> NDArray[np.float64]:
        out = make()
        out.setflags(write=False)
        return out

    return _memo("vehicle_sensed", key, frozen)
