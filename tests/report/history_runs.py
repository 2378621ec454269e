"""Three small results directories of 'different commits' for the history and site tests:
one real run (none, lqr on two datasets), copied, its metadata edited and its headline
column perturbed so the leaderboards differ."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pandas as pd
from cueing_bench.report.leaderboard import build_leaderboard
from cueing_bench.runs.runner import RunConfig, run

#: (name, suite_version, code_version, commit, dirty, date, lqr cue_nrmse factor)
RUNS = (
    ("r1", "0.2.0", "0.2.0+aaaaaaa", "a" * 40, False, "2026-01-05T10:00:00+00:00", 1.0),
    ("r2", "0.2.1", "0.2.1+bbbbbbb", "b" * 40, True, "2026-02-05T10:00:00+01:00", 1.6),
    ("r3", "0.3.0", "0.3.0", "c" * 40, False, "2026-03-05T10:00:00+00:00", 0.7),
)


def make_runs(root: Path) -> dict[str, Path]:
    """The three results directories under ``root``, each with its leaderboard.json."""
    base = root / "base"
    run(RunConfig(out=base, algorithms=["none", "lqr"], datasets=["thesis_step", "sine_2hz"],
                  timeseries="none", progress=False, report=False))
    out = {}
    for name, suite, code, commit, dirty, date, factor in RUNS:
        d = root / name
        shutil.copytree(base, d)
        meta = json.loads((d / "results.meta.json").read_text())
        meta.update(suite_version=suite, code_version=code,
                    git={"commit": commit, "dirty": dirty})
        meta["machine"]["date"] = date
        (d / "results.meta.json").write_text(json.dumps(meta, indent=2))
        rows = pd.read_csv(d / "results.csv")
        lqr = rows["algorithm"] == "lqr"
        rows.loc[lqr, "cue_nrmse"] *= factor
        rows.to_csv(d / "results.csv", index=False)
        build_leaderboard(d)
        out[name] = d
    return out
