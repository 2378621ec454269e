"""The outputs of ``cuebench tune``: ``tune.md`` (default vs tuned, held-out and training,
the best parameters, values at a bound, the held-out warning, Optuna's figures),
``tune.json`` and ``tuned.toml`` (the tuned rows as a run file)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from cueing_bench.report.leaderboard import FAILURE_PENALTY, SHIFT, shifted_geometric_mean
from cueing_bench.results.table import DEFAULT_VARIANT, atomic_write, write_json
from cueing_bench.runs.planning import RunPlan
from cueing_bench.sim.algorithm import Tunable

__all__ = ["EDGE_FRAC", "TUNED", "at_bound", "idle_row", "sgm_interval", "write_outputs"]

#: The variant name of the tuned rows.
TUNED = "tuned"


def sgm_interval(values: Any, *, seed: int = 0, n_resamples: int = 2000
                 ) -> tuple[float, float]:
    """Seeded 95 % bootstrap interval of the shifted geometric mean over datasets (the
    leaderboard's, :func:`cueing_bench.scoring.stats.bootstrap_sgm`)."""
    import pandas as pd
    from cueing_bench.scoring.stats import bootstrap_sgm

    x = np.asarray(values, dtype=float)
    if x.size < 2:
        return (math.nan, math.nan)
    b = bootstrap_sgm(pd.DataFrame([x], index=["x"]), shift=SHIFT, n_resamples=n_resamples,
                      seed=seed)
    lo, hi = b[["sgm_lo", "sgm_hi"]].to_numpy(dtype=float)[0]
    return float(lo), float(hi)


#: A tuned value within this fraction of its range from a bound is flagged in tune.md.
EDGE_FRAC = 0.02


def at_bound(value: Any, space: Tunable, frac: float = EDGE_FRAC) -> bool:
    """Whether a tuned numeric value ends within ``frac`` of its range from a bound
    (measured in log space where the range is logarithmic); False for choices."""
    if space.choices is not None or isinstance(value, bool) or space.low is None \
            or space.high is None:
        return False
    try:
        v = float(value)
    except (TypeError, ValueError):
        return False
    lo, hi = space.low, space.high
    if space.log:
        if v <= 0:
            return True
        v, lo, hi = math.log(v), math.log(lo), math.log(hi)
    pos = (v - lo) / (hi - lo)
    return pos <= frac or pos >= 1.0 - frac


def idle_row(row: dict[str, Any] | None) -> bool:
    """A stored ok row of a dataset with nothing to cue (SPEC 12.2): left out of the
    objective and the held-out scores, as the leaderboard leaves it out."""
    if row is None or row.get("status") != "ok":
        return False
    try:
        return float(row.get("nothing_to_cue", 0.0) or 0.0) == 1.0
    except (TypeError, ValueError):
        return False




def _group_scores(tuner: Any, plan: RunPlan, variant: str, algo: str) -> list[float]:
    vals = []
    for t in plan.tasks:
        if t.algorithm != algo or t.variant != variant:
            continue
        row = tuner.store.table.find(t.key)
        if idle_row(row):
            continue
        ok = row is not None and row["status"] == "ok" and row.get("cue_nrmse") is not None
        vals.append(float(row["cue_nrmse"]) if ok and row is not None
                    else FAILURE_PENALTY * tuner.penalty_ref.get(t.dataset, 1.0))
    return vals


def write_outputs(spec: Any, tuner: Any, held: RunPlan, train_tuned: RunPlan,
                   defaults_train: RunPlan, best: dict[str, dict[str, Any]],
                   kept: dict[str, tuple[float, float]], beside: dict[str, list[str]],
                   batch: int
                   ) -> tuple[dict[str, dict[str, float]], list[str]]:
    from cueing_bench.report.tune_figures import draw_tune_figures

    out = tuner.store.out
    summary: dict[str, dict[str, float]] = {}
    warnings: list[str] = []
    lines = ["# Tuning: default vs tuned parameters", "",
             f"Equal budget: {spec.trials} trials per algorithm (Optuna TPE, seed {spec.seed},"
             f" batches of {batch}), objective the shifted geometric "
             f"mean of cue_nrmse over {len(spec.train)} training datasets; held out: "
             f"{len(spec.test)} datasets never seen while tuning ({', '.join(spec.test)}). "
             f"Intervals: seeded bootstrap (95 %, {spec.bootstrap} resamples) over datasets.",
             "", "## Held-out datasets", "",
             "| algorithm | default SGM [95 % CI] | tuned SGM [95 % CI] | tuned / default |",
             "|---|---|---|---|"]
    for algo in spec.algorithms:
        d = _group_scores(tuner, held, DEFAULT_VARIANT, algo)
        t = _group_scores(tuner, held, TUNED, algo)
        sd, st = shifted_geometric_mean(d), shifted_geometric_mean(t)
        ci_d = sgm_interval(d, seed=spec.seed, n_resamples=spec.bootstrap)
        ci_t = sgm_interval(t, seed=spec.seed, n_resamples=spec.bootstrap)
        dtr = shifted_geometric_mean(_group_scores(tuner, defaults_train, DEFAULT_VARIANT, algo))
        ttr = shifted_geometric_mean(_group_scores(tuner, train_tuned, TUNED, algo))
        summary[algo] = {"default_test": sd, "tuned_test": st, "default_train": dtr,
                         "tuned_train": ttr, "default_test_ci_low": ci_d[0],
                         "default_test_ci_high": ci_d[1], "tuned_test_ci_low": ci_t[0],
                         "tuned_test_ci_high": ci_t[1]}
        lines.append(f"| {algo} | {sd:.4g} [{ci_d[0]:.4g}, {ci_d[1]:.4g}] | {st:.4g} "
                     f"[{ci_t[0]:.4g}, {ci_t[1]:.4g}] | {st / sd:.3f} |")
        if st > sd:
            warnings.append(f"{algo}: the tuned parameters score worse than the defaults on "
                            f"the held-out datasets ({st:.4g} vs {sd:.4g}): the tune "
                            "overfits its training sets or the budget is too small")
    if warnings:
        lines += ["", "**Warning.** " + " ".join(w + "." for w in warnings)]
    lines += ["", "## Training datasets", "", "| algorithm | default SGM | tuned SGM |",
              "|---|---|---|"]
    for algo in spec.algorithms:
        s = summary[algo]
        lines.append(f"| {algo} | {s['default_train']:.4g} | {s['tuned_train']:.4g} |")
    lines += ["", "## Best parameters", "",
              "Trial 0 of every study is the defaults, scored on the training objective, "
              "so the tuned parameters are never worse than the defaults there.", ""]
    edge: list[str] = []
    for algo in spec.algorithms:
        if algo in beside:
            lines.append(f"- **{algo}**: its defaults lie outside the search space "
                         f"({'; '.join(beside[algo])}), so they are not a trial of the "
                         "study: they were scored once beside it, and the tuned parameters "
                         "are the better of the two on the training objective.")
        if algo in kept:
            d_val, t_val = kept[algo]
            lines.append(f"- **{algo}**: its defaults (no trial beat them on the training "
                         f"objective: default {d_val:.4g}, best trial {t_val:.4g}; raise "
                         f"trials or narrow the space)")
            continue
        lines.append(f"- **{algo}**: " + ", ".join(f"{k} = {v:.6g}" if isinstance(v, float)
                                                  else f"{k} = {v}"
                                                  for k, v in best[algo].items()))
        space = spec.spaces.get(algo, {})
        edge += [f"{algo}.{k} = {v:.6g} is within {100 * EDGE_FRAC:g} % of its range "
                 f"[{space[k].low:g}, {space[k].high:g}]{' (log scale)' if space[k].log else ''}"
                 for k, v in best[algo].items() if k in space and at_bound(v, space[k])]
    if edge:
        lines += ["", "## Values at a bound", "", "A tuned value this close to a bound of "
                  "its range may want a wider range (or marks a degenerate optimum):", ""]
        lines += [f"- {e}" for e in edge]
    lines += draw_tune_figures(out, tuner.studies, spec.algorithms,
                               spec.run.figure_formats())
    text = "\n".join(lines) + "\n"
    atomic_write(out / "tune.md", lambda p: p.write_text(text, encoding="utf-8"))
    write_json(out / "tune.json", {"best": best, "summary": summary, "train": spec.train,
                                   "defaults_kept": sorted(kept),
                                   "defaults_outside_space": beside, "warnings": warnings,
                                   "test": spec.test, "trials": spec.trials, "seed": spec.seed})
    atomic_write(out / "tuned.toml", lambda p: p.write_text(_tuned_toml(spec, best),
                                                            encoding="utf-8"))
    return summary, warnings


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v)
    return '"' + str(v).replace("\\", "\\\\").replace('"', '\\"') + '"'


def _tuned_toml(spec: Any, best: dict[str, dict[str, Any]]) -> str:
    lines = ["# Reproduces the tuned rows of `cuebench tune` as variants:",
             "#   cuebench run --config tuned.toml",
             f'preset = "{spec.run.preset}"',
             "algorithms = [" + ", ".join(f'"{a}"' for a in spec.algorithms) + "]",
             "datasets = [" + ", ".join(f'"{d}"' for d in spec.test) + "]"]
    if spec.run.problem:
        lines.append("[problem]")
        lines += [f'"{k}" = {_toml_value(v)}' for k, v in spec.run.problem.items()]
    for algo in spec.algorithms:
        params = {**spec.params.get(algo, {}), **best[algo]}
        lines += ["", "[[variants]]", f'name = "{TUNED}"', f'algorithm = "{algo}"',
                  "params = { " + ", ".join(f"{k} = {_toml_value(v)}"
                                             for k, v in params.items()) + " }"]
    return "\n".join(lines) + "\n"
