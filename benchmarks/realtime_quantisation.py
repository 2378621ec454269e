#!/usr/bin/env python3
"""How much of the 1 kHz MPC's score is the disk quantisation (issue 15's 5 % rule).

    python benchmarks/realtime_quantisation.py

writes ``reports/benchmarks/realtime_quantisation.md``.

For every built-in dataset: ``sensed_nrmse`` of ``mpc_daqp`` (the same QP as every linear
MPC backend) and, as a peer with the same feedback, ``lqr``, at ``default`` (100 Hz) and
``realtime`` (1 kHz, 50 move blocks over 1 s), each with the plant's 0.1 deg disk
quantisation on (the presets) and off (``quantize=false``), plus the count of steps
whose QP was solved again without its contact rows (``contact_relaxed_count``) and of
solver failures. Scores only: no timing, so the machine's load does not matter.
"""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from algorithms.lqr import LQRWashout  # noqa: E402
from algorithms.mpc_daqp import MPCDaqp  # noqa: E402
from benchmark import CueingProblem, load_dataset, simulate  # noqa: E402
from benchmark.datasets import builtin_datasets  # noqa: E402
from benchmark.leaderboard import SHIFT  # noqa: E402
from benchmark.metrics import sensed_nrmse  # noqa: E402

CASES = [("default", True), ("default", False), ("realtime", True), ("realtime", False)]


def sgm(values: list[float]) -> float:
    """Shifted geometric mean (the leaderboard's aggregate)."""
    v = np.asarray(values, dtype=float)
    return float(np.exp(np.mean(np.log(v + SHIFT))) - SHIFT)


def main() -> None:
    t0 = time.perf_counter()
    names = [d.name for d in builtin_datasets()]
    problems = {(p, q): CueingProblem.from_preset(p, **({} if q else {"quantize": False}))
                for p, q in CASES}
    rows = []
    for name in names:
        ds = load_dataset(name)
        cells = {}
        for key, prob in problems.items():
            mpc = MPCDaqp(prob)
            df = simulate(prob, mpc, ds)
            lqr_df = simulate(prob, LQRWashout(prob), ds)
            cells[key] = (sensed_nrmse(df["sensed_error"], df["sensed_vehicle"]),
                          sensed_nrmse(lqr_df["sensed_error"], lqr_df["sensed_vehicle"]),
                          mpc.contact_relaxed_count, mpc.solver_failure_count)
        rows.append((name, cells))
        print(name, {f"{p}{'' if q else '-noq'}": round(c[0], 4)
                     for (p, q), c in cells.items()}, flush=True)
    L = ["# The 1 kHz MPC and the disk quantisation", "",
         f"Measured by `python benchmarks/realtime_quantisation.py` "
         f"({time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, "
         f"{time.perf_counter() - t0:.0f} s). `sensed_nrmse` of mpc_daqp (and of lqr with "
         f"the same feedback) at 100 Hz (`default`) and 1 kHz (`realtime`), with the 0.1 deg "
         f"disk quantisation (q) and without (no q). `ratio`: realtime / default of the "
         f"MPC (issue 15 asks for at most 1.05). `relaxed`: realtime steps solved again "
         f"without the contact rows; `fail`: solver failures at realtime.", "",
         "| dataset | mpc 100 Hz q | mpc 1 kHz q | ratio q | mpc 100 Hz no q | "
         "mpc 1 kHz no q | ratio no q | lqr 100 Hz q | lqr 1 kHz q | relaxed | fail |",
         "|---|---|---|---|---|---|---|---|---|---|---|"]
    agg: dict[str, list[float]] = {k: [] for k in ("dq", "rq", "dn", "rn", "ld", "lr")}
    n_ok_q = n_ok_n = 0
    for name, c in rows:
        dq, rq = c[("default", True)], c[("realtime", True)]
        dn, rn = c[("default", False)], c[("realtime", False)]
        vals = [dq[0], rq[0], dn[0], rn[0], dq[1], rq[1]]
        if any(math.isnan(v) for v in vals):
            continue
        for k, v in zip(agg, vals, strict=True):
            agg[k].append(v)
        n_ok_q += rq[0] <= 1.05 * dq[0]
        n_ok_n += rn[0] <= 1.05 * dn[0]
        L.append(f"| {name} | {dq[0]:.4f} | {rq[0]:.4f} | {rq[0] / dq[0]:.2f} | {dn[0]:.4f} | "
                 f"{rn[0]:.4f} | {rn[0] / dn[0]:.2f} | {dq[1]:.4f} | {rq[1]:.4f} | {rq[2]} | "
                 f"{rq[3]} |")
    s = {k: sgm(v) for k, v in agg.items()}
    n = len(agg["dq"])
    L.append(f"| **SGM ({n} datasets)** | {s['dq']:.4f} | {s['rq']:.4f} | "
             f"{s['rq'] / s['dq']:.2f} | {s['dn']:.4f} | {s['rn']:.4f} | "
             f"{s['rn'] / s['dn']:.2f} | {s['ld']:.4f} | {s['lr']:.4f} | | |")
    L += ["", f"Within 5 % of 100 Hz: {n_ok_q} of {n} datasets with quantisation, "
          f"{n_ok_n} of {n} without.", ""]
    out = ROOT / "reports" / "benchmarks" / "realtime_quantisation.md"
    out.write_text("\n".join(L), encoding="utf-8")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
