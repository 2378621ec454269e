"""``cuebench sweep SWEEP.toml``: a grid over algorithm parameters and problem overrides.

Every point of a sweep is a variant row set (SPEC 11.4): its algorithm parameters give the
variant (named after them, e.g. ``lqr[Q=1e+06,r1=12500]``), its problem overrides give it
its own problem hash, so one results directory holds the whole sweep, a rerun resumes it
(finished points are skipped) and tables and figures group across problem hashes.

Sweep file::

    out = "reports/sweep_lqr"          # default reports/sweep
    preset = "default"
    datasets = ["thesis_step", "step_8mps2"]   # default: suite v1's 17 sets
    timeseries = "none"                # default none (a sweep has many rows)
    [problem]                          # overrides every point shares
    quantize = true
    [[sweep]]
    algorithm = "lqr"
    params = { feedback = true }       # fixed for this block
    grid = { Q = [1e5, 1e6, 5.5e6], r1 = [1e3, 1.25e4] }     # cartesian product
    # points = [{ Q = 1e5 }, { Q = 1e6, r1 = 1e3 }]          # or listed points
    problem_grid = { "design.stiffness_Npm" = [1.6e4, 2.4e4] }  # crossed with the above
    # problem_points = [{ quantize = false }, { quantum_at = "motor" }]

plus the run options ``jobs``, ``executor``, ``scheduler``, ``dask_workers``,
``budget_s``, ``timing_repeats``.
"""

from __future__ import annotations

import itertools
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from cueing_bench.errors import ConfigError, RunInterrupted
from cueing_bench.results.table import DEFAULT_VARIANT, row_label, write_json
from cueing_bench.runs.config import RunConfig
from cueing_bench.runs.planning import RunPlan, plan_run
from cueing_bench.runs.runner import make_executor
from cueing_bench.runs.store import ResultsDir, progress_printer
from cueing_bench.sim.algorithm import refuse_removed_parameters
from cueing_bench.sim.algorithm_registry import get_algorithm
from cueing_bench.tomlfile import read_toml

__all__ = ["SweepPoint", "SweepSpec", "SweepSummary", "run_sweep"]

_RUN_KEYS = ("out", "preset", "problem", "datasets", "dataset_files", "timeseries", "jobs",
             "executor", "scheduler", "dask_workers", "budget_s", "timing_repeats",
             "figure_format")
_BLOCK_KEYS = ("algorithm", "params", "grid", "points", "problem_grid", "problem_points")


def format_value(v: Any) -> str:
    """A parameter value as it appears in a variant name (``1e+06``, ``true``, ``segment``)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return f"{v:.6g}"
    return str(v)


def variant_name(params: dict[str, Any]) -> str:
    """The variant name of a parameter point: ``k1=v1,k2=v2`` sorted by key, or
    ``default`` for none."""
    if not params:
        return DEFAULT_VARIANT
    return ",".join(f"{k}={format_value(params[k])}" for k in sorted(params))


@dataclass(frozen=True)
class SweepPoint:
    """One point: an algorithm's parameter set on one problem configuration."""

    algorithm: str
    params: dict[str, Any]
    swept: dict[str, Any]
    problem: dict[str, Any]
    problem_swept: dict[str, Any]

    @property
    def variant(self) -> str:
        return variant_name(self.params)

    @property
    def label(self) -> str:
        return row_label(self.algorithm, self.variant)


#: Default largest number of points a sweep file may define (file key ``max_points``).
MAX_POINTS = 20000


def _count(where: str, block: Any) -> int:
    """The number of points a block defines, from its grid sizes (nothing is built)."""
    if not isinstance(block, dict):
        return 0
    n = 1
    for key, listed in (("grid", "points"), ("problem_grid", "problem_points")):
        grid, pts = block.get(key), block.get(listed)
        if isinstance(grid, dict):
            for values in grid.values():
                n *= len(values) if isinstance(values, list) else 1
        elif isinstance(pts, list):
            n *= len(pts)
    return n


def _product(where: str, grid: Any) -> list[dict[str, Any]]:
    if not isinstance(grid, dict) or not grid:
        raise ConfigError(f"{where} must be a non-empty table of lists, got {grid!r}")
    for k, values in grid.items():
        if not isinstance(values, list) or not values:
            raise ConfigError(f"{where}.{k} must be a non-empty list of values, got "
                              f"{values!r}")
    keys = list(grid)
    return [dict(zip(keys, combo, strict=True))
            for combo in itertools.product(*(grid[k] for k in keys))]


def _listed(where: str, points: Any) -> list[dict[str, Any]]:
    if not isinstance(points, list) or not points or not all(isinstance(p, dict)
                                                             for p in points):
        raise ConfigError(f"{where} must be a non-empty array of tables, got {points!r}")
    return [dict(p) for p in points]


