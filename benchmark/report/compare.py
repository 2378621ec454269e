"""``cuebench compare BASELINE CURRENT``: the CI regression gate (SPEC section 9), and
``cuebench baseline``: the explicit baseline update.

Quality metrics are gated with the tolerances of their :class:`~cueing_bench.scoring.metrics.Metric`
records (:func:`default_tolerances`), which a TOML file can override
(:func:`read_tolerances`, ``--tolerances FILE``); compute times are shown, never gated.
Exit 1 when any gated metric of a row is worse than the baseline beyond its tolerance, a
row went from ``ok`` to not ok (or disappeared), or a new command violation appeared; 0
otherwise. The table of every change is printed as Markdown (for a CI job summary) or
JSON. Both directories are read from ``results.csv``, the source of record;
``leaderboard.json`` is derived and never read here.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import sys
import tempfile
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TextIO

import pandas as pd
from cueing_bench.errors import ConfigError, ResultsError
from cueing_bench.report.escape import md_escape
from cueing_bench.results.table import read_meta, read_results, row_label
from cueing_bench.scoring.metrics import METRICS, get_metric

__all__ = ["CONSTRAINTS", "KEY", "TIMING", "TOLERANCES", "Tolerance", "compare_dirs",
           "compare_rows", "constraints_text", "default_tolerances", "library_changes",
           "read_tolerances", "run_versions", "update_baseline"]


@dataclass(frozen=True)
class Tolerance:
    """How a metric may change before it counts as a regression.

    ``better`` is ``lower``, ``higher`` or ``abs_lower`` (smaller magnitude is better); a
    change is a regression when it is worse by more than ``max(rel * |baseline|, abs)``.
    """

    better: str
    rel: float
    abs: float


def default_tolerances() -> dict[str, Tolerance]:
    """The gate of every metric whose record has a tolerance (``Metric.tolerance``)."""
    return {m.name: Tolerance(m.better, m.tolerance.rel, m.tolerance.abs)
            for m in METRICS if m.tolerance is not None}


#: The default gate (derived from the Metric records; kept for callers of this name).
TOLERANCES: dict[str, Tolerance] = default_tolerances()
#: Shown, never gated.
TIMING = ("step_time_median_us", "step_time_p99_us")
KEY = ("dataset", "algorithm", "variant", "preset", "problem_hash")
_TOL_KEYS = ("rel", "abs", "better", "gated")


def read_tolerances(path: Path, base: dict[str, Tolerance] | None = None
                    ) -> dict[str, Tolerance]:
    """The gate with the overrides of a TOML file applied.

    The file holds one table per metric under ``tolerances``; every key is optional::

        [tolerances.cue_nrmse]
        rel = 0.02          # relative tolerance (fraction of the baseline value)
        abs = 1e-9          # absolute tolerance (the metric's unit)

        [tolerances.theta_peak_frac]   # gate a metric that is not gated by default
        better = "lower"
        rel = 0.05
        abs = 0.01

        [tolerances.lag_s]
        gated = false       # stop gating it

    Raises
    ------
    ConfigError
        Unreadable file, unknown metric or key, a timing metric, or a bad value; the
        message names the file and the entry.
    """
    from cueing_bench.tomlfile import read_toml

    p = Path(path)
    try:
        data = read_toml(p, ConfigError, "tolerances file")
    except (OSError, UnicodeDecodeError) as exc:
        why = exc.strerror if isinstance(exc, OSError) and exc.strerror else "not UTF-8 text"
        raise ConfigError(f"{p}: cannot read the tolerances file ({why})") from None
    unknown = sorted(set(data) - {"tolerances"})
    if unknown:
        raise ConfigError(f"{p}: unknown key(s) {', '.join(unknown)}; allowed: tolerances "
                          "(one [tolerances.METRIC] table per metric)")
    tables = data.get("tolerances", {})
    if not isinstance(tables, dict):
        raise ConfigError(f"{p}: tolerances must be a table of [tolerances.METRIC] tables")
    gate = dict(default_tolerances() if base is None else base)
    for name, entry in tables.items():
        where = f"{p}: tolerances.{name}"
        try:
            metric = get_metric(name)
        except KeyError:
            import difflib

            close = difflib.get_close_matches(name, [m.name for m in METRICS], n=1)
            hint = f" (did you mean {close[0]}?)" if close else ""
            raise ConfigError(f"{where}: unknown metric{hint}; allowed: "
                              + ", ".join(m.name for m in METRICS
                                          if m.kind == "quality")) from None
        if metric.kind != "quality":
            raise ConfigError(f"{where}: {name} is a compute-time metric, shown but never "
                              "gated")
        if not isinstance(entry, dict):
            raise ConfigError(f"{where}: expected a table with rel, abs, better, gated")
        bad = sorted(set(entry) - set(_TOL_KEYS))
        if bad:
            raise ConfigError(f"{where}: unknown key(s) {', '.join(bad)}; allowed: "
                              + ", ".join(_TOL_KEYS))
        gated = entry.get("gated", True)
        if not isinstance(gated, bool):
            raise ConfigError(f"{where}.gated must be true or false, got {gated!r}")
        if not gated:
            gate.pop(name, None)
            continue
        old = gate.get(name)
        better = entry.get("better", old.better if old else metric.better)
        if better not in ("lower", "higher", "abs_lower"):
            raise ConfigError(f"{where}.better must be lower, higher or abs_lower, got "
                              f"{better!r}" + (" (this metric has no better direction: "
                                               "set one)" if better == "none" else ""))
        values = {}
        for key in ("rel", "abs"):
            v = entry.get(key, getattr(old, key) if old else 0.0)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not (
                    math.isfinite(v) and v >= 0):
                raise ConfigError(f"{where}.{key} must be a number >= 0, got {v!r}")
            values[key] = float(v)
        gate[name] = Tolerance(str(better), values["rel"], values["abs"])
    return gate


def _load(directory: Path) -> pd.DataFrame:
    """The rows of a results directory: ``results.csv`` is the source of record
    (``leaderboard.json`` is derived and never read here)."""
    return read_results(Path(directory))


def _worse(tol: Tolerance, base: float | None, cur: float | None) -> tuple[bool, float]:
    """(is a regression, signed change where positive = worse)."""
    if base is None:
        return False, 0.0
    if cur is None:
        return True, math.inf  # a metric that became undefined
    if tol.better == "lower":
        change = cur - base
    elif tol.better == "higher":
        change = base - cur
    else:
        change = abs(cur) - abs(base)
    return change > max(tol.rel * abs(base), tol.abs), change


def compare_rows(baseline: pd.DataFrame, current: pd.DataFrame,
                 tolerances: dict[str, Tolerance] | None = None, *,
                 metas: tuple[Mapping[str, Any], Mapping[str, Any]] | None = None
                 ) -> tuple[list[dict[str, Any]], bool]:
    """Compare two row tables; return (changes, any regression).

    Parameters
    ----------
    baseline, current : DataFrame
        ``results.csv`` rows.
    tolerances : dict, optional
        The gate (default: :func:`default_tolerances`).
    metas : (dict, dict), optional
        The two runs' ``results.meta.json``: a changed code hash is then named as
        algorithm code, harness code or library versions.
    """
    gate = default_tolerances() if tolerances is None else tolerances
    base = {tuple(r[k] for k in KEY): r for r in baseline.to_dict("records")}
    cur = {tuple(r[k] for k in KEY): r for r in current.to_dict("records")}
    changes: list[dict[str, Any]] = []
    regression = False
    for key in sorted(set(base) | set(cur)):
        b, c = base.get(key), cur.get(key)
        label = {"dataset": key[0], "algorithm": row_label(key[1], key[2]), "preset": key[3],
                 "problem_hash": key[4]}
        if c is None:
            assert b is not None
            changes.append({**label, "metric": "row", "baseline": b["status"],
                            "current": "missing", "verdict": "REGRESSION"})
            regression = True
            continue
        if b is None:
            changes.append({**label, "metric": "row", "baseline": "missing",
                            "current": c["status"], "verdict": "new"})
            continue
        cause = _cause(b, c, metas)
        label["cause"] = cause
        if b["status"] == "ok" and c["status"] != "ok":
            changes.append({**label, "metric": "status", "baseline": "ok",
                            "current": c["status"], "verdict": "REGRESSION"})
            regression = True
        elif b["status"] != c["status"]:
            changes.append({**label, "metric": "status", "baseline": b["status"],
                            "current": c["status"], "verdict": "improved"})
        for metric, tol in gate.items():
            bv, cv = _num(b.get(metric)), _num(c.get(metric))
            if bv is None and cv is None:
                continue
            worse, delta = _worse(tol, bv, cv)
            if worse:
                regression = True
            if worse or (bv is not None and cv is not None and bv != cv):
                changes.append({**label, "metric": metric, "baseline": bv, "current": cv,
                                "verdict": "REGRESSION" if worse else (
                                    "worse (within tolerance)" if delta > 0 else "better")})
        for metric in TIMING:
            bv, cv = _num(b.get(metric)), _num(c.get(metric))
            if bv is not None and cv is not None and bv != cv:
                changes.append({**label, "metric": metric, "baseline": bv, "current": cv,
                                "verdict": "timing (not gated)"})
    return changes, regression


#: Provenance columns that say why a row's values changed, and their words.
_CAUSES = (("params_hash", "parameters changed"), ("dataset_hash", "dataset changed"),
           ("code_hash", "code changed"), ("code_version", "suite version changed"))


def _cause(b: Mapping[Any, Any], c: Mapping[Any, Any],
           metas: tuple[Mapping[str, Any], Mapping[str, Any]] | None = None) -> str:
    """Why a row may have changed: the provenance columns that differ (``inputs
    unchanged`` when none does: the machine or the libraries' numerics).

    A row's ``code_hash`` covers its algorithm's code, the harness's code and the
    numerical libraries' versions; with both runs' metadata (``metas``) a changed code
    hash is split into those three causes.
    """
    words: list[str] = []
    for col, word in _CAUSES:
        if str(b.get(col) or "") == str(c.get(col) or ""):
            continue
        if col == "code_hash" and metas is not None:
            words += _code_causes(str(c.get("algorithm") or ""), *metas) or [word]
        else:
            words.append(word)
    return ", ".join(words) or "inputs unchanged"


def _code_causes(algorithm: str, base_meta: Mapping[str, Any],
                 cur_meta: Mapping[str, Any]) -> list[str]:
    """The parts of a changed code hash that the two runs' metadata tell apart."""
    def code(meta: Mapping[str, Any]) -> Mapping[str, Any]:
        c = meta.get("code")
        return c if isinstance(c, dict) else {}

    bc, cc = code(base_meta), code(cur_meta)
    out: list[str] = []
    b_alg, c_alg = bc.get("algorithms"), cc.get("algorithms")
    if (isinstance(b_alg, dict) and isinstance(c_alg, dict)
            and b_alg.get(algorithm) != c_alg.get(algorithm)):
        out.append("algorithm code changed")
    if bc.get("harness_hash") != cc.get("harness_hash"):
        out.append("harness code changed")
    if library_changes(base_meta, cur_meta):
        out.append("library or Python versions changed")
    return out


def run_versions(meta: Mapping[str, Any]) -> dict[str, str]:
    """The suite's and the numerical libraries' versions a run was made with
    (``cueing-bench`` first, then the libraries, then ``python``; uninstalled libraries
    are left out)."""
    out: dict[str, str] = {}
    if meta.get("suite_version"):
        out["cueing-bench"] = str(meta["suite_version"])
    packages = meta.get("packages")
    if isinstance(packages, dict):
        out.update({str(k): str(v) for k, v in packages.items() if v})
    machine = meta.get("machine")
    if isinstance(machine, dict) and machine.get("python"):
        out["python"] = str(machine["python"])
    return out


def library_changes(base_meta: Mapping[str, Any], cur_meta: Mapping[str, Any]
                    ) -> list[str]:
    """``name old → new`` for every version that differs between two runs (a library
    installed in only one of them reads ``-`` on the other side)."""
    b, c = run_versions(base_meta), run_versions(cur_meta)
    return [f"{name} {b.get(name, '-')} → {c.get(name, '-')}"
            for name in dict.fromkeys([*b, *c]) if b.get(name) != c.get(name)]


def _num(v: Any) -> float | None:
    if v is None:
        return None
    try:
        x = float(v)
    except (TypeError, ValueError):
        return None
    return None if math.isnan(x) else x


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:.6g}"
    return md_escape(v)


