"""The results table (one long table, stable columns) and its provenance sidecar.

``results.csv`` is the source of record: one row per (dataset, algorithm, variant, preset,
problem hash), SPEC 11.4, with a ``schema_version`` column. Older tables are migrated on
read, never dropped; a table that cannot be read is refused (a
:class:`~cueing_bench.errors.ResultsError` naming it), never replaced. ``results.meta.json``
holds the provenance and each row's design. Every write is atomic (temporary file in the
same directory, then ``os.replace``) and follows the umask, so an interrupted run never
leaves a half-written file.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import re
import tempfile
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from cueing_bench.errors import ResultsError
from cueing_bench.model.perception import BUILTIN_MODELS
from cueing_bench.scoring.metrics import QUALITY_COLUMNS, TIMING_COLUMNS

__all__ = [
    "DEFAULT_VARIANT",
    "ID_COLUMNS",
    "KEY",
    "NOTE_COLUMNS",
    "RESULT_COLUMNS",
    "RUN_COLUMNS",
    "SCHEMA_VERSION",
    "STATUSES",
    "ResultsTable",
    "RowKey",
    "atomic_write",
    "file_hash",
    "finite_or_none",
    "read_meta",
    "read_results",
    "row_label",
    "safe_slug",
    "timeseries_file",
    "write_json",
]

#: Version of the ``results.csv`` layout: 1 rows keyed by dataset, algorithm, preset; 2
#: the key of SPEC 11.4 with variant and problem hash, code hash and timing conditions;
#: 3 the metrics of SPEC 11.5; 4 the per-channel metrics of the four-flap seat (SPEC 11.6)
#: and the row status ``skipped``; 5 the headline ``cue_nrmse`` of SPEC 12.2, its copies
#: under each built-in perception model, ``nothing_to_cue`` and ``not_applicable``; 6 the
#: ``suite`` the run selected and the dataset's manoeuvre ``dataset_class`` (SPEC 12.6).
SCHEMA_VERSION = 6
#: Columns each schema version added to the previous one (a migration fills them empty;
#: a table of the current version must hold every column, else it is refused).
ADDED_COLUMNS: dict[int, tuple[str, ...]] = {
    3: ("sensed_nrmse_alt", "spurious_cue_frac", "sustained_force_nrmse",
        "perceptible_force_error_frac", "cue_rise_time_s", "cue_overshoot_frac"),
    4: ("sensed_nrmse_heave", "sensed_nrmse_lateral", "sensed_nrmse_surge",
        *(f"{m}_{c}" for c in ("lateral", "surge")
          for m in ("sensed_rmse", "sensed_peak_error", "sensed_corr", "lag_s",
                    "false_cue_frac", "spurious_cue_frac", "sustained_force_nrmse")),
        "theta_peak_frac_surge", "rate_peak_frac_surge", "accel_peak_frac_surge",
        "limit_active_frac_surge", "shared_flap_limit_frac"),
    5: ("cue_nrmse", *(f"cue_nrmse_{m}" for m in BUILTIN_MODELS), "nothing_to_cue",
        "not_applicable"),
    6: ("suite", "dataset_class"),
}
#: The variant name of an algorithm's own parameters (``--param`` edits it).
DEFAULT_VARIANT = "default"
#: Columns identifying a row and its provenance.
ID_COLUMNS: tuple[str, ...] = (
    "schema_version", "dataset", "algorithm", "variant", "preset", "problem_hash",
    "params_hash", "status", "message", "code_version", "code_hash", "dataset_hash", "suite",
    "dataset_class")
#: Conditions of the timing measurement: closed-loop repetitions, spread (max - min) of
#: the per-repetition median and p99 step times [us], 1-minute load average before and
#: after the row, and ``loaded`` (1 when it exceeded 0.5 per core: timings suspect).
RUN_COLUMNS: tuple[str, ...] = ("timing_repeats", "step_time_median_spread_us",
                                "step_time_p99_spread_us", "load_avg_before",
                                "load_avg_after", "loaded")
#: Why a row's empty metric cells are empty: ``metric: reason`` pairs (SPEC 12.2).
NOTE_COLUMNS: tuple[str, ...] = ("not_applicable",)
#: Every column of ``results.csv``, in order.
RESULT_COLUMNS: tuple[str, ...] = (ID_COLUMNS + QUALITY_COLUMNS + NOTE_COLUMNS
                                   + TIMING_COLUMNS + RUN_COLUMNS)
#: The row key (SPEC 11.4).
KEY: tuple[str, ...] = ("dataset", "algorithm", "variant", "preset", "problem_hash")
#: The spellings of a missing number in a numeric column (pandas' defaults).
_NUMERIC_NA = ["", "#N/A", "#N/A N/A", "#NA", "-1.#IND", "-1.#QNAN", "-NaN", "-nan", "1.#IND",
               "1.#QNAN", "<NA>", "N/A", "NA", "NULL", "NaN", "None", "n/a", "nan", "null"]
#: Row statuses (SPEC section 6).
STATUSES: tuple[str, ...] = ("ok", "error", "solver_failure", "timeout", "skipped")
_TEXT_COLUMNS = ("dataset", "algorithm", "variant", "preset", "problem_hash", "params_hash",
                 "status", "message", "code_version", "code_hash", "dataset_hash",
                 "not_applicable", "suite", "dataset_class")
_V1_ID = ("dataset", "algorithm", "preset", "params_hash", "status", "message",
          "code_version", "dataset_hash")


def row_label(algorithm: str, variant: str) -> str:
    """``algorithm`` for the default variant, ``algorithm[variant]`` otherwise."""
    return algorithm if variant == DEFAULT_VARIANT else f"{algorithm}[{variant}]"


_SLUG_BAD = re.compile(r"[^A-Za-z0-9._+\[\]-]+")


def safe_slug(name: str) -> str:
    """A file-name-safe form of any name: letters, digits and ``._+-[]`` only, no leading
    dot, at most 80 characters; a name that had to change gets 8 hex digits of its hash,
    so distinct names never share a file."""
    slug = _SLUG_BAD.sub("-", name).lstrip(".-") or "x"
    if slug != name or len(slug) > 80:
        digest = hashlib.sha256(name.encode("utf-8", "surrogatepass")).hexdigest()[:8]
        slug = f"{slug[:70]}-{digest}"
    return slug


def timeseries_file(directory: Path, dataset: str, algorithm: str, ext: str, *,
                    variant: str = DEFAULT_VARIANT, problem_hash: str = "") -> Path:
    """``<directory>/timeseries/<dataset>__<label>__<hash8>.<ext>`` with safe slugs
    (SPEC section 8 and 11.4: the name carries the variant and a short problem hash)."""
    label = safe_slug(row_label(algorithm, variant))
    tail = f"__{problem_hash[:8]}" if problem_hash else ""
    return Path(directory) / "timeseries" / f"{safe_slug(dataset)}__{label}{tail}.{ext}"


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def atomic_write(path: Path, write: Callable[[Path], object]) -> None:
    """Write ``path`` through ``write(tmp_path)`` and an atomic rename; the file gets the
    mode a plain ``open()`` would give it (``0o666`` less the umask)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    try:
        write(Path(tmp))
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def file_hash(path: Path) -> str:
    """SHA-256 (hex) of a file's bytes."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def _json_default(value: Any) -> Any:
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, complex):
        return [value.real, value.imag]
    return repr(value)


def _clean(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, Mapping):
        return {k: _clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_clean(v) for v in value]
    return value


def json_text(data: Any, *, indent: int | None = 2) -> str:
    """``data`` as JSON text (NaN/inf become null, numpy values become plain ones)."""
    return json.dumps(_clean(data), indent=indent, default=_json_default, sort_keys=False)


def write_json(path: Path, data: Any) -> None:
    """Atomically write ``data`` as indented JSON (NaN/inf become null)."""
    text = json_text(data)

    def write(p: Path) -> None:
        p.write_text(text + "\n", encoding="utf-8")

    atomic_write(path, write)


def _problem_hash_v1(preset: str, meta: Mapping[str, Any] | None) -> str:
    """The problem hash of a version-1 row: its preset with the overrides the meta
    recorded for that preset (v1 tables held one problem per preset)."""
    from cueing_bench.model.overrides import problem_hash

    overrides: Mapping[str, Any] = {}
    if meta:
        overrides = meta.get("problems", {}).get(preset, {}).get("overrides", {}) or {}
    try:
        return problem_hash(preset, overrides)
    except Exception:  # an override that no longer validates: keep the rows, mark them
        return "v1-" + hashlib.sha256(repr(sorted(overrides.items())).encode()).hexdigest()[:12]


def _migrate(frame: pd.DataFrame, p: Path, meta: Mapping[str, Any] | None) -> pd.DataFrame:
    """Bring a table of an older schema to :data:`SCHEMA_VERSION` (no row is dropped)."""
    if "schema_version" not in frame.columns:
        missing = [c for c in _V1_ID if c not in frame.columns]
        if missing:
            raise ResultsError(f"{p}: unreadable results table (no schema_version and missing "
                               f"column(s) {', '.join(missing)}); fix or move it away")
        frame = frame.copy()
        frame["schema_version"] = 1
        frame["variant"] = DEFAULT_VARIANT
        frame["problem_hash"] = [_problem_hash_v1(str(pr), meta) for pr in frame["preset"]]
        frame["code_hash"] = ""  # unknown: the next run recomputes these rows
        for col in QUALITY_COLUMNS + TIMING_COLUMNS + RUN_COLUMNS:
            if col not in frame.columns:
                frame[col] = math.nan
    versions = set(pd.to_numeric(frame["schema_version"], errors="coerce").tolist())
    known = set(range(1, SCHEMA_VERSION + 1))
    if not versions <= known:
        raise ResultsError(f"{p}: results schema_version {sorted(versions)!r} unknown (this "
                           f"cueing-bench reads 1 to {SCHEMA_VERSION}); upgrade cueing-bench")
    oldest = int(min(versions)) if versions else SCHEMA_VERSION
    for version in range(max(oldest, 2) + 1, SCHEMA_VERSION + 1):
        for col in ADDED_COLUMNS.get(version, ()):
            if col not in frame.columns:  # added since the table was written: empty
                frame[col] = math.nan
    frame["schema_version"] = SCHEMA_VERSION
    return frame


def read_results(path: Path, meta: Mapping[str, Any] | None = None) -> pd.DataFrame:
    """Read a ``results.csv`` (or the directory holding it), migrated to the current
    schema and checked.

    Raises
    ------
    ResultsError
        No file, unreadable CSV, missing columns, an unknown status, a non-numeric metric
        or a duplicated row key; the message names the file.
    """
    p = Path(path)
    if p.is_dir():
        if meta is None and (p / "results.meta.json").exists():
            try:
                meta = read_meta(p)
            except ResultsError:
                meta = None
        p = p / "results.csv"
    if not p.is_file():
        raise ResultsError(f"{p}: no results file")
    try:
        # names are text, never NA: a dataset called "NA" or "null" stays itself; only
        # an empty text cell is missing, and numeric columns keep pandas' NA spellings
        header = pd.read_csv(p, nrows=0, encoding="utf-8").columns
        na = {str(c): ([""] if c in _TEXT_COLUMNS else _NUMERIC_NA) for c in header}
        frame = pd.read_csv(p, dtype={c: str for c in _TEXT_COLUMNS}, keep_default_na=False,
                            na_values=na, encoding="utf-8")
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError,
            ValueError) as exc:
        raise ResultsError(f"{p}: unreadable results table ({type(exc).__name__}: "
                           f"{str(exc).splitlines()[0] if str(exc) else ''})") from None
    frame = _migrate(frame, p, meta)
    missing = [c for c in RESULT_COLUMNS if c not in frame.columns]
    if missing:
        raise ResultsError(f"{p}: unreadable results table, missing column(s) "
                           f"{', '.join(missing)}; fix or move it away")
    frame["message"] = frame["message"].fillna("")
    frame["not_applicable"] = ["" if pd.isna(v) else str(v) for v in frame["not_applicable"]]
    for col in ("code_hash", "code_version", "params_hash", "dataset_hash"):
        frame[col] = frame[col].fillna("")
    for col in ("suite", "dataset_class"):  # all empty in a migrated table (float NaN)
        frame[col] = ["" if pd.isna(v) else str(v) for v in frame[col]]
    for col in KEY:
        if frame[col].isna().any():
            raise ResultsError(f"{p}: column {col} has an empty cell (row "
                               f"{int(np.flatnonzero(frame[col].isna())[0]) + 2})")
    bad = ~frame["status"].isin(STATUSES)
    if bad.any():
        i = int(np.flatnonzero(bad.to_numpy())[0])
        raise ResultsError(f"{p}: row {i + 2} has status {frame['status'].iloc[i]!r}; allowed: "
                           f"{', '.join(STATUSES)}")
    for col in QUALITY_COLUMNS + TIMING_COLUMNS + RUN_COLUMNS:
        values = pd.to_numeric(frame[col], errors="coerce")
        broken = values.isna() & frame[col].notna()
        if broken.any():
            i = int(np.flatnonzero(broken.to_numpy())[0])
            raise ResultsError(f"{p}: column {col} row {i + 2} is not a number "
                               f"({frame[col].iloc[i]!r})")
        frame[col] = values.astype(float)
    dup = frame.duplicated(list(KEY))
    if dup.any():
        i = int(np.flatnonzero(dup.to_numpy())[0])
        raise ResultsError(f"{p}: row {i + 2} repeats the key of an earlier row ("
                           + ", ".join(f"{k}={frame[k].iloc[i]}" for k in KEY) + ")")
    return frame[list(RESULT_COLUMNS)]


def read_meta(directory: Path) -> dict[str, Any]:
    """Read ``results.meta.json`` of a results directory."""
    p = Path(directory) / "results.meta.json"
    if not p.is_file():
        raise ResultsError(f"{p}: no metadata file")
    try:
        data = json.loads(p.read_text(encoding="utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise ResultsError(f"{p}: invalid JSON ({exc})") from None
    from cueing_bench.results.meta_schema import validate_meta

    return validate_meta(data, p)


RowKey = tuple[str, str, str, str, str]


def row_key(row: Mapping[str, Any]) -> RowKey:
    """The key tuple of a row (SPEC 11.4)."""
    return (str(row["dataset"]), str(row["algorithm"]), str(row["variant"]),
            str(row["preset"]), str(row["problem_hash"]))


class ResultsTable:
    """The long results table of one output directory, updated row by row.

    Raises
    ------
    ResultsError
        An existing ``results.csv`` cannot be read (it is never replaced silently).
    """

    def __init__(self, directory: Path, meta: Mapping[str, Any] | None = None) -> None:
        self.path = Path(directory) / "results.csv"
        self.rows: dict[RowKey, dict[str, Any]] = {}
        if self.path.exists():
            old = read_results(self.path, meta)
            for raw in old.to_dict("records"):
                rec = {str(k): (None if isinstance(v, float) and math.isnan(v) else v)
                       for k, v in raw.items()}
                self.rows[row_key(rec)] = rec

    def find(self, key: RowKey) -> dict[str, Any] | None:
        """The stored row for a key, if any."""
        return self.rows.get(key)

    def put(self, row: dict[str, Any]) -> None:
        """Insert or replace a row (by its key)."""
        row = dict(row)
        row["schema_version"] = SCHEMA_VERSION
        self.rows[row_key(row)] = row

    def frame(self, keys: Iterable[RowKey] | None = None) -> pd.DataFrame:
        """The table (or the rows of ``keys``) as a DataFrame with :data:`RESULT_COLUMNS`,
        sorted by key."""
        chosen = sorted(self.rows) if keys is None else sorted(k for k in set(keys)
                                                                if k in self.rows)
        records = [self.rows[k] for k in chosen]
        return pd.DataFrame.from_records(records, columns=list(RESULT_COLUMNS))

    def save(self) -> None:
        """Atomically write ``results.csv``."""
        frame = self.frame()
        atomic_write(self.path, lambda p: frame.to_csv(p, index=False, float_format="%.17g"))


def finite_or_none(v: Any) -> float | None:
    """``v`` as a finite float, or None (unparseable, NaN or infinite): how a number read
    from a results or leaderboard file is stored in JSON and the history."""
    try:
        x = float(v)
    except (TypeError, ValueError):
        return None
    return x if math.isfinite(x) else None
