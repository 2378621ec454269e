"""An open results directory: locked, its table and metadata loaded, rows recorded.

:class:`ResultsDir` is what ``cuebench run``, ``sweep`` and ``tune`` write through: the
directory is probed for writing and locked on entry (:mod:`cueing_bench.results.lock`), the table
(the source of record) is read or refused, and each finished row is saved at once with
atomic writes in the order time series, metadata, table, so the table never names a row
whose other files are missing. Only the parent process writes.
"""

from __future__ import annotations

import contextlib
import errno
import math
import os
import sys
import time
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import Any

import pandas as pd
from cueing_bench.errors import ConfigError, ResultsError
from cueing_bench.results.lock import locked
from cueing_bench.results.provenance import (
    UNHASHABLE,
    code_version,
    git_info,
    harness_hash,
    machine_info,
    package_versions,
    suite_version,
)
from cueing_bench.results.table import (
    ResultsTable,
    RowKey,
    atomic_write,
    json_text,
    read_meta,
    timeseries_file,
    write_json,
)
from cueing_bench.runs.executor import Executor
from cueing_bench.runs.tasks import RowOutcome, RowTask

__all__ = ["SAVE_INTERVAL_S", "ResultsDir", "probe_writable"]

#: Stored statuses that ``retry_failed`` computes again (a plain run keeps them).
RETRIED_STATUSES = ("error", "timeout")

#: While rows stream in, ``results.csv`` is rewritten at most this often [s] (and always
#: when a computation ends, fails or is interrupted). A rewrite costs time in proportion
#: to the table, so one per row made a long sweep's parent quadratic and left the workers
#: waiting on it; a parent killed outright (SIGKILL, power) loses at most the rows of the
#: last interval, which a rerun computes again. The interval also grows to
#: :data:`SAVE_COST_FACTOR` times the last rewrite's duration, so that rewriting a large
#: table takes at most about 5 % of the parent's time (which shares the cores with the
#: workers).
SAVE_INTERVAL_S = 1.0
#: See :data:`SAVE_INTERVAL_S`.
SAVE_COST_FACTOR = 20.0


def probe_writable(out: Path) -> None:
    """Create ``out`` and write a probe file in it, or raise ConfigError saying why."""
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / f".cuebench-probe-{os.getpid()}"
        probe.write_bytes(b"probe")
        probe.unlink()
    except OSError as exc:
        why = {errno.EACCES: "permission denied", errno.EROFS: "read-only file system",
               errno.ENOSPC: "no space left on the device",
               errno.ENOTDIR: "a path component is not a directory"}.get(
                   exc.errno or 0, exc.strerror or str(exc))
        raise ConfigError(f"--out {out}: cannot write there ({why})") from None


def _fingerprint(entry: dict[str, Any]) -> str:
    """A metadata entry as the compact JSON text it would be written as."""
    return json_text(entry, indent=None)


def _same_entry(new: dict[str, Any], old: dict[str, Any]) -> bool:
    """Two metadata entries would be written alike: equal plain values (no JSON text
    needed), else the same JSON text (NaN, arrays)."""
    try:
        if new == old:
            return True
    except (TypeError, ValueError):  # arrays
        pass
    return _fingerprint(new) == _fingerprint(old)


def is_current(old: dict[str, Any] | None, task: RowTask) -> bool:
    """True when a stored row was made from exactly what ``task`` would compute."""
    return (old is not None and old.get("params_hash") == task.params_hash
            and old.get("dataset_hash") == task.dataset_hash
            and old.get("code_hash") == task.code_hash and task.code_hash != UNHASHABLE
            # a row's suite and class label the headline (SPEC 12.6): a row made by a
            # run of another selection is recomputed with this run's labels
            and (old.get("suite") or "") == task.suite
            and (old.get("dataset_class") or "") == task.dataset_class)


