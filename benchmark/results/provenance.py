"""Provenance of a run: suite version, source commit, code hashes, packages, machine, date.

The suite's version comes from its installed metadata (``importlib.metadata``); a git
commit is recorded only when the suite runs from a checkout of its own repository (an
editable install or a source tree), never the commit of a user's repository that merely
contains an installed copy. The code hash of a row covers what determines it
(:func:`algorithm_code_hash`, :func:`harness_hash`, :func:`package_versions`), so a rerun
recomputes a row whenever any of them changed.
"""

from __future__ import annotations

import datetime as _dt
import hashlib
import importlib
import inspect
import json
import os
import platform
import subprocess
import sys
import tomllib
import types
from functools import lru_cache
from importlib import metadata
from pathlib import Path
from typing import Any

__all__ = [
    "DISTRIBUTION",
    "algorithm_code_hash",
    "code_version",
    "git_info",
    "harness_files",
    "harness_hash",
    "machine_info",
    "package_versions",
    "row_code_hash",
    "source_root",
    "suite_version",
]

#: The distribution name of the suite.
DISTRIBUTION = "cueing-bench"
_PACKAGES = ("numpy", "scipy", "pandas", "control", "osqp", "casadi", "qpsolvers", "daqp",
             "clarabel", "proxsuite", "matplotlib", "pyarrow")
#: Marker of code that has no source to hash (rows made with it are always recomputed).
UNHASHABLE = "unhashable"


@lru_cache(maxsize=1)
def suite_version() -> str:
    """The installed version of cueing-bench (its metadata; ``0+unknown`` for a bare
    source tree that is not installed)."""
    try:
        return metadata.version(DISTRIBUTION)
    except metadata.PackageNotFoundError:
        return "0+unknown"


def source_root(root: Path | None = None) -> Path | None:
    """The root of this project's source tree when the suite runs from one (``root``:
    where to look, default the folder above the package), else None."""
    root = _PACKAGE_DIR.parent if root is None else Path(root).resolve()
    try:
        data = tomllib.loads((root / "pyproject.toml").read_text(encoding="utf-8"))
    except (OSError, tomllib.TOMLDecodeError, UnicodeDecodeError):
        return None
    return root if data.get("project", {}).get("name") == DISTRIBUTION else None


@lru_cache(maxsize=1)
def git_info() -> dict[str, Any]:
    """``{"commit": sha or None, "dirty": bool or None}`` of this project's checkout.

    None unless the suite's own source tree is the top of a git work tree (an installed
    wheel inside somebody else's repository records no commit).
    """
    return git_info_at(None)


def git_info_at(where: Path | None) -> dict[str, Any]:
    """:func:`git_info` for the tree that holds the package, or for ``where``."""
    root = source_root(where)
    none: dict[str, Any] = {"commit": None, "dirty": None}
    if root is None:
        return none
    try:
        top = subprocess.run(["git", "rev-parse", "--show-toplevel"], cwd=root,
                             capture_output=True, text=True, timeout=10, check=True).stdout
        if Path(top.strip()).resolve() != root:
            return none
        sha = subprocess.run(["git", "rev-parse", "HEAD"], cwd=root, capture_output=True,
                             text=True, timeout=10, check=True).stdout.strip()
        status = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"],
                                cwd=root, capture_output=True, text=True, timeout=10,
                                check=True).stdout
        return {"commit": sha, "dirty": bool(status.strip())}
    except (OSError, subprocess.SubprocessError):
        return none


def code_version() -> str:
    """Suite version plus the short git commit of its own checkout, e.g. ``0.2.0+1a2b3c4``
    (``+dirty`` when the checkout has uncommitted changes)."""
    info = git_info()
    sha = info["commit"]
    if not sha:
        return suite_version()
    return f"{suite_version()}+{sha[:7]}" + (".dirty" if info["dirty"] else "")


def _module_source(module: types.ModuleType) -> bytes | None:
    try:
        path = inspect.getsourcefile(module)
    except TypeError:
        path = None
    if not path or not os.path.isfile(path):
        return None
    return Path(path).read_bytes()


#: The package's own folder (``benchmark/`` in the repository, ``cueing_bench/`` installed).
_PACKAGE_DIR = Path(__file__).resolve().parent.parent
#: The package's import name and its algorithms subpackage (hashed per algorithm).
_PACKAGE = "cueing_bench"
_ALGORITHMS = "cueing_bench.algorithms"


def _is_harness(module: str) -> bool:
    """A module of the harness: the package without its algorithms subpackage."""
    return (module == _PACKAGE or module.startswith(_PACKAGE + ".")) and not (
        module == _ALGORITHMS or module.startswith(_ALGORITHMS + "."))


