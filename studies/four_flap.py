#!/usr/bin/env python3
"""The four-flap seat (SPEC 11.6, issue 16): limits, MPC vs per-channel lqr, preload, run time.

    python studies/four_flap.py [--jobs 1] [--skip-timing]
        # writes reports/studies/four_flap.md (results in reports/studies/four_flap/)

Sections (every number is measured here, through the suite's own harness):

1. Limits on random demands: every built-in of the default run on ``four_flap`` (preload
   0, 4 and 12 deg) under seeded random piecewise-constant demands on all three channels:
   commands outside any flap's angle limits (``command_violation_count``) and the largest
   simulated flap angle.
2. The MIMO MPC (``mpc_daqp``, default ``mimo = true``: one QP per step over the three
   channels with the coupled per-flap limits, :mod:`cueing_bench.algorithms.mpc.mimo`) against the
   same MPC per channel (``mpc_daqp[per_channel]``: ``mimo = false``, one single-channel
   QP per channel, allocation and clip) and the per-channel ``lqr`` with allocation and
   clip, all with feedback, on every built-in dataset: the pooled ``sensed_nrmse`` (SPEC
   11.6), its shifted geometric mean with a seeded bootstrap interval over datasets, the
   paired ratios, the rows where the shared pan-flap limits bind
   (``shared_flap_limit_frac`` above 1 %), and the per-step time of the MIMO QP against
   the single-channel ``mpc_daqp`` on preset ``default``.
3. Preload 0, 2, 4 deg on ``step_neg_2mps2`` and ``jsbsim_ah1s_flight_test`` (presets
   ``default`` and ``four_flap``), and the cost in flap range on the loading steps.
4. Run time: the default run's algorithms over its 17 datasets, preset ``four_flap`` vs
   ``default`` (``--jobs 1``, no time series, no report), with the load average.
"""

from __future__ import annotations

import argparse
import math
import os
import re
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from cueing_bench.data.catalog import builtin_datasets  # noqa: E402
from cueing_bench.data.dataset import Dataset  # noqa: E402
from cueing_bench.model.problem import CueingProblem  # noqa: E402
from cueing_bench.model.seat import FLAP_NAMES, flap_column  # noqa: E402
from cueing_bench.report.leaderboard import SHIFT  # noqa: E402
from cueing_bench.results.table import read_results, row_label  # noqa: E402
from cueing_bench.runs.config import RunConfig  # noqa: E402
from cueing_bench.runs.planning import plan_run  # noqa: E402
from cueing_bench.runs.runner import run_plans  # noqa: E402
from cueing_bench.scoring.stats import bootstrap_sgm, paired_sgm_ratio  # noqa: E402
from cueing_bench.sim.algorithm_registry import get_algorithm, loadable_algorithms  # noqa: E402
from cueing_bench.sim.loop import run_closed_loop  # noqa: E402
from cueing_bench.sim.per_channel import build_algorithm  # noqa: E402
from cueing_bench.units import DEG, G0_MPS2  # noqa: E402

SEED = 20261216
RESAMPLES = 4000
MPC = "mpc_daqp"  # the MIMO MPC of the comparison: exact (DAQP) and fast
#: the same MPC per channel (mimo = false), a run-file variant
MPC_PC = "mpc_daqp[per_channel]"
PC_VARIANT = {"name": "per_channel", "algorithm": MPC, "params": {"mimo": False}}
OSQP = "mpc_osqp"  # the same QP through OSQP (optional on four_flap: --with-osqp)
LQR = "lqr"
PRELOADS = (0.0, 2.0, 4.0)
PRELOAD_SETS = ("step_neg_2mps2", "jsbsim_ah1s_flight_test")
LOADING_SETS = ("thesis_step", "step_8mps2", "step_10mps2", "jsbsim_f16_pullup_pushover")
PRELOAD_ALGOS = ("none", "classical", "lqr", "mpc_unconstrained", MPC, MPC_PC, OSQP)
SHARED_FRAC = 0.01


