"""``cuebench tune TUNE.toml``: equal-budget tuning, then a held-out comparison.

Every algorithm gets the same number of trials (default 50) of a seeded Optuna TPE
sampler over the parameters it declares ``tunable`` (bounds and scale, or choices), on the
training datasets; its best parameters are then scored, beside its defaults, on held-out
datasets it never saw. The defaults are a candidate too: when no trial beats them on the
training objective, the tuned parameters are the defaults and ``tune.md`` says so. The
objective is the leaderboard's: the shifted geometric mean
(shift 0.01) of ``cue_nrmse`` over the training sets with something to cue (SPEC 12.2),
a failed row counting as the
failure penalty (10) times the worst default ``cue_nrmse`` of its dataset (the default
rows of every tuned algorithm and ``none``, computed first).

Trials run on the run executors (local processes or Dask) in fixed-order batches of
``batch`` trials (ask, compute, tell), with the sampler re-seeded from ``(seed, batch)``,
so a seed reproduces the study and a resumed study (Optuna's SQLite storage
``tune.db`` in the out directory; finished rows are skipped) continues exactly. Outputs:
``tuned.toml`` (a run file that reproduces the tuned rows as variants) and ``tune.md``
("default vs tuned, held-out", with seeded bootstrap intervals over datasets).

Tune file::

    out = "reports/tune"
    preset = "default"
    algorithms = ["classical", "lqr"]
    trials = 50           # per algorithm: the same budget for every algorithm
    seed = 1
    batch = 2             # trials per batch (default: the executor's workers)
    train = [...]         # default: synthetic sets and flight sets with split = "train"
    test = [...]          # default: flight sets with split = "test"
    defaults = "preset"   # or "section5": the default rows use the class's defaults,
                          # not the preset's table (rerun a tune that made a table)
    [space.lqr]           # narrow a declared range (it must stay inside it)
    Q = { low = 1e5, high = 1e8 }
    [params.classical]    # fixed parameters (not tuned)
    feedback = true
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from cueing_bench.data.catalog import builtin_datasets
from cueing_bench.errors import ConfigError, RunInterrupted
from cueing_bench.report.leaderboard import FAILURE_PENALTY, SHIFT, shifted_geometric_mean
from cueing_bench.results.table import DEFAULT_VARIANT, atomic_write, write_json
from cueing_bench.runs.config import RunConfig
from cueing_bench.runs.planning import RunPlan, plan_run
from cueing_bench.runs.runner import make_executor
from cueing_bench.runs.store import ResultsDir, progress_printer
from cueing_bench.runs.tasks import RowTask
from cueing_bench.sim.algorithm import CueingAlgorithm, Tunable, refuse_removed_parameters
from cueing_bench.sim.algorithm_registry import get_algorithm
from cueing_bench.tomlfile import read_toml

__all__ = ["EDGE_FRAC", "TuneSpec", "TuneSummary", "at_bound", "run_tune", "sgm_interval"]

_RUN_KEYS = ("out", "preset", "problem", "jobs", "executor", "scheduler", "dask_workers",
             "budget_s", "timeseries")
_KEYS = (*_RUN_KEYS, "algorithms", "trials", "seed", "batch", "train", "test", "space",
         "params", "bootstrap", "defaults")
#: Values of the tune file's ``defaults`` key.
DEFAULTS_FROM = ("preset", "section5")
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


def _space_of(cls: type[CueingAlgorithm], where: str, override: Any) -> dict[str, Tunable]:
    declared: dict[str, Tunable] = dict(getattr(cls, "tunable", {}))
    if not declared:
        raise ConfigError(f"{where}: {cls.algorithm_name()} declares no tunable parameters "
                          "(class attribute tunable)")
    if override is None:
        return declared
    if not isinstance(override, dict):
        raise ConfigError(f"{where} must be a table of ranges")
    space = dict(declared)
    for key, spec in override.items():
        if key not in declared:
            raise ConfigError(f"{where}.{key}: not a tunable parameter of "
                              f"{cls.algorithm_name()}; tunable: {', '.join(declared)}")
        if not isinstance(spec, dict) or not (set(spec) <= {"low", "high", "log", "choices"}):
            raise ConfigError(f"{where}.{key} must be {{ low = ..., high = ... }} or "
                              "{ choices = [...] }")
        base = declared[key]
        try:
            if "choices" in spec:
                new = Tunable(choices=tuple(spec["choices"]))
            else:
                new = Tunable(float(spec.get("low", base.low)),  # type: ignore[arg-type]
                              float(spec.get("high", base.high)),  # type: ignore[arg-type]
                              log=bool(spec.get("log", base.log)), integer=base.integer)
        except (TypeError, ValueError) as exc:
            raise ConfigError(f"{where}.{key}: {exc}") from None
        if not base.contains(new):
            rng = (f"choices {list(base.choices)}" if base.choices is not None
                   else f"[{base.low:g}, {base.high:g}]")
            raise ConfigError(f"{where}.{key}: {spec} lies outside the declared range {rng}")
        space[key] = new
    return space


@dataclass
class TuneSpec:
    """A parsed, validated tune file."""

    path: str
    run: RunConfig
    algorithms: list[str]
    trials: int
    seed: int
    batch: int | None
    train: list[str]
    test: list[str]
    spaces: dict[str, dict[str, Tunable]]
    params: dict[str, dict[str, Any]] = field(default_factory=dict)
    bootstrap: int = 2000
    #: ``preset``: the default rows (and the candidate the trials must beat) use the
    #: preset's defaults (``preset_defaults``); ``section5``: the class's ``defaults``,
    #: so that a tune that produced a preset's table can be rerun against what it
    #: replaced
    defaults: str = "preset"

    @classmethod
    def from_toml(cls, path: str | Path) -> TuneSpec:
        """Read and validate a tune file.

        Raises
        ------
        ConfigError
            Unknown keys or parameters, a bound outside the declared range, no trials,
            overlapping or empty train/test sets (the message names file and key).
        """
        p = Path(path)
        return cls.from_dict(read_toml(p, ConfigError, "tune file"), str(p))

    @classmethod
    def from_dict(cls, data: dict[str, Any], where: str = "tune") -> TuneSpec:
        unknown = sorted(set(data) - set(_KEYS))
        if unknown:
            raise ConfigError(f"{where}: unknown key(s) {', '.join(unknown)}; allowed: "
                              f"{', '.join(sorted(_KEYS))}")
        cfg = RunConfig.from_table(data, _RUN_KEYS, where, out=Path("reports/tune"),
                                   timeseries="none", report=False)

        def integer(key: str, default: int, lo: int, hi: int) -> int:
            v = data.get(key, default)
            if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
                raise ConfigError(f"{where}: {key} must be an integer from {lo} to {hi}, "
                                  f"got {v!r}")
            return v

        trials = integer("trials", 50, 1, 100000)
        seed = integer("seed", 1, 0, 2**31 - 1)
        batch = data.get("batch")
        if batch is not None:
            batch = integer("batch", 1, 1, 1024)
        algos = data.get("algorithms", ["classical", "lqr"])
        if isinstance(algos, str) or not isinstance(algos, list) or not algos:
            raise ConfigError(f"{where}: algorithms must be a non-empty list of names")
        spaces = {}
        space_tbl = data.get("space", {})
        if not isinstance(space_tbl, dict):
            raise ConfigError(f"{where}: space must be a table ([space.lqr])")
        for name in space_tbl:
            if name not in algos:
                raise ConfigError(f"{where}: space.{name}: {name} is not in algorithms")
        params = data.get("params", {})
        if not isinstance(params, dict) or not all(isinstance(v, dict) for v in params.values()):
            raise ConfigError(f"{where}: params must be a table of tables ([params.lqr])")
        for name in algos:
            cls_ = get_algorithm(name)
            spaces[name] = _space_of(cls_, f"{where}: space.{name}", space_tbl.get(name))
            fixed = params.get(name, {})
            bad = sorted(set(fixed) - set(cls_.defaults))
            if bad:
                refuse_removed_parameters(f"{where}: params.{name}", bad)
                raise ConfigError(f"{where}: params.{name}.{bad[0]}: unknown parameter")
            both = sorted(set(fixed) & set(spaces[name]))
            if both:
                raise ConfigError(f"{where}: params.{name}.{both[0]} is tunable; fix it by "
                                  f"narrowing space.{name}.{both[0]} instead")
        # the default pool: every built-in set outside the v2 corpus (whose split by
        # aircraft is its own; a tune file names v2 flights to tune on them)
        infos = [i for i in builtin_datasets() if i.suites != ("v2",)]
        train = data.get("train", [i.name for i in infos if i.split == "train"])
        test = data.get("test", [i.name for i in infos if i.group == "flight"
                                 and i.split == "test"])
        for key, sets in (("train", train), ("test", test)):
            if isinstance(sets, str) or not isinstance(sets, list) or not sets:
                raise ConfigError(f"{where}: {key} must be a non-empty list of dataset names")
        overlap = sorted(set(train) & set(test))
        if overlap:
            raise ConfigError(f"{where}: dataset {overlap[0]!r} is in both train and test")
        boot = integer("bootstrap", 2000, 100, 100000)
        defaults = data.get("defaults", "preset")
        if defaults not in DEFAULTS_FROM:
            raise ConfigError(f"{where}: defaults must be one of {', '.join(DEFAULTS_FROM)}, "
                              f"got {defaults!r}")
        return cls(where, cfg, list(algos), trials, seed, batch, list(train), list(test),
                   spaces, {k: dict(v) for k, v in params.items()}, boot, defaults)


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


def _suggest(trial: Any, space: dict[str, Tunable]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, t in space.items():
        if t.choices is not None:
            out[key] = trial.suggest_categorical(key, list(t.choices))
        elif t.integer:
            out[key] = trial.suggest_int(key, int(t.low), int(t.high), log=t.log)  # type: ignore[arg-type]
        else:
            out[key] = trial.suggest_float(key, float(t.low), float(t.high), log=t.log)  # type: ignore[arg-type]
    return out


@dataclass
class TuneSummary:
    """Outcome of :func:`run_tune`."""

    out: Path
    best: dict[str, dict[str, Any]]
    held_out: dict[str, dict[str, float]]
    n_rows: int
    elapsed_s: float


class _Tuner:
    """One tuning session: the open results directory, the executor, the studies."""

    def __init__(self, spec: TuneSpec) -> None:
        self.spec = spec
        self.executor = make_executor(spec.run)
        self.store = ResultsDir(Path(spec.run.out))
        self.penalty_ref: dict[str, float] = {}

    def plan(self, algorithms: list[str], variants: list[dict[str, Any]],
             datasets: list[str], with_defaults: bool) -> RunPlan:
        s = self.spec
        given = {a: dict(s.params.get(a, {})) for a in algorithms}
        if s.defaults == "section5":  # the class's defaults, given: the table is bypassed
            given = {a: {**get_algorithm(a).defaults, **p} for a, p in given.items()}
        cfg = RunConfig(preset=s.run.preset, problem=dict(s.run.problem), out=s.run.out,
                        datasets=datasets, algorithms=algorithms if with_defaults else [],
                        params={a: p for a, p in given.items() if with_defaults and p},
                        variants=variants, timeseries="none", budget_s=s.run.budget_s,
                        report=False)
        return plan_run(cfg)

    def compute(self, plan: RunPlan, label: str) -> None:
        todo = self.store.pending(plan.tasks)
        self.store.describe_run(self.executor, jobs=self.spec.run.jobs, timing_repeats=1,
                                timeseries="none", problems=[plan.problem],
                                datasets=plan.datasets, code_hashes=plan.code_hashes)
        on_row, close = progress_printer(len(todo), progress=self.progress,
                                         verbose=self.verbose, unit="row")
        try:
            self.store.compute(todo, self.executor, on_row=on_row)
        finally:
            close()

    def score(self, tasks: list[RowTask]) -> float:
        """The objective of a trial's rows (SGM over datasets with the failure penalty)."""
        vals = []
        for t in tasks:
            row = self.store.table.find(t.key)
            if _idle(row):  # nothing to cue: out of the objective, as out of the leaderboard
                continue
            good = (row is not None and row["status"] == "ok"
                    and row.get("cue_nrmse") is not None
                    and not math.isnan(float(row["cue_nrmse"])))
            vals.append(float(row["cue_nrmse"]) if good and row is not None
                        else FAILURE_PENALTY * self.penalty_ref.get(t.dataset, 1.0))
        return shifted_geometric_mean(vals) if vals else math.nan

    progress = True
    verbose = False