def _meta_or_empty(directory: Path) -> dict[str, Any]:
    """A run's metadata, or ``{}`` for a table without one (versions then unknown)."""
    try:
        return read_meta(Path(directory))
    except ResultsError:
        return {}


def _markdown(baseline: Path, current: Path, changes: list[dict[str, Any]], regression: bool,
              n_rows: int, gate: dict[str, Tolerance], present: set[str],
              versions: list[str] | None = None) -> str:
    gated = [c for c in changes if c["verdict"] != "timing (not gated)"]
    timing = [c for c in changes if c["verdict"] == "timing (not gated)"]
    n_reg = sum(c["verdict"] == "REGRESSION" for c in changes)
    lines = [f"## cuebench compare: {md_escape(baseline)} -> {md_escape(current)}", "",
             f"**{'REGRESSION' if regression else 'OK'}**: {n_reg} regressions in {n_rows} "
             "rows.", "",
             "Tolerances: " + ", ".join(f"{m} {t.better} (rel {t.rel:g}, abs {t.abs:g})"
                                        for m, t in gate.items() if m in present)
             + (f" ({len(gate) - len(present)} more gated metrics are empty in both tables)"
                if len(present) < len(gate) else ""), ""]
    if versions:
        lines += ["**Versions differ** from the baseline's (its values may move for that "
                  "reason alone): " + md_escape("; ".join(versions)) + ".", ""]
    if gated:
        lines += ["| dataset | algorithm | preset | metric | baseline | current | verdict | "
                  "cause |", "|---|---|---|---|---|---|---|---|"]
        lines += [f"| {md_escape(c['dataset'])} | {md_escape(c['algorithm'])} | "
                  f"{md_escape(c['preset'])} | {c['metric']} | {_fmt(c['baseline'])} | "
                  f"{_fmt(c['current'])} | {c['verdict']} | {c.get('cause', '-')} |"
                  for c in gated]
    else:
        lines.append("No quality metric changed.")
    if timing:
        lines += ["", f"{len(timing)} timing values changed (shown, not gated):", "",
                  "| dataset | algorithm | metric | baseline | current |",
                  "|---|---|---|---|---|"]
        lines += [f"| {md_escape(c['dataset'])} | {md_escape(c['algorithm'])} | "
                  f"{c['metric']} | {_fmt(c['baseline'])} | {_fmt(c['current'])} |"
                  for c in timing]
    lines += ["", f"{'REGRESSION' if regression else 'OK'}: {n_reg} regressions in {n_rows} "
              "rows"]
    return "\n".join(lines) + "\n"


