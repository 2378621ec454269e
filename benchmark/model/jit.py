"""numba as the suite's compiled kernels use it: the on-disk cache in the user's cache
folder (:func:`kernel_cache_dir`: one folder per source digest), no ``fastmath`` (IEEE
operations in the order written, no contraction into fused multiply-adds), so that
compiled results are bit-identical to the Python (or scipy) reference they replace.
Import numba through this module: the cache folder is read when numba is imported.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path
from typing import Any

__all__ = ["cache_dir", "cached_njit", "entry_point", "f8_pointer", "kernel_cache_dir", "numba",
           "source_stamp", "types"]


def cache_dir() -> Path:
    """The folder numba caches the compiled kernel in: ``$CUEBENCH_CACHE_DIR`` or the
    user's cache folder (``$XDG_CACHE_HOME`` or ``~/.cache`` on Linux, ``~/Library/Caches``
    on macOS, ``%LOCALAPPDATA%`` on Windows) + ``cueing-bench/numba``."""
    if os.environ.get("CUEBENCH_CACHE_DIR"):
        return Path(os.environ["CUEBENCH_CACHE_DIR"]) / "numba"
    if sys.platform == "win32":
        base = Path(os.environ.get("LOCALAPPDATA", Path.home() / "AppData" / "Local"))
    elif sys.platform == "darwin":
        base = Path.home() / "Library" / "Caches"
    else:
        base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return base / "cueing-bench" / "numba"


def source_stamp(root: Path | None = None) -> str:
    """A digest of every Python source of the package (``root``: another source tree)
    and of numba's version.

    numba checks a cached kernel against the file that defines it only, and freezes the
    globals it reads (a constant, a function of another module) when it compiles: a
    kernel of ``algorithms/mpc/kernels.py`` built on ``model/packed.py``'s layout would
    keep the old layout after an edit of ``packed.py`` alone. The cache folder is
    therefore one per source digest (:func:`kernel_cache_dir`): an installed version
    compiles once, a changed source tree compiles anew."""
    import contextlib
    import hashlib
    from importlib.metadata import PackageNotFoundError, version

    digest = hashlib.sha256()
    top = Path(__file__).absolute().parents[1] if root is None else root  # the package
    for path in sorted(top.rglob("*.py")):
        digest.update(path.relative_to(top).as_posix().encode())
        digest.update(path.read_bytes())
    with contextlib.suppress(PackageNotFoundError):  # numba is a dependency
        digest.update(version("numba").encode())
    return digest.hexdigest()[:16]


def kernel_cache_dir() -> Path:
    """Where the compiled kernels of this source tree are cached: :func:`cache_dir` /
    :func:`source_stamp`."""
    return cache_dir() / _STAMP


_STAMP = source_stamp()

if "numba" not in sys.modules and not os.environ.get("NUMBA_CACHE_DIR"):
    os.environ["NUMBA_CACHE_DIR"] = str(kernel_cache_dir())
import numba  # noqa: E402  (the cache folder is read when numba is imported)
from numba.core import types  # noqa: E402
from numba.extending import intrinsic  # noqa: E402

if not getattr(numba.config, "CACHE_DIR", ""):  # numba was imported before this module
    setattr(numba.config, "CACHE_DIR", str(kernel_cache_dir()))  # noqa: B010  (read at decoration)


def _cache_writable() -> bool:
    """The cache folder exists or can be made, and can be written (else: no disk cache,
    the kernel compiles in every process)."""
    try:
        folder = Path(getattr(numba.config, "CACHE_DIR", "") or kernel_cache_dir())
        folder.mkdir(parents=True, exist_ok=True)
        return os.access(folder, os.W_OK)
    except OSError:
        return False


#: numba's ``njit`` as the suite's kernels use it: no ``fastmath``, cached in
#: :func:`cache_dir` when it can be written.
cached_njit = numba.njit(cache=_cache_writable())


@intrinsic
def f8_pointer(typingctx: Any, address: Any) -> Any:  # pragma: no cover - compiled
    """An int64 address as a float64 pointer, in compiled code: a kernel called with the
    address of its buffer (``numba.carray(f8_pointer(address), shape)``) skips numba's
    array unboxing, the largest part of a small call. The caller keeps the buffer
    alive."""
    sig = types.CPointer(types.float64)(address)

    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
        return builder.inttoptr(args[0], context.get_value_type(types.CPointer(types.float64)))

    return sig, codegen


def entry_point(dispatcher: Any, *arg_types: Any) -> Any:
    """The compiled entry point of a kernel function for exactly ``arg_types`` (compiled
    now if it is not yet), which skips numba's per-call type dispatch (about 0.1 us an
    argument); the dispatcher itself if numba exposes none. Call it with arguments of
    those types only."""
    try:
        if arg_types not in dispatcher.overloads:
            dispatcher.compile(arg_types)
        return dispatcher.overloads[arg_types].entry_point
    except (AttributeError, KeyError, TypeError):
        return dispatcher
