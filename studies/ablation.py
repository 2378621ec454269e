#!/usr/bin/env python3
"""The factorial ablation: feedback x constraint handling, nominal and under model error.

    python studies/ablation.py [--jobs 2]     # writes reports/studies/ablation.md

Rows: ``none``; ``classical``, ``lqr``, the MPC's unconstrained twin ``mpc_unconstrained``
and ``mpc_daqp`` (the QP every linear MPC backend solves; the fastest), each with the
measured feedback off and on (SPEC 11.1; ``lqr`` with it off is the thesis's open-loop
filter, ``lqr[open_loop]``). Columns: the 17 datasets of the
turn-1 default run (less those with nothing to cue, SPEC 12.2) and the shifted geometric
mean (shift 0.01) of the headline ``cue_nrmse`` with a seeded 95 % bootstrap interval over
datasets. Conditions: the nominal ``default`` preset;
the design view mismatched with the (nominal) true plant: stiffness +-20 %, damping x0.5 and
x2, a different cam map; quantisation off; the quantum at the motor shaft (SPEC 11.3).
Everything runs through the suite's own harness (one results directory, variants and
problem hashes), so every cell is a reproducible results row.

The MPC's gain from feedback and constraint handling is a 2x2 factorial on the log SGM
scale (``U``: mpc_unconstrained, ``C``: mpc_daqp, ``0``/``1``: feedback off/on), paired
over datasets (the same bootstrap resamples for every quantity)::

    gap            = log U0 - log C1
    feedback first : feedback = log U0 - log U1,  constraints = log U1 - log C1
    constraints 1st: constraints = log U0 - log C0,  feedback = log C0 - log C1
    interaction    = (log C0 - log C1) - (log U0 - log U1)
    Shapley        : the mean of the two orders for each factor

Attribution by one order alone depends on the order when the interaction is large; the
Shapley average does not.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from cueing_bench.data.catalog import builtin_datasets  # noqa: E402
from cueing_bench.model.plant import CamMap  # noqa: E402
from cueing_bench.report.leaderboard import SHIFT  # noqa: E402
from cueing_bench.results.table import read_results, row_label  # noqa: E402
from cueing_bench.runs.config import RunConfig  # noqa: E402
from cueing_bench.runs.planning import plan_run  # noqa: E402
from cueing_bench.runs.runner import run_plans  # noqa: E402
from cueing_bench.scoring.stats import bootstrap_sgm, paired_sgm_ratio  # noqa: E402

OFF = "no_feedback"
ROWS = [("none", None), ("classical", OFF), ("classical", None), ("lqr", "open_loop"),
        ("lqr", None), ("mpc_unconstrained", OFF), ("mpc_unconstrained", None),
        ("mpc_daqp", OFF), ("mpc_daqp", None)]
K0, C0 = 2.0e4, 3000.0
SEED = 20261215
RESAMPLES = 4000


def conditions(cam_csv: Path) -> list[tuple[str, dict[str, object]]]:
    return [
        ("nominal", {}),
        ("design stiffness +20 %", {"design.stiffness_Npm": 1.2 * K0}),
        ("design stiffness -20 %", {"design.stiffness_Npm": 0.8 * K0}),
        ("design damping x0.5", {"design.damping_Nspm": 0.5 * C0}),
        ("design damping x2", {"design.damping_Nspm": 2.0 * C0}),
        ("design cam map u + 0.10 sin(pi u)", {"design.cam_csv": str(cam_csv)}),
        ("quantisation off", {"quantize": False}),
        ("quantum at the motor", {"quantum_at": "motor"}),
    ]


def write_cam(path: Path) -> None:
    """A cam table unlike the stand-in (0.10 instead of 0.15 in the sine term)."""
    stand = CamMap.standin()
    u = stand.disk_deg / stand.disk_max_deg
    flap = (u + 0.10 * np.sin(np.pi * u)) * stand.flap_deg[-1]
    pd.DataFrame({"disk_deg": stand.disk_deg[::50], "flap_deg": flap[::50]}).to_csv(
        path, index=False, float_format="%.9g")


def labels() -> list[str]:
    return [row_label(a, v or "default") for a, v in ROWS]


def run_all(out: Path, jobs: int) -> None:
    datasets = [d.name for d in builtin_datasets(suite="v1")]
    out.mkdir(parents=True, exist_ok=True)
    cam = out / "cam_mismatch.csv"
    write_cam(cam)
    plans = []
    for _, overrides in conditions(cam):
        variants = [{"name": OFF, "algorithm": a, "params": {"feedback": False}}
                    for a, v in ROWS if v == OFF]
        cfg = RunConfig(out=out, problem=dict(overrides), datasets=datasets,
                        algorithms=[row_label(a, v or "default") for a, v in ROWS if v != OFF],
                        variants=variants, timeseries="none", report=False, jobs=jobs)
        plans.append(plan_run(cfg))
    run_plans(plans, out, jobs=jobs)


def matrix(res: pd.DataFrame, p_hash: str) -> pd.DataFrame:
    sel = res[res["problem_hash"] == p_hash].assign(
        label=lambda f: [row_label(a, v) for a, v in zip(f["algorithm"], f["variant"],
                                                         strict=True)])
    idle = set(sel.loc[sel["nothing_to_cue"] == 1.0, "dataset"])
    sel = sel[~sel["dataset"].isin(idle)]
    m = sel.pivot_table(index="label", columns="dataset", values="cue_nrmse",
                        aggfunc="first")
    return m.loc[[lb for lb in labels() if lb in m.index]]


FACTORIAL = ("gap (log U0 / C1)", "feedback, feedback first", "constraints, feedback first",
             "constraints, constraints first", "feedback, constraints first",
             "interaction", "feedback, Shapley", "constraints, Shapley")


def _factorial_terms(u0: np.ndarray, u1: np.ndarray, c0: np.ndarray, c1: np.ndarray
                     ) -> np.ndarray:
    from cueing_bench.scoring.stats import shifted_geometric_mean as sgm

    lu0, lu1, lc0, lc1 = (math.log(sgm(x, SHIFT) + SHIFT) for x in (u0, u1, c0, c1))
    fb_a, con_a = lu0 - lu1, lu1 - lc1
    con_b, fb_b = lu0 - lc0, lc0 - lc1
    return np.array([lu0 - lc1, fb_a, con_a, con_b, fb_b, fb_b - fb_a,
                     0.5 * (fb_a + fb_b), 0.5 * (con_a + con_b)])


def factorial(m: pd.DataFrame) -> list[tuple[str, float, float, float]]:
    """The 2x2 factorial of feedback x constraints (module docstring): each term on the
    log scale of SGM + shift with its paired percentile bootstrap interval
    (``scipy.stats.bootstrap``, datasets resampled together)."""
    import scipy.stats

    rows = [m.loc[lb].to_numpy(dtype=float) for lb in
            ("mpc_unconstrained[no_feedback]", "mpc_unconstrained", "mpc_daqp[no_feedback]",
             "mpc_daqp")]
    point = _factorial_terms(*rows)
    out = []
    for i, name in enumerate(FACTORIAL):
        res = scipy.stats.bootstrap(
            rows, lambda *x, i=i: _factorial_terms(*x)[i], paired=True, vectorized=False,
            n_resamples=RESAMPLES, method="percentile",
            random_state=np.random.default_rng(SEED))
        ci = res.confidence_interval
        out.append((name, float(point[i]), float(ci.low), float(ci.high)))
    return out


def paired_ratios(m: pd.DataFrame, pairs: list[tuple[str, str]]) -> list[tuple[float, float,
                                                                               float]]:
    """SGM(a) / SGM(b) and its paired bootstrap interval for each pair."""
    return [paired_sgm_ratio(m.loc[a].to_numpy(dtype=float), m.loc[b].to_numpy(dtype=float),
                             shift=SHIFT, resamples=RESAMPLES, seed=SEED) for a, b in pairs]


def figure(summary: pd.DataFrame, path: Path) -> None:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    conds = list(dict.fromkeys(summary["condition"]))
    rows = [lb for lb in labels() if lb != "none"]
    fig = Figure(figsize=(9.0, 4.2))
    FigureCanvasAgg(fig)
    ax = fig.subplots()
    width = 0.8 / len(rows)
    for j, lb in enumerate(rows):
        part = summary[summary["label"] == lb].set_index("condition").loc[conds]
        x = np.arange(len(conds)) + (j - len(rows) / 2 + 0.5) * width
        err = np.vstack([part["sgm"] - part["lo"], part["hi"] - part["sgm"]])
        ax.bar(x, part["sgm"], width, yerr=err, capsize=2, label=lb,
               color=f"C{j}", alpha=0.9 if "[" not in lb else 0.45)
    ax.set_xticks(np.arange(len(conds)), conds, rotation=20, ha="right", fontsize=8)
    ax.set_yscale("log")
    ax.set_ylabel("SGM cue_nrmse over the default datasets (95 % CI)")
    ax.set_title("Ablation: feedback (light = off) x constraint handling, nominal and "
                 "under model error", fontsize=10)
    ax.legend(ncol=4, fontsize=7, loc="upper left")
    fig.tight_layout()
    fig.savefig(path)


def report(out: Path, md: Path) -> None:
    res = read_results(out)
    cam = out / "cam_mismatch.csv"
    lines = ["# Ablation: measured feedback and constraint handling", "",
             "Command: `python studies/ablation.py`; results directory "
             f"`{out.relative_to(ROOT) if out.is_relative_to(ROOT) else out}` "
             f"(reproducible rows; rerun skips finished ones). Date "
             f"{time.strftime('%Y-%m-%d', time.gmtime())}. Cells: cue_nrmse; SGM: "
             f"shifted geometric mean (shift {SHIFT}) over the datasets of the turn-1 "
             f"default run with something to cue, with a seeded ({SEED}) 95 % percentile "
             f"bootstrap interval over datasets ({RESAMPLES} resamples). `[no_feedback]`: "
             "the same algorithm with feedback = false; `lqr[open_loop]` is the thesis's "
             "filter.", ""]
    from cueing_bench.model.problem import CueingProblem

    summary = []
    decomp = []
    factorials: dict[str, list[tuple[str, float, float, float]]] = {}
    for name, overrides in conditions(cam):
        p_hash = CueingProblem.from_preset("default", **overrides).problem_hash
        m = matrix(res, p_hash)
        boot = bootstrap_sgm(m, shift=SHIFT, n_resamples=RESAMPLES, seed=SEED)
        lines += [f"## {name}", "", f"Problem overrides: `{overrides or 'none'}` (problem "
                  f"{p_hash[:8]}).", ""]
        cols = list(m.columns)
        lines.append("| row | " + " | ".join(cols) + " | SGM [95 % CI] |")
        lines.append("|---|" + "---|" * len(cols) + "---|")
        for lb in m.index:
            b = boot.loc[lb]
            lines.append(f"| {lb} | " + " | ".join(f"{v:.4g}" for v in m.loc[lb])
                         + f" | {b['sgm']:.4g} [{b['sgm_lo']:.4g}, {b['sgm_hi']:.4g}] |")
            summary.append({"condition": name, "label": lb, "sgm": b["sgm"],
                            "lo": b["sgm_lo"], "hi": b["sgm_hi"]})
        pairs = [("lqr[open_loop]", "mpc_daqp"), ("lqr[open_loop]", "lqr"),
                 ("lqr", "mpc_unconstrained"), ("mpc_unconstrained", "mpc_daqp"),
                 ("mpc_daqp[no_feedback]", "mpc_daqp"), ("classical[no_feedback]", "classical")]
        ratios = paired_ratios(m, pairs)
        total = math.log(ratios[0][0])
        lines += ["", "| ratio of SGMs (paired bootstrap) | value [95 % CI] | share of the log "
                  "gap |", "|---|---|---|"]
        for (a, b), (r, lo, hi) in zip(pairs, ratios, strict=True):
            share = math.log(r) / total if total and (a, b) in pairs[1:4] else math.nan
            lines.append(f"| {a} / {b} | {r:.3f} [{lo:.3f}, {hi:.3f}] | "
                         + (f"{100 * share:.0f} %" if math.isfinite(share) else "-") + " |")
        decomp.append((name, ratios))
        terms = factorial(m)
        gap = terms[0][1]
        gap_sure = not (terms[0][2] <= 0.0 <= terms[0][3])  # shares only of a real gap
        lines += ["", "2x2 factorial of feedback x constraints (mpc_unconstrained / mpc_daqp, "
                  "feedback off / on) on log(SGM + shift), paired bootstrap:", "",
                  "| term | log value [95 % CI] | share of the gap (when its interval "
                  "excludes 0) |", "|---|---|---|"]
        for tname, v, lo, hi in terms:
            share = (f"{100 * v / gap:.0f} %" if gap_sure and tname != FACTORIAL[0]
                     else "-")
            lines.append(f"| {tname} | {v:.3f} [{lo:.3f}, {hi:.3f}] | {share} |")
        factorials[name] = terms
        # where does the MPC lose to a simpler baseline with the same information?
        worse = [d for d in cols if m.loc["mpc_daqp", d] > 1.01 * min(
            m.loc["lqr", d], m.loc["mpc_unconstrained", d])]
        lines += ["", "Datasets where mpc_daqp (feedback) scores more than 1 % worse than lqr "
                  "or mpc_unconstrained (the same information): "
                  + (", ".join(f"{d} ({m.loc['mpc_daqp', d]:.3g} vs "
                               f"{min(m.loc['lqr', d], m.loc['mpc_unconstrained', d]):.3g})"
                               for d in worse) or "none") + ".", ""]
    fig = md.parent / "ablation.png"
    figure(pd.DataFrame(summary), fig)
    head = ["## Summary", "", "| condition | lqr[open_loop] / mpc | feedback (lqr[open_loop] / "
            "lqr) | model (lqr / twin) | constraints (twin / mpc) | mpc feedback off / on |",
            "|---|---|---|---|---|---|"]
    for name, r in decomp:
        head.append(f"| {name} | " + " | ".join(f"{x[0]:.3f} [{x[1]:.3f}, {x[2]:.3f}]"
                                              for x in (r[0], r[1], r[2], r[3], r[4])) + " |")
    head += ["", f"![ablation]({fig.name})", ""]
    nominal = factorials.get("nominal")
    if nominal is not None:  # the finding first
        t = {name: (v, lo, hi) for name, v, lo, hi in nominal}
        gap, glo, ghi = t[FACTORIAL[0]]

        def term(key: str) -> str:
            v, lo, hi = t[key]
            return f"{v:+.3f} [{lo:+.3f}, {hi:+.3f}]"

        if glo <= 0.0 <= ghi:
            verdict = ("the gap's interval contains 0, so shares of it are not meaningful and "
                       "none is given")
        else:
            fb, con = (100 * t[FACTORIAL[i]][0] / gap for i in (6, 7))
            verdict = f"as shares of the gap: Shapley feedback {fb:.0f} %, constraints {con:.0f} %"
        lines[2:2] = [
            "Nominal, on log(SGM cue_nrmse + shift), mpc_unconstrained[no_feedback] minus "
            "mpc_daqp (the gap that feedback and constraints together make) is "
            f"{term(FACTORIAL[0])}; "
            f"feedback first: feedback {term(FACTORIAL[1])}, constraints {term(FACTORIAL[2])}; "
            f"constraints first: constraints {term(FACTORIAL[3])}, feedback "
            f"{term(FACTORIAL[4])}; interaction {term(FACTORIAL[5])}; Shapley average: "
            f"feedback {term(FACTORIAL[6])}, constraints {term(FACTORIAL[7])} (positive: "
            f"the factor lowers the score). {verdict[0].upper() + verdict[1:]}.", ""]
    text = "\n".join(lines[:6] + head + lines[6:]) + "\n"  # the summary after the header
    md.write_text(text)
    print(f"wrote {md}")


def main() -> None:
    ap = argparse.ArgumentParser(description="factorial ablation (feedback x constraints)")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--out", default=str(ROOT / "reports" / "studies" / "ablation_run"))
    ap.add_argument("--report-only", action="store_true")
    args = ap.parse_args()
    out = Path(args.out)
    if not args.report_only:
        run_all(out, args.jobs)
    report(out, ROOT / "reports" / "studies" / "ablation.md")


if __name__ == "__main__":
    main()
