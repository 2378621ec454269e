"""The run configuration: command-line and run-file (TOML) options, validated strictly.

Every value is checked for its type and range before anything runs or is written; a
wrong value is a :class:`~cueing_bench.errors.ConfigError` naming the file and the field
(``algorithms = "lqr"`` is an error, not the algorithm ``l``; ``rerun = "no"`` is an
error, not true).
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from cueing_bench.data.catalog import DEFAULT_SUITE, SUITES
from cueing_bench.errors import ConfigError
from cueing_bench.tomlfile import read_toml

__all__ = ["EXECUTORS", "RunConfig", "parse_value"]

#: Executors of ``--executor``.
EXECUTORS = ("local", "dask")
#: Largest accepted row budget [s] (a week).
MAX_BUDGET_S = 7 * 86400.0
_TIMESERIES = ("parquet", "csv", "none")


def parse_value(text: str) -> Any:
    """Parse a command-line value: TOML scalar (number, bool, string, array) or ``none``;
    anything else is kept as text."""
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
    preset : str or None
        Problem preset (``thesis``, ``default``, ``realtime``, ``flight``, ...); None: the
        suite's preset (``flight`` for the default suite ``v2``, SPEC 12.6; ``default``
        for ``v1``, named datasets and files).
    suite : str or None
        The built-in suite to run (``v1``: the frozen 17 sets; ``v2``: the flight corpus
        and the synthetic diagnostics); None: ``v2`` unless datasets or files are named.
    problem : dict
        Preset overrides (SPEC sections 4 and 11.3).
    algorithms : list of str or None
        Registered names, ``name[variant]`` or ``module:Class``; None = the default run
        (every registered algorithm that does not declare itself out of it, with its
        declared variants).
    datasets : list of str or None
        Built-in dataset names; None = the default run's datasets (unless only files are
        given).
    dataset_files : list of str
        Extra CSV / Parquet files.
    params : dict
        ``{algorithm: {parameter: value}}`` for the ``default`` variant.
    variants : list of dict
        Run-file ``[[variants]]``: ``{"name", "algorithm", "params"}``.
    out : Path
        Output directory.
    jobs : int
        Parallel worker processes (timings are only comparable at one row per core).
    rerun : bool
        Recompute rows even when unchanged.
    retry_failed : bool
        Recompute the selected rows whose stored status is ``error`` or ``timeout`` (a
        plain run keeps them, and says how many it kept).
    timeseries : str
        ``parquet``, ``csv`` or ``none``.
    budget_s : float
        Wall-time budget per row [s].
    timing_repeats : int
        Closed-loop repetitions per row for the step-time statistics.
    executor : str
        ``local`` (worker processes) or ``dask``.
    scheduler : str or None
        Address of an existing ``dask.distributed`` scheduler (``--executor dask``).
    dask_workers : int or None
        Workers of a ``LocalCluster`` started for the run (``--executor dask``).
    report : bool
        Build figures and reports at the end.
    figure_format : str
        Figure format(s) of the report, ``png`` and optionally ``svg``/``pdf``.
    progress : bool
        Show progress (a bar on a terminal, one line per row otherwise).
    verbose : bool
        One line per row even on a terminal.
    """

    preset: str | None = None
    suite: str | None = None
    problem: dict[str, Any] = field(default_factory=dict)
    algorithms: list[str] | None = None
    datasets: list[str] | None = None
    dataset_files: list[str] = field(default_factory=list)
    params: dict[str, dict[str, Any]] = field(default_factory=dict)
    variants: list[dict[str, Any]] = field(default_factory=list)
    out: Path = Path("reports/latest")
    jobs: int = 1
    rerun: bool = False
    retry_failed: bool = False
    timeseries: str = "parquet"
    budget_s: float = 600.0
    timing_repeats: int = 1
    executor: str = "local"
    scheduler: str | None = None
    dask_workers: int | None = None
    report: bool = True
    figure_format: str = "png"
    progress: bool = True
    verbose: bool = False

    #: Keys a run file may set.
    FILE_KEYS = ("preset", "suite", "problem", "algorithms", "datasets", "dataset_files", "params",
                 "variants", "out", "jobs", "rerun", "retry_failed", "timeseries", "budget_s",
                 "timing_repeats", "executor", "scheduler", "dask_workers", "figure_format")

    @classmethod
    def from_toml(cls, path: str | Path) -> RunConfig:
        """Read a run file (keys as the attributes; ``[problem]``, ``[params.ALGO]``,
        ``[[variants]]``), checking each value's type.

        Raises
        ------
        ConfigError
            Missing, unreadable, non-UTF-8 or invalid TOML file, unknown key, or a value
            of the wrong type (the message names the file and the key).
        """
        p = Path(path)
        data = read_toml(p, ConfigError, "run file")
        unknown = sorted(set(data) - set(cls.FILE_KEYS))
        if unknown:
            raise ConfigError(f"{p}: unknown key(s) {', '.join(unknown)}; allowed: "
                              f"{', '.join(sorted(cls.FILE_KEYS))}")
        cfg = cls()
        for key, value in data.items():
            setattr(cfg, key, value)
        cfg.check(where=str(p))
        if "out" in data:
            cfg.out = Path(data["out"])
        return cfg

    @classmethod
    def from_table(cls, data: dict[str, Any], keys: tuple[str, ...], where: str,
                   **defaults: Any) -> RunConfig:
        """A checked configuration from the run keys ``keys`` of a parsed file table
        (sweep and tune files share the run options; ``defaults`` set other starting
        values, e.g. ``timeseries="none"``)."""
        cfg = cls(**defaults)
        for key in keys:
            if key in data:
                setattr(cfg, key, data[key])
        if cfg.preset is None:  # sweeps and tunes run at default unless told
            cfg.preset = "default"
        if cfg.suite is None and cfg.datasets is None and not cfg.dataset_files:
            cfg.suite = "v1"  # and on the first release's 17 sets unless told
        cfg.check(where=where)
        cfg.out = Path(cfg.out)
        return cfg

    def selected_suite(self) -> str | None:
        """The suite the run selects: ``suite``, else the default suite when no dataset
        or file is named, else None."""
        if self.suite is not None:
            return self.suite
        if self.datasets is None and not self.dataset_files:
            return DEFAULT_SUITE
        return None

    def resolved_preset(self) -> str:
        """``preset``, else the suite's preset (``flight`` for v2, ``default`` otherwise)."""
        if self.preset is not None:
            return self.preset
        return "flight" if self.selected_suite() == "v2" else "default"

    def figure_formats(self) -> tuple[str, ...]:
        """``figure_format`` as a tuple (``("png", "svg")``); checked by :meth:`check`."""
        return tuple(f.strip().lower() for f in str(self.figure_format).split(",")
                     if f.strip())

    def check(self, where: str = "run") -> None:
        """Validate every field's type and range (raises :class:`ConfigError`)."""

        def fail(key: str, what: str, value: Any) -> None:
            raise ConfigError(f"{where}: {key} must be {what}, got {value!r}")

        def names(key: str, value: Any, allow_none: bool) -> None:
            if value is None and allow_none:
                return
            if isinstance(value, str) or not isinstance(value, list) or not all(
                    isinstance(v, str) and v.strip() for v in value):
                fail(key, "a list of names (e.g. [\"lqr\", \"classical\"])", value)

        if self.preset is not None and not isinstance(self.preset, str):
            fail("preset", "a preset name", self.preset)
        if self.suite is not None and self.suite not in SUITES:
            fail("suite", f"one of {', '.join(SUITES)}", self.suite)
        if self.suite is not None and (self.datasets is not None or self.dataset_files):
            raise ConfigError(f"{where}: give a suite or datasets/dataset files, not both "
                              f"(suite {self.suite!r})")
        if not isinstance(self.problem, dict) or not all(isinstance(k, str)
                                                         for k in self.problem):
            fail("problem", "a table of overrides", self.problem)
        names("algorithms", self.algorithms, True)
        names("datasets", self.datasets, True)
        names("dataset_files", self.dataset_files, False)
        if not isinstance(self.params, dict) or not all(
                isinstance(k, str) and isinstance(v, dict) for k, v in self.params.items()):
            fail("params", "a table of tables ([params.lqr] Q = 1e6)", self.params)
        if not isinstance(self.variants, list) or not all(isinstance(v, dict)
                                                          for v in self.variants):
            fail("variants", "an array of tables ([[variants]])", self.variants)
        out: Any = self.out
        if isinstance(out, Path):
            out = str(out)
        if not isinstance(out, str) or not out.strip():
            fail("out", "a non-empty directory path", self.out)
        for key in ("jobs", "timing_repeats"):
            value = getattr(self, key)
            if isinstance(value, bool) or not isinstance(value, int) or not 1 <= value <= 1000:
                fail(key, "an integer from 1 to 1000", value)
        for key in ("rerun", "retry_failed", "report", "progress", "verbose"):
            if not isinstance(getattr(self, key), bool):
                fail(key, "true or false", getattr(self, key))
        if self.timeseries not in _TIMESERIES:
            fail("timeseries", f"one of {', '.join(_TIMESERIES)}", self.timeseries)
        b = self.budget_s
        if isinstance(b, bool) or not isinstance(b, (int, float)) or not (
                math.isfinite(b) and 0 < b <= MAX_BUDGET_S):
            fail("budget_s", f"a finite number of seconds in (0, {MAX_BUDGET_S:g}]", b)
        if self.executor not in EXECUTORS:
            fail("executor", f"one of {', '.join(EXECUTORS)}", self.executor)
        if self.scheduler is not None and (not isinstance(self.scheduler, str)
                                           or not self.scheduler.strip()):
            fail("scheduler", "a scheduler address (tcp://host:port)", self.scheduler)
        w = self.dask_workers
        if w is not None and (isinstance(w, bool) or not isinstance(w, int) or not 1 <= w <= 256):
            fail("dask_workers", "an integer from 1 to 256", w)
        if self.executor == "local" and (self.scheduler is not None or w is not None):
            raise ConfigError(f"{where}: scheduler and dask_workers need executor = dask")
        if self.executor == "dask" and self.scheduler is not None and w is not None:
            raise ConfigError(f"{where}: give either scheduler (an existing cluster) or "
                              "dask_workers (a local cluster), not both")
        formats = self.figure_format.split(",") if isinstance(self.figure_format, str) else None
        if not formats or not all(f.strip() in ("png", "svg", "pdf") for f in formats):
            fail("figure_format", "png, svg, pdf or a comma-separated list of them",
                 self.figure_format)
