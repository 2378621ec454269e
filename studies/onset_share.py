"""How much of each dataset's sensed vehicle energy falls in its first second (SPEC 12.1).

With the flight in progress at t = 0 (perception at steady state for the first sample's
force), no record should open with a step: the share of the vehicle's sensed energy
(the integral of y_a^2) in [0, 1 s) must be at most max(2 / T, twice the median share of
the record's 1-s windows). Prints one line per dataset and writes
``reports/studies/onset_share.md``; exits 1 when a dataset breaks the rule.

Usage: ``python studies/onset_share.py [--preset default] [--datasets a,b,...]
[FILE.csv ...]``
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from cueing_bench.data.catalog import builtin_datasets, load_dataset, trim
from cueing_bench.data.onset import onset_share
from cueing_bench.model.problem import CueingProblem


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--preset", default="default")
    ap.add_argument("--datasets", default="", help="comma-separated names (default: all "
                    "built-in datasets)")
    ap.add_argument("files", nargs="*", help="extra dataset files (e.g. fresh JSBSim runs)")
    ap.add_argument("--out", default="reports/studies/onset_share.md")
    ap.add_argument("--find-trim", action="store_true", help="for a dataset that breaks "
                    "the rule, print the smallest trim_s (0.5 s steps, up to 10 s) that "
                    "satisfies it: the manifest's trim rule")
    args = ap.parse_args(argv)
    problem = CueingProblem.from_preset(args.preset)
    names = ([n for n in args.datasets.split(",") if n] or
             [i.name for i in builtin_datasets()]) + list(args.files)
    lines = [f"# Share of the sensed vehicle energy in the first second (preset "
             f"{args.preset})", "", "Command: `python studies/onset_share.py"
             + (f" --preset {args.preset}" if args.preset != "default" else "")
             + "".join(f" {f}" for f in args.files) + "`", "",
             "| dataset | T [s] | share [0, 1 s) | bound | holds |", "|---|---|---|---|---|"]
    bad = 0
    for name in names:
        ds = load_dataset(name)
        share, bound, duration = onset_share(problem, ds)
        if share > bound and args.find_trim:
            for k in range(1, 21):
                s2, b2, _ = onset_share(problem, trim(ds, 0.5 * k, name))
                if s2 <= b2:
                    print(f"{name}: trim_s = {0.5 * k:g} (share {s2:.4f} <= {b2:.4f})")
                    break
        ok = share <= bound
        bad += not ok
        label = Path(name).name.split(".")[0] if Path(name).exists() else name
        lines.append(f"| {label} | {duration:.1f} | {share:.4f} | {bound:.4f} | "
                     f"{'yes' if ok else 'NO'} |")
        print(f"{label:40s} T={duration:8.1f} share={share:.4f} bound={bound:.4f} "
              f"{'ok' if ok else 'BROKEN'}")
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