def _sampler(seed: int, batch_index: int) -> Any:
    import optuna

    return optuna.samplers.TPESampler(seed=seed * 100003 + batch_index)


def run_tune(spec: TuneSpec, *, progress: bool = True, verbose: bool = False) -> TuneSummary:
    """Run (or resume) the tuning study of every algorithm, then score the best
    parameters on the held-out sets; write ``tuned.toml`` and ``tune.md``.

    Raises
    ------
    CueingBenchError
        Bad input (nothing written), a locked or unreadable results directory.
    RunInterrupted
        Ctrl-C: finished rows and trials are kept; rerun to resume.
    """
    try:
        import optuna
    except ImportError:
        raise ConfigError("cuebench tune needs optuna: pip install 'cueing-bench[tune]'") from None
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    start = time.perf_counter()
    tuner = _Tuner(spec)
    tuner.progress, tuner.verbose = progress, verbose
    store = tuner.store
    # validate everything before writing: the plans of the default and held-out rows
    defaults_train = tuner.plan([*spec.algorithms, "none"], [], spec.train, True)
    tuner.plan(spec.algorithms, [], spec.test, True)
    batch = spec.batch or _workers(spec)
    best: dict[str, dict[str, Any]] = {}
    try:
        tuner.executor.prepare(defaults_train.tasks)
        with store:
            tuner.compute(defaults_train, "defaults")
            for t in defaults_train.tasks:
                row = store.table.find(t.key)
                value = None if row is None else row.get("cue_nrmse")
                if row is not None and row["status"] == "ok" and value is not None and (
                        math.isfinite(float(value))):
                    tuner.penalty_ref[t.dataset] = max(tuner.penalty_ref.get(t.dataset, 1.0),
                                                       float(value))
            storage = f"sqlite:///{(store.out / 'tune.db').resolve()}"
            kept: dict[str, tuple[float, float]] = {}
            for algo in spec.algorithms:
                best[algo], best_value = _tune_one(spec, tuner, algo, storage, batch)
                default_value = tuner.score([t for t in defaults_train.tasks
                                             if t.algorithm == algo])
                if not best_value < default_value:  # the defaults are a candidate too
                    kept[algo] = (default_value, best_value)
                    cls_ = get_algorithm(algo)
                    base = (cls_.defaults if spec.defaults == "section5"
                            else cls_.defaults_for(str(spec.run.preset)))
                    best[algo] = {k: base[k] for k in spec.spaces[algo]}
            variants = [{"name": TUNED, "algorithm": a, "params": {**spec.params.get(a, {}),
                                                                  **best[a]}}
                        for a in spec.algorithms]
            held = tuner.plan(spec.algorithms, variants, spec.test, True)
            tuner.compute(held, "held-out")
            train_tuned = tuner.plan(spec.algorithms, variants, spec.train, False)
            tuner.compute(train_tuned, "train")
            summary = _write_outputs(spec, tuner, held, train_tuned, defaults_train, best,
                                     kept)
    except KeyboardInterrupt:
        raise RunInterrupted(store.out, store.saved, 0) from None
    finally:
        tuner.executor.close()
    return TuneSummary(store.out, best, summary, len(store.table.rows),
                       time.perf_counter() - start)