class ResultsDir:
    """A results directory opened for writing (use as a context manager).

    Parameters
    ----------
    out : Path
        The directory (created if needed).

    Raises
    ------
    ConfigError
        It cannot be written, or another run holds its lock.
    ResultsError
        Its table or metadata exists but cannot be read.
    """

    def __init__(self, out: Path) -> None:
        self.out = Path(out)
        self.saved = 0
        #: rows recorded but not yet in the file -> the row they replace (None: new)
        self._unsaved: dict[RowKey, dict[str, Any] | None] = {}
        self._saved_t = -math.inf
        self._save_cost_s = 0.0  # the last table rewrite's duration
        #: a row's metadata entry changed since the metadata was last written (it is
        #: written before the table, so the table never holds a row without its entry)
        self._meta_dirty = False
        self._lock: contextlib.ExitStack | None = None

    def __enter__(self) -> ResultsDir:
        if self.out.exists() and not self.out.is_dir():
            raise ConfigError(f"--out {self.out}: exists and is not a directory")
        probe_writable(self.out)
        stack = contextlib.ExitStack()
        stack.enter_context(locked(self.out))
        self._lock = stack
        try:
            self.meta: dict[str, Any] = (read_meta(self.out) if (
                self.out / "results.meta.json").exists() else {})
            self.table = ResultsTable(self.out, self.meta)
        except BaseException:
            stack.close()
            raise
        for key in ("algorithms", "datasets", "problems"):
            self.meta.setdefault(key, {})
        return self

    def __exit__(self, *exc: object) -> None:
        if self._lock is not None:
            self._lock.close()
            self._lock = None

    # ------------------------------------------------------------------ metadata
    def describe_run(self, executor: Executor, *, jobs: int, timing_repeats: int,
                     timeseries: str, problems: Iterable[Any],
                     datasets: Iterable[tuple[str, str, Any]],
                     code_hashes: dict[str, str]) -> None:
        """Record the run's provenance, problems and datasets in the metadata."""
        m = self.meta
        m.update({
            "suite": "cueing-bench", "suite_version": suite_version(),
            "code_version": code_version(), "git": git_info(),
            "packages": package_versions(), "machine": machine_info(),
            "executor": executor.describe(), "jobs": jobs,
            "timing_repeats": timing_repeats, "timeseries": timeseries,
            "timing_note": "step times are comparable only with one row per core (jobs = 1 "
                           "best) on an idle machine; rows flagged loaded were measured with "
                           "a load average above 0.5 per core",
        })
        code = m.setdefault("code", {})
        code["harness_hash"] = harness_hash()
        code.setdefault("algorithms", {}).update(code_hashes)
        for prob in problems:
            m["problems"][prob.problem_hash] = prob.describe()
        for ds_name, _, ds in datasets:
            m["datasets"][ds_name] = {
                "source": ds.source, "kind": ds.kind, "duration_s": ds.duration_s,
                "sample_rate_hz": ds.sample_rate_hz, "hash": ds.content_hash(),
                "step_time_s": ds.step_time_s, "group": ds.metadata.get("group", "file"),
                "peak_demand_mps2": float(abs(ds.heave_demand_mps2).max()),
            }
        self._write_meta()

    def _write_meta(self) -> None:
        write_json(self.out / "results.meta.json", self.meta)

    # ------------------------------------------------------------------ rows
    def pending(self, tasks: Sequence[RowTask], rerun: bool = False,
                retry_failed: bool = False) -> list[RowTask]:
        """The tasks whose rows are missing or stale (all of them with ``rerun``; also those
        stored as ``error`` or ``timeout`` with ``retry_failed``)."""
        def failed(t: RowTask) -> bool:
            row = self.table.find(t.key)
            return row is not None and row.get("status") in RETRIED_STATUSES

        return [t for t in tasks if rerun or not is_current(self.table.find(t.key), t)
                or (retry_failed and failed(t))]

    def kept_failures(self, tasks: Sequence[RowTask], todo: Sequence[RowTask]) -> int:
        """How many of ``tasks`` are stored as ``error`` or ``timeout`` and not in
        ``todo`` (a plain run keeps them)."""
        running = {t.key for t in todo}
        return sum(1 for t in tasks if t.key not in running
                   and (self.table.find(t.key) or {}).get("status") in RETRIED_STATUSES)

    def record(self, task: RowTask, outcome: RowOutcome) -> None:
        """Save one finished row: its time series and metadata now, the table within
        :data:`SAVE_INTERVAL_S` (and always when :meth:`compute` ends; see :meth:`flush`).

        Raises
        ------
        ResultsError
            A write failed (e.g. a full disk); the message says how many rows were saved,
            and every file is intact (atomic writes).
        """
        from cueing_bench.sim.algorithm_registry import get_algorithm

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
            new = {"params": task.full_params, "params_hash": task.params_hash,
                   "code_hash": task.code_hash,
                   "design": outcome.design or old.get("design", {})}
            # one entry per (row label, problem) serves every dataset's row: written (with
            # the table, first) when it changes, so a sweep over D datasets rewrites the
            # metadata once per point at most (and the table never holds a row whose
            # entry is not on disk)
            if not _same_entry(new, old):
                entry["problems"][task.problem_hash] = new
                self._meta_dirty = True
        except OSError as exc:
            with contextlib.suppress(ResultsError):  # the rows before this one are whole
                self.flush()
            raise self._save_error(exc, f"the row {task.label} on {task.dataset}") from None
        self._unsaved.setdefault(task.key, self.table.find(task.key))
        self.table.put(outcome.row)  # last: a row is saved when the saved table holds it
        if time.monotonic() - self._saved_t >= max(SAVE_INTERVAL_S,
                                                  SAVE_COST_FACTOR * self._save_cost_s):
            self.flush()

    def flush(self) -> None:
        """Write the table if rows were recorded since it was last written.

        Raises
        ------
        ResultsError
            The write failed; the rows recorded since the last write are dropped again
            (the file on disk is the last complete table).
        """
        if not self._unsaved and not self._meta_dirty:
            return
        t0 = time.monotonic()
        try:
            if self._meta_dirty:  # the rows' entries first
                self._write_meta()
                self._meta_dirty = False
            if self._unsaved:
                self.table.save()
        except OSError as exc:
            n = len(self._unsaved)
            for key, previous in self._unsaved.items():  # back to what the file holds
                if previous is None:
                    self.table.rows.pop(key, None)
                else:
                    self.table.rows[key] = previous
            self._unsaved.clear()
            raise self._save_error(exc, f"{n} finished row(s)") from None
        self.saved += len(self._unsaved)
        self._unsaved.clear()
        self._saved_t = time.monotonic()
        self._save_cost_s = self._saved_t - t0

    def _save_error(self, exc: OSError, what: str) -> ResultsError:
        why = "no space left on the device" if exc.errno == errno.ENOSPC else (
            exc.strerror or str(exc))
        return ResultsError(f"{self.out}: cannot save {what} ({why}); {self.saved} rows of "
                            "this run were saved before and the results files are intact")

    def compute(self, tasks: Sequence[RowTask], executor: Executor, *,
                on_row: Callable[[int, RowTask, RowOutcome], None] | None = None) -> None:
        """Compute ``tasks`` on ``executor`` and record each row as it finishes; the
        table is complete on disk when this returns or raises (an interrupt included)."""
        results = executor.run(tasks)
        try:
            for n_done, (task, outcome) in enumerate(results, start=1):
                self.record(task, outcome)
                if on_row is not None:
                    on_row(n_done, task, outcome)
        finally:
            with contextlib.suppress(Exception):
                results.close()  # type: ignore[attr-defined]
            self.flush()

    def frame(self, keys: Iterable[RowKey] | None = None) -> pd.DataFrame:
        """The table, or the rows of ``keys``."""
        return self.table.frame(keys)