def default_algorithms() -> list[str]:
    """The default run's rows (registered built-ins in the default run, their variants)."""
    out: list[str] = []
    for spec in loadable_algorithms():
        cls = get_algorithm(spec.name)
        if not cls.__module__.startswith("algorithms.") or not cls.in_default_run:
            continue
        out.append(spec.name)
        out.extend(f"{spec.name}[{v}]" for v in cls.variants)
    return out


def label_params(label: str) -> tuple[str, dict[str, object]]:
    """Algorithm name and parameters of a row label (declared variants and
    :data:`MPC_PC`)."""
    name, _, variant = label.partition("[")
    variant = variant.rstrip("]")
    if label == MPC_PC:
        return name, dict(PC_VARIANT["params"])  # type: ignore[arg-type]
    return name, dict(get_algorithm(name).variants[variant]) if variant else {}


def compute(out: Path, configs: list[RunConfig], jobs: int) -> None:
    """Compute every row of ``configs`` into one results directory (reruns skip)."""
    run_plans([plan_run(c) for c in configs], out, jobs=jobs)


def _cfg(out: Path, preset: str, problem: dict[str, object], datasets: list[str],
         algorithms: list[str], jobs: int) -> RunConfig:
    variants = [dict(PC_VARIANT)] if MPC_PC in algorithms else []
    return RunConfig(out=out, preset=preset, problem=dict(problem), datasets=datasets,
                     algorithms=[a for a in algorithms if a != MPC_PC], variants=variants,
                     timeseries="none", report=False, jobs=jobs)


def labelled(res: pd.DataFrame) -> pd.DataFrame:
    return res.assign(label=[row_label(a, v) for a, v in
                             zip(res["algorithm"], res["variant"], strict=True)])


# ---------------------------------------------------------------------- 1. limits
def random_demands(rng: np.random.Generator, n_levels: int = 12, hold_s: float = 0.4,
                   amp_mps2: float = 15.0) -> Dataset:
    """Seeded piecewise-constant specific force on all three axes (large enough to drive
    every limit)."""
    dt = 0.01
    t = np.arange(round(n_levels * hold_s / dt) + 1) * dt
    levels = rng.uniform(-amp_mps2, amp_mps2, size=(n_levels, 3))
    idx = np.minimum((t / hold_s).astype(int), n_levels - 1)
    f = levels[idx].copy()
    f[:, 2] = -(G0_MPS2 + f[:, 2])
    return Dataset("random", t, f)


def limits_section(n_runs: int) -> list[str]:
    rng = np.random.default_rng(SEED)
    sets = [random_demands(rng) for _ in range(n_runs)]
    lines = ["## 1. Every command inside every flap's limits (random demands)", "",
             f"{n_runs} seeded random piecewise-constant demand histories (12 levels of 0.4 s, "
             "each axis uniform in +-15 m/s^2, seed "
             f"{SEED}), on `four_flap` with preload 0, 4 and 12 deg; each algorithm as the "
             "harness builds it. `violations`: control steps whose command left some flap's "
             "[0, 16.5 deg] (SPEC section 6's `command_violation_count`); `max angle`: the "
             "largest simulated flap angle. The linear MPCs (`mpc_casadi`, `mpc_daqp`, "
             "`mpc_osqp`, `mpc_qp`) are the MIMO QP (their plan inside every flap's limits, "
             f"then each flap's drive target); `{MPC_PC}` is `mpc_daqp` per channel "
             "(`mimo = false`: the wrapper's clip).", "",
             "| algorithm | preload [deg] | runs | violations | max angle [deg] | "
             "min angle [deg] |", "|---|---|---|---|---|---|"]
    total = 0
    for label in [*default_algorithms(), MPC_PC]:
        name, params = label_params(label)
        cls = get_algorithm(name)
        for preload in (0.0, 4.0, 12.0):
            p = CueingProblem.from_preset("four_flap", preload_deg=preload)
            viol, hi, lo = 0, -math.inf, math.inf
            for ds in sets:
                res = run_closed_loop(p, build_algorithm(cls, p.design_view(), **params), ds)
                viol += res.command_violation_count
                th = res.frame[[flap_column("theta", f, "rad") for f in FLAP_NAMES]]
                hi, lo = max(hi, float(th.max().max())), min(lo, float(th.min().min()))
            if label != "lqr[open_loop]":
                total += viol
            lines.append(f"| {label} | {preload:g} | {len(sets)} | {viol} | {hi / DEG:.4f} "
                         f"| {lo / DEG:.4f} |")
    lines += ["", f"Violations of every row with a clip (all but `lqr[open_loop]`): "
              f"**{total}**. `lqr[open_loop]` is the thesis's open-loop filter: it has no clip "
              "by design (SPEC 11.1), so its commands leave the limits and the plant clips "
              "them (the simulated flaps stay inside, as the angle columns show).", ""]
    return lines


