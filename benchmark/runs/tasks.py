"""One benchmark row as a frozen task, and its outcome.

A :class:`RowTask` carries everything a worker needs to compute one results row (it
pickles: a local process, a Dask worker and the parent see the same task), and
:func:`compute_row` turns it into a :class:`RowOutcome`: the results row, the algorithm's
design and, if asked for, the encoded time series. Only the parent writes files.
"""

from __future__ import annotations

import io
import json
import math
import os
import sys
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
from cueing_bench.data.dataset import Dataset
from cueing_bench.errors import CueingBenchError, RowTimeoutError
from cueing_bench.model.problem import CueingProblem
from cueing_bench.model.seat import CHANNELS
from cueing_bench.results.table import RUN_COLUMNS, RowKey, row_label
from cueing_bench.scoring.metrics import QUALITY_COLUMNS, TIMING_COLUMNS, score
from cueing_bench.sim.loop import TIMESERIES_COLUMNS, SimResult, run_closed_loop
from cueing_bench.sim.per_channel import ChannelSupportError, build_algorithm

__all__ = ["SOLVER_FAILURE_FRAC", "RowOutcome", "RowTask", "compute_row", "compute_rows",
           "load_average"]

#: Status of a row whose solver failed on more than this fraction of steps.
SOLVER_FAILURE_FRAC = 0.01
#: Extra time-series columns written beside SPEC section 8's.
TS_EXTRA = ("theta_ddot_radps2", "limit_angle", "limit_rate", "limit_accel", "step_time_us")
_AXIS_OF = {"surge": "fx", "lateral": "fy", "heave": "fz"}
#: A row measured with a higher 1-minute load average per core is flagged ``loaded``.
LOADED_PER_CORE = 0.5


@dataclass(frozen=True)
class RowTask:
    """Everything needed to compute one results row.

    Attributes
    ----------
    dataset : str
        Dataset name (row key).
    data : Dataset
        The loaded dataset.
    algorithm, variant : str
        Registered name (or ``module:Class``) and variant name (row key).
    params : dict
        The parameters given to the algorithm (the variant's; defaults fill the rest).
    full_params : dict
        Defaults updated with ``params`` (recorded in the meta).
    preset : str
        Problem preset (row key).
    problem : dict
        The problem overrides as given.
    problem_hash, params_hash, dataset_hash, code_hash, code_version : str
        Row key part and skip-key parts (SPEC 11.4).
    timeseries : str
        ``parquet``, ``csv`` or ``none``.
    budget_s : float
        Wall-time budget of the row [s].
    timing_repeats : int
        Closed-loop repetitions for the step-time statistics (quality from the first).
    sys_path : tuple of str
        The parent's import path (``module:Class`` plugins resolve the same way).
    suite : str
        The suite the run selected (``v1``, ``v2``; empty for named datasets).
    dataset_class : str
        The dataset's manoeuvre class (``synthetic``, ``turn``, ...; ``file`` for a file).
    """

    dataset: str
    data: Dataset
    algorithm: str
    variant: str
    params: dict[str, Any]
    full_params: dict[str, Any]
    preset: str
    problem: dict[str, Any]
    problem_hash: str
    params_hash: str
    dataset_hash: str
    code_hash: str
    code_version: str
    timeseries: str = "parquet"
    budget_s: float = 600.0
    timing_repeats: int = 1
    sys_path: tuple[str, ...] = field(default_factory=tuple)
    suite: str = ""
    dataset_class: str = ""

    @property
    def key(self) -> RowKey:
        """The row key (dataset, algorithm, variant, preset, problem hash)."""
        return (self.dataset, self.algorithm, self.variant, self.preset, self.problem_hash)

    @property
    def label(self) -> str:
        """``algorithm`` or ``algorithm[variant]``."""
        return row_label(self.algorithm, self.variant)


@dataclass
class RowOutcome:
    """The result of a task: the row, the design and the encoded time series (or None)."""

    row: dict[str, Any]
    design: dict[str, Any]
    timeseries: bytes | None = None
    elapsed_s: float = 0.0


def load_average() -> float:
    """The 1-minute load average (NaN where the OS has none)."""
    try:
        return float(os.getloadavg()[0])
    except (AttributeError, OSError):
        return math.nan


def _base_row(task: RowTask) -> dict[str, Any]:
    row: dict[str, Any] = {
        "dataset": task.dataset, "algorithm": task.algorithm, "variant": task.variant,
        "preset": task.preset, "problem_hash": task.problem_hash,
        "params_hash": task.params_hash, "code_version": task.code_version,
        "code_hash": task.code_hash, "dataset_hash": task.dataset_hash, "status": "ok",
        "message": "", "suite": task.suite, "dataset_class": task.dataset_class}
    for col in QUALITY_COLUMNS + TIMING_COLUMNS + RUN_COLUMNS:
        row[col] = math.nan
    return row


