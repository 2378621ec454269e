"""An exclusive lock on a results directory, so two runs never write one ``--out``.

The lock is an OS file lock (``filelock``: ``flock`` on POSIX), held for the whole run and
released by the OS when the holder dies, so a killed run never leaves a stale lock. A
sidecar file names the holder (pid, host, start time) for the error message of a second
run. On a file system that cannot lock, the run stops with a clear error instead of
running unprotected.
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import json
import os
import socket
from collections.abc import Iterator
from pathlib import Path

import filelock
from cueing_bench.errors import ConfigError

__all__ = ["LOCK_NAME", "locked"]

#: Name of the lock file inside a results directory.
LOCK_NAME = ".cuebench.lock"
_HOLDER = ".cuebench.lock.json"


def _holder(directory: Path) -> str:
    try:
        info = json.loads((directory / _HOLDER).read_text(encoding="utf-8"))
        return (f"pid {info.get('pid')} on {info.get('host')}, started "
                f"{info.get('started')}")
    except (OSError, ValueError):
        return "another process"


@contextlib.contextmanager
def locked(directory: Path) -> Iterator[None]:
    """Hold the exclusive lock of ``directory`` (created if needed) inside the block.

    Raises
    ------
    ConfigError
        Another run holds it (the message names the holder), or the file system cannot
        lock.
    """
    directory = Path(directory)
    lock = filelock.FileLock(str(directory / LOCK_NAME), timeout=0)
    try:
        lock.acquire()
    except filelock.Timeout:
        raise ConfigError(f"{directory}: another cuebench run is writing this results "
                          f"directory ({_holder(directory)}); wait for it or choose another "
                          "--out") from None
    except (NotImplementedError, OSError) as exc:
        raise ConfigError(f"{directory}: cannot lock the results directory (the file system "
                          f"does not support file locks: {exc}); use a local directory for "
                          "--out") from None
    try:
        info = {"pid": os.getpid(), "host": socket.gethostname(),
                "started": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")}
        with contextlib.suppress(OSError):
            (directory / _HOLDER).write_text(json.dumps(info), encoding="utf-8")
        yield
    finally:
        with contextlib.suppress(OSError):
            (directory / _HOLDER).unlink()
        lock.release()
