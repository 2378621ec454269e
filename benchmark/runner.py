"""``cuebench run``: every selected algorithm on every selected dataset, scored and stored.

The run is validated completely before anything is written (bad preset, override,
algorithm, parameter or dataset: :class:`~benchmark.errors.CueingBenchError`, no output).
Rows whose dataset hash, parameters hash (algorithm parameters + problem) and code version
are unchanged are skipped unless ``rerun``; each finished row is saved at once (atomic
writes), so an interrupted run keeps what it finished and the next run resumes.
"""

from __future__ import annotations

import math
import sys
import time
import tomllib
import traceback
import warnings
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd

from benchmark.algorithm import CueingAlgorithm, params_hash
from benchmark.dataset import Dataset
from benchmark.datasets import builtin_datasets, load_dataset
from benchmark.errors import ConfigError, CueingBenchError, RowTimeoutError
from benchmark.metrics import QUALITY_COLUMNS, TIMING_COLUMNS, score
from benchmark.problem import PRESETS, CueingProblem
from benchmark.provenance import (
    UNHASHABLE,
    algorithm_code_hash,
    code_version,
    git_info,
    machine_info,
    package_versions,
    row_code_hash,
)
from benchmark.registry import get_algorithm, loadable_algorithms, split_label
from benchmark.results import (
    DEFAULT_VARIANT,
    ResultsTable,
    atomic_write,
    read_meta,
    row_label,
    timeseries_file,
    write_json,
)
from benchmark.simulate import TIMESERIES_COLUMNS, run_closed_loop
from benchmark.tomlfile import read_toml

__all__ = ["RunConfig", "RunSummary", "parse_value", "run"]

#: Status of a row whose solver failed on more than this fraction of steps.
SOLVER_FAILURE_FRAC = 0.01
_TS_EXTRA = ("theta_ddot_radps2", "limit_angle", "limit_rate", "limit_accel", "step_time_us")


def parse_value(text: str) -> Any:
    """Parse a command-line value: TOML scalar (number, bool, string, array) or ``none``."""
    if text.strip().lower() in ("none", "null"):
        return None
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


@dataclass
class RunConfig:
    """Everything a run needs; see ``cuebench run --help``.

    Attributes
    ----------
    preset : str
        Problem preset (``thesis``, ``default``, ``realtime``).
    problem : dict
        Preset overrides (SPEC section 4).
    algorithms : list of str or None
        Registered names or ``module:Class``; None = every registered algorithm.
    datasets : list of str or None
        Built-in dataset names; None = every built-in (unless only files are given).
    dataset_files : list of str
        Extra CSV / Parquet files.
    params : dict
        ``{algorithm: {parameter: value}}``.
    out : Path
        Output directory.
    jobs : int
        Parallel worker processes (timings are only comparable at 1).
    rerun : bool
        Recompute rows even when unchanged.
    timeseries : str
        ``parquet``, ``csv`` or ``none``.
    budget_s : float
        Wall-time budget per row [s].
    report : bool
        Build figures and reports at the end.
    """

    preset: str = "default"
    problem: dict[str, Any] = field(default_factory=dict)
    algorithms: list[str] | None = None
    datasets: list[str] | None = None
    dataset_files: list[str] = field(default_factory=list)
    params: dict[str, dict[str, Any]] = field(default_factory=dict)
    variants: list[dict[str, Any]] = field(default_factory=list)
    out: Path = Path("reports/latest")
    jobs: int = 1
    rerun: bool = False
    timeseries: str = "parquet"
    budget_s: float = 600.0
    report: bool = True
    progress: bool = True

    @classmethod
    def from_toml(cls, path: str | Path) -> RunConfig:
        """Read a run file (keys as the attributes; ``[problem]`` and ``[params.ALGO]``)."""
        p = Path(path)
        data = read_toml(p, ConfigError, "run file")
        allowed = {"preset", "problem", "algorithms", "datasets", "dataset_files", "params",
                   "variants", "out", "jobs", "rerun", "timeseries", "budget_s"}
        unknown = sorted(set(data) - allowed)
        if unknown:
            raise ConfigError(f"{p}: unknown key(s) {', '.join(unknown)}; allowed: "
                              f"{', '.join(sorted(allowed))}")
        cfg = cls()
        for key, value in data.items():
            setattr(cfg, key, Path(value) if key == "out" else value)
        return cfg