# ---------------------------------------------------------------------- 2. MPC vs lqr
def paired_ratio(m: pd.DataFrame, num: str, den: str) -> tuple[float, float, float, int]:
    """SGM(num) / SGM(den) over the datasets with its paired 95 % bootstrap interval, and
    on how many datasets ``den`` is better (lower)."""
    a = m.loc[num].to_numpy(dtype=float)
    b = m.loc[den].to_numpy(dtype=float)
    ratio, lo, hi = paired_sgm_ratio(a, b, shift=SHIFT, resamples=RESAMPLES, seed=SEED)
    return ratio, lo, hi, int(np.sum(b < a))


def comparison_section(res: pd.DataFrame, datasets: list[str]) -> list[str]:
    p_hash = CueingProblem.from_preset("four_flap").problem_hash
    sel = labelled(res[(res["problem_hash"] == p_hash) & res["dataset"].isin(datasets)])
    rows = [LQR, MPC, MPC_PC, OSQP, "mpc_unconstrained", "classical", "none"]
    m = sel.pivot_table(index="label", columns="dataset", values="sensed_nrmse",
                        aggfunc="first")
    m = m.loc[[r for r in rows if r in m.index]]
    m = m.loc[:, m.notna().all(axis=0)]
    boot = bootstrap_sgm(m, shift=SHIFT, n_resamples=RESAMPLES, seed=SEED)
    lines = ["## 2. MIMO MPC vs the same MPC per channel vs per-channel lqr (all with "
             "feedback)", "",
             f"Preset `four_flap` (problem {p_hash[:8]}), every built-in dataset "
             f"({m.shape[1]}). `{MPC}` is the MIMO QP (default `mimo = true`: one QP per "
             "step over the three channels, the per-flap angle, rate, acceleration, contact "
             f"and braking rows coupled through MIX); `{MPC_PC}` is the same MPC with "
             "`mimo = false` (one single-channel QP per channel, allocation and clip: what "
             "every linear MPC was on this preset before). Score: the pooled sensed_nrmse "
             f"of SPEC 11.6; SGM: shifted geometric mean (shift {SHIFT}) over datasets with "
             f"a seeded ({SEED}) 95 % percentile bootstrap interval ({RESAMPLES} "
             "resamples).", "",
             "| row | SGM pooled sensed_nrmse [95 % CI] | datasets | solver failures |",
             "|---|---|---|---|"]
    fails = sel.groupby("label")["solver_failure_count"].sum()
    for lb in m.index:
        b = boot.loc[lb]
        lines.append(f"| {lb} | {b['sgm']:.4g} [{b['sgm_lo']:.4g}, {b['sgm_hi']:.4g}] | "
                     f"{int(m.loc[lb].notna().sum())} | {int(fails.get(lb, 0))} |")
    lines.append("")
    for num, den in ((LQR, MPC), (MPC_PC, MPC), (LQR, MPC_PC)):
        if num in m.index and den in m.index:
            r, lo, hi, wins = paired_ratio(m, num, den)
            lines.append(f"- SGM({num}) / SGM({den}) = **{r:.3g}** (paired 95 % interval "
                         f"{lo:.3g}-{hi:.3g}); {den} is better on {wins} of {m.shape[1]} "
                         "datasets.")
    lines.append("")
    cmp_rows = [r for r in (LQR, MPC_PC, MPC) if r in m.index]
    per = sel[sel["label"].isin(cmp_rows)].pivot_table(
        index="dataset", columns="label",
        values=["sensed_nrmse", "sensed_nrmse_heave", "sensed_nrmse_lateral",
                "sensed_nrmse_surge", "shared_flap_limit_frac"], aggfunc="first")
    lines += ["### Per dataset", "", "Pooled and per-channel sensed_nrmse (heave / lateral / "
              "surge; `-`: the channel has no vehicle cue), and `shared`: "
              "shared_flap_limit_frac, the fraction of samples with a pan flap at an angle "
              "limit while a lateral cue is on. **Bold** datasets: the shared pan-flap limits "
              f"bind (shared above {100 * SHARED_FRAC:g} % for any of the rows).", "",
              "| dataset | " + " | ".join(f"{r} pooled" for r in cmp_rows) + " | "
              + " | ".join(f"{r} h / l / s" for r in cmp_rows) + " | "
              + " | ".join(f"{r} shared" for r in cmp_rows) + " |",
              "|---|" + "---|" * (3 * len(cmp_rows))]

    def f(v: float) -> str:
        return "-" if pd.isna(v) else f"{v:.3g}"

    binding = []
    for ds in per.index:
        def g(col: str, lb: str, ds: str = ds) -> float:
            try:
                return float(per.loc[ds, (col, lb)])
            except KeyError:
                return math.nan
        sh = [g("shared_flap_limit_frac", lb) for lb in cmp_rows]
        bold = any(x > SHARED_FRAC for x in sh if not math.isnan(x))
        if bold:
            binding.append(ds)
        name = f"**{ds}**" if bold else ds
        ch = [" / ".join(f(g(f"sensed_nrmse_{c}", lb)) for c in ("heave", "lateral", "surge"))
              for lb in cmp_rows]
        lines.append(f"| {name} | " + " | ".join(f(g("sensed_nrmse", lb)) for lb in cmp_rows)
                     + " | " + " | ".join(ch) + " | " + " | ".join(f(x) for x in sh) + " |")
    if binding:
        mb = m[[d for d in binding if d in m.columns]]
        lines += ["", f"Shared pan-flap limits bind on {len(binding)} datasets: "
                  f"{', '.join(binding)}. There:", ""]
        for num, den in ((LQR, MPC), (MPC_PC, MPC)):
            if num in mb.index and den in mb.index and mb.shape[1] > 1:
                r, lo, hi, wins = paired_ratio(mb, num, den)
                lines.append(f"- SGM({num}) / SGM({den}) = **{r:.3g}** (paired 95 % "
                             f"interval {lo:.3g}-{hi:.3g}); {den} is better on {wins} of "
                             f"{mb.shape[1]}.")
    lines.append("")
    return lines


