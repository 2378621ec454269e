"""Provenance of a run: suite version, git commit, package versions, machine, date."""

from __future__ import annotations

import datetime as _dt
import platform
import subprocess
from functools import lru_cache
from importlib import metadata
from pathlib import Path
from typing import Any

__all__ = ["code_version", "git_info", "machine_info", "package_versions"]

_PACKAGES = ("numpy", "scipy", "pandas", "control", "osqp", "casadi", "qpsolvers", "daqp",
             "clarabel", "proxsuite", "matplotlib", "pyarrow")


@lru_cache(maxsize=1)
def git_info() -> dict[str, Any]:
    """``{"commit": sha or None, "dirty": bool or None}`` of the source checkout."""
    root = Path(__file__).resolve().parent.parent
    try:
        sha = subprocess.run(["git", "rev-parse", "HEAD"], cwd=root, capture_output=True,
                             text=True, timeout=10, check=True).stdout.strip()
        status = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"],
                                cwd=root, capture_output=True, text=True, timeout=10,
                                check=True).stdout
        return {"commit": sha, "dirty": bool(status.strip())}
    except (OSError, subprocess.SubprocessError):
        return {"commit": None, "dirty": None}


def code_version() -> str:
    """Suite version plus the short git commit, e.g. ``0.1.0+1a2b3c4``."""
    from benchmark import __version__

    sha = git_info()["commit"]
    return f"{__version__}+{sha[:7]}" if sha else __version__


def package_versions() -> dict[str, str | None]:
    """Installed versions of the numerical packages the results depend on."""
    out: dict[str, str | None] = {}
    for name in _PACKAGES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = None
    return out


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
    import os

    return {
        "cpu": _cpu_model(),
        "cores": os.cpu_count(),
        "os": f"{platform.system()} {platform.release()}",
        "python": platform.python_version(),
        "date": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
    }
