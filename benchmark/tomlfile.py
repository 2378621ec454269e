"""Read a TOML file, failing with a one-line error that names it."""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any

from benchmark.errors import CueingBenchError

__all__ = ["read_toml"]


def read_toml(path: Path, error: type[CueingBenchError], what: str) -> dict[str, Any]:
    """Parse the TOML file ``path``.

    Parameters
    ----------
    path : Path
        The file.
    error : type of CueingBenchError
        The error class raised (the caller's layer: ``DatasetError``, ``ConfigError``).
    what : str
        What the file is, for the message (``"run file"``).

    Raises
    ------
    CueingBenchError
        ``error("<path>: <what> not found")`` or ``error("<path>: invalid TOML (...)")``.
    """
    try:
        return tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise error(f"{path}: {what} not found") from None
    except tomllib.TOMLDecodeError as exc:
        raise error(f"{path}: invalid TOML ({exc})") from None