def _json_value(v: Any) -> Any:
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


def compare_dirs(baseline: Path, current: Path, *, output: str = "md",
                 tolerances: dict[str, Tolerance] | None = None,
                 stream: TextIO | None = None) -> int:
    """Print the diff of two results directories; return the exit code (0 or 1).

    Parameters
    ----------
    baseline, current : Path
        Results directories (their ``results.csv``).
    output : str
        ``md`` (Markdown, for a CI job summary) or ``json``.
    tolerances : dict, optional
        The gate (default: :func:`default_tolerances`).
    stream : file, optional
        Where to print (default: stdout).

    Raises
    ------
    ResultsError
        A directory without a readable results table.
    ConfigError
        An unknown output format.
    """
    if output not in ("md", "json"):
        raise ConfigError(f"--format {output!r} unknown; allowed: md, json")
    gate = default_tolerances() if tolerances is None else tolerances
    base, cur = _load(baseline), _load(current)
    metas = (_meta_or_empty(baseline), _meta_or_empty(current))
    changes, regression = compare_rows(base, cur, gate, metas=metas)
    versions = library_changes(*metas)
    present = {m for m in gate if any(
        m in t.columns and pd.to_numeric(t[m], errors="coerce").notna().any()
        for t in (base, cur))}
    out = stream or sys.stdout
    if output == "json":
        n_reg = sum(c["verdict"] == "REGRESSION" for c in changes)
        doc = {"baseline": str(baseline), "current": str(current), "regression": regression,
               "n_regressions": n_reg, "rows": len(cur),
               "versions": {"baseline": run_versions(metas[0]),
                            "current": run_versions(metas[1]), "changed": versions},
               "tolerances": {m: {"better": t.better, "rel": t.rel, "abs": t.abs}
                              for m, t in gate.items() if m in present},
               "changes": [{k: _json_value(v) for k, v in c.items()} for c in changes]}
        out.write(json.dumps(doc, indent=2) + "\n")
    else:
        out.write(_markdown(baseline, current, changes, regression, len(cur), gate, present,
                            versions))
    return 1 if regression else 0


