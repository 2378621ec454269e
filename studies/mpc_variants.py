#!/usr/bin/env python3
"""Cueing quality of the MPC design options against the LQR, on every built-in dataset.

One closed loop (``cueing_bench.simulate``, preset ``default``) per (variant, dataset):

- ``lqr``: the optimal washout with the measured feedback and a clip (the simpler
  baseline with the same information), and ``mpc_unconstrained``, the MPC's own
  unconstrained twin;
- ``mpc_daqp``: the default (feedback on, contact rows on, the drive's shaping on);
- ``mpc_daqp contact=False``: no contact rows (the plan may count on negative forces);
- ``mpc_daqp feedback=False``: the internal model assumes its plan was executed;
- ``mpc_daqp, drive_shaping=false``: the drive rounds each command to the nearest level
  (the problem key of SPEC 12.5; before it the MPC's own ``drive_target=False``);
- the same MPC with the quantisation off (``quantize=false`` for the problem): what the
  quantum costs;
- ``mpc_casadi_nl``: the nonlinear MPC (real-time iteration).

Reported: ``sensed_nrmse`` per variant, the ratio to the LQR, command violations, solver
failures and the median / p99 of ``step()`` [us] (two processes share the two cores, so
times here are for comparison within the table only; ``studies/mpc_step.py`` is the
timing benchmark). Writes ``reports/studies/mpc_variants.md``.

Usage::

    python studies/mpc_variants.py            # about 15 minutes on 2 cores
    python studies/mpc_variants.py --jobs 1   # one process
"""

from __future__ import annotations

import argparse
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np
from cueing_bench import CueingProblem, load_dataset, simulate
from cueing_bench.data.catalog import builtin_datasets
from cueing_bench.results.provenance import machine_info
from cueing_bench.scoring.functions import sensed_nrmse
from cueing_bench.sim.algorithm_registry import get_algorithm

ROOT = Path(__file__).resolve().parent.parent

#: label -> (registered algorithm, parameters, problem overrides)
VARIANTS: dict[str, tuple[str, dict[str, Any], dict[str, Any]]] = {
    "lqr": ("lqr", {}, {}),
    "mpc_unconstrained": ("mpc_unconstrained", {}, {}),
    "mpc_daqp": ("mpc_daqp", {}, {}),
    "mpc_daqp contact=False": ("mpc_daqp", {"contact": False}, {}),
    "mpc_daqp feedback=False": ("mpc_daqp", {"feedback": False}, {}),
    "mpc_daqp, drive_shaping=false": ("mpc_daqp", {}, {"drive_shaping": False}),
    "lqr, no quantum": ("lqr", {}, {"quantize": False}),
    "mpc_daqp, no quantum": ("mpc_daqp", {}, {"quantize": False}),
    "mpc_casadi_nl": ("mpc_casadi_nl", {}, {}),
}


def _run(label: str, dataset: str) -> dict[str, Any]:
    name, params, overrides = VARIANTS[label]
    problem = CueingProblem.from_preset("default", **overrides)
    algo = get_algorithm(name)(problem, **params)
    df = simulate(problem, algo, load_dataset(dataset))
    us = df.attrs["step_time_ns"] / 1e3
    return {"variant": label, "dataset": dataset,
            "nrmse": sensed_nrmse(df["sensed_error"], df["sensed_vehicle"]),
            "violations": int(df.attrs["command_violation_count"]),
            "failures": int(df.attrs["solver_failure_count"]),
            "median_us": float(np.median(us)), "p99_us": float(np.percentile(us, 99))}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--jobs", type=int, default=2, help="worker processes (default 2)")
    parser.add_argument("--out", type=Path,
                        default=ROOT / "reports" / "studies" / "mpc_variants.md")
    args = parser.parse_args()
    datasets = [d.name for d in builtin_datasets()]  # also those outside the default run
    tasks = [(label, ds) for ds in datasets for label in VARIANTS]
    t0 = time.perf_counter()
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        futures = [pool.submit(_run, *task) for task in tasks]
        results = []
        for i, fut in enumerate(futures, start=1):
            results.append(fut.result())
            r = results[-1]
            print(f"[{i:3d}/{len(tasks)}] {r['dataset']:30s} {r['variant']:30s} "
                  f"nrmse {r['nrmse']:.4f}  failures {r['failures']}", flush=True)
    wall_s = time.perf_counter() - t0
    by = {(r["dataset"], r["variant"]): r for r in results}
    mach = machine_info()
    labels = list(VARIANTS)
    lines = [
        "# MPC design options vs the LQR (sensed_nrmse, preset `default`)", "",
        "Rerun with: `python studies/mpc_variants.py`.", "",
        f"Measured by `python studies/mpc_variants.py` on {mach.get('cpu', '?')}, "
        f"Python {mach.get('python', '?')}, {mach.get('date', '?')}, "
        f"{wall_s:.0f} s wall time.", "",
        "Each cell: sensed_nrmse (ratio to lqr of the same problem: the no-quantum columns "
        "are compared with `lqr, no quantum`). `v` command violations, `f` solver "
        "failures (shown when non-zero).", "",
        "| dataset | " + " | ".join(labels) + " |",
        "|---|" + "---|" * len(labels),
    ]
    for ds in datasets:
        cells = []
        for label in labels:
            r = by[(ds, label)]
            ref_label = "lqr, no quantum" if "no quantum" in label else "lqr"
            ref = by[(ds, ref_label)]["nrmse"]
            cell = f"{r['nrmse']:.4f}" + ("" if label == ref_label
                                          else f" ({r['nrmse'] / ref:.2f})")
            extra = [f"v{r['violations']}" if r["violations"] else "",
                     f"f{r['failures']}" if r["failures"] else ""]
            cells.append(" ".join([cell, *[e for e in extra if e]]))
        lines.append(f"| {ds} | " + " | ".join(cells) + " |")
    lines += ["", "## step() time [us]: the largest per-dataset median and p99", "",
              "| variant | worst median | worst p99 | total solver failures |",
              "|---|---|---|---|"]
    for label in labels:
        rs = [by[(ds, label)] for ds in datasets]
        lines.append(f"| {label} | {max(r['median_us'] for r in rs):.0f} | "
                     f"{max(r['p99_us'] for r in rs):.0f} | "
                     f"{sum(r['failures'] for r in rs)} |")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text("\n".join(lines) + "\n", encoding="utf-8")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
