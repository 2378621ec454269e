#!/usr/bin/env python3
"""Where the MPC beats the best linear baseline on the v2 suite, per manoeuvre class, and
the measured cause of each loss (issue 23, item 5).

Reads a results directory of a v2 run (``cuebench run``: suite v2 at preset ``flight``)
and, for each manoeuvre class and for the headline (all flights with something to cue),
gives the paired ratio ``SGM(baseline) / SGM(mpc)`` of ``cue_nrmse`` with a 95 %
percentile bootstrap interval that resamples datasets within each class (the headline's
rule, SPEC 12.6): above 1 the MPC is better. The baseline is the linear algorithm with
the best headline SGM (``lqr``, ``lqr[open_loop]``, ``classical``, ``mpc_unconstrained``).
The cause of a class the MPC loses is measured by the same ratio on each pathway of the
headline, the onset (``sensed_nrmse``) and the sustained (``sustained_force_nrmse``): the
pathway whose ratio is below 1 is where it loses.

Usage::

    cuebench run --out reports/latest            # the default v2 run
    python studies/v2_classes.py reports/latest  # writes reports/studies/v2_classes.md
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
from cueing_bench.report.leaderboard import SHIFT
from cueing_bench.results.table import read_results, row_label
from cueing_bench.scoring.stats import (
    BOOTSTRAP_RESAMPLES,
    BOOTSTRAP_SEED,
    paired_sgm_ratio,
    shifted_geometric_mean,
)

ROOT = Path(__file__).resolve().parent.parent
LINEAR = ("lqr", "lqr[open_loop]", "classical", "mpc_unconstrained")
METRICS = ("cue_nrmse", "sensed_nrmse", "sustained_force_nrmse")


def paired_ratio(base: np.ndarray, mpc: np.ndarray, strata: list[str]
                 ) -> tuple[float, float, float]:
    """``SGM(base) / SGM(mpc)`` and its stratified percentile bootstrap interval."""
    return paired_sgm_ratio(base, mpc, shift=SHIFT, resamples=BOOTSTRAP_RESAMPLES,
                            seed=BOOTSTRAP_SEED, strata=strata)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("results", type=Path, help="results directory of a v2 run")
    ap.add_argument("--mpc", default="mpc_daqp")
    ap.add_argument("--out", type=Path, default=ROOT / "reports" / "studies" / "v2_classes.md")
    args = ap.parse_args(argv)
    res = read_results(args.results)
    res = res.assign(label=[row_label(a, v) for a, v in zip(res["algorithm"], res["variant"],
                                                             strict=True)])
    res = res[(res["status"] == "ok") & (res["suite"] == "v2")]
    if res.empty:
        print(f"{args.results}: no ok rows of suite v2", file=sys.stderr)
        return 2
    flights = res[(res["dataset_class"] != "synthetic") & (res["nothing_to_cue"] != 1)]
    wide = {m: flights.pivot_table(index="dataset", columns="label", values=m, aggfunc="first")
            for m in METRICS}
    cue = wide["cue_nrmse"].dropna(axis=0)
    klass = flights.groupby("dataset")["dataset_class"].first().reindex(cue.index)
    sgm = {lb: shifted_geometric_mean(cue[lb].to_numpy(), SHIFT) for lb in LINEAR if lb in cue}
    base = min(sgm, key=lambda k: sgm[k])
    preset = ", ".join(sorted(res["preset"].unique()))
    lines = [f"# v2 per class: {base} (best linear baseline) vs {args.mpc}", "",
             f"Data: suite v2, preset {preset}, the {len(cue)} flights with something to "
             f"cue (results `{args.results}`). Ratio = SGM({base}) / SGM({args.mpc}) of each "
             "metric, > 1: the MPC is better; 95 % percentile bootstrap within classes "
             f"({BOOTSTRAP_RESAMPLES} resamples, seed {BOOTSTRAP_SEED}). Linear baselines' "
             "headline SGM: " + ", ".join(f"{k} {v:.3f}" for k, v in sorted(sgm.items(),
                                                                        key=lambda kv: kv[1]))
             + ".", "",
             f"Command: `python studies/v2_classes.py {args.results}`", "",
             "| class | flights | cue_nrmse ratio [95 % CI] | verdict | onset (sensed_nrmse) "
             "ratio | sustained ratio | cause of a loss |", "|---|---|---|---|---|---|---|"]
    groups = [("all flights (headline)", list(cue.index))] + [
        (str(c), list(klass.index[klass == c])) for c in sorted(klass.unique())]
    for name, members in groups:
        strata = [str(klass[d]) for d in members] if name.startswith("all") else \
            ["x"] * len(members)
        cells = []
        for m in METRICS:
            w = wide[m].reindex(members)
            ok = w[[base, args.mpc]].dropna()
            st = [s for s, d in zip(strata, members, strict=True) if d in ok.index]
            cells.append(paired_ratio(ok[base].to_numpy(), ok[args.mpc].to_numpy(), st))
        (r, lo, hi), onset, sus = cells
        verdict = ("too few flights to tell" if len(members) < 3 else
                   "MPC better" if lo > 1 else f"{base} better" if hi < 1 else
                   "no difference shown")
        cause = ""
        if r < 1:
            weak = [n for n, c in (("onset", onset), ("sustained", sus)) if c[0] < 1]
            cause = " and ".join(weak) or "neither pathway alone"
        lines.append(f"| {name} | {len(members)} | {r:.3f} [{lo:.3f}, {hi:.3f}] | {verdict} | "
                     f"{onset[0]:.3f} [{onset[1]:.3f}, {onset[2]:.3f}] | "
                     f"{sus[0]:.3f} [{sus[1]:.3f}, {sus[2]:.3f}] | {cause} |")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text("\n".join(lines) + "\n", encoding="utf-8")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