def _error_message(exc: BaseException) -> str:
    if isinstance(exc, CueingBenchError):
        msg = str(exc)
    else:
        msg = f"{type(exc).__name__}: {exc}"
        tb = traceback.extract_tb(exc.__traceback__)
        if tb:
            msg += f" (at {Path(tb[-1].filename).name}:{tb[-1].lineno})"
    return msg.replace("\n", " ").replace("\r", " ")


def _arrow_column(values: np.ndarray) -> pa.Array:
    """An Arrow array of a time-series column, NaN as null (as pandas writes it): a float
    column without NaN goes zero-copy (``from_pandas`` scans and copies every column)."""
    if values.dtype.kind == "f":
        nan = np.isnan(values)
        return pa.array(values, mask=nan) if nan.any() else pa.array(values)
    return pa.array(values, from_pandas=True)


def _encode_timeseries(frame: pd.DataFrame, fmt: str) -> bytes:
    cols = list(TIMESERIES_COLUMNS) + list(TS_EXTRA)
    cols += [c for c in frame.columns if c not in cols]  # preload and four-flap columns
    buf = io.BytesIO()
    if fmt == "parquet":  # straight to Arrow; no dictionary pages (float samples repeat
        # rarely: the dictionary attempt cost 3/4 of the write and made the file larger);
        # LZ4: half the time of zstd level 1 for files about 15 % larger; no column
        # statistics (min/max per page, read by nothing here: 40 % of a zstd write)
        table = pa.table({c: _arrow_column(frame[c].to_numpy()) for c in cols})
        pq.write_table(table, buf, compression="lz4", use_dictionary=False,
                       write_statistics=False)
    else:
        out = pd.DataFrame({c: frame[c].to_numpy() for c in cols})  # no attrs into the file
        out.to_csv(buf, index=False, float_format="%.17g")
    return buf.getvalue()


def _timing(runs: list[SimResult], dt_s: float) -> dict[str, float]:
    """Step-time statistics over repeated closed loops: medians of the per-run median and
    p99 (SPEC: success uses the median p99), their spread (max - min), the largest step."""
    med = np.array([np.median(r.step_time_ns) / 1e3 for r in runs])
    p99 = np.array([np.percentile(r.step_time_ns, 99) / 1e3 for r in runs])
    first = runs[0].step_time_ns
    return {
        "step_time_median_us": float(np.median(med)),
        "step_time_p99_us": float(np.median(p99)),
        "step_time_max_us": float(max(np.max(r.step_time_ns) for r in runs) / 1e3),
        "deadline_miss_frac": float(np.median([np.mean(r.step_time_ns > dt_s * 1e9)
                                               for r in runs])) if first.size else math.nan,
        "step_time_median_spread_us": float(med.max() - med.min()),
        "step_time_p99_spread_us": float(p99.max() - p99.min()),
    }


def _check_planned_params(task: RowTask, cls: Any) -> None:
    """The row computes with the parameters it was planned with: the class's defaults
    here, updated with the row's, equal the planned full parameters (a plugin that edited
    a class's ``defaults`` in the planning process or in this one is caught here, and the
    row fails naming it instead of recording other numbers than it computed).

    Raises
    ------
    AlgorithmError
        The parameters differ (the message names the keys).
    """
    from cueing_bench.errors import AlgorithmError

    here = cls.defaults_for(task.preset)
    here.update(task.params)
    planned = task.full_params

    def canon(v: Any) -> str:
        return json.dumps(v, sort_keys=True, default=repr)

    diff = sorted(k for k in set(here) | set(planned)
                  if canon(here.get(k)) != canon(planned.get(k)))
    if diff:
        shown = ", ".join(f"{k}: planned {planned.get(k)!r}, here {here.get(k)!r}"
                          for k in diff[:3])
        raise AlgorithmError(f"{task.label}: the parameters in this process differ from "
                             f"the planned ones ({shown}): code that ran before this row "
                             f"changed {task.algorithm}'s defaults; not computed")


_PROBLEMS: dict[str, CueingProblem] = {}


def _file_stamp(value: Any) -> Any:
    """``(mtime_ns, size)`` of an override that names a file (a cam table), else None."""
    if isinstance(value, str) and value:
        try:
            st = os.stat(value)
        except (OSError, ValueError):
            return None
        return (st.st_mtime_ns, st.st_size)
    return None


