#!/usr/bin/env python3
"""Every metric column is finite and meaningful on every dataset (issue "a score that sees
what the pilot feels", SPEC 12.2).

    python studies/metric_ranges.py [--run] [--out DIR] [--preset default] [FILE.csv ...]

With ``--run`` it first runs every built-in algorithm of the default run on every built-in
dataset (and on the given extra dataset files, e.g. fresh JSBSim trajectories) into
``--out`` (default ``reports/studies/metric_ranges_run``), then checks the ok rows of that
results directory: every ``*_frac`` column in [0, 1], every ``*_nrmse`` column finite and
at most 10 where it is not empty, and every empty cell of a quality column named in the
row's ``not_applicable``. Writes ``reports/studies/metric_ranges.md`` and exits 1 on a
violation.
"""

from __future__ import annotations

import argparse
import math
import subprocess
import sys
from pathlib import Path

import pandas as pd

ROOT = Path(__file__).resolve().parent.parent
NRMSE_MAX = 10.0


def check(results: pd.DataFrame) -> list[str]:
    """The violations of the ranges above, one line each."""
    from cueing_bench.scoring.metrics import QUALITY_COLUMNS, SEAT_COLUMNS

    ok = results[results["status"] == "ok"]
    bad = []
    for rec in ok.to_dict("records"):
        where = f"{rec['dataset']} / {rec['algorithm']}[{rec['variant']}]"
        na = str(rec.get("not_applicable") or "")
        for col in QUALITY_COLUMNS:
            v = rec[col]
            if pd.isna(v):
                step_col = col.startswith(("rise_", "overshoot_", "settling_", "cue_rise",
                                           "cue_over"))
                explained = (col in SEAT_COLUMNS or f"{col}:" in na
                             or (step_col and "step metrics" in na))
                if not explained:
                    bad.append(f"{where}: {col} is empty without a reason")
                continue
            if col.endswith("_frac") and not (0.0 <= v <= 1.0):
                bad.append(f"{where}: {col} = {v:.4g} outside [0, 1]")
            if "_nrmse" in col and not (math.isfinite(v) and v <= NRMSE_MAX):
                bad.append(f"{where}: {col} = {v:.4g} not finite or above {NRMSE_MAX:g}")
    return bad


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--run", action="store_true")
    ap.add_argument("--out", default=str(ROOT / "reports" / "studies" / "metric_ranges_run"))
    ap.add_argument("--preset", default="default")
    ap.add_argument("--jobs", default="2")
    ap.add_argument("files", nargs="*")
    args = ap.parse_args()
    if args.run:
        from cueing_bench.data.catalog import builtin_datasets

        names = [d.name for d in builtin_datasets()] + [str(Path(f).resolve())
                                                        for f in args.files]
        subprocess.run([sys.executable, "-m", "cueing_bench", "run", "--out", args.out,
                        "--preset", args.preset, "--datasets", ",".join(names),
                        "--timeseries", "none", "--no-report", "--jobs", args.jobs, "-q"],
                       check=False)
    from cueing_bench.results.table import read_results

    res = read_results(Path(args.out))
    bad = check(res)
    ok = res[res["status"] == "ok"]
    lines = ["# Metric ranges on every dataset", "",
             f"Command: `python studies/metric_ranges.py --run --preset {args.preset}"
             + "".join(f" {Path(f).name}" for f in args.files) + "`", "",
             f"{len(ok)} ok rows ({ok['dataset'].nunique()} datasets, "
             f"{ok['algorithm'].nunique()} algorithms; rows not ok: "
             f"{len(res) - len(ok)}). Rules: every `*_frac` in [0, 1], every `*_nrmse` "
             f"finite and at most {NRMSE_MAX:g}, every empty quality cell explained in "
             "`not_applicable`.", ""]
    if bad:
        lines += [f"**{len(bad)} violations:**", ""] + [f"- {b}" for b in bad]
    else:
        lines.append("No violation.")
    cols = [c for c in ok.columns if c.endswith("_frac") or "_nrmse" in c]
    lines += ["", "| column | min | max |", "|---|---|---|"]
    for c in cols:
        v = pd.to_numeric(ok[c], errors="coerce").dropna()
        if len(v):
            lines.append(f"| {c} | {v.min():.4g} | {v.max():.4g} |")
    md = ROOT / "reports" / "studies" / "metric_ranges.md"
    md.parent.mkdir(parents=True, exist_ok=True)
    md.write_text("\n".join(lines) + "\n", encoding="utf-8")
    print("\n".join(bad) or "no violation")
    print(f"wrote {md}")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
