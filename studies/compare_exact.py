"""Value-for-value comparison of two results directories (every column but timing).

``cuebench compare`` gates with tolerances; a change that must not move any score (a
refactoring, a new layout) is checked to the last digit instead: the two ``results.csv``
are read as text and every column except the timing ones, ``code_hash``, ``code_version``
and ``message`` is compared row by row (rows keyed by dataset, algorithm, variant,
preset).

Usage::

    python studies/compare_exact.py BASELINE_DIR CURRENT_DIR [--ignore-algorithm NAME ...]

Exit 0 when the row sets and every compared value agree, 1 otherwise (the first 20
differences are printed).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from cueing_bench.scoring.metrics import TIMING_COLUMNS  # noqa: E402

KEY = ["dataset", "algorithm", "variant", "preset"]
#: Columns that differ by design between two runs of the same rows.
SKIP = {*TIMING_COLUMNS, "timing_repeats", "step_time_median_spread_us",
        "step_time_p99_spread_us", "load_avg_before", "load_avg_after", "loaded",
        "code_version", "code_hash", "message"}


def read(directory: Path, ignore: set[str]) -> pd.DataFrame:
    frame = pd.read_csv(directory / "results.csv", dtype=str, keep_default_na=False)
    return frame[~frame["algorithm"].isin(ignore)].set_index(KEY).sort_index()


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("baseline", type=Path)
    ap.add_argument("current", type=Path)
    ap.add_argument("--ignore-algorithm", action="append", default=[],
                    help="leave this algorithm's rows out (e.g. a plugin installed on one side)")
    args = ap.parse_args()
    ignore = set(args.ignore_algorithm)
    a, b = read(args.baseline, ignore), read(args.current, ignore)
    cols = [c for c in a.columns if c not in SKIP and c in b.columns]
    print(f"rows {len(a)} vs {len(b)}; columns compared {len(cols)}")
    bad = False
    if set(a.index) != set(b.index):
        print("row sets differ:", sorted(set(a.index) ^ set(b.index))[:10])
        bad = True
    if set(a.columns) ^ set(b.columns):
        print("column sets differ:", sorted(set(a.columns) ^ set(b.columns)))
        bad = True
    common = a.index.intersection(b.index)
    n = 0
    for c in cols:
        diff = a.loc[common, c] != b.loc[common, c]
        for k in diff[diff].index:
            n += 1
            if n <= 20:
                print(f"  {k} {c}: {a.loc[k, c]} -> {b.loc[k, c]}")
    print(f"changed values: {n}")
    return 1 if bad or n else 0


if __name__ == "__main__":
    raise SystemExit(main())
