"""Dataset loading, validation and the built-in datasets.

Built-in datasets are listed in ``datasets/manifest.toml``: synthetic ones are generated on
load (deterministically, :mod:`cueing_bench.data.generators`), recorded ones are CSV files under
``datasets/trajectories/``. Any user file in the SPEC format (CSV with ``# key: value``
metadata lines before the header, or Parquet with the same columns) loads through the
same validation.

Manifest (SPEC 12.6): every entry has a ``suites`` list (``v1``: the frozen 17 sets of the
first release; ``v2``: the flight corpus and the synthetic diagnostic sets) and a
manoeuvre ``class`` (``synthetic`` for generated sets); ``include = [...]`` at the top of
``manifest.toml`` names further manifest files of the same form (the v2 corpus's
``flights_v2.toml``, written by its generator). A file ending in ``.gz`` is read as gzip.

CSV format (SPEC section 8): columns ``t`` [s] (strictly increasing, finite) and ``fz``
(required), ``fx``, ``fy`` (default 0), optional ``fx_platform, fy_platform,
fz_platform``; units ``m/s^2`` (default) or ``g`` (``# units: g``; level flight reads
``fz = -1``). ``# trim_s: X`` drops the file's first X seconds (an initialisation
transient, SPEC 12.1; a manifest entry may declare ``trim_s`` the same way) and re-zeroes
the time. Validation (each a :class:`~cueing_bench.errors.DatasetError` naming the file,
column and row): empty file, fewer than two rows, missing ``t`` or ``fz``, non-numeric,
NaN or infinite cells, duplicate or decreasing time, a gap (a time step more than
:data:`GAP_FACTOR` times the median step), unknown units, magnitudes above
:data:`MAX_ABS_G` g.
"""

from __future__ import annotations

import csv
import math
import re
import unicodedata
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from cueing_bench.data import generators
from cueing_bench.data.dataset import Dataset
from cueing_bench.errors import DatasetError
from cueing_bench.tomlfile import read_toml
from cueing_bench.units import G0_MPS2

__all__ = [
    "DEFAULT_SUITE",
    "GAP_FACTOR",
    "MAX_ABS_G",
    "SUITES",
    "Dataset",
    "DatasetInfo",
    "builtin_datasets",
    "datasets_dir",
    "load_dataset",
    "trim",
]

#: The suites of the manifest (SPEC 12.6) and the one a run selects by default.
SUITES: tuple[str, ...] = ("v1", "v2")
DEFAULT_SUITE = "v2"
#: A time step larger than this multiple of the median step is a gap (an error).
GAP_FACTOR = 10.0
#: Largest plausible specific-force magnitude [g]; above it a dataset is rejected.
MAX_ABS_G = 100.0
#: Longest dataset name [bytes of UTF-8] (time-series files are named after it).
MAX_NAME_BYTES = 120
#: Median fz [g] of a recording in m/s^2 whose values look like g (level flight reads
#: -1 g; a g file read as m/s^2 reads about -0.1 g) and of a file declared in g whose
#: values look like m/s^2 (about -9.81 g).
G_LIKE_MEDIAN_G = (-0.2, -0.05)
MPS2_LIKE_MEDIAN_G = -5.0

_UNITS = {"m/s^2": 1.0, "m/s2": 1.0, "mps2": 1.0, "m s^-2": 1.0, "g": G0_MPS2}
_FORCE_COLUMNS = ("fx", "fy", "fz")
_PLATFORM_COLUMNS = ("fx_platform", "fy_platform", "fz_platform")


#: Package name under which the top-level ``datasets/`` folder is installed (package data;
#: ``datasets/`` itself stays a data-only folder, never an importable ``datasets``).
DATA_PACKAGE = "cueing_bench.datasets"
#: Largest dataset file accepted [bytes].
MAX_FILE_BYTES = 512 * 1024 * 1024
_AXES = ("z-down", "z-up")
#: A file whose median fz is above this [g] is taken as z-up (SPEC 11.6 sign check).
Z_UP_MEDIAN_G = 0.5


def datasets_dir() -> Path:
    """The folder of the built-in datasets: ``$CUEBENCH_DATASETS`` if set, else the
    installed package data (``importlib.resources``, wheel and editable installs alike),
    else the ``datasets/`` folder of a source checkout next to the package."""
    import importlib.resources
    import os

    env = os.environ.get("CUEBENCH_DATASETS")
    if env:
        return Path(env)
    try:
        res = importlib.resources.files(DATA_PACKAGE) / "manifest.toml"
        if res.is_file():
            return Path(str(res)).parent
    except (ModuleNotFoundError, TypeError, OSError):
        pass
    return Path(__file__).resolve().parent.parent / "datasets"


