"""Rows on a ``dask.distributed`` cluster: an existing scheduler or a ``LocalCluster``.

Same rules as :class:`cueing_bench.runs.executor.LocalExecutor`: workers only compute (the row, the
design and the encoded time series travel back to the parent, which alone writes the
results directory, so a cluster needs no shared file system); one row at a time per
worker thread (``threads_per_worker = 1``) and at most one task in flight per worker, so a
row's wall time is its own; short rows of built-in algorithms travel as one task of up to
:data:`BATCH_ROWS` rows run one after another (:func:`batches`: one scheduling round trip
for all of them); a row past its budget has its worker restarted (status ``timeout``); a
worker that dies mid-row has its row retried once elsewhere, then the row is recorded as
``error``; a worker process that has run a third-party algorithm's row computes no other
algorithm's (:func:`_isolated` refuses them, the worker is restarted and the rows are
sent again, which counts as no retry). The local cluster sets
``distributed.scheduler.allowed-failures = 1`` and ``worker-saturation = 1.0`` (an
existing scheduler applies its own settings, which should be the same). A batch that
fails, is lost or outlives one row's budget is sent again row by row, where these rules
apply. Workers
pin BLAS to one thread and import the suite when they start (a ``WorkerPlugin``). The local
cluster's workers run without dask's ``MALLOC_TRIM_THRESHOLD_`` and without its
statistical profiler: with either a row runs markedly slower than in a local worker
(``reports/studies/sweep_scaling.md``), so workers of an existing cluster should be
started the same way.
Plugins reach the workers through the parent's import path (a shared
file system) or, for a single-module ``module:Class`` plugin, an upload of its file; a
plugin the workers cannot import stops the run (exit 2) before any row runs.
"""

from __future__ import annotations

import contextlib
import importlib
import importlib.util
import math
import sys
import time
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

from cueing_bench.errors import ConfigError
from cueing_bench.runs.executor import (
    BLAS_ENV,
    GRACE_S,
    dead_worker_outcome,
    timeout_outcome,
    worker_preload,
)
from cueing_bench.runs.tasks import RowOutcome, RowTask, _base_row, compute_rows
from cueing_bench.sim.algorithm_registry import is_builtin

__all__ = ["BATCH_DATA_S", "BATCH_ROWS", "CONNECT_TIMEOUT_S", "DaskExecutor", "batches"]

#: How long [s] to wait for a scheduler to answer.
CONNECT_TIMEOUT_S = 10.0
#: Most rows sent as one Dask task (a task's round trip costs about 17 ms on a local
#: cluster, reports/studies/dask_throughput.md: sixteen short rows share it).
BATCH_ROWS = 16
#: Most recorded time [s] of the datasets of one batch: longer rows go alone (their round
#: trip is a small part of them already).
BATCH_DATA_S = 240.0


def _batchable(task: RowTask) -> bool:
    """A built-in algorithm's row on a short dataset (a plugin's row always goes alone,
    so that its worker's fate is its own)."""
    return (":" not in task.algorithm and is_builtin(task.algorithm)
            and task.data.duration_s <= BATCH_DATA_S / 2)


def batches(tasks: Sequence[RowTask], *, max_rows: int = BATCH_ROWS,
            max_data_s: float = BATCH_DATA_S) -> list[list[RowTask]]:
    """Consecutive short built-in rows grouped, at most ``max_rows`` and ``max_data_s``
    seconds of data a batch; every other row alone. Order kept."""
    out: list[list[RowTask]] = []
    cur: list[RowTask] = []
    cur_s = 0.0
    for t in tasks:
        if not _batchable(t):
            if cur:
                out.append(cur)
                cur, cur_s = [], 0.0
            out.append([t])
            continue
        if cur and (len(cur) >= max_rows or cur_s + t.data.duration_s > max_data_s):
            out.append(cur)
            cur, cur_s = [], 0.0
        cur.append(t)
        cur_s += t.data.duration_s
    if cur:
        out.append(cur)
    return out


def _dask() -> Any:
    try:
        import distributed
    except ImportError:
        raise ConfigError("--executor dask needs dask.distributed: pip install "
                          "'cueing-bench[dask]'") from None
    return distributed


def _pin_blas() -> bool:
    """Limit the BLAS/OpenMP pools of this worker process to one thread."""
    import os

    os.environ.update(BLAS_ENV)
    try:
        import threadpoolctl
    except ImportError:
        return False
    global _LIMITS
    _LIMITS = threadpoolctl.threadpool_limits(limits=1)
    return True


_LIMITS: Any = None



def _worker_setup() -> bool:
    """Pin BLAS to one thread and import what
    :func:`~cueing_bench.runs.executor.worker_preload` names (on a starting worker; the
    local executor's fork-server preload)."""
    pinned = _pin_blas()
    for mod in worker_preload():
        with contextlib.suppress(Exception):  # a missing module fails the row, not this
            importlib.import_module(mod)
    return pinned