# ---------------------------------------------------------------------- baseline
#: The baseline's pip constraints: the numerical libraries' versions it was made with.
CONSTRAINTS = "constraints.txt"
_BASELINE_FILES = ("results.csv", "results.meta.json", "leaderboard.json", CONSTRAINTS)


def constraints_text(meta: Mapping[str, Any]) -> str:
    """The pip constraints file of a baseline: one ``name==version`` line per numerical
    library of its run (``pip install -c constraints.txt ...`` installs the same ones; the
    gate's pip cache is keyed on this file), the suite's and Python's versions as
    comments."""
    versions = run_versions(meta)
    suite = versions.pop("cueing-bench", "unknown")
    python = versions.pop("python", "unknown")
    lines = ["# The versions this baseline was made with (written by cuebench baseline).",
             f"# cueing-bench {suite} ({meta.get('code_version') or suite}), Python {python}",
             "# pip install -c constraints.txt installs the same numerical libraries.",
             *(f"{name}=={version}" for name, version in sorted(versions.items()))]
    return "\n".join(lines) + "\n"


def _check_consistent(directory: Path) -> None:
    """Refuse a results directory whose table and metadata do not belong together."""
    meta = read_meta(directory)
    rows = read_results(directory, meta)
    if rows.empty:
        raise ResultsError(f"{directory / 'results.csv'}: the results table is empty")
    problems = set((meta.get("problems") or {}).keys())
    missing = sorted(set(rows["problem_hash"]) - problems)
    if missing:
        raise ResultsError(f"{directory / 'results.meta.json'}: no problem description for "
                           f"problem {missing[0]} of results.csv (an inconsistent or partial "
                           "results directory)")
    labels = set((meta.get("algorithms") or {}).keys())
    have = {row_label(a, v) for a, v in zip(rows["algorithm"], rows["variant"], strict=True)}
    lost = sorted(have - labels)
    if lost:
        raise ResultsError(f"{directory / 'results.meta.json'}: no entry for algorithm "
                           f"{lost[0]} of results.csv (an inconsistent or partial results "
                           "directory)")


