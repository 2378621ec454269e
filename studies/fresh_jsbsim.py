#!/usr/bin/env python3
"""Fresh JSBSim trajectories for checking claims outside the built-in set.

    python studies/fresh_jsbsim.py --out /tmp/fresh

Runs shipped JSBSim scripts that no built-in dataset uses (or other windows of those
that one does) through ``datasets/generate_jsbsim.py``'s recorder and writes one CSV per
case; a case whose script fails to load or leaves fewer than 10 s is skipped with a line.
The studies take the files as extra datasets (``studies/onset_share.py FILES``,
``studies/metric_ranges.py --run FILES``).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "datasets"))

from generate_jsbsim import Case, write_case  # noqa: E402

FRESH = (
    Case("fresh_b747_script1", "B747", "B747_script1.xml", False, 5.0, 65.0,
         "after the script's trim", "Boeing 747 script 1"),
    Case("fresh_l410", "L410", "L410.xml", False, 5.0, 65.0, "after the script's trim",
         "Let L-410 script"),
    Case("fresh_c1722", "c172x", "c1722.xml", False, 5.0, 65.0, "after the script's trim",
         "Cessna 172 script 2"),
    Case("fresh_c172_cross_wind", "c172x", "c172_cross_wind.xml", False, 5.0, 65.0,
         "after the script's trim", "Cessna 172 in a cross wind"),
    Case("fresh_f16_test", "f16", "f16_test.xml", False, 5.0, 65.0,
         "after the script's trim", "F-16 test script"),
    Case("fresh_c3101", "c310", "c3101.xml", False, 20.0, 120.0, "after take-off",
         "Cessna 310 script 1"),
    Case("fresh_c172_takeoff_late", "c172x", "c1723.xml", False, 200.0, 320.0,
         "a later window of c1723 than the built-in take-off", "Cessna 172 climb-out"),
    Case("fresh_p51d_tail_wind", "p51d", "p51d_tail_wind.xml", False, 5.0, 65.0,
         "after the script's trim", "P-51D in a tail wind"),
)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("/tmp/cuebench_fresh"))
    args = ap.parse_args()
    n = 0
    for case in FRESH:
        try:
            path = write_case(case, args.out)
        except Exception as exc:  # a shipped script that does not run here
            print(f"skipped {case.name}: {type(exc).__name__}: {exc}")
            continue
        lines = sum(1 for ln in path.read_text().splitlines() if ln and ln[0].isdigit())
        if lines < 100:
            path.unlink()
            print(f"skipped {case.name}: only {lines} samples in the window")
            continue
        n += 1
        print(f"wrote {path} ({lines} samples)")
    return 0 if n else 1


if __name__ == "__main__":
    sys.exit(main())