@dataclass
class SweepSpec:
    """A parsed, validated sweep file."""

    path: str
    run: RunConfig
    points: list[SweepPoint] = field(default_factory=list)

    @classmethod
    def from_toml(cls, path: str | Path) -> SweepSpec:
        """Read and validate a sweep file (every error names the file and the key).

        Raises
        ------
        ConfigError
            Unknown keys, an empty grid, an unknown algorithm or parameter, an invalid
            problem override, both ``grid`` and ``points`` in one block.
        """
        p = Path(path)
        data = read_toml(p, ConfigError, "sweep file")
        return cls.from_dict(data, str(p))

    @classmethod
    def from_dict(cls, data: dict[str, Any], where: str = "sweep") -> SweepSpec:
        unknown = sorted(set(data) - set(_RUN_KEYS) - {"sweep", "max_points"})
        if unknown:
            raise ConfigError(f"{where}: unknown key(s) {', '.join(unknown)}; allowed: "
                              f"{', '.join(sorted((*_RUN_KEYS, 'sweep', 'max_points')))}")
        cfg = RunConfig.from_table(data, _RUN_KEYS, where, out=Path("reports/sweep"),
                                   timeseries="none", report=False)
        blocks = data.get("sweep")
        if not isinstance(blocks, list) or not blocks:
            raise ConfigError(f"{where}: needs at least one [[sweep]] block")
        limit = data.get("max_points", MAX_POINTS)
        if isinstance(limit, bool) or not isinstance(limit, int) or limit < 1:
            raise ConfigError(f"{where}: max_points must be a positive integer, got {limit!r}")
        counts = [_count(f"{where}: sweep[{i}]", b) for i, b in enumerate(blocks)]
        if sum(counts) > limit:
            raise ConfigError(f"{where}: the sweep defines {sum(counts)} points ("
                              + " + ".join(str(c) for c in counts) + f"), more than "
                              f"max_points = {limit}; set max_points = {sum(counts)} in the "
                              "sweep file to run it")
        points: list[SweepPoint] = []
        for i, block in enumerate(blocks):
            points.extend(_block_points(f"{where}: sweep[{i}]", block, cfg))
        seen: set[tuple[str, str, str]] = set()
        for pt in points:
            point_key = (pt.algorithm, pt.variant, repr(sorted(pt.problem.items())))
            if point_key in seen:
                raise ConfigError(f"{where}: the point {pt.label} with problem {pt.problem} "
                                  "appears twice")
            seen.add(point_key)
        return cls(where, cfg, points)

    def plans(self) -> list[RunPlan]:
        """One validated run plan per problem configuration of the sweep."""
        by_problem: dict[str, list[SweepPoint]] = {}
        for pt in self.points:
            by_problem.setdefault(repr(sorted(pt.problem.items())), []).append(pt)
        plans = []
        for pts in by_problem.values():
            cfg = RunConfig(**{k: getattr(self.run, k) for k in (
                "preset", "suite", "datasets", "dataset_files", "out", "jobs", "timeseries",
                "budget_s", "timing_repeats", "executor", "scheduler", "dask_workers")})
            cfg.problem = dict(pts[0].problem)
            cfg.algorithms = []
            cfg.report = False
            cfg.params = {}
            for pt in pts:
                if pt.variant == DEFAULT_VARIANT:
                    cfg.algorithms.append(pt.algorithm)
                else:
                    cfg.variants.append({"name": pt.variant, "algorithm": pt.algorithm,
                                         "params": pt.params})
            plans.append(plan_run(cfg, validate="values"))
        return plans


def _block_points(where: str, block: Any, cfg: RunConfig) -> list[SweepPoint]:
    if not isinstance(block, dict):
        raise ConfigError(f"{where} must be a table")
    unknown = sorted(set(block) - set(_BLOCK_KEYS))
    if unknown:
        raise ConfigError(f"{where}: unknown key(s) {', '.join(unknown)}; allowed: "
                          f"{', '.join(_BLOCK_KEYS)}")
    algo = block.get("algorithm")
    if not isinstance(algo, str) or not algo:
        raise ConfigError(f"{where}.algorithm must be an algorithm name, got {algo!r}")
    cls = get_algorithm(algo)  # unknown names: ConfigError listing the registered ones
    fixed = block.get("params", {})
    if not isinstance(fixed, dict):
        raise ConfigError(f"{where}.params must be a table, got {fixed!r}")
    if "grid" in block and "points" in block:
        raise ConfigError(f"{where}: give grid or points, not both")
    if "problem_grid" in block and "problem_points" in block:
        raise ConfigError(f"{where}: give problem_grid or problem_points, not both")
    swept = (_product(f"{where}.grid", block["grid"]) if "grid" in block else
             _listed(f"{where}.points", block["points"]) if "points" in block else [{}])
    prob = (_product(f"{where}.problem_grid", block["problem_grid"]) if "problem_grid" in block
            else _listed(f"{where}.problem_points", block["problem_points"])
            if "problem_points" in block else [{}])
    if swept == [{}] and prob == [{}] and not fixed:
        raise ConfigError(f"{where}: nothing to sweep (give grid, points, problem_grid or "
                          "problem_points)")
    for point in swept:
        unknown_p = sorted((set(point) | set(fixed)) - set(cls.defaults))
        if unknown_p:
            refuse_removed_parameters(f"{where}: {algo}", unknown_p)
            raise ConfigError(f"{where}: {algo} has no parameter {unknown_p[0]!r}; allowed: "
                              f"{', '.join(sorted(cls.defaults)) or 'none'}")
        overlap = sorted(set(point) & set(fixed))
        if overlap:
            raise ConfigError(f"{where}: parameter {overlap[0]!r} is both fixed and swept")
    out = []
    for point in swept:
        for ppoint in prob:
            problem = {**cfg.problem, **ppoint}
            out.append(SweepPoint(algo, {**fixed, **point}, dict(point), problem,
                                  dict(ppoint)))
    return out