@dataclass
class RunSummary:
    """Outcome of :func:`run`."""

    out: Path
    n_rows: int
    n_run: int
    n_skipped: int
    n_failed: int
    elapsed_s: float

    @property
    def exit_code(self) -> int:
        """0 when every row is ok, 1 otherwise (SPEC section 9)."""
        return 0 if self.n_failed == 0 else 1


# ---------------------------------------------------------------------- validation
def _task_key(task: dict[str, Any]) -> tuple[str, str, str, str, str]:
    return (task["dataset"], task["algorithm"], task["variant"], task["preset"],
            task["problem_hash"])


def _run_file_variants(cfg: RunConfig) -> dict[str, dict[str, Any]]:
    """``{"algorithm[name]": params}`` of the run file's ``[[variants]]`` tables."""
    out: dict[str, dict[str, Any]] = {}
    for i, v in enumerate(cfg.variants):
        where = f"variants[{i}]"
        if not isinstance(v, dict):
            raise ConfigError(f"{where}: expected a table with name, algorithm, params")
        unknown = sorted(set(v) - {"name", "algorithm", "params"})
        if unknown:
            raise ConfigError(f"{where}: unknown key(s) {', '.join(unknown)}; allowed: "
                              "name, algorithm, params")
        name, algo, params = v.get("name"), v.get("algorithm"), v.get("params", {})
        if not isinstance(name, str) or not name or name == DEFAULT_VARIANT or any(
                c in name for c in "[]/\\\n"):
            raise ConfigError(f"{where}.name must be a non-empty name other than "
                              f"{DEFAULT_VARIANT!r} without brackets or slashes, got {name!r}")
        if not isinstance(algo, str) or not algo:
            raise ConfigError(f"{where}.algorithm must be an algorithm name, got {algo!r}")
        if not isinstance(params, dict):
            raise ConfigError(f"{where}.params must be a table, got {params!r}")
        label = f"{algo}[{name}]"
        if label in out:
            raise ConfigError(f"{where}: variant {label} is declared twice")
        out[label] = params
    return out


