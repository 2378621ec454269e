"""What a worker computes once per (dataset, problem) and reuses for every algorithm and
variant: the dataset on the simulation grid, the packed flap drives and the vehicle's
sensed pressure.

None of it depends on the algorithm. Only immutable data is kept: every cached array is
read-only and a cached dataset is handed out as a shallow copy with its own metadata, so
no row can change what the next one reads (a row that tries gets a ``ValueError`` from
numpy). The cache is bounded (:data:`MAX_BYTES` and :data:`MAX_ENTRIES` per kind, least
recently used out) and keyed by content: the dataset's samples (:meth:`Dataset.content_hash
<cueing_bench.data.dataset.Dataset.content_hash>`) and name, the problem's description
with the content of its plants (cam tables included) and perception models
(:func:`problem_key`); bounded in entries and bytes.
"""

from __future__ import annotations

import copy
import dataclasses
import hashlib
import json
from collections import OrderedDict
from collections.abc import Callable, Hashable
from typing import Any, TypeVar

import numpy as np
from cueing_bench.data.dataset import Dataset
from cueing_bench.model import flap_kernel
from cueing_bench.model.perception import scored_models
from cueing_bench.model.plant import CamMap
from cueing_bench.model.problem import CueingProblem
from numpy.typing import NDArray

__all__ = ["MAX_BYTES", "MAX_ENTRIES", "clear", "dataset_key", "memo", "packed_drives",
           "problem_key", "resampled", "vehicle_sensed"]

#: Entries kept per kind of value: a tune or sweep cycles through all of its datasets
#: for every trial or point (3 vehicle pressures a dataset, 9 on the four-flap seat), so
#: the bound is set by :data:`MAX_BYTES`; this one only caps the bookkeeping.
MAX_ENTRIES = 1024
#: Bytes of arrays kept per kind of value (least recently used out beyond it).
MAX_BYTES = 256 * 2**20

T = TypeVar("T")
_CACHES: dict[str, OrderedDict[Hashable, Any]] = {}
_BYTES: dict[str, int] = {}  # the bytes each kind's cache holds


def clear() -> None:
    """Forget everything (tests; a worker never needs it)."""
    _CACHES.clear()
    _BYTES.clear()


def memo(kind: str, key: Hashable, make: Callable[[], T]) -> T:
    """``make()``, computed once per ``(kind, key)`` in this process (least recently used
    out beyond :data:`MAX_ENTRIES` or :data:`MAX_BYTES` per kind). The caller keys by
    content and keeps the value immutable (read-only arrays, frozen dataclasses)."""
    cache = _CACHES.setdefault(kind, OrderedDict())
    if key in cache:
        cache.move_to_end(key)
        return cache[key]
    value = make()
    cache[key] = value
    _BYTES[kind] = _BYTES.get(kind, 0) + _nbytes(value)
    while len(cache) > 1 and (len(cache) > MAX_ENTRIES or _BYTES[kind] > MAX_BYTES):
        _, old = cache.popitem(last=False)
        _BYTES[kind] -= _nbytes(old)
    return value


def _nbytes(value: Any) -> int:
    if isinstance(value, np.ndarray):
        return int(value.nbytes)
    names = ([f.name for f in dataclasses.fields(value)] if dataclasses.is_dataclass(value)
             else _DATASET_ARRAYS)
    return sum(int(a.nbytes) for a in (getattr(value, n, None) for n in names)
               if isinstance(a, np.ndarray))


_DATASET_ARRAYS = ("t_s", "f_mps2", "platform_mps2", "heave_exact_mps2")


def _frozen(a: NDArray[Any] | None) -> NDArray[Any] | None:
    if a is None:
        return None
    a = np.array(a)  # a private copy, then read-only
    a.setflags(write=False)
    return a


def dataset_key(ds: Dataset) -> tuple[str, str, str]:
    """A dataset's identity for reuse: name, kind and sample content hash."""
    return ds.name, ds.kind, ds.content_hash()


def _value_key(v: Any) -> Any:
    if isinstance(v, CamMap):
        return ("cam", v.content_hash())
    if isinstance(v, np.ndarray):
        return ("array", v.dtype.str, v.shape, v.tobytes())
    if dataclasses.is_dataclass(v) and not isinstance(v, type):
        return (type(v).__qualname__, tuple((f.name, _value_key(getattr(v, f.name)))
                                            for f in dataclasses.fields(v) if f.compare))
    if isinstance(v, (tuple, list)):
        return tuple(_value_key(x) for x in v)
    return repr(v)


def problem_key(problem: CueingProblem) -> str:
    """A problem's identity for reuse: its description plus the content of what it
    simulates and scores with (every simulated plant's parameters and cam tables, the
    perception model and the other scored models, coefficient by coefficient), hashed;
    computed once per problem object (a frozen dataclass, which the harness never
    changes: algorithms design on their own copy, ``design_view()``)."""
    known = _PROBLEM_KEYS.get(id(problem))
    if known is not None and known[0] is problem:
        return known[1]
    plants = (problem.simulated_seat.flaps if problem.simulated_seat is not None
              else (problem.simulated_plant,))
    models = (problem.perception, *scored_models(problem.perception))
    h = hashlib.sha256(json.dumps(problem.describe(), sort_keys=True, default=str).encode())
    h.update(repr(_value_key(plants)).encode())
    h.update(repr(_value_key(models)).encode())
    key = h.hexdigest()
    if len(_PROBLEM_KEYS) >= 16:
        _PROBLEM_KEYS.clear()
    _PROBLEM_KEYS[id(problem)] = (problem, key)  # the object is held: its id stays its own
    return key


#: :func:`problem_key` of the last problem objects, by ``id`` (with the object).
_PROBLEM_KEYS: dict[int, tuple[CueingProblem, str]] = {}


def resampled(ds: Dataset, dt_s: float, key: Hashable | None = None) -> Dataset:
    """``ds.resample(dt_s)``, computed once: a shallow copy of the cached result with its
    own metadata dict and read-only sample arrays. ``key``: ``dataset_key(ds)`` when the
    caller has it."""
    def make() -> Dataset:
        out = ds.resample(dt_s)
        if out is ds:
            out = copy.copy(ds)
        for name in _DATASET_ARRAYS:
            object.__setattr__(out, name, _frozen(getattr(out, name)))
        return out

    shared = memo("resampled", (dataset_key(ds) if key is None else key, float(dt_s)), make)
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

    return memo("packed", (problem_id, float(dt_s)), make)


def vehicle_sensed(key: Hashable, make: Callable[[], NDArray[np.float64]]
                   ) -> NDArray[np.float64]:
    """A vehicle's sensed pressure under one model, computed once per ``key`` (the
    dataset, problem, channel, model and warm-up length it depends on); read-only."""
    def frozen() -> NDArray[np.float64]:
        out = make()
        out.setflags(write=False)
        return out

    return memo("vehicle_sensed", key, frozen)


def neutral_angles(problem_id: str, make: Callable[[], NDArray[np.float64]]
                   ) -> NDArray[np.float64]:
    """Each flap's rest angle after phase 1 of the warm-up [rad]
    (:func:`~cueing_bench.sim.warmup.warm_up_packed`, which depends on the problem
    only), computed once per problem (``problem_id``: its :func:`problem_key`); a run
    gets its own copy."""
    def frozen() -> NDArray[np.float64]:
        out = np.array(make(), dtype=float)
        out.setflags(write=False)
        return out

    return memo("neutral", problem_id, frozen).copy()
