"""Read a TOML file, failing with a one-line error that names it."""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any

from cueing_bench.errors import CueingBenchError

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
        ``error("<path>: <what> not found")``, not a regular file, not UTF-8, unreadable,
        or ``error("<path>: invalid TOML (...)")``.
    """
    if path.exists() and not path.is_file():
        raise error(f"{path}: {what} is not a regular file")
    try:
        return tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise error(f"{path}: {what} not found") from None
    except UnicodeDecodeError:
        raise error(f"{path}: {what} is not UTF-8 text") from None
    except OSError as exc:
        raise error(f"{path}: cannot read the {what} ({exc.strerror})") from None
    except tomllib.TOMLDecodeError as exc:
        raise error(f"{path}: invalid TOML ({exc})") from None