def format_duration(seconds: float) -> str:
    """``42 s``, ``3 min 05 s`` or ``2 h 07 min``."""
    s = max(0, round(seconds))
    if s < 60:
        return f"{s} s"
    if s < 3600:
        return f"{s // 60} min {s % 60:02d} s"
    return f"{s // 3600} h {s % 3600 // 60:02d} min"


def progress_printer(total: int, *, progress: bool, verbose: bool, unit: str = "row"
                     ) -> tuple[Callable[[int, RowTask, RowOutcome], None], Callable[[], None]]:
    """A per-row callback and a closer: a tqdm bar on a terminal (with its rate and ETA),
    else a line per row ending in the elapsed time and the ETA of the rest."""
    bar: Any = None
    if progress and not verbose and sys.stderr.isatty():
        from tqdm import tqdm

        bar = tqdm(total=total, unit=unit, file=sys.stderr, dynamic_ncols=True)
    t0 = time.perf_counter()

    def on_row(n_done: int, task: RowTask, outcome: RowOutcome) -> None:
        row = outcome.row
        line = (f"[{n_done}/{total}] {task.label} on {task.dataset}: {row['status']}"
                + (f" ({row['message']})" if row["message"] else "")
                + f" in {outcome.elapsed_s:.1f} s")
        if bar is not None:
            bar.set_postfix_str(f"{task.dataset} / {task.label}")
            bar.update(1)
            if row["status"] != "ok":
                bar.write(line)
        elif progress:
            elapsed = time.perf_counter() - t0
            eta = elapsed / n_done * (total - n_done) if 0 < n_done <= total else 0.0
            print(f"{line}; elapsed {format_duration(elapsed)}, ETA {format_duration(eta)}",
                  file=sys.stderr, flush=True)

    def close() -> None:
        if bar is not None:
            bar.close()

    return on_row, close
