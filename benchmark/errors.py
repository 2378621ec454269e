"""Exception tree of cueing-bench.

Every error the suite raises on purpose derives from :class:`CueingBenchError`; its
message names the file, field or option at fault and what is allowed, so the command line
can print it as one line and exit with code 2.
"""

from __future__ import annotations

__all__ = [
    "INTERRUPTED",
    "INTERRUPTED_MESSAGE",
    "AlgorithmError",
    "ConfigError",
    "CueingBenchError",
    "DatasetError",
    "ResultsError",
    "RowTimeoutError",
    "RunInterrupted",
]


class CueingBenchError(Exception):
    """Root of every error raised on purpose by cueing-bench."""


class DatasetError(CueingBenchError):
    """A dataset file or array is malformed (names the file, column and row)."""


class AlgorithmError(CueingBenchError):
    """An algorithm misbehaved: bad command (NaN/inf), failed to load, not a CueingAlgorithm."""


class ConfigError(CueingBenchError, ValueError):
    """A parameter, preset, option or override is invalid (names it and what is allowed)."""


class ResultsError(CueingBenchError):
    """A results directory or file is missing, malformed or inconsistent."""


class RowTimeoutError(AlgorithmError):
    """A benchmark row exceeded its wall-time budget."""


class RunInterrupted(CueingBenchError):  # noqa: N818 (an outcome, not a fault)
    """The run was interrupted (Ctrl-C); the finished rows are saved (exit code 130)."""

    def __init__(self, out: object, saved: int, selected: int) -> None:
        super().__init__(f"interrupted: {saved} rows of this run were saved in {out} "
                         f"({selected} selected); the rows in progress were discarded "
                         "(rerun to finish)")
        self.out, self.saved, self.selected = out, saved, selected


#: Exit code of an interrupted command (128 + SIGINT).
INTERRUPTED = 130
#: What an interrupt outside a run's rows says (files are complete: writes are atomic).
INTERRUPTED_MESSAGE = ("interrupted; every file already written is complete (rerun to "
                       "finish)")