def _setup_plugin() -> Any:
    """A ``WorkerPlugin`` running :func:`_worker_setup` on every worker, present and
    future (a worker restarted at a row's budget starts pinned and warm too)."""
    from distributed.diagnostics.plugin import WorkerPlugin

    class CuebenchWorkerSetup(WorkerPlugin):
        name = "cuebench-worker-setup"

        def setup(self, worker: Any) -> None:
            _worker_setup()

    return CuebenchWorkerSetup()


def _importable(targets: list[str], sys_path: list[str]) -> dict[str, str]:
    """Which ``module`` names fail to import on this worker (name -> error)."""
    for p in sys_path:
        if p not in sys.path:
            sys.path.append(p)
    bad = {}
    for mod in targets:
        try:
            importlib.import_module(mod)
        except Exception as exc:
            bad[mod] = f"{type(exc).__name__}: {exc}"
    return bad


#: What a worker process has run that no other algorithm may follow: the name of the
#: third-party algorithm it computed a row of (set in the worker, by :func:`_isolated`).
_PROCESS_RAN: dict[str, str] = {}


def _isolated(tasks: list[RowTask]) -> list[RowOutcome] | tuple[str, str]:
    """The rows of ``tasks`` on this worker, unless it has run another algorithm's
    third-party row: then ``("tainted", address)`` and nothing is computed (row
    isolation: the parent restarts the worker and sends the rows again)."""
    ran = _PROCESS_RAN.get("plugin")
    if ran is not None and any(t.algorithm != ran for t in tasks):
        from distributed import get_worker

        return ("tainted", get_worker().address)
    if not is_builtin(tasks[0].algorithm):  # before the row: a plugin that fails taints too
        _PROCESS_RAN["plugin"] = tasks[0].algorithm
    return compute_rows(tasks)


#: How often one batch may find its worker tainted before it is recorded as an error.
MAX_TAINTED_BOUNCES = 20


def _isolation_outcome(task: RowTask) -> RowOutcome:
    """The ``error`` row of a task that found only workers a third-party algorithm had
    run on (their restart failed every time)."""
    row = _base_row(task)
    row.update(status="error", message=f"no dask worker free of another algorithm's "
                                       f"third-party row after {MAX_TAINTED_BOUNCES} "
                                       "restarts; not computed")
    return RowOutcome(row, {}, None, 0.0)


