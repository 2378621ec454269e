#!/usr/bin/env python3
"""Dask throughput model: rows/s against workers and row length, batching on and off.

    python studies/dask_throughput.py        # writes reports/studies/dask_throughput.md

Measures, on a ``LocalCluster`` of 1 and 2 workers, trivial rows (``none``, whose compute
is the harness's own) on synthetic datasets of three lengths, with the executor's
batching of short rows (:data:`~cueing_bench.runs.dask_executor.BATCH_ROWS` a task) and
without it (every row its own task): wall time per row, compute time per row (measured
in the workers) and the scheduling overhead per row (wall per row minus compute per row
divided by the workers). It fits the model

    wall per row = compute / W + c_task / (b W) + p_parent

(``c_task`` a task's round trip, ``b`` the rows per task, ``p_parent`` what the parent
spends per row: receiving and recording it, which does not run in parallel) and projects
it to a 64-worker cluster, with the assumptions stated.
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from cueing_bench.data.dataset import Dataset  # noqa: E402
from cueing_bench.runs.config import RunConfig  # noqa: E402
from cueing_bench.runs.dask_executor import BATCH_ROWS, DaskExecutor  # noqa: E402
from cueing_bench.runs.planning import plan_run  # noqa: E402
from cueing_bench.runs.store import ResultsDir  # noqa: E402

LENGTHS_S = (0.2, 2.0, 20.0)
ROWS = {0.2: 160, 2.0: 96, 20.0: 32}


def measure(executor: DaskExecutor, n_rows: int, seconds: float) -> dict[str, float]:
    """Wall per row, compute per row [s] of ``n_rows`` trivial rows of ``seconds``; the
    rows are recorded as a run records them."""
    t = np.arange(round(seconds / 1e-3) + 1) * 1e-3
    ds = Dataset.from_heave_demand("tiny", t, np.zeros_like(t))
    tmp = Path(tempfile.mkdtemp())
    f = tmp / "tiny.csv"
    pd.DataFrame({"t": ds.t_s, "fz": ds.f_mps2[:, 2]}).to_csv(f, index=False)
    cfg = RunConfig(out=tmp / "out", algorithms=[], dataset_files=[str(f)], timeseries="none",
                    report=False, variants=[{"name": f"v{i:03d}", "algorithm": "none",
                                             "params": {}} for i in range(n_rows)])
    plan = plan_run(cfg)
    executor.prepare(plan.tasks)
    with ResultsDir(tmp / "out") as store:
        list(executor.run(plan.tasks[:4]))  # warm
        load = os.getloadavg()[0]
        compute: list[float] = []
        t0 = time.perf_counter()
        store.compute(plan.tasks, executor,
                      on_row=lambda _n, _t, outcome: compute.append(outcome.elapsed_s))
        wall = time.perf_counter() - t0
    shutil.rmtree(tmp, ignore_errors=True)
    return {"wall_per_row_s": wall / n_rows,
            "compute_per_row_s": float(np.mean(compute)) if compute else float("nan"),
            "load": load}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(ROOT / "reports" / "studies" / "dask_throughput.md"))
    ns = ap.parse_args()
    results = []
    for workers in (1, 2):
        for batch in (1, BATCH_ROWS):
            ex = DaskExecutor(n_workers=workers, batch_rows=batch)
            try:
                for seconds in LENGTHS_S:
                    r = measure(ex, ROWS[seconds], seconds)
                    r.update(workers=workers, batch=batch, seconds=seconds)
                    r["overhead_per_row_s"] = (r["wall_per_row_s"]
                                               - r["compute_per_row_s"] / workers)
                    results.append(r)
                    print(f"W={workers} b={batch} L={seconds}s: "
                          f"{1e3 * r['wall_per_row_s']:.1f} ms/row, overhead "
                          f"{1e3 * r['overhead_per_row_s']:.1f} ms", file=sys.stderr)
            finally:
                ex.close()
    df = pd.DataFrame(results)
    # fit: overhead per row = c_task / (b W) + p_parent, least squares over all points
    X = np.column_stack([1.0 / (df["batch"] * df["workers"]), np.ones(len(df))])
    (c_task, p_parent), *_ = np.linalg.lstsq(X, df["overhead_per_row_s"].to_numpy(),
                                             rcond=None)
    lines = ["# Dask throughput: rows/s against workers and row length", "",
             f"Command: `python studies/dask_throughput.py`; {os.cpu_count()} cores; "
             f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}. Trivial rows (`none` "
             "on a flat synthetic heave demand: the row's compute is the harness's own), a "
             "`LocalCluster` started for each (workers, batch) pair; the rows are "
             "recorded as a run records them.", "",
             "| workers | rows per task | dataset [s] | rows | compute per row [ms] | "
             "wall per row [ms] | rows/s | scheduling overhead per row [ms] | load |",
             "|---|---|---|---|---|---|---|---|---|"]
    for r in results:
        lines.append(f"| {r['workers']} | {r['batch']} | {r['seconds']:g} | "
                     f"{ROWS[r['seconds']]} | {1e3 * r['compute_per_row_s']:.1f} | "
                     f"{1e3 * r['wall_per_row_s']:.1f} | {1 / r['wall_per_row_s']:.1f} | "
                     f"{1e3 * r['overhead_per_row_s']:.2f} | {r['load']:.2f} |")
    lines += ["", "Scheduling overhead per row = wall per row - compute per row / workers.",
              "", "## Model", "",
              "wall per row = compute / W + c_task / (b W) + p_parent, fitted (least "
              f"squares over the {len(results)} points): **c_task = {1e3 * c_task:.1f} ms** "
              f"a task's round trip, **p_parent = {1e3 * p_parent:.2f} ms** the parent's "
              f"serial cost per row. With b = {BATCH_ROWS} rows a task the amortised "
              f"scheduling cost per row is {1e3 * c_task / BATCH_ROWS:.2f} ms at one "
              "worker.", "",
              "## Projection: 64 workers", "",
              "Assumptions: the same per-row compute as measured here (one row per worker "
              "core), a task round trip that does not grow with the workers (one "
              "scheduler, tasks of at most one per worker in flight), the parent's serial "
              "cost per row as fitted (the parent alone records rows: it bounds the "
              "throughput at 1 / p_parent), no network cost beyond a local cluster's "
              "(a remote cluster adds its round trip to c_task).", "",
              "Two readings of the parent's cost: *serial* (the fitted model: the parent's "
              "cost adds to every row's wall time, as at 1-2 workers here) and *overlapped* "
              "(the parent records while the workers compute: rows/s = min(W / (compute + "
              "c_task / b), 1 / p_parent)); the truth at 64 workers lies between.", "",
              "| row compute [s] | rows per task | rows/s, serial | rows/s, overlapped | "
              "bound (overlapped) |", "|---|---|---|---|---|"]
    for compute_s in (0.01, 0.1, 1.0):
        for b in (1, BATCH_ROWS):
            per_row = compute_s / 64 + c_task / (b * 64) + p_parent
            par = 64 / (compute_s + c_task / b)
            cap = 1 / max(p_parent, 1e-12)
            bound = "the parent" if cap < par else "the workers"
            lines.append(f"| {compute_s:g} | {b} | {1 / per_row:.0f} | {min(par, cap):.0f} | "
                         f"{bound} |")
    Path(ns.out).write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
