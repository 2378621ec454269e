"""``cuebench run``: every selected row computed, scored and stored; the parent writes.

The guarantees (README, "What a run guarantees"):

- The run is validated completely before anything is written (:mod:`cueing_bench.runs.planning`);
  the output directory is probed for writing before the first row.
- One run at a time per output directory: an exclusive lock (:mod:`cueing_bench.results.lock`).
- ``results.csv`` is the source of record; a table that cannot be read is refused, never
  replaced; older schemas are migrated.
- A row is skipped only when its key and everything that determines it are unchanged:
  dataset content, parameters and problem, the algorithm's code, the harness's code and
  the numerical libraries (``code_hash``); ``--rerun`` forces it.
- Rows run in worker processes (:mod:`cueing_bench.runs.executor`): a row that hangs is killed at
  its budget (``timeout``), a worker that dies is retried once, then ``error``.
- Each finished row is saved at once with atomic writes (time series, then the metadata,
  then the table), so an interrupt or a crash keeps every finished row and nothing half
  written (the table, the source of record, is written last); an interrupt discards the
  rows in flight (never stored as results) and the run ends with exit code 130.
- The exit code reflects the rows this invocation selected.
"""

from __future__ import annotations

import contextlib
import signal
import sys
import threading
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from cueing_bench.errors import ConfigError, RunInterrupted
from cueing_bench.model import flap_kernel
from cueing_bench.runs.config import RunConfig, parse_value
from cueing_bench.runs.executor import Executor, LocalExecutor
from cueing_bench.runs.planning import RunPlan, plan_run
from cueing_bench.runs.store import ResultsDir, progress_printer
from cueing_bench.runs.tasks import RowTask

__all__ = ["RunConfig", "RunInterrupted", "RunSummary", "make_executor", "parse_value", "run",
           "run_plans"]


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


