"""The console entry point: Ctrl-C at any moment, even while the suite's modules are
still being imported, ends with one line and exit code 130, never a traceback.

An interrupted process leaves without the interpreter's finalisation (``os._exit`` after
flushing the standard streams): a C extension interrupted halfway through its import can
crash the interpreter's shutdown. Every results file is already complete then (the run
writes atomically and kills its workers before it returns).
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys

from cueing_bench.errors import INTERRUPTED, INTERRUPTED_MESSAGE
from cueing_bench.registry import caused_by_interrupt

__all__ = ["main"]


def _leave(code: int) -> None:
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(Exception):
            stream.flush()
    os._exit(code)


def main() -> int:
    """Run ``cuebench`` (``cueing_bench.cli.main``) and return its exit code."""
    try:
        from cueing_bench.cli import main as cli_main

        code = cli_main()
        signal.signal(signal.SIGINT, signal.SIG_IGN)  # done: a late Ctrl-C changes nothing
    except (KeyboardInterrupt, ImportError) as exc:
        if not caused_by_interrupt(exc):
            raise
        with contextlib.suppress(Exception):
            print(f"cuebench: {INTERRUPTED_MESSAGE}", file=sys.stderr)
        _leave(INTERRUPTED)
    if code == INTERRUPTED:
        _leave(code)
    return code