@dataclass(frozen=True)
class DatasetInfo:
    """One entry of ``datasets/manifest.toml``.

    Attributes
    ----------
    name, kind, purpose, source : str
        As in the manifest.
    entry : dict
        The whole manifest table.
    group : str
        ``synthetic`` (made by a generator) or ``flight`` (a recorded trajectory).
    split : str
        ``train`` or ``test``: the held-out split of ``cuebench tune``.
    in_default_run : bool
        In the default suite (:data:`DEFAULT_SUITE`); the others run when named
        (``--datasets``), with ``--suite`` or in tuning/robustness studies.
    suites : tuple of str
        The manifest's ``suites``: ``v1``, ``v2`` (SPEC 12.6).
    klass : str
        The manoeuvre class (manifest ``class``; ``synthetic`` for generated sets).
    """

    name: str
    kind: str
    purpose: str
    source: str
    entry: dict[str, Any]

    @property
    def group(self) -> str:
        return "flight" if "file" in self.entry else "synthetic"

    @property
    def in_default_run(self) -> bool:
        return DEFAULT_SUITE in self.suites

    @property
    def suites(self) -> tuple[str, ...]:
        return tuple(str(s) for s in self.entry.get("suites", ()))

    @property
    def klass(self) -> str:
        return str(self.entry.get("class", "synthetic" if self.group == "synthetic"
                                  else "unclassified"))

    @property
    def split(self) -> str:
        """``train`` or ``test`` for tuning (manifest ``split``; synthetic sets train)."""
        return str(self.entry.get("split", "train"))


def _manifest() -> dict[str, DatasetInfo]:
    root = datasets_dir()
    data = read_toml(root / "manifest.toml", DatasetError, "built-in dataset manifest")
    tables = [("manifest.toml", data)]
    for name in data.get("include", []):
        tables.append((name, read_toml(root / name, DatasetError,
                                       f"built-in dataset manifest {name}")))
    out: dict[str, DatasetInfo] = {}
    for where, table in tables:
        for name, entry in table.get("datasets", {}).items():
            if name in out:
                raise DatasetError(f"{root / where}: dataset {name!r} is already in the "
                                   "manifest")
            out[name] = DatasetInfo(name, entry.get("kind", "trajectory"),
                                    entry.get("purpose", ""), entry.get("source", ""), entry)
    return out


def builtin_datasets(*, default_run_only: bool = False,
                     suite: str | None = None) -> list[DatasetInfo]:
    """Built-in datasets of the manifest, in manifest order.

    Parameters
    ----------
    default_run_only : bool
        Only those of the default suite (:data:`DEFAULT_SUITE`).
    suite : str or None
        Only those of this suite (``v1``, ``v2``); None: every entry.

    Raises
    ------
    DatasetError
        An unknown suite.
    """
    if suite is not None and suite not in SUITES:
        raise DatasetError(f"unknown suite {suite!r}; allowed: {', '.join(SUITES)}")
    want = DEFAULT_SUITE if default_run_only and suite is None else suite
    infos = list(_manifest().values())
    return infos if want is None else [i for i in infos if want in i.suites]


def load_dataset(name_or_path: str | Path) -> Dataset:
    """Load a built-in dataset by name, or a CSV / Parquet file by path.

    Parameters
    ----------
    name_or_path : str or Path
        A name from ``datasets/manifest.toml`` (``thesis_step``, ...) or a file path.

    Returns
    -------
    Dataset
        At the file's own sample times; :func:`cueing_bench.simulate` resamples it.

    Raises
    ------
    DatasetError
        Unknown name, unreadable file or any validation rule above (message names the
        file, column and row).
    """
    key = str(name_or_path)
    manifest = _manifest()
    if key in manifest:
        return _load_builtin(manifest[key])
    path = Path(key)
    if not path.exists():
        raise DatasetError(f"{key}: no such dataset file or built-in dataset (built-in: "
                           f"{', '.join(manifest)})")
    return load_file(path)