def _workers(spec: TuneSpec) -> int:
    if spec.run.executor == "dask":
        return spec.run.dask_workers or 2
    return spec.run.jobs


def _tune_one(spec: TuneSpec, tuner: _Tuner, algo: str, storage: str, batch: int
              ) -> tuple[dict[str, Any], float]:
    """The best trial's parameters and training objective of ``algo``'s study."""
    import optuna

    study = optuna.create_study(study_name=f"{algo}", storage=storage, direction="minimize",
                                load_if_exists=True, sampler=_sampler(spec.seed, 0))
    space = spec.spaces[algo]
    fixed = spec.params.get(algo, {})
    done = [t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE]
    n_done = len(done)
    for t in study.trials:  # a trial asked but never told (an interrupt): finish it now
        if t.state == optuna.trial.TrialState.RUNNING:
            study.tell(t.number, state=optuna.trial.TrialState.FAIL)
    while n_done < spec.trials:
        k = min(batch, spec.trials - n_done)
        study.sampler = _sampler(spec.seed, n_done // max(batch, 1) + 1)
        trials = [study.ask() for _ in range(k)]
        points = [_suggest(tr, space) for tr in trials]
        variants = [{"name": f"trial{tr.number:04d}", "algorithm": algo,
                     "params": {**fixed, **pt}} for tr, pt in zip(trials, points, strict=True)]
        plan = tuner.plan([algo], variants, spec.train, False)
        tuner.compute(plan, f"{algo} trials {n_done + 1}-{n_done + k}")
        for tr, v in zip(trials, variants, strict=True):
            mine = [t for t in plan.tasks if t.variant == v["name"]]
            study.tell(tr, tuner.score(mine))
        n_done += k
    complete = [t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE]
    best_trial = min(complete, key=lambda t: (t.value, t.number))
    value = best_trial.value
    return dict(best_trial.params), math.nan if value is None else float(value)


def _idle(row: dict[str, Any] | None) -> bool:
    """A stored ok row of a dataset with nothing to cue (SPEC 12.2): left out of the
    objective and the held-out scores, as the leaderboard leaves it out."""
    if row is None or row.get("status") != "ok":
        return False
    try:
        return float(row.get("nothing_to_cue", 0.0) or 0.0) == 1.0
    except (TypeError, ValueError):
        return False


def _group_scores(tuner: _Tuner, plan: RunPlan, variant: str, algo: str) -> list[float]:
    vals = []
    for t in plan.tasks:
        if t.algorithm != algo or t.variant != variant:
            continue
        row = tuner.store.table.find(t.key)
        if _idle(row):
            continue
        ok = row is not None and row["status"] == "ok" and row.get("cue_nrmse") is not None
        vals.append(float(row["cue_nrmse"]) if ok and row is not None
                    else FAILURE_PENALTY * tuner.penalty_ref.get(t.dataset, 1.0))
    return vals


def _write_outputs(spec: TuneSpec, tuner: _Tuner, held: RunPlan, train_tuned: RunPlan,
                   defaults_train: RunPlan, best: dict[str, dict[str, Any]],
                   kept: dict[str, tuple[float, float]]) -> dict[str, dict[str, float]]:
    out = tuner.store.out
    summary: dict[str, dict[str, float]] = {}
    lines = ["# Tuning: default vs tuned parameters", "",
             f"Equal budget: {spec.trials} trials per algorithm (Optuna TPE, seed {spec.seed},"
             f" batches of {spec.batch or _workers(spec)}), objective the shifted geometric "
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
    lines += ["", "## Training datasets", "", "| algorithm | default SGM | tuned SGM |",
              "|---|---|---|"]
    for algo in spec.algorithms:
        s = summary[algo]
        lines.append(f"| {algo} | {s['default_train']:.4g} | {s['tuned_train']:.4g} |")
    lines += ["", "## Best parameters", ""]
    edge: list[str] = []
    for algo in spec.algorithms:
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
    text = "\n".join(lines) + "\n"
    atomic_write(out / "tune.md", lambda p: p.write_text(text, encoding="utf-8"))
    write_json(out / "tune.json", {"best": best, "summary": summary, "train": spec.train,
                                   "defaults_kept": sorted(kept),
                                   "test": spec.test, "trials": spec.trials, "seed": spec.seed})
    atomic_write(out / "tuned.toml", lambda p: p.write_text(_tuned_toml(spec, best),
                                                            encoding="utf-8"))
    return summary


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v)
    return '"' + str(v).replace("\\", "\\\\").replace('"', '\\"') + '"'


def _tuned_toml(spec: TuneSpec, best: dict[str, dict[str, Any]]) -> str:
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