def _validate(cfg: RunConfig) -> tuple[list[tuple[str, str, dict[str, Any]]],
                                       list[tuple[str, str, Dataset]], dict[str, Any]]:
    """Resolve algorithms and datasets (loaded once, here) and check every option; write
    nothing. Returns the algorithm names, ``(name, source, dataset)`` and the problem."""
    if cfg.preset not in PRESETS:
        raise ConfigError(f"--preset {cfg.preset!r} unknown; allowed: {', '.join(PRESETS)}")
    if cfg.timeseries not in ("parquet", "csv", "none"):
        raise ConfigError(f"--timeseries {cfg.timeseries!r} unknown; allowed: parquet, csv, none")
    if not isinstance(cfg.jobs, int) or cfg.jobs < 1:
        raise ConfigError(f"--jobs must be a positive integer, got {cfg.jobs!r}")
    if not (isinstance(cfg.budget_s, (int, float)) and cfg.budget_s > 0):
        raise ConfigError(f"budget_s must be > 0 s, got {cfg.budget_s!r}")
    if cfg.datasets is None:
        ds_names = [] if cfg.dataset_files else [
            d.name for d in builtin_datasets(default_run_only=True)]
    else:
        ds_names = list(dict.fromkeys(cfg.datasets))
    datasets: list[tuple[str, str, Dataset]] = []
    for d in ds_names:
        datasets.append((d, d, load_dataset(d)))  # raises DatasetError naming it
    for f in cfg.dataset_files:
        ds = load_dataset(f)
        datasets.append((ds.name, str(f), ds))
    seen: set[str] = set()
    for name, _, _ in datasets:
        if name in seen:
            raise ConfigError(f"dataset name {name!r} appears twice in the run")
        seen.add(name)
    if not datasets:
        raise ConfigError("no datasets selected")
    problem = CueingProblem.from_preset(cfg.preset, **cfg.problem)
    if cfg.algorithms is None:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            names = [s.name for s in loadable_algorithms()
                     if get_algorithm(s.name).in_default_run]
        for w in caught:
            print(f"warning: {w.message}", file=sys.stderr)
        labels = []
        for n in names:  # the default run adds each algorithm's declared variants
            labels.append(n)
            labels.extend(f"{n}[{v}]" for v in get_algorithm(n).variants)
    else:
        labels = list(dict.fromkeys(cfg.algorithms))
    run_variants = _run_file_variants(cfg)
    labels.extend(lb for lb in run_variants if lb not in labels)
    if not labels:
        raise ConfigError("no algorithms selected")
    rows: list[tuple[str, str, dict[str, Any]]] = []
    for label in labels:
        name, variant = split_label(label)
        cls = get_algorithm(name)
        if variant is None:
            rows.append((name, DEFAULT_VARIANT, dict(cfg.params.get(name, {}))))
        elif label in run_variants:
            rows.append((name, variant, dict(run_variants[label])))
        elif variant in cls.variants:
            rows.append((name, variant, dict(cls.variants[variant])))
        else:
            known = ", ".join(cls.variants) or "none"
            raise ConfigError(f"algorithm {label!r}: {name} declares no variant {variant!r} "
                              f"(declared: {known}; a run file can add [[variants]])")
    default_names = {n for n, v, _ in rows if v == DEFAULT_VARIANT}
    for algo in cfg.params:
        if algo not in default_names:
            raise ConfigError(f"--param {algo}.*: algorithm {algo!r} is not in the run "
                              f"(selected: {', '.join(sorted(default_names)) or 'none'})")
    for name, variant, params in rows:
        cls = get_algorithm(name)
        unknown = sorted(set(params) - set(cls.defaults))
        if unknown:
            where = f"--param {name}" if variant == DEFAULT_VARIANT else f"variant {variant}"
            raise ConfigError(f"{where}.{unknown[0]}: unknown parameter; allowed: "
                              f"{', '.join(sorted(cls.defaults)) or 'none'}")
        try:  # values are checked by the algorithm itself; plugin crashes fail their rows
            cls(problem.design_view(), **params)
        except ConfigError:
            raise
        except Exception:
            pass
    return rows, datasets, problem.describe()


# ---------------------------------------------------------------------- one row
def _row_base(dataset: str, algorithm: str, cfg_preset: str) -> dict[str, Any]:
    row: dict[str, Any] = {"dataset": dataset, "algorithm": algorithm, "preset": cfg_preset}
    for col in QUALITY_COLUMNS + TIMING_COLUMNS:
        row[col] = math.nan
    return row


def _write_timeseries(frame: Any, path: Path, fmt: str) -> None:
    cols = list(TIMESERIES_COLUMNS) + list(_TS_EXTRA)
    out = pd.DataFrame({c: frame[c].to_numpy() for c in cols})  # no attrs into the file
    if fmt == "parquet":
        atomic_write(path, lambda p: out.to_parquet(p, index=False, compression="zstd"))
    else:
        atomic_write(path, lambda p: out.to_csv(p, index=False, float_format="%.17g"))


