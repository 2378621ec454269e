"""``cuebench run``: every selected row computed, scored and stored; the parent writes.

The guarantees (README, "What a run guarantees"):

- The run is validated completely before anything is written (:mod:`benchmark.planning`);
  the output directory is probed for writing before the first row.
- One run at a time per output directory: an exclusive lock (:mod:`benchmark.lock`).
- ``results.csv`` is the source of record; a table that cannot be read is refused, never
  replaced; older schemas are migrated.
- A row is skipped only when its key and everything that determines it are unchanged:
  dataset content, parameters and problem, the algorithm's code, the harness's code and
  the numerical libraries (``code_hash``); ``--rerun`` forces it.
- Rows run in worker processes (:mod:`benchmark.executor`): a row that hangs is killed at
  its budget (``timeout``), a worker that dies is retried once, then ``error``.
- Each finished row is saved at once with atomic writes (time series, then the metadata,
  then the table), so an interrupt or a crash keeps every finished row and nothing half
  written (the table, the source of record, is written last); an interrupt discards the
  rows in flight (never stored as results) and the run ends with exit code 130.
- The exit code reflects the rows this invocation selected.
"""

from __future__ import annotations

import contextlib
import errno
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from benchmark.errors import ConfigError, ResultsError, RunInterrupted
from benchmark.executor import Executor, LocalExecutor
from benchmark.lock import locked
from benchmark.planning import RunPlan, plan_run
from benchmark.provenance import (
    UNHASHABLE,
    code_version,
    git_info,
    harness_hash,
    machine_info,
    package_versions,
    suite_version,
)
from benchmark.results import ResultsTable, atomic_write, read_meta, timeseries_file, write_json
from benchmark.runconfig import RunConfig, parse_value
from benchmark.tasks import RowOutcome, RowTask

__all__ = ["RunConfig", "RunInterrupted", "RunSummary", "parse_value", "run"]


@dataclass
class RunSummary:
    """Outcome of :func:`run`."""

    out: Path
    n_rows: int
    n_run: int
    n_skipped: int
    n_failed: int
    elapsed_s: float

    @property
    def exit_code(self) -> int:
        """0 when every selected row is ok, 1 otherwise (SPEC section 9)."""
        return 0 if self.n_failed == 0 else 1


def _probe_writable(out: Path) -> None:
    """Create ``out`` and write a probe file in it, or raise ConfigError saying why."""
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / f".cuebench-probe-{os.getpid()}"
        probe.write_bytes(b"probe")
        probe.unlink()
    except OSError as exc:
        why = {errno.EACCES: "permission denied", errno.EROFS: "read-only file system",
               errno.ENOSPC: "no space left on the device"}.get(exc.errno or 0,
                                                                 exc.strerror or str(exc))
        raise ConfigError(f"--out {out}: cannot write there ({why})") from None


def _make_executor(cfg: RunConfig) -> Executor:
    if cfg.executor == "dask":
        from benchmark.dask_executor import DaskExecutor

        return DaskExecutor(scheduler=cfg.scheduler, n_workers=cfg.dask_workers)
    return LocalExecutor(jobs=cfg.jobs)


def _is_current(old: dict[str, Any] | None, task: RowTask) -> bool:
    return (old is not None and old.get("params_hash") == task.params_hash
            and old.get("dataset_hash") == task.dataset_hash
            and old.get("code_hash") == task.code_hash and task.code_hash != UNHASHABLE)


class _Recorder:
    """Writes finished rows: time series, then the metadata, then the table (atomic)."""

    def __init__(self, out: Path, table: ResultsTable, meta: dict[str, Any]) -> None:
        self.out, self.table, self.meta = out, table, meta
        self.saved = 0

    def record(self, task: RowTask, outcome: RowOutcome) -> None:
        from benchmark.registry import get_algorithm

        try:
            if outcome.timeseries is not None:
                path = timeseries_file(self.out, task.dataset, task.algorithm, task.timeseries,
                                       variant=task.variant, problem_hash=task.problem_hash)
                blob = outcome.timeseries
                atomic_write(path, lambda p: p.write_bytes(blob))
            entry = self.meta["algorithms"].setdefault(task.label, {})
            entry.update(algorithm=task.algorithm, variant=task.variant,
                         reference=bool(get_algorithm(task.algorithm).reference))
            old = entry.setdefault("problems", {}).get(task.problem_hash, {})
            entry["problems"][task.problem_hash] = {
                "params": task.full_params, "params_hash": task.params_hash,
                "code_hash": task.code_hash, "design": outcome.design or old.get("design", {}),
            }
            write_json(self.out / "results.meta.json", self.meta)
            self.table.put(outcome.row)  # last: a row is saved when the table holds it
            try:
                self.table.save()
            except BaseException:
                self.table.rows.pop(task.key, None)
                raise
        except OSError as exc:
            why = "no space left on the device" if exc.errno == errno.ENOSPC else (
                exc.strerror or str(exc))
            raise ResultsError(f"{self.out}: cannot save the row {task.label} on "
                               f"{task.dataset} ({why}); {self.saved} rows of this run were "
                               "saved before it and the results files are intact") from None
        self.saved += 1