def step_time_section(res: pd.DataFrame, datasets: list[str]) -> list[str]:
    """Per-step time of the MIMO QP on ``four_flap`` against the single-channel MPC on
    ``default`` (the same datasets), from each row's own timing columns."""
    lab = labelled(res[res["dataset"].isin(datasets)])
    four = CueingProblem.from_preset("four_flap").problem_hash
    single = CueingProblem.from_preset("default").problem_hash
    cases = [(MPC, "four_flap", four, "MIMO QP (3 channels, 4 flaps)"),
             (MPC_PC, "four_flap", four, "per channel: 3 single-channel QPs"),
             (MPC, "default", single, "single channel (one flap)"),
             (OSQP, "four_flap", four, "MIMO QP through OSQP"),
             (OSQP, "default", single, "single channel through OSQP")]
    lines = ["### Per-step time", "", "`step()` time of each row (the harness's own timing: "
             "median and 99th percentile per row), summarised over the datasets of that row "
             "(median of the per-row medians, median and maximum of the per-row p99). One "
             "core, the other core busy with other jobs: noisy.", "",
             "| row | preset | what | datasets | median [us] | p99 median [us] | p99 max [us] |",
             "|---|---|---|---|---|---|---|"]
    for label, preset, h, what in cases:
        r = lab[(lab["label"] == label) & (lab["problem_hash"] == h) & (lab["status"] == "ok")]
        if r.empty:
            continue
        lines.append(f"| {label} | {preset} | {what} | {len(r)} | "
                     f"{r['step_time_median_us'].median():.0f} | "
                     f"{r['step_time_p99_us'].median():.0f} | "
                     f"{r['step_time_p99_us'].max():.0f} |")
    lines.append("")
    return lines


