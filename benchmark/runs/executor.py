"""Executors compute rows; only the parent process writes the results directory.

:class:`LocalExecutor` runs every row in a worker process (one row at a time per worker,
workers reused across rows for timing fidelity), so a row cannot take the run down with
it:

- a row that overruns its budget (a ``step()`` or ``setup()`` that never returns) is
  killed with its worker at the budget plus a grace period (status ``timeout``), and a
  fresh worker takes the next row;
- a worker that dies mid-row (a plugin calling ``os._exit()`` or ``sys.exit()``, a
  segfault, the OOM killer) gets its row retried once in a fresh worker; a second death
  records the row as ``error`` with the exit code. Rows are never lost, never duplicated;
- workers run in their own session and ignore SIGINT, so Ctrl-C reaches only the parent
  (a solver such as OSQP that catches SIGINT never sees it and cannot turn an interrupt
  into a result); the parent kills the workers, discards the rows in flight and re-raises.

Workers pin BLAS to one thread. The Dask executor of :mod:`cueing_bench.runs.dask_executor`
follows the same rules.
"""

from __future__ import annotations

import contextlib
import multiprocessing as mp
import os
import signal
import time
import traceback
from collections import deque
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from multiprocessing.connection import Connection, wait
from typing import Any, Protocol

from cueing_bench.runs.tasks import RowOutcome, RowTask, _base_row, compute_row
from cueing_bench.sim.algorithm_registry import is_builtin

__all__ = ["BLAS_ENV", "Executor", "LocalExecutor", "dead_worker_outcome", "timeout_outcome",
           "worker_preload"]

#: Environment that pins the BLAS / OpenMP thread pools of a worker to one thread.
BLAS_ENV = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1",
            "BLIS_NUM_THREADS": "1", "VECLIB_MAXIMUM_THREADS": "1", "NUMEXPR_NUM_THREADS": "1"}
#: Extra wall time [s] past a row's budget before its worker is killed (the row's own
#: budget check reports first when the closed loop is still responsive).
GRACE_S = 2.0
#: How long [s] workers get to exit when the executor closes, before they are killed.
EXIT_WAIT_S = 5.0


class Executor(Protocol):
    """What the runner needs from an executor."""

    def describe(self) -> dict[str, Any]:
        """JSON-ready description for ``results.meta.json`` (kind, workers, isolation)."""
        ...

    def run(self, tasks: Sequence[RowTask]) -> Iterator[tuple[RowTask, RowOutcome]]:
        """Compute the tasks; yield each with its outcome as it finishes."""
        ...

    def prepare(self, tasks: Sequence[RowTask]) -> None:
        """Check, before any row runs, that the workers can run ``tasks`` (ConfigError)."""
        ...

    def close(self) -> None:
        """Release the workers."""
        ...


def timeout_outcome(task: RowTask, elapsed_s: float) -> RowOutcome:
    """The row of a task whose worker was killed at its budget."""
    row = _base_row(task)
    row.update(status="timeout", message=f"{task.label} exceeded the row budget of "
               f"{task.budget_s:g} s (worker killed after {elapsed_s:.1f} s)")
    return RowOutcome(row, {}, None, elapsed_s)


def dead_worker_outcome(task: RowTask, exitcode: int | None, attempts: int) -> RowOutcome:
    """The row of a task whose worker died ``attempts`` times."""
    row = _base_row(task)
    code = "unknown" if exitcode is None else (
        f"signal {-exitcode}" if exitcode < 0 else str(exitcode))
    row.update(status="error", message=f"the worker process running {task.label} died "
               f"(exit code {code}) on {attempts} attempts; the plugin may call sys.exit() "
               "or os._exit(), or crash the interpreter")
    return RowOutcome(row, {}, None, 0.0)