def _load_builtin(info: DatasetInfo) -> Dataset:
    entry = dict(info.entry)
    meta = {"source": info.source or "synthetic", "purpose": info.purpose}
    meta["group"] = info.group
    if "file" in entry:
        path = datasets_dir() / entry["file"]
        ds = load_file(path, name=info.name)
        meta.update(ds.metadata)
        meta["group"] = info.group
        ds = Dataset(info.name, ds.t_s, ds.f_mps2, ds.platform_mps2, info.kind,
                     entry.get("step_time_s"), meta)
        if "trim_s" in entry:  # the manifest declares the file's initialisation transient
            ds = trim(ds, _trim_value(entry["trim_s"], f"manifest entry {info.name!r}"),
                      str(path))
        return ds
    gen = entry.pop("generator", None)
    if gen is None:
        raise DatasetError(f"manifest entry {info.name!r} has neither file nor generator")
    for k in ("kind", "purpose", "source", "in_default_run", "split", "suites", "class"):
        entry.pop(k, None)
    t, demand = generators.generate(gen, **entry)
    meta["generator"] = gen
    meta.update({k: v for k, v in entry.items()})
    return Dataset.from_heave_demand(info.name, t, demand, kind=info.kind,
                                     step_time_s=entry.get("step_time_s"), metadata=meta)


# ---------------------------------------------------------------------- files
def _check_file(path: Path) -> None:
    """Only regular files of a sane size are read (not devices, FIFOs or directories)."""
    if not path.is_file():
        raise DatasetError(f"{path}: not a regular file (a dataset must be a CSV or Parquet "
                           "file)")
    size = path.stat().st_size
    if size > MAX_FILE_BYTES:
        raise DatasetError(f"{path}: {size / 2**20:.0f} MiB is above the limit of "
                           f"{MAX_FILE_BYTES // 2**20} MiB for a dataset file")


def _check_name(name: str, path: Path) -> str:
    """A dataset name becomes part of file names: no separators, control characters or
    leading dots."""
    if (not name or name.strip() != name or name.startswith(".") or any(
            c in name for c in "/\\") or any(ord(c) < 32 or ord(c) == 127 for c in name)
            or any(unicodedata.category(c) in ("Zl", "Zp", "Cc", "Cf") for c in name)):
        raise DatasetError(f"{path}: dataset name {name!r} is not allowed (no path "
                           "separators, control or format characters, leading dots or "
                           "surrounding spaces)")
    if len(name.encode("utf-8")) > MAX_NAME_BYTES:
        raise DatasetError(f"{path}: dataset name of {len(name.encode('utf-8'))} bytes is "
                           f"longer than {MAX_NAME_BYTES} (it becomes part of file names); "
                           "give a shorter '# name:' or file name")
    return name


def _read_csv(path: Path) -> tuple[pd.DataFrame, dict[str, str], int]:
    import gzip
    import io
    import zlib

    try:
        if path.suffix == ".gz":
            text = gzip.decompress(path.read_bytes()).decode("utf-8")
        else:
            text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise DatasetError(f"{path}: not a text CSV file") from None
    except (gzip.BadGzipFile, EOFError, OSError, zlib.error) as exc:
        what = getattr(exc, "strerror", None) or str(exc) or type(exc).__name__
        raise DatasetError(f"{path}: cannot read ({what})") from None
    text = text.removeprefix("\ufeff")  # a byte-order mark hides no metadata line
    # lines end where the CSV parser ends them (\n, \r\n, \r), not at Unicode line
    # separators inside a value (str.splitlines would split there)
    lines = re.split(r"\r\n|\n|\r", text)
    if lines and lines[-1] == "":
        lines.pop()
    meta: dict[str, str] = {}
    n_comment = 0
    for line in lines:
        stripped = line.strip()
        if stripped.startswith("#"):
            body = stripped.lstrip("#").strip()
            if ":" in body:
                k, _, v = body.partition(":")
                meta[k.strip().lower()] = v.strip()
            n_comment += 1
        elif not stripped:
            n_comment += 1
        else:
            break
    if n_comment >= len(lines):
        raise DatasetError(f"{path}: empty file (no header row)")
    try:
        frame = pd.read_csv(io.StringIO(text), skiprows=n_comment, dtype=str,
                            keep_default_na=False, skipinitialspace=True, comment=None)
    except pd.errors.EmptyDataError:
        raise DatasetError(f"{path}: empty file (no header row)") from None
    except pd.errors.ParserError as exc:
        raise DatasetError(f"{path}: malformed CSV ({exc})") from None
    names = next(csv.reader([lines[n_comment]], skipinitialspace=True))
    names = [c.strip() for c in names]
    seen: dict[str, int] = {}
    for i, c in enumerate(names):
        if c in seen:
            raise DatasetError(f"{path}: column {c!r} appears twice in the header (columns "
                               f"{seen[c] + 1} and {i + 1}, line {n_comment + 1}); keep one")
        seen[c] = i
    frame.columns = [str(c).strip() for c in frame.columns]
    return frame, meta, n_comment + 1  # file line of the header


