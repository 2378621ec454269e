"""Step-time A/B: the same rows run by two installations of the suite, interleaved.

Used to check that a change of the harness (not of an algorithm) leaves the timed step
alone: each round runs the rows once with the baseline installation and once with this
one, one worker, the same timing repeats, so that drifts of the machine's load hit both.
Reports the median over rounds of each algorithm's median and p99 step time and the ratio
this / baseline (quality columns must agree exactly; the script checks it).

Usage::

    python studies/step_time_ab.py --baseline-cuebench /path/to/old/venv/bin/cuebench \\
        --baseline-cwd /path/to/old/checkout [--rounds 2] [--out reports/studies/step_time_ab.md]

The baseline may be any earlier version (its command line must accept the same ``run``
options).
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from cueing_bench.results.provenance import machine_info  # noqa: E402
from cueing_bench.scoring.metrics import QUALITY_COLUMNS  # noqa: E402

ALGORITHMS = "classical,lqr,mpc_daqp,mpc_unconstrained,mpc_casadi_nl"
DATASETS = "step_8mps2,sine_1hz,jsbsim_737_rudder_kick,jsbsim_f16_pullup_pushover"
KEY = ["dataset", "algorithm", "variant", "preset"]


def run(cuebench: str, cwd: Path, out: Path, repeats: int) -> pd.DataFrame:
    """One run of the rows into ``out``; the results table."""
    cmd = [cuebench, "run", "--algorithms", ALGORITHMS, "--datasets", DATASETS, "--jobs", "1",
           "--timing-repeats", str(repeats), "--timeseries", "none", "--no-report", "--rerun",
           "-q", "--out", str(out)]
    subprocess.run(cmd, cwd=cwd, check=True, capture_output=True, text=True)
    return pd.read_csv(out / "results.csv").set_index(KEY).sort_index()


def as_text(out: Path) -> pd.DataFrame:
    """The results table as the file's text (values compared to the last digit)."""
    return (pd.read_csv(out / "results.csv", dtype=str, keep_default_na=False)
            .set_index(KEY).sort_index())


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--baseline-cuebench", required=True, help="the baseline's cuebench")
    ap.add_argument("--baseline-cwd", type=Path, required=True, help="its checkout")
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--repeats", type=int, default=3, help="timing repeats per row")
    ap.add_argument("--out", type=Path, default=ROOT / "reports" / "studies" / "step_time_ab.md")
    args = ap.parse_args()
    this = shutil.which("cuebench") or str(Path(sys.executable).parent / "cuebench")
    tmp = Path(tempfile.mkdtemp(prefix="step_time_ab_"))
    runs: dict[str, list[pd.DataFrame]] = {"baseline": [], "this": []}
    for i in range(args.rounds):
        runs["baseline"].append(run(args.baseline_cuebench, args.baseline_cwd,
                                    tmp / f"baseline_{i}", args.repeats))
        runs["this"].append(run(this, ROOT, tmp / f"this_{i}", args.repeats))
    a = runs["baseline"][0]
    ta, tb = as_text(tmp / "baseline_0"), as_text(tmp / "this_0")
    cols = [c for c in QUALITY_COLUMNS if c in ta.columns and c in tb.columns]
    same = ta.index.equals(tb.index) and bool((ta[cols] == tb[cols]).to_numpy().all())
    table = []
    for alg in sorted(a.index.get_level_values("algorithm").unique()):
        line = {"algorithm": alg}
        for tag in ("baseline", "this"):
            for col in ("step_time_median_us", "step_time_p99_us"):
                vals = [f.xs(alg, level="algorithm")[col].median() for f in runs[tag]]
                line[f"{tag} {col[10:-3]} [us]"] = float(pd.Series(vals).median())
        for col in ("median", "p99"):
            line[f"ratio {col}"] = line[f"this {col} [us]"] / line[f"baseline {col} [us]"]
        table.append(line)
    df = pd.DataFrame(table).set_index("algorithm")
    m = machine_info()
    lines = ["# Step-time A/B", "",
             f"Command: `python studies/step_time_ab.py --baseline-cuebench ... "
             f"--rounds {args.rounds} --repeats {args.repeats}`; machine: "
             f"{m.get('cpu', '?')}, {m.get('cores', '?')} cores.", "",
             f"Rows: {ALGORITHMS} x {DATASETS}, preset default, one worker, {args.repeats} "
             f"timing repeats, {args.rounds} interleaved rounds; each cell is the median "
             "over rounds of the median over datasets.", "",
             f"Quality columns identical in both: **{'yes' if same else 'NO'}**.", "",
             "| algorithm | " + " | ".join(df.columns) + " |",
             "|---|" + "---:|" * len(df.columns),
             *(f"| {alg} | " + " | ".join(f"{v:.3f}" for v in row) + " |"
               for alg, row in df.iterrows()), ""]
    args.out.write_text("\n".join(lines), encoding="utf-8")
    print("\n".join(lines))
    shutil.rmtree(tmp, ignore_errors=True)
    return 0 if same else 1


if __name__ == "__main__":
    raise SystemExit(main())