# ---------------------------------------------------------------------- 3. preload
def preload_section(res: pd.DataFrame) -> list[str]:
    lab = labelled(res)
    lines = ["## 3. Preload: unloading cues become possible", "",
             "`preload_deg` is the neutral angle of every flap (SPEC 11.6): an unscored 5 s "
             "warm-up ramps the flaps there, algorithms start at it, scores are relative to "
             "its force. Cells: sensed_nrmse (pooled on `four_flap`).", ""]
    for preset in ("default", "four_flap"):
        lines += [f"### Preset `{preset}`", "",
                  "| dataset | algorithm | " + " | ".join(f"preload {p:g} deg"
                                                         for p in PRELOADS) + " |",
                  "|---|---|" + "---|" * len(PRELOADS)]
        for ds in PRELOAD_SETS:
            for algo in PRELOAD_ALGOS:
                cells = []
                for p in PRELOADS:
                    h = CueingProblem.from_preset(preset, preload_deg=p).problem_hash
                    r = lab[(lab["problem_hash"] == h) & (lab["dataset"] == ds)
                            & (lab["label"] == algo)]
                    cells.append("-" if r.empty else f"{float(r['sensed_nrmse'].iloc[0]):.4g}"
                                 + ("" if r["status"].iloc[0] == "ok" else
                                    f" ({r['status'].iloc[0]})"))
                lines.append(f"| {ds} | {algo} | " + " | ".join(cells) + " |")
        lines.append("")
    h4 = CueingProblem.from_preset("default", preload_deg=4.0).problem_hash
    r = lab[(lab["problem_hash"] == h4) & (lab["dataset"] == "step_neg_2mps2")
            & (lab["label"] == OSQP)]
    if not r.empty:
        v = float(r["sensed_nrmse"].iloc[0])
        lines += [f"Target: {OSQP} on `step_neg_2mps2`, preset `default`, preload_deg = 4: "
                  f"sensed_nrmse = **{v:.4g}** ({'meets' if v <= 0.7 else 'misses'} the "
                  "target <= 0.7).", ""]
    lines += ["### The cost in flap range for loading cues (preset `default`)", "",
              "A preload p leaves (16.5 - p) / 16.5 of the travel for loading cues. Cells: "
              "sensed_nrmse / theta_peak_frac.", "",
              "| dataset | algorithm | " + " | ".join(
                  f"p = {p:g} ({(16.5 - p) / 16.5:.0%} range)" for p in PRELOADS) + " |",
              "|---|---|" + "---|" * len(PRELOADS)]
    for ds in LOADING_SETS:
        for algo in ("lqr", OSQP):
            cells = []
            for p in PRELOADS:
                h = CueingProblem.from_preset("default", preload_deg=p).problem_hash
                r = lab[(lab["problem_hash"] == h) & (lab["dataset"] == ds)
                        & (lab["label"] == algo)]
                cells.append("-" if r.empty else
                             f"{float(r['sensed_nrmse'].iloc[0]):.4g} / "
                             f"{float(r['theta_peak_frac'].iloc[0]):.3f}")
            lines.append(f"| {ds} | {algo} | " + " | ".join(cells) + " |")
    lines.append("")
    return lines