def _numeric_column(path: Path, frame: pd.DataFrame, col: str, header_line: int
                    ) -> np.ndarray:
    raw = frame[col]
    if not pd.api.types.is_numeric_dtype(raw):
        text = raw.astype(str).str.strip()
        values = pd.to_numeric(text, errors="coerce").to_numpy(dtype=float)
        for i in np.flatnonzero(np.isnan(values)):
            cell = text.iloc[i]
            what = "is empty" if cell == "" else ("is NaN" if cell.lower() == "nan"
                                                  else f"is not a number ({cell!r})")
            raise DatasetError(f"{path}: column {col} row {i + 1} (line {header_line + i + 1}) "
                               f"{what}")
    else:
        values = raw.to_numpy(dtype=float)
    bad = np.flatnonzero(~np.isfinite(values))
    if bad.size:
        j = int(bad[0])
        raise DatasetError(f"{path}: column {col} row {j + 1} (line {header_line + j + 1}) "
                           f"is not finite ({values[j]})")
    return values


def load_file(path: str | Path, name: str | None = None) -> Dataset:
    """Load and validate a dataset CSV or Parquet file (see the module docstring)."""
    p = Path(path)
    _check_file(p)
    header_line = 1
    if p.suffix.lower() in (".parquet", ".pq"):
        try:
            frame = pd.read_parquet(p)
        except Exception as exc:
            raise DatasetError(f"{p}: cannot read Parquet ({type(exc).__name__}: {exc})") from None
        meta: dict[str, str] = {}
        try:
            import pyarrow.parquet as pq

            kv = pq.read_schema(p).metadata or {}
            meta = {k.decode().lower(): v.decode() for k, v in kv.items()
                    if not k.decode().startswith(("pandas", "ARROW"))}
        except Exception:  # metadata is optional
            meta = {}
        frame.columns = [str(c).strip() for c in frame.columns]
    else:
        frame, meta, header_line = _read_csv(p)
    if len(frame) == 0:
        raise DatasetError(f"{p}: no data rows after the header")
    for col in ("t", "fz"):
        if col not in frame.columns:
            raise DatasetError(f"{p}: missing column {col!r} (have: "
                               f"{', '.join(frame.columns) or 'none'})")
    if len(frame) < 2:
        raise DatasetError(f"{p}: only one data row; a dataset needs at least two samples")
    units = meta.get("units", "m/s^2").strip()
    if units.lower() not in _UNITS:
        raise DatasetError(f"{p}: metadata units {units!r} unknown; allowed: m/s^2, g")
    scale = _UNITS[units.lower()]
    t = _numeric_column(p, frame, "t", header_line)
    dt = np.diff(t)
    bad = np.flatnonzero(dt <= 0)
    if bad.size:
        i = int(bad[0] + 1)
        what = "duplicates" if dt[i - 1] == 0 else "is before"
        raise DatasetError(f"{p}: column t row {i + 1} (line {header_line + i + 1}) {what} "
                           f"the previous time ({t[i]} s after {t[i - 1]} s)")
    med = float(np.median(dt))
    gaps = np.flatnonzero(dt > GAP_FACTOR * med)
    if gaps.size:
        i = int(gaps[0]) + 1
        raise DatasetError(f"{p}: column t row {i + 1} (line {header_line + i + 1}) follows a "
                           f"gap of {dt[i - 1]:.6g} s (> {GAP_FACTOR:g} x the median step "
                           f"{med:.6g} s)")
    force = np.zeros((t.size, 3))
    for j, col in enumerate(_FORCE_COLUMNS):
        if col in frame.columns:
            force[:, j] = _numeric_column(p, frame, col, header_line) * scale
    platform = None
    if any(c in frame.columns for c in _PLATFORM_COLUMNS):
        platform = np.zeros((t.size, 3))
        platform[:, 2] = -G0_MPS2
        for j, col in enumerate(_PLATFORM_COLUMNS):
            if col in frame.columns:
                platform[:, j] = _numeric_column(p, frame, col, header_line) * scale
    limit = MAX_ABS_G * G0_MPS2
    for arr, cols in ((force, _FORCE_COLUMNS), (platform, _PLATFORM_COLUMNS)):
        if arr is None:
            continue
        over = np.argwhere(np.abs(arr) > limit)
        if over.size:
            i, j = (int(v) for v in over[0])
            raise DatasetError(f"{p}: column {cols[j]} row {i + 1} (line {header_line + i + 1}) "
                               f"is {arr[i, j] / scale:.6g} {units}, above {MAX_ABS_G:g} g; "
                               "check the units (# units: g or m/s^2)")
    axes = meta.get("axes", "z-down").strip().lower()
    if axes not in _AXES:
        raise DatasetError(f"{p}: metadata axes {axes!r} unknown; allowed: z-down (aerospace "
                           "body axes, level flight fz = -9.81 m/s^2) or z-up")
    if axes == "z-up":  # right-handed z-up with x forward has y to the left: flip y and z
        force[:, 1:] *= -1.0
        if platform is not None:
            platform[:, 1:] *= -1.0
    med_fz_g = float(np.median(force[:, 2])) / G0_MPS2
    said = "declared" if "units" in meta else "the default, no '# units:' line"
    if scale == 1.0 and G_LIKE_MEDIAN_G[0] <= med_fz_g <= G_LIKE_MEDIAN_G[1]:
        raise DatasetError(f"{p}: column fz has a median of {med_fz_g * G0_MPS2:+.3g} in "
                           f"m/s^2 ({said}); level flight reads -9.81 m/s^2: the values "
                           "look like g, declare '# units: g'")
    if scale != 1.0 and med_fz_g <= MPS2_LIKE_MEDIAN_G:
        raise DatasetError(f"{p}: column fz has a median of {med_fz_g:+.3g} g (units g "
                           "declared); level flight reads -1 g: the values look like m/s^2, "
                           "declare '# units: m/s^2'")
    if med_fz_g > Z_UP_MEDIAN_G:
        raise DatasetError(f"{p}: column fz has a median of {med_fz_g:+.2f} g, but body "
                           "axes are z down (level flight reads fz = -9.81 m/s^2 = -1 g); "
                           "a z-up log must declare '# axes: z-up' to be flipped")
    kind = meta.get("kind", "trajectory")
    if kind not in ("step", "trajectory"):
        raise DatasetError(f"{p}: metadata kind {kind!r} unknown; allowed: step, trajectory")
    step_time = meta.get("step_time_s")
    try:
        step_time_s = float(step_time) if step_time is not None else None
    except ValueError:
        raise DatasetError(f"{p}: metadata step_time_s {step_time!r} is not a number") from None
    meta = dict(meta)
    meta["force_columns"] = ",".join(c for c in _FORCE_COLUMNS if c in frame.columns)
    meta["path"] = str(p)
    meta.setdefault("source", str(p))
    meta.setdefault("group", "file")
    stem = p.name.removesuffix(".gz").rsplit(".", 1)[0] if p.suffix == ".gz" else p.stem
    ds_name = _check_name(name or meta.get("name", stem), p)
    trim_s = meta.pop("trim_s", None)
    ds = Dataset(ds_name, t, force, platform, kind, step_time_s, meta)
    if trim_s is not None:
        ds = trim(ds, _trim_value(trim_s, f"{p}: metadata trim_s"), str(p))
    return ds