def _worker_main(conn: Connection) -> None:
    """Worker loop: receive a task, send its outcome, until the parent hangs up."""
    with contextlib.suppress(OSError):
        os.setsid()  # out of the terminal's process group: Ctrl-C reaches the parent only
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    while True:
        try:
            task = conn.recv()
        except (EOFError, OSError):
            return
        try:
            outcome: Any = compute_row(task)
        except KeyboardInterrupt:  # raised by the algorithm: this worker ignores SIGINT
            row = _base_row(task)
            row.update(status="error", message=f"{task.label} raised KeyboardInterrupt "
                       "inside the algorithm (not a Ctrl-C: workers ignore SIGINT)")
            outcome = RowOutcome(row, {}, None, 0.0)
        except Exception as exc:  # a harness fault: report it as the row's error
            row = _base_row(task)
            tb = traceback.format_exception_only(type(exc), exc)[-1].strip()
            row.update(status="error", message=f"internal error in the harness: {tb}")
            outcome = RowOutcome(row, {}, None, 0.0)
        try:
            conn.send(outcome)
        except (OSError, ValueError):
            return


@dataclass
class _Worker:
    process: Any
    conn: Connection
    task: RowTask | None = None
    started: float = 0.0
    #: the third-party algorithm this worker has run (it serves no other one after it)
    ran_plugin: str | None = None

    def kill(self) -> None:
        with contextlib.suppress(Exception):
            self.process.kill()
        with contextlib.suppress(Exception):
            self.process.join(EXIT_WAIT_S)
        with contextlib.suppress(Exception):
            self.conn.close()


def worker_preload() -> list[str]:
    """Modules a worker imports when it starts, so that its first row does not pay for
    them: the row computation and the modules of the built-in algorithms, as the
    registry names them."""
    from cueing_bench.sim.algorithm_registry import builtin_modules

    return ["cueing_bench.runs.tasks", *builtin_modules()]


@contextlib.contextmanager
def _main_not_reimported() -> Iterator[None]:
    """Start worker processes without importing the caller's ``__main__`` in them.

    multiprocessing's fork server (and each process it starts) imports the parent's main
    script or module, so a plain script that calls :func:`cueing_bench.run` without an
    ``if __name__ == "__main__":`` guard would run again inside every worker. The workers
    need nothing from it (rows name their algorithms by import path), so while a worker
    starts the main module hides its ``__file__`` and ``__spec__``, the two things the
    preparation data is built from. A plugin class defined in the script itself is then
    not importable in a worker: its row fails with the import error (give it a module).
    """
    import sys

    main = sys.modules.get("__main__")
    if main is None:
        yield
        return
    saved: dict[str, Any] = {k: main.__dict__[k] for k in ("__file__", "__spec__")
                             if k in main.__dict__}
    main.__dict__.pop("__file__", None)
    main.__dict__["__spec__"] = None
    try:
        yield
    finally:
        main.__dict__.pop("__spec__", None)
        main.__dict__.update(saved)


