#!/usr/bin/env python3
"""Sweep throughput and scheduling overhead of the executors; the tune budget.

    python studies/sweep_scaling.py            # writes reports/studies/sweep_scaling.md
    python studies/sweep_scaling.py --tune     # also times the default-split tune

Measures, in one run on this machine:

1. a 40-point ``lqr`` sweep (Q x r1 grid) over 4 datasets on a Dask ``LocalCluster`` of 1
   and of 2 workers, and locally with ``--jobs 1`` and ``--jobs 2``: wall time and
   throughput (rows/s), the 2-worker / 1-worker ratio, and whether every quality column
   of the Dask table equals the local one bit for bit;
2. the scheduling overhead per row with a trivial algorithm (``none`` on a 0.2 s
   dataset): wall time per row minus the rows' own compute time (measured in the
   workers), for both executors;
3. with ``--tune``: ``cuebench tune examples/tune_default.toml`` (50 trials each for
   classical and lqr on the default split) with 2 workers, wall time.

The load average is recorded before each measurement; timings on a loaded machine are
flagged.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from cueing_bench.data.dataset import Dataset  # noqa: E402
from cueing_bench.results.table import read_results  # noqa: E402
from cueing_bench.runs.config import RunConfig  # noqa: E402
from cueing_bench.runs.store import ResultsDir  # noqa: E402
from cueing_bench.runs.sweep import SweepSpec, run_sweep  # noqa: E402
from cueing_bench.scoring.metrics import QUALITY_COLUMNS  # noqa: E402

DATASETS = ["thesis_step", "sine_2hz", "multisine", "jsbsim_c172_elevator_doublet"]
GRID = {"Q": [5.5e4, 2.2e5, 5.5e5, 1.1e6, 2.2e6, 5.5e6, 1.1e7, 2.2e7, 5.5e7, 1.1e8],
        "r1": [1.25e3, 6.25e3, 1.25e4, 6.25e4]}


def _load() -> float:
    return os.getloadavg()[0]


def sweep(out: Path, **run: object) -> tuple[float, float, pd.DataFrame]:
    """End-to-end wall [s], wall of the rows alone [s] and the results table."""
    data = {"out": str(out), "datasets": DATASETS, "timeseries": "none", **run,
            "sweep": [{"algorithm": "lqr", "grid": GRID}]}
    spec = SweepSpec.from_dict(data, "sweep_scaling")
    t0 = time.perf_counter()
    summary = run_sweep(spec, progress=False)
    wall = time.perf_counter() - t0
    assert summary.n_rows == 40 * len(DATASETS) and summary.n_failed == 0
    return wall, summary.rows_wall_s, read_results(out)


def overhead(executor: object, n_rows: int) -> tuple[float, float]:
    """Mean wall time per row and mean compute time per row [s] of trivial rows."""
    from cueing_bench.runs.planning import plan_run

    t = np.arange(201) * 1e-3
    ds = Dataset.from_heave_demand("tiny", t, np.zeros_like(t))
    tmp = Path(tempfile.mkdtemp())
    f = tmp / "tiny.csv"
    pd.DataFrame({"t": ds.t_s, "fz": ds.f_mps2[:, 2]}).to_csv(f, index=False)
    cfg = RunConfig(out=tmp / "out", algorithms=[], dataset_files=[str(f)], timeseries="none",
                    report=False, variants=[{"name": f"v{i:03d}", "algorithm": "none",
                                             "params": {}} for i in range(n_rows)])
    plan = plan_run(cfg)
    compute = []
    executor.prepare(plan.tasks)  # type: ignore[attr-defined]
    with ResultsDir(tmp / "out") as store:
        warm = list(executor.run(plan.tasks[:4]))  # type: ignore[attr-defined]
        del warm
        t0 = time.perf_counter()
        for _, outcome in executor.run(plan.tasks):  # type: ignore[attr-defined]
            compute.append(outcome.elapsed_s)
        wall = time.perf_counter() - t0
        del store
    shutil.rmtree(tmp, ignore_errors=True)
    return wall / n_rows, float(np.mean(compute))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tune", action="store_true", help="also time the default-split tune")
    ap.add_argument("--out", default=str(ROOT / "reports" / "studies" / "sweep_scaling.md"))
    ap.add_argument("--repeats", type=int, default=3,
                    help="runs of each sweep configuration (medians are reported)")
    args = ap.parse_args()
    work = Path(tempfile.mkdtemp(prefix="sweep_scaling_"))
    lines = ["# Sweep scaling, scheduling overhead and the tune budget", "",
             "Command: `python studies/sweep_scaling.py" + (" --tune" if args.tune else "")
             + f"`; machine: {os.cpu_count()} cores; "
             f"date {time.strftime('%Y-%m-%d %H:%M', time.gmtime())} UTC; "
             f"{args.repeats} runs of each configuration (interleaved), medians.", ""]
    configs = (("local, jobs 1", {"jobs": 1}), ("local, jobs 2", {"jobs": 2}),
               ("dask, 1 worker", {"executor": "dask", "dask_workers": 1}),
               ("dask, 2 workers", {"executor": "dask", "dask_workers": 2}))
    walls: dict[str, list[float]] = {lb: [] for lb, _ in configs}
    row_walls: dict[str, list[float]] = {lb: [] for lb, _ in configs}
    loads: dict[str, list[float]] = {lb: [] for lb, _ in configs}
    tables: dict[str, pd.DataFrame] = {}
    n_rows = 40 * len(DATASETS)
    for rep in range(args.repeats):  # interleaved: a change of load hits every one
        for label, run in configs:
            loads[label].append(_load())
            out = work / f"{label.replace(' ', '_').replace(',', '')}_{rep}"
            wall, rows_wall, table = sweep(out, **run)
            tables.setdefault(label, table)
            walls[label].append(wall)
            row_walls[label].append(rows_wall)
            print(f"{label} (run {rep + 1}): {wall:.1f} s end to end, rows {rows_wall:.1f} s, "
                  f"{n_rows / rows_wall:.2f} rows/s (load {loads[label][-1]:.2f})")
            shutil.rmtree(out, ignore_errors=True)
    med = {lb: (float(np.median(walls[lb])), float(np.median(row_walls[lb]))) for lb in walls}
    key = ["dataset", "algorithm", "variant", "problem_hash"]

    def same(a: pd.DataFrame, b: pd.DataFrame) -> bool:
        a = a.sort_values(key).reset_index(drop=True)
        b = b.sort_values(key).reset_index(drop=True)
        return all(a[c].equals(b[c]) for c in QUALITY_COLUMNS)

    identical = same(tables["local, jobs 1"], tables["dask, 2 workers"]) and same(
        tables["local, jobs 1"], tables["dask, 1 worker"])

    def ratio(fast: str, slow: str, i: int) -> float:
        return med[slow][i] / med[fast][i]

    lines += [f"## 40-point lqr sweep over 4 datasets ({n_rows} rows)", "",
              "| executor | end-to-end wall [s] | rows wall [s] | row throughput [rows/s] "
              "(min-max) | load average before each run |", "|---|---|---|---|---|"]
    for lb in walls:
        lo, hi = n_rows / max(row_walls[lb]), n_rows / min(row_walls[lb])
        lines.append(f"| {lb} | {med[lb][0]:.1f} | {med[lb][1]:.2f} | "
                     f"{n_rows / med[lb][1]:.2f} ({lo:.2f}-{hi:.2f}) | "
                     f"{', '.join(f'{x:.2f}' for x in loads[lb])} |")
    lines += ["",
              "*Rows wall* runs from the first row sent to the last row saved "
              "(`SweepSummary.rows_wall_s`); *end to end* adds planning, starting the "
              "executor (a `LocalCluster` takes about 1.5 s), the sweep report's figures "
              "and closing: 4-6 s that do not depend on the number of workers.", "",
              f"- Dask 2 workers / 1 worker, row throughput: "
              f"**{ratio('dask, 2 workers', 'dask, 1 worker', 1):.2f}x** (target >= 1.7x); "
              f"end to end {ratio('dask, 2 workers', 'dask, 1 worker', 0):.2f}x.",
              f"- Local jobs 2 / jobs 1, row throughput: "
              f"{ratio('local, jobs 2', 'local, jobs 1', 1):.2f}x; end to end "
              f"{ratio('local, jobs 2', 'local, jobs 1', 0):.2f}x.",
              f"- Dask 2 workers / local jobs 2, row throughput: "
              f"{ratio('dask, 2 workers', 'local, jobs 2', 1):.2f}x.",
              f"- Every quality column of the Dask tables equals the local table bit for bit: "
              f"**{'yes' if identical else 'NO'}**.", ""]
    from cueing_bench.runs.dask_executor import DaskExecutor
    from cueing_bench.runs.executor import LocalExecutor

    lines += ["## Scheduling overhead per row (trivial algorithm `none`, 0.2 s dataset)", "",
              "| executor | wall per row [ms] | compute per row [ms] | overhead [ms] |",
              "|---|---|---|---|"]
    for label, ex in (("local, jobs 1", LocalExecutor(jobs=1)),
                      ("dask, 2 workers", DaskExecutor(n_workers=2))):
        try:
            per_row, comp = overhead(ex, 200)
        finally:
            ex.close()
        over = per_row - comp / (2 if "2" in label else 1)
        lines.append(f"| {label} | {1e3 * per_row:.1f} | {1e3 * comp:.1f} | {1e3 * over:.1f} |")
        print(f"overhead {label}: {1e3 * over:.1f} ms per row")
    lines += ["", "Target: under 50 ms per row. Overhead = wall time per row minus the rows' own "
              "compute time (divided by the workers that run in parallel).", ""]
    if args.tune:
        out = work / "tune"
        load = _load()
        t0 = time.perf_counter()
        proc = subprocess.run([sys.executable, "-m", "cueing_bench", "tune",
                               str(ROOT / "examples" / "tune_default.toml"), "--out", str(out),
                               "--jobs", "2", "-q"], capture_output=True, text=True)
        wall = time.perf_counter() - t0
        lines += ["## Tune budget", "",
                  f"`cuebench tune examples/tune_default.toml --jobs 2` (50 trials each for "
                  f"classical and lqr on the default split): **{wall / 60:.1f} min** "
                  f"(target under 15 min; load average before {load:.2f}; exit "
                  f"{proc.returncode}).", "", "```", proc.stdout.strip(), "```", ""]
        if (out / "tune.md").exists():
            lines += ["Held-out table (from `tune.md`):", "",
                      *(out / "tune.md").read_text().splitlines()[4:], ""]
        print(f"tune: {wall / 60:.1f} min")
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text("\n".join(lines) + "\n")
    shutil.rmtree(work, ignore_errors=True)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
