"""From a :class:`~cueing_bench.runs.config.RunConfig` to the list of row tasks, writing nothing.

Everything is validated here, before the first row runs or a file is touched: preset and
overrides, algorithms, variants and their parameters, datasets (loaded once; their
resampled size checked against the problem's simulation period), the output path.
"""

from __future__ import annotations

import sys
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from cueing_bench.data.catalog import builtin_datasets, load_dataset, load_file
from cueing_bench.data.dataset import Dataset
from cueing_bench.errors import ConfigError, DatasetError
from cueing_bench.model.overrides import PRESETS
from cueing_bench.model.problem import CueingProblem
from cueing_bench.results.provenance import algorithm_code_hash, code_version, row_code_hash
from cueing_bench.results.table import DEFAULT_VARIANT, row_label
from cueing_bench.runs.config import RunConfig
from cueing_bench.runs.tasks import RowTask
from cueing_bench.sim.algorithm import params_hash, refuse_removed_parameters
from cueing_bench.sim.algorithm_registry import (
    get_algorithm,
    import_path,
    is_builtin,
    loadable_algorithms,
    split_label,
)
from cueing_bench.sim.per_channel import build_algorithm

__all__ = ["RunPlan", "plan_run"]


@dataclass(frozen=True)
class RunPlan:
    """A validated run: the problem, the datasets, the rows and their tasks."""

    problem: CueingProblem
    datasets: list[tuple[str, str, Dataset]]
    rows: list[tuple[str, str, dict[str, Any]]]
    tasks: list[RowTask]
    code_hashes: dict[str, str]

    @property
    def problem_description(self) -> dict[str, Any]:
        return self.problem.describe()


def _run_file_variants(cfg: RunConfig) -> dict[str, dict[str, Any]]:
    """``{"algorithm[name]": params}`` of the run file's ``[[variants]]`` tables."""
    out: dict[str, dict[str, Any]] = {}
    for i, v in enumerate(cfg.variants):
        where = f"variants[{i}]"
        unknown = sorted(set(v) - {"name", "algorithm", "params"})
        if unknown:
            raise ConfigError(f"{where}: unknown key(s) {', '.join(unknown)}; allowed: "
                              "name, algorithm, params")
        name, algo, params = v.get("name"), v.get("algorithm"), v.get("params", {})
        if not isinstance(name, str) or not name or name == DEFAULT_VARIANT or any(
                c in name for c in "[]/\\\n\r\t"):
            raise ConfigError(f"{where}.name must be a non-empty name other than "
                              f"{DEFAULT_VARIANT!r} without brackets, slashes or control "
                              f"characters, got {name!r}")
        if not isinstance(algo, str) or not algo:
            raise ConfigError(f"{where}.algorithm must be an algorithm name, got {algo!r}")
        if not isinstance(params, dict):
            raise ConfigError(f"{where}.params must be a table, got {params!r}")
        label = f"{algo}[{name}]"
        if label in out:
            raise ConfigError(f"{where}: variant {label} is declared twice")
        out[label] = params
    return out


def _select_rows(cfg: RunConfig, problem: CueingProblem, validate: str = "rows"
                 ) -> list[tuple[str, str, dict[str, Any]]]:
    """``(algorithm, variant, params)`` of every selected row of one dataset.

    ``validate``: ``rows`` builds every built-in row's algorithm with its parameters (a
    bad value is a ConfigError before anything runs); ``values`` builds one per distinct
    parameter value (``{key: value}`` on the defaults), for sweeps of thousands of
    points (a value that is only bad in combination then fails its own rows)."""
    if cfg.algorithms is None:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            names = [s.name for s in loadable_algorithms()
                     if get_algorithm(s.name).in_default_run]
        for w in caught:
            print(f"warning: {w.message}", file=sys.stderr)
        labels: list[str] = []
        for n in names:  # the default run adds each algorithm's declared variants
            labels.append(n)
            labels.extend(f"{n}[{v}]" for v in get_algorithm(n).variants)
    else:
        labels = list(dict.fromkeys(a.strip() for a in cfg.algorithms))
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
    built: set[tuple[str, str, str]] = set()
    for name, variant, params in rows:
        cls = get_algorithm(name)
        unknown = sorted(set(params) - set(cls.defaults))
        if unknown:
            where = (f"--param {name}" if variant == DEFAULT_VARIANT
                     else f"variant {row_label(name, variant)}")
            refuse_removed_parameters(where, unknown)
            raise ConfigError(f"{where}.{unknown[0]}: unknown parameter; allowed: "
                              f"{', '.join(sorted(cls.defaults)) or 'none'}")
        if not is_builtin(name):
            continue  # a plugin's own setup runs only in its (isolated) rows
        checks = [params] if validate == "rows" else [
            {k: v} for k, v in params.items() if (name, k, repr(v)) not in built]
        for one in checks:
            if validate != "rows":
                built.update((name, k, repr(v)) for k, v in one.items())
            try:  # the built-ins check their values here, before anything runs, built
                # as their rows build them (per channel where the harness wraps them)
                build_algorithm(cls, problem.design_view(), **one)
            except ConfigError as exc:
                if validate == "rows":
                    raise
                raise ConfigError(f"variant {row_label(name, variant)}: {exc}") from None
            except Exception:
                pass
    return rows


