"""The local executor (cueing_bench.runs.executor): rows in worker processes, the same
scores whatever the number of workers, workers reused across calls and closed at the
end, and the row a task describes (independently recomputed in this process)."""

from __future__ import annotations

import math

import pytest
from cueing_bench.runs.config import RunConfig
from cueing_bench.runs.executor import LocalExecutor
from cueing_bench.runs.planning import plan_run
from cueing_bench.runs.tasks import compute_row
from cueing_bench.scoring.metrics import QUALITY_COLUMNS


def _tasks():
    cfg = RunConfig(algorithms=["lqr", "classical", "none"],
                    datasets=["thesis_step", "sine_2hz"], timeseries="none", report=False)
    return plan_run(cfg).tasks


def _quality(row: dict) -> dict:
    return {c: row[c] for c in QUALITY_COLUMNS if not (isinstance(row[c], float)
                                                       and math.isnan(row[c]))}


def test_one_and_two_workers_give_the_rows_a_direct_run_gives() -> None:
    tasks = _tasks()
    direct = {t.key: _quality(compute_row(t).row) for t in tasks}
    for jobs in (1, 2):
        ex = LocalExecutor(jobs=jobs)
        try:
            got = {t.key: (o.row["status"], _quality(o.row)) for t, o in ex.run(tasks)}
            assert len(ex._workers) == min(jobs, len(tasks))  # idle workers stay for reuse
            again = list(ex.run(tasks[:1]))  # a second call reuses them
            assert len(again) == 1
        finally:
            ex.close()
        assert not ex._workers
        assert set(got) == set(direct)
        for key, (status, quality) in got.items():
            assert status == "ok", key
            assert quality == direct[key], key


def test_describe_names_the_isolation_and_the_worker_count() -> None:
    d = LocalExecutor(jobs=3).describe()
    assert d["kind"] == "local" and d["workers"] == 3 and "isolation" in d


def test_dask_batches_group_short_builtin_rows_and_leave_plugins_alone() -> None:
    from types import SimpleNamespace

    from cueing_bench.runs.dask_executor import BATCH_DATA_S, BATCH_ROWS, batches

    def row(algorithm: str, seconds: float) -> SimpleNamespace:
        return SimpleNamespace(algorithm=algorithm, data=SimpleNamespace(duration_s=seconds))

    short = [row("lqr", 10.0) for _ in range(5 + BATCH_ROWS + 2)]
    plugin = row("my_plugin:Algo", 10.0)
    long = row("lqr", BATCH_DATA_S)
    tasks = [*short[:5], plugin, *short[5:], long]
    got = batches(tasks)  # type: ignore[arg-type]
    assert [t for b in got for t in b] == tasks  # every row once, in order
    assert [len(b) for b in got] == [5, 1, BATCH_ROWS, 2, 1]
    assert got[1] == [plugin] and got[-1] == [long]
    heavy = [row("lqr", 0.4 * BATCH_DATA_S) for _ in range(4)]
    assert [len(b) for b in batches(heavy)] == [2, 2]  # at most BATCH_DATA_S of data


def test_a_dask_batch_that_fails_is_resent_row_by_row() -> None:
    from types import SimpleNamespace

    pytest.importorskip("distributed")
    from cueing_bench.runs.dask_executor import DaskExecutor

    class Failing:
        def result(self):
            raise MemoryError("outside compute_row's try")

    batch = [SimpleNamespace(algorithm="lqr"), SimpleNamespace(algorithm="lqr")]
    assert DaskExecutor()._outcomes(Failing(), batch) is None  # type: ignore[arg-type]