def harness_problem(preset: str, overrides: dict[str, Any]) -> CueingProblem:
    """``CueingProblem.from_preset(preset, **overrides)``, built once per worker process
    for the harness's side (the plant it simulates and the perception it scores with;
    frozen, and never given to an algorithm, which designs on its own deep copy,
    ``design_view()``), so that what is reused per problem is found without rebuilding
    and rehashing it every row. A file named by an override (a cam table) is keyed by
    its modification time and size too."""
    key = json.dumps({"preset": preset, "overrides": overrides,
                      "files": {k: _file_stamp(v) for k, v in sorted(overrides.items())}},
                     sort_keys=True, default=repr)
    problem = _PROBLEMS.get(key)
    if problem is None:
        if len(_PROBLEMS) >= 16:
            _PROBLEMS.clear()
        problem = _PROBLEMS[key] = CueingProblem.from_preset(preset, **overrides)
    return problem


def compute_row(task: RowTask) -> RowOutcome:
    """Compute one row; algorithm faults become the row's status, never an exception.

    ``KeyboardInterrupt`` and ``SystemExit`` propagate (an interrupt never becomes a
    result; a plugin that exits is handled by the executor as a dead worker).
    """
    t_start = time.perf_counter()
    for p in task.sys_path:
        if p not in sys.path:
            sys.path.append(p)
    from cueing_bench.sim.algorithm_registry import get_algorithm

    row = _base_row(task)
    design: dict[str, Any] = {}
    problem = harness_problem(task.preset, task.problem)
    dataset = task.data
    if dataset.name != task.dataset:
        dataset = Dataset(task.dataset, dataset.t_s, dataset.f_mps2, dataset.platform_mps2,
                          dataset.kind, dataset.step_time_s, dataset.metadata,
                          dataset.heave_exact_mps2)
    load_before = load_average()
    runs: list[SimResult] = []
    deadline = time.perf_counter() + task.budget_s
    try:
        cls = get_algorithm(task.algorithm)
        _check_planned_params(task, cls)
        view = problem.design_view()  # the algorithm's own copy: the harness scores on its
        t0 = time.perf_counter()
        algo = build_algorithm(cls, view, **task.params)  # per channel where it must be
        setup_s = time.perf_counter() - t0
        design = algo.design()
        for _ in range(task.timing_repeats):
            left = deadline - time.perf_counter()
            runs.append(run_closed_loop(problem, algo, dataset, budget_s=max(left, 1e-3)))
    except ChannelSupportError as exc:
        row.update(status="skipped", message=_error_message(exc))
        return RowOutcome(row, design, None, time.perf_counter() - t_start)
    except RowTimeoutError as exc:
        row.update(status="timeout", message=_error_message(exc))
        return RowOutcome(row, design, None, time.perf_counter() - t_start)
    except Exception as exc:
        row.update(status="error", message=_error_message(exc))
        return RowOutcome(row, design, None, time.perf_counter() - t_start)
    sim = runs[0]
    metrics = score(sim.frame, problem.describe(), kind=dataset.kind,
                    step_time_s=dataset.step_time_s, step_time_ns=sim.step_time_ns)
    row.update(metrics)
    row.update(_timing(runs, problem.dt_s))
    load_after = load_average()
    cores = os.cpu_count() or 1
    row.update(setup_time_s=setup_s, timing_repeats=task.timing_repeats,
               load_avg_before=load_before, load_avg_after=load_after,
               loaded=float(max(load_before, load_after) > LOADED_PER_CORE * cores))
    if problem.seat is not None:
        idle = [c for c in CHANNELS if c not in dataset.cue_channels]
        if idle:
            row["message"] = (f"dataset has no {', '.join(_AXIS_OF[c] for c in idle)} "
                              f"column: cues {', '.join(dataset.cue_channels)} only")
    row["command_violation_count"] = sim.command_violation_count
    failures = sim.solver_failure_count
    row["solver_failure_count"] = failures
    if failures > SOLVER_FAILURE_FRAC * sim.n_steps:
        row.update(status="solver_failure",
                   message=f"solver failed or hit its limit on {failures} of "
                           f"{sim.n_steps} steps")
    blob = None if task.timeseries == "none" else _encode_timeseries(sim.frame, task.timeseries)
    return RowOutcome(row, design, blob, time.perf_counter() - t_start)


def compute_rows(tasks: list[RowTask]) -> list[RowOutcome]:
    """:func:`compute_row` of each task, one after another (a batch of short rows sent as
    one Dask task: one scheduling round trip for all of them)."""
    return [compute_row(t) for t in tasks]

