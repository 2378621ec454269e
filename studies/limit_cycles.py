#!/usr/bin/env python3
"""Limit cycles at 1 kHz: every built-in dataset, the linear baselines with feedback.

Issue 23's criterion at ``realtime`` and ``flight_realtime``: no built-in linear baseline
with feedback, with its per-preset defaults (SPEC 12.6), falls into a limit cycle on any
built-in dataset, i.e. no ``sensed_nrmse`` above 1.5 where ``lqr[open_loop]`` is below 1,
and no sustained flap-velocity oscillation (:func:`cueing_bench.scoring.oscillation.
flap_oscillation`: one spectral line above 5 Hz holding half of theta_dot's power, with
an angle amplitude of at least 1 mrad, ten drive quanta, that the demand does not hold
itself: a 5 Hz sine asks for a 5 Hz flap). The
rows ``name[section5]`` run section 5's weights (the ``defaults`` without the preset's
table) to show the cycle the per-preset defaults remove; ``mpc_daqp`` is the constrained
reference. One closed loop per (row, preset, dataset) with ``cueing_bench.simulate`` and
``metrics.score`` as the harness scores a row.

Usage::

    python studies/limit_cycles.py --out reports/studies/limit_cycles.md
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

import numpy as np
from _closed_loop import run_tasks, scored_closed_loop
from cueing_bench import CueingProblem, load_dataset
from cueing_bench.data.catalog import builtin_datasets
from cueing_bench.errors import CueingBenchError
from cueing_bench.scoring.oscillation import (
    LIMIT_CYCLE_ABOVE_HZ,
    LIMIT_CYCLE_AMPLITUDE_RAD,
    LIMIT_CYCLE_SHARE,
    flap_oscillation,
)
from cueing_bench.sim.algorithm_registry import get_algorithm

#: The linear baselines with feedback, the open-loop reference, section 5's weights, the MPC.
ROWS = ("classical", "lqr", "lqr_aw", "mpc_unconstrained", "lqr[open_loop]", "lqr[section5]",
        "mpc_unconstrained[section5]", "mpc_daqp")
#: The rows the criterion applies to (built-in linear baselines with feedback, their defaults).
JUDGED = ("classical", "lqr", "lqr_aw", "mpc_unconstrained")
PRESETS = ("realtime", "flight_realtime")
#: sensed_nrmse above this where lqr[open_loop] is below OPEN_LOOP_BELOW: a limit cycle.
CYCLE_NRMSE = 1.5
OPEN_LOOP_BELOW = 1.0


def _params(label: str) -> tuple[str, dict[str, Any]]:
    name, _, variant = label.partition("[")
    variant = variant.rstrip("]")
    cls = get_algorithm(name)
    if variant == "section5":
        return name, dict(cls.defaults)  # given explicitly: the preset's table is bypassed
    return name, dict(cls.variants.get(variant, {})) if variant else {}


def _one(label: str, preset: str, dataset: str) -> dict[str, Any]:
    name, params = _params(label)
    problem = CueingProblem.from_preset(preset)
    ds = load_dataset(dataset)
    out: dict[str, Any] = {"label": label, "preset": preset, "dataset": dataset}
    try:
        frame, row = scored_closed_loop(problem, get_algorithm(name)(problem, **params), ds)
        osc = flap_oscillation(frame["theta_dot_radps"].to_numpy(), problem.sim_dt_s,
                               demand=frame["demand_mps2"].to_numpy())
    except CueingBenchError as exc:
        return {**out, "ok": False, "error": str(exc), "sensed": np.nan, "cue": np.nan,
                "share": np.nan, "peak_hz": np.nan, "amp": np.nan, "sustained": False}
    return {**out, "ok": True, "error": "", "sensed": float(row["sensed_nrmse"]),
            "cue": float(row["cue_nrmse"]), "share": osc.share, "peak_hz": osc.peak_hz,
            "amp": osc.amplitude_rad, "sustained": osc.sustained}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--datasets", default="all", help="all, or comma-separated names")
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args(argv)
    names = ([d.name for d in builtin_datasets()] if args.datasets == "all"
             else args.datasets.split(","))
    tasks = [(lb, p, d) for p in PRESETS for lb in ROWS for d in names]
    rows, elapsed = run_tasks(_one, tasks, args.jobs)
    by = {(r["label"], r["preset"], r["dataset"]): r for r in rows}
    lines = ["# Limit cycles at 1 kHz: the linear baselines with feedback", "",
             f"Command: `python studies/limit_cycles.py --out {args.out}` ({elapsed:.0f} s, "
             f"{args.jobs} processes, {len(names)} built-in datasets). A row is a *cycle* "
             f"when its sensed_nrmse exceeds {CYCLE_NRMSE} where lqr[open_loop] is below "
             f"{OPEN_LOOP_BELOW} (issue 23), or when one spectral line of theta_dot above "
             f"{LIMIT_CYCLE_ABOVE_HZ:g} Hz holds at least {LIMIT_CYCLE_SHARE:.0%} of its "
             f"power with an amplitude of at least {1e3 * LIMIT_CYCLE_AMPLITUDE_RAD:g} mrad "
             "that the demand does not hold (sustained; the drive's 0.1 mrad quantum "
             "dither is below it, a 5 Hz sine's flap is in its demand). `[section5]`: "
             "section 5's weights instead of the preset's defaults. Rows judged by the "
             "criterion: " + ", ".join(JUDGED) + ".", "",
             "| preset | row | rows | not ok | nrmse cycles | sustained | largest line share "
             "(amplitude mrad, peak Hz, dataset) | largest sensed_nrmse (dataset) |",
             "|---|---|---|---|---|---|---|---|"]
    failures = []
    for p in PRESETS:
        for lb in ROWS:
            mine = [by[(lb, p, d)] for d in names]
            bad = [r for r in mine if not r["ok"]]
            ok = [r for r in mine if r["ok"]]
            cyc = [r for r in ok if r["sensed"] > CYCLE_NRMSE
                   and by[("lqr[open_loop]", p, r["dataset"])]["sensed"] < OPEN_LOOP_BELOW]
            sus = [r for r in ok if r["sustained"]]
            top = max(ok, key=lambda r: r["share"])
            worst = max(ok, key=lambda r: r["sensed"])
            lines.append(f"| {p} | {lb} | {len(mine)} | {len(bad)} | {len(cyc)} | {len(sus)} |"
                         f" {top['share']:.2f} ({1e3 * top['amp']:.3f}, {top['peak_hz']:.0f} Hz, "
                         f"{top['dataset']}) | "
                         f"{worst['sensed']:.3f} ({worst['dataset']}) |")
            if lb in JUDGED and (bad or cyc or sus):
                failures.append(f"{lb} at {p}: {len(bad)} not ok, {len(cyc)} nrmse cycles "
                                f"({', '.join(r['dataset'] for r in cyc[:5])}), {len(sus)} "
                                "sustained")
    lines += ["", "**Criterion: " + ("holds** for every judged row at both presets." if not
                                      failures else "fails**: " + "; ".join(failures) + ".")]
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text("\n".join(lines) + "\n", encoding="utf-8")
    print("\n".join(lines))
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