def _trim_value(raw: object, where: str) -> float:
    try:
        value = float(str(raw))
    except ValueError:
        raise DatasetError(f"{where} {raw!r} is not a number of seconds") from None
    if not (math.isfinite(value) and value >= 0):
        raise DatasetError(f"{where} must be a finite number of seconds >= 0, got {raw!r}")
    return value


def trim(ds: Dataset, trim_s: float, where: str) -> Dataset:
    """``ds`` without its first ``trim_s`` seconds (SPEC 12.1: an initialisation
    transient), re-zeroed so that the first kept sample is at t = 0; the step time moves
    with it. The metadata records ``trim_s``.

    Raises
    ------
    DatasetError
        Fewer than two samples are left, or a step dataset's step falls inside the cut.
    """
    if trim_s == 0.0:
        return ds
    t0 = float(ds.t_s[0]) + trim_s
    keep = ds.t_s >= t0 - 1e-9
    if int(keep.sum()) < 2:
        raise DatasetError(f"{where}: trim_s = {trim_s:g} s leaves fewer than two samples "
                           f"(the record is {ds.t_s[-1] - ds.t_s[0]:.6g} s long)")
    first = float(ds.t_s[keep][0])
    step = ds.step_time_s
    if step is not None:
        if step < first:
            raise DatasetError(f"{where}: trim_s = {trim_s:g} s cuts off the step at "
                               f"{step:g} s")
        step = step - first
    t = ds.t_s[keep] - first
    meta = {**ds.metadata, "trim_s": trim_s}
    exact = None if ds.heave_exact_mps2 is None else ds.heave_exact_mps2[keep]
    return Dataset(ds.name, t, ds.f_mps2[keep],
                   None if ds.platform_mps2 is None else ds.platform_mps2[keep], ds.kind,
                   step, meta, exact)