class DaskExecutor:
    """Rows on a Dask cluster.

    Parameters
    ----------
    scheduler : str, optional
        Address of an existing ``dask.distributed`` scheduler (``tcp://host:8786``).
    n_workers : int, optional
        Workers of a ``LocalCluster`` started for the run (default: the machine's cores);
        ignored with ``scheduler``.
    batch_rows : int
        Most short rows sent as one task (:func:`batches`; 1: every row alone).
    """

    def __init__(self, scheduler: str | None = None, n_workers: int | None = None, *,
                 batch_rows: int = BATCH_ROWS) -> None:
        self.scheduler = scheduler
        self.n_workers = n_workers
        self.batch_rows = max(1, int(batch_rows))
        self._client: Any = None
        self._cluster: Any = None
        self._uploaded: set[str] = set()

    # ------------------------------------------------------------------ cluster
    def _connect(self) -> Any:
        if self._client is not None:
            return self._client
        distributed = _dask()
        import dask

        if self.scheduler is not None:
            try:
                client = distributed.Client(self.scheduler, timeout=f"{CONNECT_TIMEOUT_S}s",
                                            set_as_default=True)
            except (OSError, TimeoutError) as exc:
                raise ConfigError(f"--scheduler {self.scheduler}: the scheduler does not "
                                  f"answer within {CONNECT_TIMEOUT_S:g} s ({exc})") from None
            except Exception as exc:  # malformed addresses raise ValueError & co.
                raise ConfigError(f"--scheduler {self.scheduler}: cannot connect "
                                  f"({type(exc).__name__}: {exc})") from None
        else:
            import os

            n = self.n_workers or os.cpu_count() or 1
            with dask.config.set({"distributed.scheduler.allowed-failures": 1,
                                  # one task per worker thread, the rest wait on the
                                  # scheduler: a worker never holds two rows at once
                                  "distributed.scheduler.worker-saturation": 1.0,
                                  "distributed.worker.daemon": False,
                                  # the statistical profiler samples every thread: it
                                  # slows a Python-heavy row (sweep_scaling.md)
                                  "distributed.worker.profile.enabled": False,
                                  # not dask's MALLOC_TRIM_THRESHOLD_=65536: it turns off
                                  # glibc's adaptive mmap threshold and makes the numpy
                                  # allocations of a row a quarter slower than locally
                                  "distributed.nanny.pre-spawn-environ": dict(BLAS_ENV),
                                  "distributed.logging.distributed": "error"}):
                self._cluster = distributed.LocalCluster(
                    n_workers=n, threads_per_worker=1, processes=True, env=dict(BLAS_ENV),
                    dashboard_address=None, silence_logs=50)
                client = distributed.Client(self._cluster, set_as_default=True)
        client.register_plugin(_setup_plugin())
        self._client = client
        return client

    def _workers(self) -> list[str]:
        return list(self._client.scheduler_info(n_workers=-1)["workers"])

    def describe(self) -> dict[str, Any]:
        n = self.n_workers
        if self._client is not None:
            with contextlib.suppress(Exception):
                n = len(self._workers())
        return {"kind": "dask", "scheduler": self.scheduler or "LocalCluster",
                "workers": n, "threads_per_worker": 1, "blas_threads": 1,
                "isolation": "one row at a time per dask worker process; a worker that "
                             "ran a third-party algorithm's row computes no other "
                             "algorithm's (it is restarted first; short built-in "
                             f"rows in batches of up to {self.batch_rows}, run one after "
                             "another); a row "
                             "past its budget restarts its worker; a dead worker's row is "
                             "retried once elsewhere",
                "timing_note": "step times are comparable only with one row per core; "
                               "workers on other machines time on their own CPUs"}

    def prepare(self, tasks: Sequence[RowTask]) -> None:
        """Connect, make the plugins importable on every worker, or raise ConfigError
        naming the one the workers cannot import (before any row runs)."""
        client = self._connect()
        modules = sorted({t.algorithm.partition(":")[0] for t in tasks if ":" in t.algorithm})
        sys_path = list(tasks[0].sys_path) if tasks else []
        for mod in modules:  # a single-module plugin: upload its file
            spec = importlib.util.find_spec(mod)
            origin = getattr(spec, "origin", None) if spec else None
            if (origin and "." not in mod and Path(origin).suffix == ".py"
                    and Path(origin).name != "__init__.py" and mod not in self._uploaded):
                bad = client.run(_importable, [mod], sys_path)
                if any(bad.values()):
                    try:
                        client.upload_file(origin)  # imports it on every worker
                    except Exception as exc:
                        raise ConfigError(
                            f"plugin module {mod!r} cannot be imported on the dask workers "
                            f"({type(exc).__name__}: {exc}); install it there or fix it"
                        ) from None
                    self._uploaded.add(mod)
        if modules:
            failures = {w: b for w, b in client.run(_importable, modules, sys_path).items()
                        if b}
            if failures:
                worker, bad = next(iter(failures.items()))
                mod, err = next(iter(bad.items()))
                raise ConfigError(f"plugin module {mod!r} cannot be imported on dask worker "
                                  f"{worker} ({err}); install it there or make it a single "
                                  "module file the suite can upload")

    # ------------------------------------------------------------------ rows
    def run(self, tasks: Sequence[RowTask]) -> Iterator[tuple[RowTask, RowOutcome]]:
        """Compute ``tasks`` with at most one task in flight per worker; short built-in
        rows travel in batches (:func:`batches`), whose rows run one after another, so
        a worker still computes one row at a time. A batch that is lost, or outlives the
        largest budget of its rows, has its rows sent again one by one, where the budget
        and the retry rule (a row whose worker dies is retried once) apply to each."""
        if not tasks:
            return
        distributed = _dask()
        self.prepare(tasks)
        client = self._client
        pending = batches(tasks, max_rows=self.batch_rows)
        pending.reverse()
        flight: dict[Any, tuple[list[RowTask], float]] = {}
        retried: dict[Any, int] = {}
        bounced: dict[Any, int] = {}
        finished = False
        capacity, capacity_t = 1, -math.inf
        try:
            while pending or flight:
                if time.perf_counter() - capacity_t > 2.0:  # a scheduler round trip
                    capacity = max(len(self._workers()), 1)
                    capacity_t = time.perf_counter()
                self._fill(client, pending, flight, capacity)
                try:
                    done = distributed.wait(list(flight), timeout=1.0,
                                            return_when="FIRST_COMPLETED").done
                except TimeoutError:  # nothing finished within the poll period
                    done = set()
                except Exception:  # wait() raises when a future was cancelled
                    done = {f for f in flight if f.status in ("finished", "error",
                                                              "cancelled", "lost")}
                finished_rows: list[tuple[RowTask, RowOutcome]] = []
                for fut in done:
                    batch, _ = flight.pop(fut)
                    tainted = self._tainted(fut)
                    if tainted is not None:  # row isolation: a fresh worker, then again
                        key = batch[0].key
                        bounced[key] = bounced.get(key, 0) + 1
                        if bounced[key] <= MAX_TAINTED_BOUNCES:
                            self._retire(tainted)
                            pending.append(batch)
                            continue
                        finished_rows.extend((t, _isolation_outcome(t)) for t in batch)
                        continue
                    outcomes = self._outcomes(fut, batch)
                    if outcomes is None and len(batch) > 1:  # lost: each row on its own
                        pending.extend([t] for t in reversed(batch))
                        continue
                    if outcomes is None:  # lost with a worker another row killed: once more
                        task = batch[0]
                        retried[task.key] = retried.get(task.key, 0) + 1
                        if retried[task.key] <= 1:
                            pending.append([task])
                            continue
                        outcomes = [dead_worker_outcome(task, None, 2)]
                    finished_rows.extend(zip(batch, outcomes, strict=True))
                now = time.perf_counter()
                for fut, (batch, t0) in list(flight.items()):
                    # a batch of short rows gets one row's budget: past it, its rows go
                    # again one by one, each with its own
                    if now - t0 > max(t.budget_s for t in batch) + GRACE_S:
                        flight.pop(fut)
                        self._kill_row(fut)
                        if len(batch) > 1:
                            pending.extend([t] for t in reversed(batch))
                        else:
                            finished_rows.append((batch[0], timeout_outcome(batch[0],
                                                                            now - t0)))
                # the freed workers get their next rows before the parent records these
                # (recording takes the parent tens of ms; the workers would idle meanwhile)
                self._fill(client, pending, flight, capacity)
                yield from finished_rows
            finished = True
        finally:
            if not finished:
                for fut in flight:
                    with contextlib.suppress(Exception):
                        fut.cancel()

    @staticmethod
    def _fill(client: Any, pending: list[list[RowTask]],
              flight: dict[Any, tuple[list[RowTask], float]], capacity: int) -> None:
        """Submit pending batches until ``capacity`` are in flight (one per worker)."""
        while pending and len(flight) < capacity:
            batch = pending.pop()
            # the dataset travels inside the task: scattered data would be lost with a
            # worker that dies, and a row must survive that
            fut = client.submit(_isolated, batch, pure=False)
            flight[fut] = (batch, time.perf_counter())

    def _outcomes(self, fut: Any, batch: list[RowTask]) -> list[RowOutcome] | None:
        """The rows of a finished future (a batch's list, a single row's one), None when
        it was lost: a single row cancelled with another row's worker, or a batch that
        did not return (its rows are then sent one by one, where a failing row fails
        alone)."""
        if len(batch) == 1:
            one = self._outcome(fut, batch[0])
            return None if one is None else [one]
        try:
            out: list[RowOutcome] = fut.result()
            return out
        except Exception:  # killed, cancelled or failed: each row on its own says which
            return None

    @staticmethod
    def _tainted(fut: Any) -> str | None:
        """The address of the worker that refused ``fut``'s rows (it ran another
        algorithm's third-party row), or None."""
        try:
            out = fut.result()  # done already
        except Exception:
            return None
        if isinstance(out, tuple) and len(out) == 2 and out[0] == "tainted":
            return str(out[1])
        return None

    def _outcome(self, fut: Any, task: RowTask) -> RowOutcome | None:
        """The row of a finished future; None when the scheduler cancelled it (its worker
        went down with another row), so that it is submitted once more."""
        distributed = _dask()
        try:
            out: list[RowOutcome] = fut.result()
            return out[0]
        except distributed.KilledWorker:
            return dead_worker_outcome(task, None, 2)
        except Exception as exc:
            if "Cancelled" in type(exc).__name__:
                return None
            row = _base_row(task)
            row.update(status="error", message=f"dask task failed: {type(exc).__name__}: "
                                               f"{exc}".replace("\n", " "))
            return RowOutcome(row, {}, None, 0.0)

    def _retire(self, address: str) -> None:
        """Restart the worker at ``address``, which has run a third-party algorithm's row,
        so that nothing the plugin did to that process reaches another row."""
        with contextlib.suppress(Exception):
            self._client.restart_workers([address], timeout=30)

    def _kill_row(self, fut: Any) -> None:
        """Restart the worker running ``fut`` (a hung row cannot be stopped otherwise)."""
        client = self._client
        key = fut.key
        with contextlib.suppress(Exception):
            fut.cancel()
        try:
            owners = [w for w, keys in client.processing().items() if key in keys]
            if owners:
                client.restart_workers(owners, timeout=30)
        except Exception:
            pass

    def close(self) -> None:
        """Close the client and the local cluster, if any."""
        if self._client is not None:
            with contextlib.suppress(Exception):
                self._client.close()
        if self._cluster is not None:
            with contextlib.suppress(Exception):
                self._cluster.close()
        self._client = self._cluster = None
