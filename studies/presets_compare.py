#!/usr/bin/env python3
"""Every default algorithm under two or more problem configurations, paired per dataset
(issue 23: the drive's shaping on and off at 1 kHz; the host presets against a clean
100 Hz).

Each configuration is a preset with optional overrides, written ``preset`` or
``preset:key=value,key=value`` (``realtime:drive_shaping=false``). For each algorithm and
configuration: the SGM of ``cue_nrmse`` (and of ``sensed_nrmse``) over the datasets, the
number of rows that are not ok, and the paired ratio ``SGM(config) / SGM(first config)``
with a 95 % percentile bootstrap over datasets (stratified by manoeuvre class). One
closed loop per (algorithm, configuration, dataset), ``cueing_bench.simulate`` and
``metrics.score`` as the harness scores a row.

Usage::

    python studies/presets_compare.py --configs realtime,realtime:drive_shaping=false \\
        --datasets v1 --out reports/studies/drive_shaping.md
    python studies/presets_compare.py --configs flight,host60,host50 --datasets v2-flights \\
        --out reports/studies/host_presets.md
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
from cueing_bench.report.leaderboard import SHIFT
from cueing_bench.runs.runner import parse_value
from cueing_bench.scoring.stats import (
    BOOTSTRAP_RESAMPLES,
    BOOTSTRAP_SEED,
    paired_sgm_ratio,
)
from cueing_bench.sim.algorithm_registry import available_algorithms, get_algorithm

ALGORITHMS = ("none", "classical", "lqr", "lqr[open_loop]", "mpc_unconstrained", "mpc_daqp")


def _config(text: str) -> tuple[str, dict[str, Any]]:
    preset, _, rest = text.partition(":")
    overrides = {}
    for item in filter(None, rest.split(",")):
        key, _, value = item.partition("=")
        overrides[key] = parse_value(value)
    return preset, overrides


def _one(label: str, config: str, dataset: str) -> dict[str, Any]:
    name, _, variant = label.partition("[")
    preset, overrides = _config(config)
    problem = CueingProblem.from_preset(preset, **overrides)
    cls = get_algorithm(name)
    params = dict(cls.variants.get(variant.rstrip("]"), {})) if variant else {}
    ds = load_dataset(dataset)
    try:
        _, row = scored_closed_loop(problem, cls(problem, **params), ds)
        ok = True
    except CueingBenchError:
        row, ok = {"cue_nrmse": np.nan, "sensed_nrmse": np.nan, "nothing_to_cue": 0}, False
    return {"label": label, "config": config, "dataset": dataset, "ok": ok,
            "cue": float(row["cue_nrmse"]), "sensed": float(row["sensed_nrmse"]),
            "idle": bool(row.get("nothing_to_cue", 0))}


def _sgm(x: np.ndarray) -> float:
    return float(np.exp(np.mean(np.log(x + SHIFT))) - SHIFT)


def _every_builtin() -> list[str]:
    """Every built-in algorithm and its declared variants (``--algorithms all``)."""
    out = []
    for spec in available_algorithms():
        if spec.builtin:
            out.append(spec.name)
            out += [f"{spec.name}[{v}]" for v in get_algorithm(spec.name).variants]
    return out


def _ratio_ci(a: np.ndarray, b: np.ndarray, strata: list[str]) -> tuple[float, float, float]:
    return paired_sgm_ratio(a, b, shift=SHIFT, resamples=BOOTSTRAP_RESAMPLES,
                            seed=BOOTSTRAP_SEED, strata=strata)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--configs", required=True, help="comma-separated configurations; the "
                    "first is the reference (overrides after ':' separated by ';')")
    ap.add_argument("--datasets", default="v1", help="v1, v2, v2-flights or names")
    ap.add_argument("--algorithms", default=",".join(ALGORITHMS),
                    help="comma-separated rows, or all (every built-in and its variants)")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args(argv)
    configs = [c.replace(";", ",") for c in args.configs.split(",") if c]
    if args.datasets in ("v1", "v2"):
        infos = builtin_datasets(suite=args.datasets)
    elif args.datasets == "v2-flights":
        infos = [d for d in builtin_datasets(suite="v2") if d.group == "flight"]
    else:
        wanted = args.datasets.split(",")
        infos = [d for d in builtin_datasets() if d.name in wanted]
    names = [d.name for d in infos]
    klass = {d.name: d.klass for d in infos}
    labels = ([a for a in args.algorithms.split(",") if a] if args.algorithms != "all"
              else _every_builtin())
    tasks = [(lb, c, d) for lb in labels for c in configs for d in names]
    rows, elapsed = run_tasks(_one, tasks, args.jobs)
    by = {(r["label"], r["config"], r["dataset"]): r for r in rows}
    # datasets with something to cue under the reference configuration's none
    cued = [d for d in names if not by.get(("none", configs[0], d), {"idle": False})["idle"]]
    default_rows = args.algorithms == ",".join(ALGORITHMS)
    which = ("every default algorithm" if default_rows else "every built-in algorithm"
             if args.algorithms == "all" else "the named algorithms")
    opt = "" if default_rows else f" --algorithms {args.algorithms}"
    lines = [f"# {' vs '.join(configs)}: {which}, paired per dataset", "",
             f"Command: `python studies/presets_compare.py --configs {args.configs} "
             f"--datasets {args.datasets}{opt} --out {args.out}` ({elapsed:.0f} s, "
             f"{args.jobs} processes). Datasets: {len(cued)} of {len(names)} with something "
             f"to cue. Ratio: SGM(config) / SGM({configs[0]}) of cue_nrmse, 95 % "
             f"percentile bootstrap over datasets within classes ({BOOTSTRAP_RESAMPLES} "
             "resamples); > 1: worse than the reference.", "",
             "| algorithm | config | SGM cue_nrmse | SGM sensed_nrmse | rows not ok | "
             f"ratio to {configs[0]} [95 % CI] |", "|---|---|---|---|---|---|"]
    for lb in labels:
        ref = np.array([by[(lb, configs[0], d)]["cue"] for d in cued])
        for c in configs:
            cue = np.array([by[(lb, c, d)]["cue"] for d in cued])
            sen = np.array([by[(lb, c, d)]["sensed"] for d in cued])
            bad = sum(not by[(lb, c, d)]["ok"] for d in names)
            finite = np.isfinite(cue) & np.isfinite(ref)
            ratio = ("-" if c == configs[0] or not finite.any() else
                     "{:.3f} [{:.3f}, {:.3f}]".format(*_ratio_ci(
                         cue[finite], ref[finite],
                         [klass[d] for d, f in zip(cued, finite, strict=True) if f])))
            lines.append(f"| {lb} | {c} | {_sgm(cue[np.isfinite(cue)]):.4f} | "
                         f"{_sgm(sen[np.isfinite(sen)]):.4f} | {bad} | {ratio} |")
    worst = sorted(((by[(lb, c, d)]["sensed"], lb, c, d) for lb in labels for c in configs
                    for d in names if np.isfinite(by[(lb, c, d)]["sensed"])), reverse=True)[:5]
    lines += ["", "Largest sensed_nrmse of any row: " + "; ".join(
        f"{lb} at {c} on {d}: {v:.3f}" for v, lb, c, d in worst) + "."]
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text("\n".join(lines) + "\n", encoding="utf-8")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