# ---------------------------------------------------------------------- 4. run time
def timing_section(tmp: Path, jobs: int = 1) -> list[str]:
    datasets = [d.name for d in builtin_datasets(suite="v1")]
    algos = default_algorithms()
    out = []
    for preset in ("default", "four_flap"):
        d = tmp / f"timing_{preset}"
        if d.exists():
            import shutil

            shutil.rmtree(d)
        load0 = os.getloadavg()[0]
        t0 = time.perf_counter()
        cmd = [sys.executable, "-m", "cueing_bench", "run", "--preset", preset, "--algorithms",
               ",".join(algos), "--datasets", ",".join(datasets), "--jobs", str(jobs),
               "--timeseries", "none", "--no-report", "--out", str(d)]
        proc = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT, check=False)
        wall = time.perf_counter() - t0
        per: dict[str, float] = {}
        for line in (proc.stdout + proc.stderr).splitlines():
            m = re.match(r"\[\d+/\d+\] (\S+) on \S+: \w+.* in ([0-9.]+) s$", line.strip())
            if m:
                per[m.group(1)] = per.get(m.group(1), 0.0) + float(m.group(2))
        out.append((preset, wall, load0, os.getloadavg()[0], proc.returncode, per))
    base = out[0][1]
    lines = ["## 4. Run time", "",
             f"`cuebench run --preset P --algorithms {','.join(algos)}` over the "
             f"{len(datasets)} datasets of the default run, `--jobs {jobs} --timeseries none "
             "--no-report`, on this machine (2 cores shared with other jobs: timings are "
             "noisy).", "", "| preset | wall time [s] | ratio | load average before / after "
             "| exit code |", "|---|---|---|---|---|"]
    for preset, wall, l0, l1, rc, _ in out:
        lines.append(f"| {preset} | {wall:.1f} | {wall / base:.2f} | {l0:.2f} / {l1:.2f} | "
                     f"{rc} |")
    ratio = out[1][1] / base
    lines += ["", f"`four_flap` / `default` = **{ratio:.2f}** (target under 4).", "",
              "Row time per algorithm (sum over the datasets of each row's time, as the run "
              "prints it) [s]:", "", "| algorithm | default | four_flap | ratio |",
              "|---|---|---|---|"]
    d_per, f_per = out[0][5], out[1][5]
    for algo in sorted(set(d_per) | set(f_per)):
        a, b = d_per.get(algo, math.nan), f_per.get(algo, math.nan)
        lines.append(f"| {algo} | {a:.1f} | {b:.1f} | {b / a:.2f} |")
    lines.append("")
    return lines


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--skip-timing", action="store_true")
    ap.add_argument("--random-runs", type=int, default=8)
    ap.add_argument("--timing-jobs", type=int, default=1)
    ap.add_argument("--with-osqp", action="store_true",
                    help="also run mpc_osqp on four_flap (slow: OSQP on the MIMO QP)")
    args = ap.parse_args()
    out = ROOT / "reports" / "studies" / "four_flap"
    md = ROOT / "reports" / "studies" / "four_flap.md"
    all_sets = [d.name for d in builtin_datasets()]
    cmp_algos = [LQR, MPC, MPC_PC, "mpc_unconstrained", "classical", "none"]
    if args.with_osqp:
        cmp_algos.append(OSQP)
    configs = [_cfg(out, "four_flap", {}, all_sets, cmp_algos, args.jobs),
               # the single-channel MPC on the same datasets: the per-step time baseline
               _cfg(out, "default", {}, all_sets, [MPC], args.jobs)]
    for preset in ("default", "four_flap"):
        for p in PRELOADS:
            sets = list(PRELOAD_SETS) + (list(LOADING_SETS) if preset == "default" else [])
            algos = [a for a in PRELOAD_ALGOS
                     if (a != OSQP or preset == "default" or args.with_osqp)
                     and (a != MPC_PC or preset == "four_flap")]
            configs.append(_cfg(out, preset, {"preload_deg": p} if p else {}, sets, algos,
                                args.jobs))
    started = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())
    load0 = os.getloadavg()
    compute(out, configs, args.jobs)
    res = read_results(out)
    lines = ["# The four-flap seat: limits, MIMO MPC vs per channel, preload, run time",
             "", f"Command: `python studies/four_flap.py`; started {started}; results "
             f"directory `{out.relative_to(ROOT)}` (reproducible rows; a rerun skips finished "
             f"ones). Load average at the start {load0[0]:.2f} / {load0[1]:.2f} / "
             f"{load0[2]:.2f} (2 cores).", ""]
    lines += limits_section(args.random_runs)
    lines += comparison_section(res, all_sets)
    lines += step_time_section(res, all_sets)
    lines += preload_section(res)
    if not args.skip_timing:
        lines += timing_section(out, args.timing_jobs)
    md.write_text("\n".join(lines) + "\n", encoding="utf-8")
    print(f"wrote {md}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