def _progress_bar(total: int, cfg: RunConfig) -> Any:
    if not cfg.progress or cfg.verbose or not sys.stderr.isatty():
        return None
    from tqdm import tqdm

    return tqdm(total=total, unit="row", file=sys.stderr, dynamic_ncols=True)


def _announce(cfg: RunConfig, bar: Any, n_done: int, total: int, task: RowTask,
              outcome: RowOutcome) -> None:
    row = outcome.row
    line = (f"[{n_done}/{total}] {task.label} on {task.dataset}: {row['status']}"
            + (f" ({row['message']})" if row["message"] else "")
            + f" in {outcome.elapsed_s:.1f} s")
    if bar is not None:
        bar.set_postfix_str(f"{task.dataset} / {task.label}")
        bar.update(1)
        if row["status"] != "ok":
            bar.write(line)
    elif cfg.progress:
        print(line, file=sys.stderr, flush=True)


def _meta(out: Path, cfg: RunConfig, plan: RunPlan, executor: Executor,
          table_exists: bool) -> dict[str, Any]:
    meta: dict[str, Any] = {}
    if (out / "results.meta.json").exists():
        meta = read_meta(out)  # a broken one is refused, never dropped silently
    elif table_exists:
        meta = {}
    meta.update({
        "suite": "cueing-bench", "suite_version": suite_version(),
        "code_version": code_version(), "git": git_info(),
        "code": {"harness_hash": harness_hash(), "algorithms": plan.code_hashes},
        "packages": package_versions(), "machine": machine_info(),
        "executor": executor.describe(), "jobs": cfg.jobs,
        "timing_repeats": cfg.timing_repeats, "timeseries": cfg.timeseries,
        "timing_note": "step times are comparable only with one row per core (jobs = 1 "
                       "best) on an idle machine; rows flagged loaded were measured with a "
                       "load average above 0.5 per core",
    })
    meta.setdefault("algorithms", {})
    meta.setdefault("datasets", {})
    meta.setdefault("problems", {})[plan.problem.problem_hash] = plan.problem_description
    for ds_name, _, ds in plan.datasets:
        meta["datasets"][ds_name] = {
            "source": ds.source, "kind": ds.kind, "duration_s": ds.duration_s,
            "sample_rate_hz": ds.sample_rate_hz, "hash": ds.content_hash(),
            "step_time_s": ds.step_time_s, "group": ds.metadata.get("group", "file"),
            "peak_demand_mps2": float(abs(ds.heave_demand_mps2).max()),
        }
    return meta


def run(config: RunConfig | None = None, **kwargs: Any) -> RunSummary:
    """Run the benchmark (what ``cuebench run`` does).

    Parameters
    ----------
    config : RunConfig, optional
        The run; keyword arguments override its attributes (e.g. ``algorithms=["lqr"]``).

    Returns
    -------
    RunSummary
        Counts and the exit code (0 all selected rows ok, 1 otherwise).

    Raises
    ------
    CueingBenchError
        Bad input or configuration (nothing is written then), a results directory that is
        locked or unreadable, or a disk error while saving (the message says what was
        saved).
    RunInterrupted
        Ctrl-C: the finished rows are saved, the rows in flight discarded.
    """
    cfg = config or RunConfig()
    for key, value in kwargs.items():
        if not hasattr(cfg, key) or key.startswith("_"):
            raise ConfigError(f"run(): unknown option {key!r}")
        if key == "out" and (not isinstance(value, (str, Path)) or not str(value).strip()):
            raise ConfigError(f"run(): out must be a non-empty directory path, got {value!r}")
        setattr(cfg, key, Path(value) if key == "out" else value)
    start = time.perf_counter()
    plan = plan_run(cfg)
    out = Path(cfg.out)
    executor = _make_executor(cfg)
    _probe_writable(out)
    saved = 0
    try:
        with locked(out):
            table_exists = (out / "results.csv").exists()
            meta = _meta(out, cfg, plan, executor, table_exists)
            table = ResultsTable(out, meta)  # refuses an unreadable table
            todo = [t for t in plan.tasks
                    if cfg.rerun or not _is_current(table.find(t.key), t)]
            skipped = len(plan.tasks) - len(todo)
            recorder = _Recorder(out, table, meta)
            write_json(out / "results.meta.json", meta)
            bar = _progress_bar(len(todo), cfg)
            results = executor.run(todo)
            try:
                for n_done, (task, outcome) in enumerate(results, start=1):
                    recorder.record(task, outcome)
                    saved = recorder.saved
                    _announce(cfg, bar, n_done, len(todo), task, outcome)
            finally:
                with contextlib.suppress(Exception):
                    results.close()  # type: ignore[attr-defined]
                if bar is not None:
                    bar.close()
            frame = table.frame([t.key for t in plan.tasks])  # the rows this run selected
            n_failed = int((frame["status"] != "ok").sum())
            if cfg.report:
                from benchmark.report import build_report

                build_report(out)
    except KeyboardInterrupt:
        raise RunInterrupted(out, saved, len(plan.tasks)) from None
    return RunSummary(out, len(frame), len(todo), skipped, n_failed,
                      time.perf_counter() - start)