@dataclass
class LocalExecutor:
    """Rows in worker processes on this machine.

    Parameters
    ----------
    jobs : int
        Worker processes (one row at a time each). Step timings are comparable only at
        one row per core, and best at ``jobs = 1``.
    """

    jobs: int = 1
    _ctx: Any = field(default=None, init=False, repr=False)
    _workers: list[_Worker] = field(default_factory=list, init=False, repr=False)

    def describe(self) -> dict[str, Any]:
        return {"kind": "local", "workers": self.jobs,
                "isolation": "one worker process per concurrent row (reused across rows); "
                             "killed at the row budget, retried once if it dies",
                "blas_threads": 1,
                "timing_note": "step times are comparable only with one row per core "
                               "(jobs <= cores), best at jobs = 1"}

    def _context(self) -> Any:
        if self._ctx is None:
            ctx = mp.get_context("forkserver")
            ctx.set_forkserver_preload(worker_preload())
            self._ctx = ctx
        return self._ctx

    def _start(self) -> _Worker:
        ctx = self._context()
        parent, child = ctx.Pipe(duplex=True)
        saved = {k: os.environ.get(k) for k in BLAS_ENV}
        os.environ.update(BLAS_ENV)  # captured by the fork server when it starts
        try:
            proc = ctx.Process(target=_worker_main, args=(child,), daemon=True,
                               name="cuebench-worker")
            with _main_not_reimported():
                proc.start()
        finally:
            for k, v in saved.items():
                if v is None:
                    os.environ.pop(k, None)
                else:
                    os.environ[k] = v
        child.close()
        return _Worker(proc, parent)

    def run(self, tasks: Sequence[RowTask]) -> Iterator[tuple[RowTask, RowOutcome]]:
        """Compute ``tasks``; yield ``(task, outcome)`` as each finishes.

        Idle workers stay alive for the next call (worker reuse, e.g. the batches of a
        tuning study) until :meth:`close`; if the caller stops early (an interrupt, an
        error while saving) the busy workers are killed and their rows discarded.
        """
        pending: deque[RowTask] = deque(tasks)
        attempts: dict[Any, int] = {}
        workers = self._workers
        finished = False
        try:
            while len(workers) < min(self.jobs, len(pending)):
                workers.append(self._start())
            while pending or any(w.task is not None for w in workers):
                self._assign(workers, pending)
                busy = [w for w in workers if w.task is not None]
                if not busy:
                    continue
                now = time.perf_counter()
                timeout = min(max(w.started + w.task.budget_s + GRACE_S - now, 0.0)  # type: ignore[union-attr]
                              for w in busy)
                handles: list[Any] = [w.conn for w in busy] + [w.process.sentinel for w in busy]
                ready = set(wait(handles, timeout=min(timeout, 1.0)))
                finished_rows: list[tuple[RowTask, RowOutcome]] = []
                for i, w in enumerate(workers):
                    task = w.task
                    if task is None:
                        continue
                    outcome: RowOutcome | None = None
                    dead = False
                    if w.conn in ready:
                        try:
                            outcome = w.conn.recv()
                        except (EOFError, OSError):
                            dead = True
                    elif w.process.sentinel in ready:
                        dead = True
                    elif time.perf_counter() > w.started + task.budget_s + GRACE_S:
                        elapsed = time.perf_counter() - w.started
                        w.kill()
                        workers[i] = self._start()
                        finished_rows.append((task, timeout_outcome(task, elapsed)))
                        continue
                    if outcome is not None:
                        w.task = None
                        finished_rows.append((task, outcome))
                        continue
                    if dead:
                        w.process.join(EXIT_WAIT_S)
                        code = w.process.exitcode
                        w.kill()
                        workers[i] = self._start()
                        n = attempts.get(task.key, 0) + 1
                        attempts[task.key] = n
                        if n < 2:
                            pending.appendleft(task)  # retried once, in a fresh worker
                        else:
                            finished_rows.append((task, dead_worker_outcome(task, code, n)))
                # the freed workers get their next rows before the parent records these
                # (recording takes the parent tens of ms; the workers would idle meanwhile)
                self._assign(workers, pending)
                yield from finished_rows
            finished = True
        finally:
            if not finished:  # interrupted or abandoned: rows in flight are discarded
                for w in workers:
                    if w.task is not None:
                        w.kill()
                self._workers = [w for w in workers if w.task is None]

    def _assign(self, workers: list[_Worker], pending: deque[RowTask]) -> None:
        """Send the next pending row to every idle worker.

        Row isolation: a worker that has run a third-party algorithm serves no other
        algorithm afterwards (it is replaced by a fresh one), so nothing a plugin does
        to the process (class attributes, module globals, numpy's or the random state)
        reaches another algorithm's row; the built-ins share warm workers."""
        for i, w in enumerate(workers):
            if w.task is None and pending:
                task = pending.popleft()
                if w.ran_plugin is not None and w.ran_plugin != task.algorithm:
                    w.kill()
                    workers[i] = w = self._start()
                if not is_builtin(task.algorithm):
                    w.ran_plugin = task.algorithm
                w.task = task
                w.started = time.perf_counter()
                # a dead worker is found by run() through its sentinel
                with contextlib.suppress(OSError, ValueError):
                    w.conn.send(w.task)

    def prepare(self, tasks: Sequence[RowTask]) -> None:
        """Nothing to check: local workers share this process's files and import path."""

    def close(self) -> None:
        """Let idle workers exit (they see the pipe close); kill stuck ones."""
        workers, self._workers = self._workers, []
        for w in workers:
            with contextlib.suppress(Exception):
                w.conn.close()
        deadline = time.perf_counter() + EXIT_WAIT_S
        for w in workers:
            with contextlib.suppress(Exception):
                w.process.join(max(deadline - time.perf_counter(), 0.0))
            if w.process.is_alive():
                w.kill()

    def __enter__(self) -> LocalExecutor:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
