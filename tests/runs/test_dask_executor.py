"""The Dask executor: same rows as local, bit for bit; dead workers retried once; the
budget holds; bad schedulers and plugins the workers cannot import are exit 2."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pandas as pd
import pytest

distributed = pytest.importorskip("distributed")

from cueing_bench.results.table import read_results  # noqa: E402
from cueing_bench.runs.runner import RunConfig, run  # noqa: E402
from cueing_bench.scoring.metrics import QUALITY_COLUMNS  # noqa: E402

pytestmark = pytest.mark.slow

ROWS = dict(algorithms=["lqr", "classical", "mpc_unconstrained"],
            datasets=["thesis_step", "sine_2hz", "jsbsim_c172_elevator_doublet"],
            report=False, progress=False, timeseries="none")


def _cli(*args: str, cwd=None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "cueing_bench", *args], capture_output=True,
                          text=True, cwd=cwd, timeout=600)


def _same_quality(a: pd.DataFrame, b: pd.DataFrame) -> None:
    key = ["dataset", "algorithm", "variant"]
    a = a.sort_values(key).reset_index(drop=True)
    b = b.sort_values(key).reset_index(drop=True)
    assert list(a[key].itertuples(index=False)) == list(b[key].itertuples(index=False))
    for col in QUALITY_COLUMNS:
        assert a[col].equals(b[col]), col


def test_a_dask_run_equals_a_local_run_bit_for_bit(tmp_path) -> None:
    run(RunConfig(out=tmp_path / "local", **ROWS))
    run(RunConfig(out=tmp_path / "dask", executor="dask", dask_workers=2, **ROWS))
    _same_quality(read_results(tmp_path / "local"), read_results(tmp_path / "dask"))
    import json

    meta = json.loads((tmp_path / "dask" / "results.meta.json").read_text())
    assert meta["executor"]["kind"] == "dask" and meta["executor"]["workers"] == 2


SLOW_PLUGIN = '''
import os, time
from cueing_bench import CueingAlgorithm

class Slow(CueingAlgorithm):
    """Busy-waits 3 ms per step: a row of thesis_step takes about 3 s."""
    def step(self, demand, future=None):
        t = time.perf_counter() + 0.003
        while time.perf_counter() < t:
            pass
        return 0.0

class KillsItsWorker(CueingAlgorithm):
    """Ends its worker process at the first step, every time."""
    def step(self, demand, future=None):
        os._exit(9)

class Hangs(CueingAlgorithm):
    """Never returns from step()."""
    def step(self, demand, future=None):
        while True:
            pass
'''


@pytest.fixture
def cluster():
    import dask

    with dask.config.set({"distributed.scheduler.allowed-failures": 1,
                          "distributed.scheduler.worker-saturation": 1.0}):
        c = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                     dashboard_address=None, silence_logs=40)
        client = distributed.Client(c, set_as_default=False)
        try:
            yield c, client
        finally:
            client.close()
            c.close()


def test_a_killed_worker_loses_no_row_and_duplicates_none(tmp_path, cluster) -> None:
    c, client = cluster
    (tmp_path / "slow_plugins.py").write_text(SLOW_PLUGIN)
    sys.path.insert(0, str(tmp_path))
    killed: list[int] = []

    def killer() -> None:  # kill the worker process that runs a row, once
        deadline = time.time() + 60
        while time.time() < deadline and not killed:
            busy = [w for w, keys in client.processing().items() if keys]
            if busy:
                time.sleep(1.0)  # mid-row
                pid = client.run(os.getpid, workers=[busy[0]])[busy[0]]
                os.kill(pid, signal.SIGKILL)
                killed.append(pid)
            time.sleep(0.1)

    th = threading.Thread(target=killer)
    th.start()
    try:
        summary = run(RunConfig(out=tmp_path / "out", executor="dask",
                                scheduler=c.scheduler_address,
                                algorithms=["slow_plugins:Slow"],
                                datasets=["thesis_step", "sine_2hz"], report=False,
                                progress=False, timeseries="none"))
    finally:
        th.join()
        sys.path.remove(str(tmp_path))
    assert killed, "no worker was killed"
    res = read_results(tmp_path / "out")
    assert len(res) == 2 and set(res["status"]) == {"ok"}  # retried elsewhere, once each
    assert summary.exit_code == 0


def test_a_worker_that_dies_twice_records_the_row_as_error(tmp_path) -> None:
    (tmp_path / "slow_plugins.py").write_text(SLOW_PLUGIN)
    proc = _cli("run", "--algorithms", "lqr,slow_plugins:KillsItsWorker", "--datasets",
                "thesis_step", "--out", str(tmp_path / "out"), "--no-report", "--executor",
                "dask", "--dask-workers", "2", cwd=tmp_path)
    assert proc.returncode == 1, proc.stderr
    res = read_results(tmp_path / "out").set_index("algorithm")
    assert res.loc["lqr", "status"] == "ok"
    row = res.loc["slow_plugins:KillsItsWorker"]
    assert row["status"] == "error" and "died" in row["message"]


def test_the_row_budget_holds_on_dask(tmp_path) -> None:
    (tmp_path / "slow_plugins.py").write_text(SLOW_PLUGIN)
    t0 = time.perf_counter()
    proc = _cli("run", "--algorithms", "lqr,slow_plugins:Hangs", "--datasets", "thesis_step",
                "--out", str(tmp_path / "out"), "--no-report", "--executor", "dask",
                "--dask-workers", "2", "--budget-s", "3", cwd=tmp_path)
    assert time.perf_counter() - t0 < 90
    assert proc.returncode == 1, proc.stderr
    res = read_results(tmp_path / "out").set_index("algorithm")
    assert res.loc["slow_plugins:Hangs", "status"] == "timeout"
    assert res.loc["lqr", "status"] == "ok"


def test_a_scheduler_that_does_not_answer_is_exit_2(tmp_path) -> None:
    proc = _cli("run", "--algorithms", "lqr", "--datasets", "thesis_step", "--out",
                str(tmp_path / "out"), "--executor", "dask", "--scheduler",
                "tcp://127.0.0.1:9")
    assert proc.returncode == 2 and "Traceback" not in proc.stderr, proc.stderr
    assert "does not answer" in proc.stderr or "cannot connect" in proc.stderr
    assert not (tmp_path / "out" / "results.csv").exists()


def test_a_plugin_the_workers_cannot_import_is_exit_2_before_any_row(tmp_path) -> None:
    (tmp_path / "parent_only.py").write_text(
        "import multiprocessing\n"
        "from cueing_bench import CueingAlgorithm\n"
        "if multiprocessing.parent_process() is not None:  # a dask worker process\n"
        "    raise ImportError('this module refuses dask workers')\n"
        "class Zero(CueingAlgorithm):\n"
        "    def step(self, demand, future=None):\n"
        "        return 0.0\n")
    proc = _cli("run", "--algorithms", "lqr,parent_only:Zero", "--datasets", "thesis_step",
                "--out", str(tmp_path / "out"), "--executor", "dask", "--dask-workers", "2",
                cwd=tmp_path)
    assert proc.returncode == 2, proc.stderr
    assert "parent_only" in proc.stderr and "Traceback" not in proc.stderr
    assert not Path(tmp_path / "out" / "results.csv").exists()