def update_baseline(source: Path, target: Path, *, keep: bool = True) -> Path | None:
    """Make a results directory's table the new baseline, atomically.

    ``results.csv`` and ``results.meta.json`` are copied into a staging directory beside
    the target, checked there (a readable, non-empty table whose problems and algorithms
    the metadata describe), ``leaderboard.json`` is rebuilt from the copy and
    ``constraints.txt`` records the numerical libraries' versions of the run
    (:func:`constraints_text`); other files of the old target are carried over. Then the
    old target is renamed to ``<target>.prev`` and the staging directory to the target, so
    the target is always either the old or the new baseline, never a mix.

    Parameters
    ----------
    source : Path
        A results directory.
    target : Path
        The baseline directory (created when missing).
    keep : bool
        Keep the previous baseline as ``<target>.prev`` (replacing an older one).

    Returns
    -------
    Path or None
        The ``.prev`` directory when the previous baseline was kept.

    Raises
    ------
    ResultsError
        Source and target are the same directory, or the source is missing, unreadable
        or inconsistent; nothing is changed then.
    """
    from cueing_bench.report.leaderboard import build_leaderboard

    src, tgt = Path(source), Path(target)
    if not src.is_dir():
        raise ResultsError(f"{src}: not a results directory")
    if tgt.exists() and (src.resolve() == tgt.resolve() or os.path.samefile(src, tgt)):
        raise ResultsError(f"{src}: source and target of the baseline are the same directory")
    if tgt.exists() and not tgt.is_dir():
        raise ResultsError(f"{tgt}: exists and is not a directory")
    if tgt.is_symlink() and not tgt.exists():
        raise ResultsError(f"{tgt}: a dangling symbolic link (to {os.readlink(tgt)}); "
                           "remove it or give --to a directory")
    _check_consistent(src)  # refuse early, before anything is staged
    tgt.parent.mkdir(parents=True, exist_ok=True)
    stage = Path(tempfile.mkdtemp(prefix=f".{tgt.name}.", suffix=".tmp", dir=tgt.parent))
    mask = os.umask(0)
    os.umask(mask)
    try:
        os.chmod(stage, 0o777 & ~mask)
        for name in ("results.csv", "results.meta.json"):
            shutil.copyfile(src / name, stage / name)
        _check_consistent(stage)  # the copy itself: a consistent snapshot
        build_leaderboard(stage)
        (stage / CONSTRAINTS).write_text(constraints_text(read_meta(stage)),
                                         encoding="utf-8")
        if tgt.is_dir():
            for entry in tgt.iterdir():
                if entry.name in _BASELINE_FILES:
                    continue
                dest = stage / entry.name
                if entry.is_dir() and not entry.is_symlink():
                    shutil.copytree(entry, dest, symlinks=True)
                else:
                    shutil.copy2(entry, dest, follow_symlinks=False)
        prev = tgt.with_name(tgt.name + ".prev")
        if tgt.exists():
            if prev.is_dir() and not prev.is_symlink():
                shutil.rmtree(prev)
            elif prev.exists() or prev.is_symlink():
                prev.unlink()
            os.rename(tgt, prev)
            os.rename(stage, tgt)
            if not keep:
                shutil.rmtree(prev)
                return None
            return prev
        os.rename(stage, tgt)
        return None
    except BaseException:
        shutil.rmtree(stage, ignore_errors=True)
        raise