def _scope(module: str) -> str:
    """The package a module's hash closure stays inside: the algorithms subpackage for a
    built-in algorithm, the top-level package for a plugin."""
    if module == _ALGORITHMS or module.startswith(_ALGORITHMS + "."):
        return _ALGORITHMS
    return module.split(".")[0]


def _closure(roots: list[str]) -> list[str]:
    """Modules reachable from ``roots`` through their globals (modules, and classes or
    functions defined elsewhere) inside the roots' own packages (:func:`_scope`), never
    the harness (hashed on its own by :func:`harness_hash`)."""
    scopes = {_scope(r) for r in roots}

    def inside(name: str) -> bool:
        return any(name == s or name.startswith(s + ".") for s in scopes) and not (
            _is_harness(name))

    seen: set[str] = set()
    todo = list(roots)
    while todo:
        name = todo.pop()
        if name in seen or not inside(name):
            continue
        seen.add(name)
        mod = sys.modules.get(name)
        if mod is None:
            try:
                mod = importlib.import_module(name)
            except Exception:
                continue
        for value in list(vars(mod).values()):
            target = value.__name__ if isinstance(value, types.ModuleType) else getattr(
                value, "__module__", None)
            if isinstance(target, str) and target not in seen and inside(target):
                todo.append(target)
    return sorted(seen)


def _distribution_of(top: str) -> list[str]:
    try:
        dists = metadata.packages_distributions().get(top, [])
    except Exception:
        return []
    out = []
    for d in sorted(set(dists)):
        try:
            out.append(f"{d}=={metadata.version(d)}")
        except metadata.PackageNotFoundError:
            out.append(d)
    return out


def algorithm_code_hash(cls: type) -> str:
    """SHA-256 (16 hex digits) of the source of an algorithm class's modules: the module
    of every class in its MRO and the modules of its package they use (for a built-in,
    e.g. ``cueing_bench.algorithms.mpc.linear``), plus, for an installed plugin, its
    distribution name and version. The harness (the rest of ``cueing_bench``) is hashed
    separately (:func:`harness_hash`). :data:`UNHASHABLE` when a module has no source
    file (the row is then always recomputed)."""
    roots = [c.__module__ for c in cls.__mro__
             if c.__module__ != "builtins" and not _is_harness(c.__module__)]
    h = hashlib.sha256()
    for name in _closure(roots):
        mod = sys.modules.get(name)
        src = _module_source(mod) if mod is not None else None
        if src is None:
            return UNHASHABLE
        h.update(name.encode() + b"\0" + src + b"\0")
    for top in sorted({r.split(".")[0] for r in roots} - {_PACKAGE}):
        h.update("|".join(_distribution_of(top)).encode())
    return h.hexdigest()[:16]


@lru_cache(maxsize=1)
def harness_hash() -> str:
    """SHA-256 (16 hex digits) of the source of every module of the harness: every
    ``.py`` file of every subpackage of ``cueing_bench`` except the algorithms, which
    each row hashes for its own algorithm (:func:`algorithm_code_hash`)."""
    h = hashlib.sha256()
    for path in harness_files():
        rel = path.relative_to(_PACKAGE_DIR).as_posix()
        h.update(rel.encode() + b"\0" + path.read_bytes() + b"\0")
    return h.hexdigest()[:16]


def harness_files() -> list[Path]:
    """The source files :func:`harness_hash` covers, sorted: the package's own folder,
    recursively, without ``algorithms/`` (hashed per algorithm) and ``datasets/`` (data,
    hashed per row)."""
    skip = (_PACKAGE_DIR / "algorithms", _PACKAGE_DIR / "datasets")
    return sorted(p for p in _PACKAGE_DIR.rglob("*.py")
                  if not any(s in p.parents for s in skip) and "__pycache__" not in p.parts)


@lru_cache(maxsize=1)
def package_versions() -> dict[str, str | None]:
    """Installed versions of the numerical packages the results depend on."""
    out: dict[str, str | None] = {}
    for name in _PACKAGES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = None
    return out


def row_code_hash(algorithm_hash: str) -> str:
    """The code part of a row's skip key: algorithm code, harness code and the numerical
    libraries' versions (SPEC 11.4, issue: reruns ignore changed code)."""
    if algorithm_hash == UNHASHABLE:
        return UNHASHABLE
    text = json.dumps({"algorithm": algorithm_hash, "harness": harness_hash(),
                       "packages": package_versions(), "python": platform.python_version()},
                      sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def machine_info() -> dict[str, Any]:
    """CPU model, core count, OS, Python version and the current UTC date."""
    return {
        "cpu": _cpu_model(),
        "cores": os.cpu_count(),
        "os": f"{platform.system()} {platform.release()}",
        "python": platform.python_version(),
        "date": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
    }