@dataclass
class SweepSummary:
    """Outcome of :func:`run_sweep`."""

    out: Path
    n_points: int
    n_rows: int
    n_run: int
    n_failed: int
    elapsed_s: float
    #: wall time [s] of the rows alone (first row sent to last row saved): planning,
    #: connecting to the executor and the report excluded
    rows_wall_s: float = 0.0

    @property
    def exit_code(self) -> int:
        return 0 if self.n_failed == 0 else 1


def run_sweep(spec: SweepSpec, *, rerun: bool = False, progress: bool = True,
              verbose: bool = False) -> SweepSummary:
    """Run every point of a sweep (finished points are skipped), then write its tables
    and figures (:mod:`cueing_bench.report.sweep`).

    Raises
    ------
    CueingBenchError
        Bad input (nothing written), a locked or unreadable results directory, a disk
        error while saving.
    RunInterrupted
        Ctrl-C: the finished rows are saved.
    """
    from cueing_bench.report.sweep import build_sweep_report

    start = time.perf_counter()
    status = progress and sys.stderr.isatty()  # a status line, erased (bad input: 1 line)
    if status:
        print(f"planning {len(spec.points)} points ...", end="", file=sys.stderr, flush=True)
    try:
        plans = spec.plans()
    finally:
        if status:
            print("\r\033[K", end="", file=sys.stderr, flush=True)
    tasks = [t for plan in plans for t in plan.tasks]
    if progress:
        print(f"planned {len(tasks)} rows of {len(spec.points)} points on {len(plans)} "
              f"problem configuration(s) in {time.perf_counter() - start:.1f} s",
              file=sys.stderr, flush=True)
    cfg = spec.run
    executor = make_executor(cfg)
    store = ResultsDir(Path(cfg.out))
    try:
        executor.prepare(tasks)
        with store:
            hashes: dict[str, str] = {}
            for plan in plans:
                hashes.update(plan.code_hashes)
            datasets = {d[0]: d for plan in plans for d in plan.datasets}
            store.describe_run(executor, jobs=cfg.jobs, timing_repeats=cfg.timing_repeats,
                               timeseries=cfg.timeseries, problems=[p.problem for p in plans],
                               datasets=list(datasets.values()), code_hashes=hashes)
            todo = store.pending(tasks, rerun)
            # progress counts rows (a point is several rows), with an ETA
            tick, close_bar = progress_printer(len(todo), progress=progress, verbose=verbose,
                                               unit="row")
            rows_t0 = time.perf_counter()
            try:
                store.compute(todo, executor, on_row=tick)
            finally:
                close_bar()
            rows_wall_s = time.perf_counter() - rows_t0
            frame = store.frame([t.key for t in tasks])
            write_json(store.out / "sweep.json", _sweep_json(spec, plans))
            build_sweep_report(store.out, cfg.figure_formats())
    except KeyboardInterrupt:
        raise RunInterrupted(store.out, store.saved, len(tasks)) from None
    finally:
        executor.close()
    n_failed = int((frame["status"] != "ok").sum())
    return SweepSummary(store.out, len(spec.points), len(frame), len(todo), n_failed,
                        time.perf_counter() - start, rows_wall_s)


def _sweep_json(spec: SweepSpec, plans: list[RunPlan]) -> dict[str, Any]:
    hash_of = {repr(sorted(p.problem.overrides.items())): p.problem.problem_hash
               for p in plans}
    from cueing_bench.model.overrides import canonical_overrides

    points = []
    for pt in spec.points:
        canon = canonical_overrides(spec.run.resolved_preset(), pt.problem)
        points.append({
            "label": pt.label, "algorithm": pt.algorithm, "variant": pt.variant,
            "problem_hash": hash_of.get(repr(sorted(canon.items())), ""),
            "params": pt.params, "swept": pt.swept, "problem": pt.problem,
            "problem_swept": pt.problem_swept,
        })
    return {"source": spec.path, "preset": spec.run.preset, "points": points,
            "datasets": sorted({d[0] for p in plans for d in p.datasets}),
            "n_points": len(points), "note": "one variant per parameter point, one problem "
            "hash per problem point (SPEC 11.4)"}
