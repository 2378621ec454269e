"""The console entry point: Ctrl-C at any moment, even while the suite's modules are
still being imported, ends with one line and exit code 130, never a traceback; a
standard output that cannot be written ends every command the same way: one line on
stderr and exit 1 for a full or failing device (``> /dev/full``), silence and exit 141
(128 + SIGPIPE, as Unix tools do) for a pipe closed by its reader (``| head``).

An interrupted process leaves without the interpreter's finalisation (``os._exit`` after
flushing the standard streams): a C extension interrupted halfway through its import can
crash the interpreter's shutdown. Every results file is already complete then (the run
writes atomically and kills its workers before it returns).
"""

from __future__ import annotations

import contextlib
import errno
import os
import signal
import sys

from cueing_bench.errors import INTERRUPTED, INTERRUPTED_MESSAGE
from cueing_bench.registry import caused_by_interrupt

__all__ = ["CLOSED_PIPE", "STDOUT_FAILED", "main"]

#: Exit code when the reader of standard output closed the pipe (128 + SIGPIPE).
CLOSED_PIPE = 141
#: Exit code when standard output cannot be written (a full device, an I/O error).
STDOUT_FAILED = 1
#: errno values of a write to standard output that failed (no file name attached).
_STDOUT_ERRNOS = frozenset({errno.ENOSPC, errno.EIO, errno.EFBIG, errno.EDQUOT, errno.EBADF,
                            errno.EPIPE})


def _leave(code: int) -> None:
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(Exception):
            stream.flush()
    os._exit(code)


def _stdout_failed(exc: OSError) -> None:
    """Leave after a failed write to standard output (never returns)."""
    if isinstance(exc, BrokenPipeError) or exc.errno == errno.EPIPE:
        with contextlib.suppress(OSError):  # nothing more to write: drop the buffer
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, sys.stdout.fileno())
        os._exit(CLOSED_PIPE)
    command = next((a for a in sys.argv[1:] if not a.startswith("-")), "")
    with contextlib.suppress(Exception):
        print(f"cuebench{' ' + command if command else ''}: error: cannot write to "
              f"standard output: {exc.strerror or exc}", file=sys.stderr)
        sys.stderr.flush()
    os._exit(STDOUT_FAILED)


def _stdout_ok() -> OSError | None:
    """The error of flushing standard output, if it fails."""
    try:
        sys.stdout.flush()
    except OSError as exc:
        return exc
    return None


def main() -> int:
    """Run ``cuebench`` (``cueing_bench.cli.main``) and return its exit code."""
    try:
        from cueing_bench.cli import main as cli_main

        try:
            code = cli_main()
            sys.stdout.flush()  # a full or closed stdout surfaces here, not at exit
        except OSError as exc:
            broken = _stdout_ok()
            if broken is None and not (isinstance(exc, BrokenPipeError) or (
                    exc.filename is None and exc.errno in _STDOUT_ERRNOS)):
                raise  # not standard output's (a named file's errors are one-liners)
            _stdout_failed(broken or exc)
        signal.signal(signal.SIGINT, signal.SIG_IGN)  # done: a late Ctrl-C changes nothing
    except (KeyboardInterrupt, Exception) as exc:  # re-raised unless a Ctrl-C caused it
        # a Ctrl-C inside an import surfaces as the error it interrupted: ImportError
        # from a C extension, RuntimeError from a dataclass's __set_name__, ...
        if not caused_by_interrupt(exc):
            raise
        with contextlib.suppress(Exception):
            print(f"cuebench: {INTERRUPTED_MESSAGE}", file=sys.stderr)
        _leave(INTERRUPTED)
    if code == INTERRUPTED:
        _leave(code)
    return code