@contextlib.contextmanager
def _sigint_deferred() -> Iterator[None]:
    """Hold a Ctrl-C until the block ends, then raise it. numba's compiler and its cache
    call back into Python from C, where a ``KeyboardInterrupt`` is swallowed and printed
    as a traceback ("Exception ignored ..."); deferred, it interrupts the run at the
    next line instead (exit 130, nothing written)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    caught: list[int] = []
    previous = signal.signal(signal.SIGINT, lambda signum, _frame: caught.append(signum))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
    if not caught:
        return
    if callable(previous):  # Python's default handler raises KeyboardInterrupt
        previous(signal.SIGINT, None)
    elif previous == signal.SIG_DFL:
        raise KeyboardInterrupt


def make_executor(cfg: RunConfig) -> Executor:
    """The executor a run configuration asks for (``local`` or ``dask``), after the suite's
    numba kernels are compiled or loaded from their cache here, once, so that no worker
    compiles them (the first run after an install says what that cost, on stderr)."""
    from cueing_bench.algorithms.mpc import kernels as mpc_kernels

    with _sigint_deferred():  # a Ctrl-C while numba compiles: raised when it is done
        notice = flap_kernel.compile_notice(
            extra=[(mpc_kernels.compile_kernels, mpc_kernels.kernels())])
    if notice:
        print(notice, file=sys.stderr)
    if cfg.executor == "dask":
        from cueing_bench.runs.dask_executor import DaskExecutor

        return DaskExecutor(scheduler=cfg.scheduler, n_workers=cfg.dask_workers)
    return LocalExecutor(jobs=cfg.jobs)


def run(config: RunConfig | None = None, *, preset: str | None = None,
        suite: str | None = None, problem: dict[str, Any] | None = None,
        algorithms: list[str] | None = None,
        datasets: list[str] | None = None, dataset_files: list[str] | None = None,
        params: dict[str, dict[str, Any]] | None = None,
        variants: list[dict[str, Any]] | None = None, out: str | Path | None = None,
        jobs: int | None = None, rerun: bool | None = None, retry_failed: bool | None = None,
        timeseries: str | None = None, budget_s: float | None = None,
        timing_repeats: int | None = None, executor: str | None = None,
        scheduler: str | None = None, dask_workers: int | None = None,
        report: bool | None = None, figure_format: str | None = None,
        progress: bool | None = None, verbose: bool | None = None) -> RunSummary:
    """Run the benchmark (what ``cuebench run`` does).

    Every keyword mirrors a ``cuebench run`` option (and a :class:`RunConfig` attribute);
    one left at None keeps the config's value (without a config, :class:`RunConfig`'s
    default).

    Parameters
    ----------
    config : RunConfig, optional
        The run (e.g. ``RunConfig.from_toml("run.toml")``); the keywords override it.
    preset : str, optional
        ``--preset``: thesis, default, realtime, four_flap, flight, ... (None in the
        config: the suite's preset).
    suite : str, optional
        ``--suite``: v2 (the default run) or v1.
    problem : dict, optional
        ``--problem KEY=VALUE`` overrides of the preset.
    algorithms, datasets : list of str, optional
        ``--algorithms``, ``--datasets`` (None in the config: the default run's).
    dataset_files : list of str, optional
        ``--dataset-file`` paths.
    params : dict, optional
        ``--param ALGO.KEY=VALUE``: ``{algorithm: {parameter: value}}``.
    variants : list of dict, optional
        Run-file ``[[variants]]``.
    out : str or Path, optional
        ``--out``: the results directory.
    jobs : int, optional
        ``--jobs``: worker processes.
    rerun, retry_failed : bool, optional
        ``--rerun`` (recompute unchanged rows), ``--retry-failed`` (recompute the rows
        stored as error or timeout).
    timeseries : str, optional
        ``--timeseries``: parquet, csv or none.
    budget_s : float, optional
        ``--budget-s``: wall-time budget per row [s].
    timing_repeats : int, optional
        ``--timing-repeats``: closed-loop repetitions per row for the step times.
    executor, scheduler, dask_workers : optional
        ``--executor local|dask``, ``--scheduler ADDRESS``, ``--dask-workers N``.
    report : bool, optional
        Build figures and reports (``--no-report``: False).
    figure_format : str, optional
        ``--figure-format``: png, optionally svg/pdf.
    progress, verbose : bool, optional
        Progress output (``-q``: False), one line per row (``-v``).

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
    given = {"preset": preset, "suite": suite, "problem": problem, "algorithms": algorithms,
             "datasets": datasets, "dataset_files": dataset_files, "params": params,
             "variants": variants, "out": out, "jobs": jobs, "rerun": rerun,
             "retry_failed": retry_failed, "timeseries": timeseries, "budget_s": budget_s,
             "timing_repeats": timing_repeats, "executor": executor, "scheduler": scheduler,
             "dask_workers": dask_workers, "report": report, "figure_format": figure_format,
             "progress": progress, "verbose": verbose}
    for key, value in given.items():
        if value is None:
            continue
        if key == "out" and (not isinstance(value, (str, Path)) or not str(value).strip()):
            raise ConfigError(f"run(): out must be a non-empty directory path, got {value!r}")
        setattr(cfg, key, Path(str(value)) if key == "out" else value)
    start = time.perf_counter()
    plan = plan_run(cfg)
    workers = make_executor(cfg)
    store = ResultsDir(Path(cfg.out))
    try:
        with _Closing(workers):
            workers.prepare(plan.tasks)  # a cluster that cannot run them: exit 2, no files
            with store:
                todo = _compute(store, workers, [plan], jobs=cfg.jobs,
                                timing_repeats=cfg.timing_repeats, timeseries=cfg.timeseries,
                                rerun=cfg.rerun, progress=cfg.progress, verbose=cfg.verbose,
                                retry_failed=cfg.retry_failed)
                frame = store.frame([t.key for t in plan.tasks])  # this run's selection
                if cfg.report:
                    from cueing_bench.report.build import build_report

                    build_report(store.out, figure_formats=cfg.figure_formats())
    except KeyboardInterrupt:
        raise RunInterrupted(store.out, store.saved, len(plan.tasks)) from None
    n_failed = int((~frame["status"].isin(("ok", "skipped"))).sum())  # skipped: declared
    return RunSummary(store.out, len(frame), len(todo), len(plan.tasks) - len(todo), n_failed,
                      time.perf_counter() - start)


def _compute(store: ResultsDir, executor: Executor, plans: Sequence[RunPlan], *, jobs: int,
             timing_repeats: int, timeseries: str, rerun: bool, progress: bool,
             verbose: bool, retry_failed: bool = False) -> list[RowTask]:
    """Describe the run in an open store and compute its pending rows; the rows computed."""
    hashes: dict[str, str] = {}
    datasets: dict[str, Any] = {}
    for p in plans:
        hashes.update(p.code_hashes)
        datasets.update({d[0]: d for d in p.datasets})
    store.describe_run(executor, jobs=jobs, timing_repeats=timing_repeats,
                       timeseries=timeseries, problems=[p.problem for p in plans],
                       datasets=list(datasets.values()), code_hashes=hashes)
    tasks = [t for p in plans for t in p.tasks]
    todo = store.pending(tasks, rerun, retry_failed)
    kept = store.kept_failures(tasks, todo)
    if kept:
        print(f"kept {kept} failed row(s) (status error or timeout) from an earlier run; "
              "retry them with --retry-failed (run(retry_failed=True))", file=sys.stderr)
    on_row, close_bar = progress_printer(len(todo), progress=progress, verbose=verbose)
    try:
        store.compute(todo, executor, on_row=on_row)
    finally:
        close_bar()
    return todo


def run_plans(plans: Sequence[RunPlan], out: str | Path, *, jobs: int = 1,
              rerun: bool = False, progress: bool = True) -> int:
    """Compute the rows of several planned runs into one results directory.

    What a study does that compares problems (one plan per problem, e.g. nominal and
    model-error conditions): the rows of every plan, in one store, described as one run
    (no time series, one timing repeat, no report). :func:`run` is the one-plan case.

    Parameters
    ----------
    plans : sequence of RunPlan
        From :func:`cueing_bench.runs.planning.plan_run`.
    out : str or Path
        The results directory.
    jobs : int
        Worker processes.
    rerun : bool
        Recompute rows that are up to date.
    progress : bool
        Show the progress line.

    Returns
    -------
    int
        Rows computed (the others were up to date).
    """
    executor = LocalExecutor(jobs=jobs)
    try:
        with ResultsDir(Path(out)) as store:
            todo = _compute(store, executor, plans, jobs=jobs, timing_repeats=1,
                            timeseries="none", rerun=rerun, progress=progress, verbose=False)
    finally:
        executor.close()
    return len(todo)


class _Closing:
    """Close an executor when the block ends."""

    def __init__(self, executor: Executor) -> None:
        self.executor = executor

    def __enter__(self) -> Executor:
        return self.executor

    def __exit__(self, *exc: object) -> None:
        self.executor.close()