_LOADED: dict[tuple[str, bool, float, int], Dataset] = {}


def _load_cached(name: str, *, as_file: bool = False) -> Dataset:
    """Load a dataset once per process (a tune plans many batches on the same sets);
    files are keyed by path, modification time and size, so an edited file reloads.
    ``as_file``: ``name`` is a path (``--dataset-file``), even where a built-in dataset
    has the same name."""
    p = Path(name)
    stamp = (p.stat().st_mtime, p.stat().st_size) if p.is_file() else (0.0, 0)
    key = (name, as_file, *stamp)
    if key not in _LOADED:
        if len(_LOADED) > 64:
            _LOADED.clear()
        if as_file and not p.exists():
            raise DatasetError(f"--dataset-file {name}: no such file")
        _LOADED[key] = load_file(p) if as_file else load_dataset(name)
    return _LOADED[key]


def _select_datasets(cfg: RunConfig, sim_dt_s: float) -> list[tuple[str, str, Dataset]]:
    suite = cfg.selected_suite()
    if suite is not None:
        ds_names = [d.name for d in builtin_datasets(suite=suite)]
    else:
        ds_names = list(dict.fromkeys(d.strip() for d in cfg.datasets or []))
    datasets: list[tuple[str, str, Dataset]] = []
    for d in ds_names:
        datasets.append((d, d, _load_cached(d)))  # raises DatasetError naming it
    for f in cfg.dataset_files:
        ds = _load_cached(str(f), as_file=True)
        datasets.append((ds.name, str(f), ds))
    seen: set[str] = set()
    for name, source, ds in datasets:
        if name in seen:
            raise ConfigError(f"dataset name {name!r} appears twice in the run ({source})")
        seen.add(name)
        ds.check_resample(sim_dt_s)  # refuses a resampled size past the limit, up front
    if not datasets:
        raise ConfigError("no datasets selected")
    return datasets


def plan_run(cfg: RunConfig, *, validate: str = "rows") -> RunPlan:
    """Validate ``cfg`` completely and build the row tasks; nothing is written.

    ``validate = "values"`` (sweeps) checks each distinct parameter value once instead of
    building every row's algorithm (:func:`_select_rows`).

    Raises
    ------
    CueingBenchError
        Any invalid option, algorithm, parameter, variant or dataset.
    """
    cfg.check()
    cfg.preset = cfg.resolved_preset()
    if cfg.preset not in PRESETS:
        raise ConfigError(f"--preset {cfg.preset!r} unknown; allowed: {', '.join(PRESETS)}")
    out = Path(cfg.out)
    if out.exists() and not out.is_dir():
        raise ConfigError(f"--out {out}: exists and is not a directory")
    problem = CueingProblem.from_preset(cfg.preset, **cfg.problem)
    datasets = _select_datasets(cfg, problem.sim_dt_s)
    rows = _select_rows(cfg, problem, validate)
    desc = problem.describe()
    version = code_version()
    sys_path = tuple(import_path())
    hashes: dict[str, str] = {}
    tasks: list[RowTask] = []
    suite = cfg.selected_suite()
    classes = {d.name: d.klass for d in builtin_datasets()}
    for name, _, _ in rows:
        if name not in hashes:
            hashes[name] = algorithm_code_hash(get_algorithm(name))
    for ds_name, source, ds in datasets:
        ds_hash = ds.content_hash()
        ds_class = classes.get(ds_name, "file") if source == ds_name else "file"
        for algo, variant, given in rows:
            cls = get_algorithm(algo)
            full = cls.defaults_for(cfg.preset)
            full.update(given)
            tasks.append(RowTask(
                dataset=ds_name, data=ds, algorithm=algo, variant=variant, params=given,
                full_params=full, preset=cfg.preset, problem=dict(cfg.problem),
                problem_hash=problem.problem_hash,
                params_hash=params_hash(algo, {"params": full, "problem": desc}),
                dataset_hash=ds_hash, code_hash=row_code_hash(hashes[algo]),
                code_version=version, timeseries=cfg.timeseries,
                budget_s=float(cfg.budget_s), timing_repeats=cfg.timing_repeats,
                sys_path=sys_path, suite=suite or "",
                dataset_class=ds_class))
    return RunPlan(problem, datasets, rows, tasks, hashes)