def run_row(task: dict[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
    """Run one (dataset, algorithm) row; never raises for algorithm faults.

    Returns the results row and the algorithm's design (empty when it failed).
    """
    row = _row_base(task["dataset"], task["algorithm"], task["preset"])
    row.update(variant=task["variant"], problem_hash=task["problem_hash"],
               params_hash=task["params_hash"], code_version=task["code_version"],
               code_hash=task["code_hash"], dataset_hash=task["dataset_hash"], status="ok",
               message="")
    design: dict[str, Any] = {}
    problem = CueingProblem.from_preset(task["preset"], **task["problem"])
    dataset: Dataset = task["dataset_obj"]
    if dataset.name != task["dataset"]:
        dataset = Dataset(task["dataset"], dataset.t_s, dataset.f_mps2, dataset.platform_mps2,
                          dataset.kind, dataset.step_time_s, dataset.metadata,
                          dataset.heave_exact_mps2)
    try:
        cls = get_algorithm(task["algorithm"])
        view = problem.design_view()  # the algorithm's own, immutable copy
        t0 = time.perf_counter()
        algo: CueingAlgorithm = cls(view, **task["params"])
        setup_s = time.perf_counter() - t0
        design = algo.design()
        sim = run_closed_loop(problem, algo, dataset, budget_s=task["budget_s"])
        frame = sim.frame
    except RowTimeoutError as exc:
        row.update(status="timeout", message=str(exc))
        return row, design
    except Exception as exc:
        msg = str(exc) if isinstance(exc, CueingBenchError) else (
            f"{type(exc).__name__}: {exc}")
        if not isinstance(exc, CueingBenchError):
            tb = traceback.extract_tb(exc.__traceback__)
            if tb:
                msg += f" (at {Path(tb[-1].filename).name}:{tb[-1].lineno})"
        row.update(status="error", message=msg.replace("\n", " "))
        return row, design
    metrics = score(frame, problem.describe(), kind=dataset.kind,
                    step_time_s=dataset.step_time_s, step_time_ns=sim.step_time_ns)
    row.update(metrics)
    row["setup_time_s"] = setup_s
    row["command_violation_count"] = sim.command_violation_count
    failures = sim.solver_failure_count
    row["solver_failure_count"] = failures
    if failures > SOLVER_FAILURE_FRAC * sim.n_steps:
        row.update(status="solver_failure",
                   message=f"solver failed or hit its limit on {failures} of "
                           f"{sim.n_steps} steps")
    if task["timeseries"] != "none":
        ext = "parquet" if task["timeseries"] == "parquet" else "csv"
        path = timeseries_file(Path(task["out"]), task["dataset"], task["algorithm"], ext,
                               variant=task["variant"], problem_hash=task["problem_hash"])
        _write_timeseries(frame, path, task["timeseries"])
    return row, design


# ---------------------------------------------------------------------- the run
def _progress(total: int, enabled: bool) -> Any:
    if not enabled or not sys.stderr.isatty():
        return None
    from tqdm import tqdm

    return tqdm(total=total, unit="row", file=sys.stderr, dynamic_ncols=True)


def run(config: RunConfig | None = None, **kwargs: Any) -> RunSummary:
    """Run the benchmark (what ``cuebench run`` does).

    Parameters
    ----------
    config : RunConfig, optional
        The run; keyword arguments override its attributes (e.g. ``algorithms=["lqr"]``).

    Returns
    -------
    RunSummary
        Counts and the exit code (0 all ok, 1 some rows failed).

    Raises
    ------
    CueingBenchError
        Bad input or configuration; nothing is written then.
    """
    cfg = config or RunConfig()
    for key, value in kwargs.items():
        if not hasattr(cfg, key):
            raise ConfigError(f"run(): unknown option {key!r}")
        setattr(cfg, key, Path(value) if key == "out" else value)
    start = time.perf_counter()
    rows, datasets, problem_desc = _validate(cfg)
    out = Path(cfg.out)
    version = code_version()

    prob = CueingProblem.from_preset(cfg.preset, **cfg.problem)
    p_hash = prob.problem_hash
    tasks: list[dict[str, Any]] = []
    for ds_name, ds_source, ds in datasets:
        ds_hash = ds.content_hash()
        for algo, variant, given in rows:
            cls = get_algorithm(algo)
            params = dict(cls.defaults)
            params.update(given)
            tasks.append({
                "dataset": ds_name, "dataset_source": ds_source, "dataset_obj": ds,
                "dataset_hash": ds_hash, "algorithm": algo, "variant": variant,
                "params": given, "problem_hash": p_hash,
                "params_hash": params_hash(algo, {"params": params, "problem": problem_desc}),
                "preset": cfg.preset, "problem": cfg.problem, "code_version": version,
                "code_hash": row_code_hash(algorithm_code_hash(cls)),
                "timeseries": cfg.timeseries, "out": str(out), "budget_s": float(cfg.budget_s),
                "full_params": params,
            })

    out.mkdir(parents=True, exist_ok=True)
    table = ResultsTable(out)
    try:
        meta = read_meta(out)
    except CueingBenchError:
        meta = {}
    meta.update({
        "suite": "cueing-bench", "code_version": version, "git": git_info(),
        "packages": package_versions(), "machine": machine_info(), "jobs": cfg.jobs,
        "timeseries": cfg.timeseries, "preset": cfg.preset, "problem": problem_desc,
        "timing_note": "step times are comparable only for runs with jobs = 1",
    })
    meta.setdefault("algorithms", {})
    meta.setdefault("datasets", {})
    meta.setdefault("problems", {})[p_hash] = problem_desc

    todo = []
    skipped = 0
    for task in tasks:
        old = table.find(_task_key(task))
        unchanged = (old is not None and old.get("params_hash") == task["params_hash"]
                     and old.get("dataset_hash") == task["dataset_hash"]
                     and old.get("code_hash") == task["code_hash"]
                     and task["code_hash"] != UNHASHABLE)
        if unchanged and not cfg.rerun:
            skipped += 1
        else:
            todo.append(task)
    groups = {info.name: info.group for info in builtin_datasets()}
    for ds_name, ds_source, ds in datasets:
        meta["datasets"][ds_name] = {
            "source": ds.source, "kind": ds.kind, "duration_s": ds.duration_s,
            "sample_rate_hz": ds.sample_rate_hz, "hash": ds.content_hash(),
            "step_time_s": ds.step_time_s,
            "peak_demand_mps2": float(abs(ds.heave_demand_mps2).max()),
            # a dataset file (source: its path) counts as a recorded flight log
            "group": groups.get(ds_name, "flight") if ds_source == ds_name else "flight",
        }

    def record(task: dict[str, Any], row: dict[str, Any], design: dict[str, Any]) -> None:
        table.put(row)
        table.save()
        label = row_label(task["algorithm"], task["variant"])
        cls = get_algorithm(task["algorithm"])
        entry = meta["algorithms"].setdefault(label, {})
        entry.update(algorithm=task["algorithm"], variant=task["variant"],
                     reference=bool(cls.reference))
        old = entry.setdefault("problems", {}).get(task["problem_hash"], {})
        entry["problems"][task["problem_hash"]] = {
            "params": task["full_params"], "params_hash": task["params_hash"],
            "code_hash": task["code_hash"], "design": design or old.get("design", {}),
        }
        write_json(out / "results.meta.json", meta)

    write_json(out / "results.meta.json", meta)
    bar = _progress(len(todo), cfg.progress)
    n_done = 0

    def announce(task: dict[str, Any], row: dict[str, Any], secs: float) -> None:
        nonlocal n_done
        n_done += 1
        line = (f"[{n_done}/{len(todo)}] {row_label(task['algorithm'], task['variant'])} on "
                f"{task['dataset']}: "
                f"{row['status']}" + (f" ({row['message']})" if row["message"] else "")
                + f" in {secs:.1f} s")
        if bar is not None:
            bar.set_postfix_str(f"{task['dataset']} / {task['algorithm']}")
            bar.update(1)
            if row["status"] != "ok":
                bar.write(line)
        elif cfg.progress:
            print(line, file=sys.stderr, flush=True)

    try:
        if cfg.jobs == 1:
            for task in todo:
                if bar is not None:
                    bar.set_postfix_str(f"{task['dataset']} / {task['algorithm']}")
                t0 = time.perf_counter()
                row, design = run_row(task)
                record(task, row, design)
                announce(task, row, time.perf_counter() - t0)
        else:
            with ProcessPoolExecutor(max_workers=cfg.jobs) as pool:
                pending: dict[Future[Any], tuple[dict[str, Any], float]] = {
                    pool.submit(run_row, task): (task, time.perf_counter()) for task in todo}
                while pending:
                    finished, _ = wait(pending, return_when=FIRST_COMPLETED)
                    for fut in finished:
                        task, t0 = pending.pop(fut)
                        row, design = fut.result()
                        record(task, row, design)
                        announce(task, row, time.perf_counter() - t0)
    finally:
        if bar is not None:
            bar.close()

    frame = table.frame([_task_key(t) for t in tasks])  # the rows this run selected
    n_failed = int((frame["status"] != "ok").sum())
    if cfg.report:
        from benchmark.report import build_report

        build_report(out)
    return RunSummary(out, len(frame), len(todo), skipped, n_failed,
                      time.perf_counter() - start)

