"""``cuebench tune TUNE.toml``: equal-budget tuning, then a held-out comparison.

Every algorithm gets the same number of trials (default 50) of a seeded Optuna TPE
sampler over the parameters it declares ``tunable`` (bounds and scale, or choices), on the
training datasets; its best parameters are then scored, beside its defaults, on held-out
datasets it never saw. The defaults are trial 0 of every study (:mod:`.tune_study`), so
the tuned parameters are never worse than the defaults on the training objective; where
a default lies outside the search space they are scored beside the study and the better
of the two is kept, and ``tune.md`` says so. Tuned parameters worse than the defaults on
the held-out sets are a warning (stderr and ``tune.md``). The
objective is the leaderboard's: the shifted geometric mean
(shift 0.01) of ``cue_nrmse`` over the training sets with something to cue (SPEC 12.2),
a failed row counting as the
failure penalty (10) times the worst default ``cue_nrmse`` of its dataset (the default
rows of every tuned algorithm and ``none``, computed first).

Trials run on the run executors (local processes or Dask) in fixed-order batches of
``batch`` trials (ask, compute, tell), with the sampler re-seeded from ``(seed, batch)``,
so a seed reproduces the study and a study resumed at a batch boundary (Optuna's SQLite
storage ``tune.db`` in the out directory; finished rows are skipped) continues exactly;
batches end at multiples of ``batch`` trials, trial 0 (the defaults) included. Progress:
``ALGO: trial k/N`` on stderr after every trial (``--trials N`` overrides the file). Outputs:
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
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from cueing_bench.data.catalog import builtin_datasets
from cueing_bench.errors import ConfigError, RunInterrupted
from cueing_bench.report.leaderboard import FAILURE_PENALTY, shifted_geometric_mean
from cueing_bench.runs.config import RunConfig
from cueing_bench.runs.planning import RunPlan, plan_run
from cueing_bench.runs.runner import make_executor
from cueing_bench.runs.store import ResultsDir, progress_printer
from cueing_bench.runs.tasks import RowTask
from cueing_bench.runs.tune_outputs import (
    EDGE_FRAC,
    TUNED,
    at_bound,
    idle_row,
    sgm_interval,
    write_outputs,
)
from cueing_bench.runs.tune_resume import SPEC_ATTR, check_resume, study_spec
from cueing_bench.sim.algorithm import CueingAlgorithm, Tunable, refuse_removed_parameters
from cueing_bench.sim.algorithm_registry import get_algorithm
from cueing_bench.tomlfile import read_toml

__all__ = ["EDGE_FRAC", "MAX_TRIALS", "TUNED", "TuneSpec", "TuneSummary", "at_bound",
           "checked_trials", "idle_row", "run_tune", "sgm_interval", "workers_of"]

_RUN_KEYS = ("out", "preset", "problem", "jobs", "executor", "scheduler", "dask_workers",
             "budget_s", "timeseries", "figure_format")
_KEYS = (*_RUN_KEYS, "algorithms", "trials", "seed", "batch", "train", "test", "space",
         "params", "bootstrap", "defaults")
#: Values of the tune file's ``defaults`` key.
DEFAULTS_FROM = ("preset", "section5")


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

        trials = checked_trials(data.get("trials", 50), f"{where}: trials")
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


#: The largest number of trials per algorithm a tune file or ``--trials`` may ask for.
MAX_TRIALS = 100000


def checked_trials(value: Any, where: str) -> int:
    """``value`` as a number of trials (1 to :data:`MAX_TRIALS`).

    Raises
    ------
    ConfigError
        Not an integer in range (the message names ``where``).
    """
    if isinstance(value, bool) or not isinstance(value, int) or not 1 <= value <= MAX_TRIALS:
        raise ConfigError(f"{where} must be an integer from 1 to {MAX_TRIALS}, got {value!r}")
    return value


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
    #: one line each: an algorithm whose tuned parameters score worse than its
    #: defaults on the held-out datasets
    warnings: list[str] = field(default_factory=list)


class _Tuner:
    """One tuning session: the open results directory, the executor, the studies."""

    def __init__(self, spec: TuneSpec) -> None:
        self.spec = spec
        self.executor = make_executor(spec.run)
        self.store = ResultsDir(Path(spec.run.out))
        self.penalty_ref: dict[str, float] = {}
        self.studies = {}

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
            if idle_row(row):  # nothing to cue: out of the objective, as out of the leaderboard
                continue
            good = (row is not None and row["status"] == "ok"
                    and row.get("cue_nrmse") is not None
                    and not math.isnan(float(row["cue_nrmse"])))
            vals.append(float(row["cue_nrmse"]) if good and row is not None
                        else FAILURE_PENALTY * self.penalty_ref.get(t.dataset, 1.0))
        return shifted_geometric_mean(vals) if vals else math.nan

    progress = True
    verbose = False
    #: the finished Optuna study of each algorithm (for tune.md's figures)
    studies: dict[str, Any]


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
    batch = max(1, spec.batch or workers_of(spec))
    specs = {a: study_spec(spec, a, batch) for a in spec.algorithms}
    check_resume(Path(spec.run.out) / "tune.db", specs)  # before any work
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
            beside: dict[str, list[str]] = {}
            for algo in spec.algorithms:
                cls_ = get_algorithm(algo)
                base = (cls_.defaults if spec.defaults == "section5"
                        else cls_.defaults_for(str(spec.run.preset)))
                defaults = {k: base[k] for k in spec.spaces[algo]}
                default_value = tuner.score([t for t in defaults_train.tasks
                                             if t.algorithm == algo])
                best[algo], best_value, outside = _tune_one(spec, tuner, algo, storage,
                                                            batch, defaults, default_value,
                                                            specs[algo])
                if outside:
                    beside[algo] = outside
                if not best_value < default_value:  # the defaults are a candidate too
                    kept[algo] = (default_value, best_value)
                    best[algo] = defaults
            variants = [{"name": TUNED, "algorithm": a, "params": {**spec.params.get(a, {}),
                                                                  **best[a]}}
                        for a in spec.algorithms]
            held = tuner.plan(spec.algorithms, variants, spec.test, True)
            tuner.compute(held, "held-out")
            train_tuned = tuner.plan(spec.algorithms, variants, spec.train, False)
            tuner.compute(train_tuned, "train")
            summary, warnings = write_outputs(spec, tuner, held, train_tuned,
                                              defaults_train, best, kept, beside, batch)
    except KeyboardInterrupt:
        raise RunInterrupted(store.out, store.saved, 0) from None
    finally:
        tuner.executor.close()
    return TuneSummary(store.out, best, summary, len(store.table.rows),
                       time.perf_counter() - start, warnings)


def workers_of(spec: TuneSpec) -> int:
    if spec.run.executor == "dask":
        return spec.run.dask_workers or 2
    return spec.run.jobs


def _tune_one(spec: TuneSpec, tuner: _Tuner, algo: str, storage: str, batch: int,
              defaults: dict[str, Any], default_value: float, stored: dict[str, Any]
              ) -> tuple[dict[str, Any], float, list[str]]:
    """The best trial's parameters and training objective of ``algo``'s study, and the
    defaults that lie outside its search space (then not trial 0: scored beside it)."""
    import optuna
    from cueing_bench.runs.tune_study import add_defaults_trial, outside_space

    study = optuna.create_study(study_name=f"{algo}", storage=storage, direction="minimize",
                                load_if_exists=True, sampler=_sampler(spec.seed, 0))
    study.set_user_attr(SPEC_ATTR, stored)  # checked by check_resume on the next run
    space = spec.spaces[algo]
    fixed = spec.params.get(algo, {})
    for t in study.trials:  # a trial asked but never told (an interrupt): finish it now
        if t.state == optuna.trial.TrialState.RUNNING:
            study.tell(t.number, state=optuna.trial.TrialState.FAIL)
    in_study = add_defaults_trial(study, defaults, space, default_value)
    done = [t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE]
    n_done = len(done)
    say = _trial_printer(algo, spec.trials, tuner.progress)
    if in_study and n_done == 1:
        say(1, "the defaults", default_value, default_value)
    while n_done < spec.trials:
        # batches end at multiples of ``batch`` trials, trial 0 included, so a study
        # resumed at such a boundary is the uninterrupted study
        k = min(batch - n_done % batch, spec.trials - n_done)
        study.sampler = _sampler(spec.seed, n_done // batch + 1)
        trials = [study.ask() for _ in range(k)]
        points = [_suggest(tr, space) for tr in trials]
        variants = [{"name": f"trial{tr.number:04d}", "algorithm": algo,
                     "params": {**fixed, **pt}} for tr, pt in zip(trials, points, strict=True)]
        plan = tuner.plan([algo], variants, spec.train, False)
        tuner.compute(plan, f"{algo} trials {n_done + 1}-{n_done + k}")
        for tr, v in zip(trials, variants, strict=True):
            mine = [t for t in plan.tasks if t.variant == v["name"]]
            value = tuner.score(mine)
            study.tell(tr, value)
            n_done += 1
            say(n_done, v["name"], value, float(study.best_value))
    complete = [t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE]
    best_trial = min(complete, key=lambda t: (t.value, t.number))
    best_value = best_trial.value
    outside = [] if in_study else outside_space(defaults, space)
    tuner.studies[algo] = study
    return (dict(best_trial.params), math.nan if best_value is None else float(best_value),
            outside)


def _trial_printer(algo: str, n_trials: int, progress: bool) -> Any:
    """``algo: trial k/N ...`` on stderr after each trial (nothing with ``-q``)."""

    def say(k: int, what: str, value: float, best: float) -> None:
        if progress:
            print(f"{algo}: trial {k}/{n_trials} ({what}) objective {value:.4g}, best so "
                  f"far {best:.4g}", file=sys.stderr, flush=True)

    return say
