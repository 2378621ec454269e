"""The members of ``results.meta.json`` and their types, checked when the file is read.

Every member the suite reads back is checked before any work starts, so a damaged or
hand-edited file is one line naming the file and the member (exit 2) and is left as it
was, instead of a traceback after the first computed row. Unknown members are allowed
(a newer suite may add some); a member that is absent is allowed (an older file)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from cueing_bench.errors import ResultsError

__all__ = ["validate_meta"]

_OBJECT_OF_OBJECTS = ("algorithms", "datasets", "problems")
_OBJECTS = ("git", "packages", "machine", "executor", "code")
_STRINGS = ("suite", "suite_version", "code_version", "timeseries", "timing_note")
_INTEGERS = ("jobs", "timing_repeats")
#: Members of each ``algorithms`` entry.
_ALGORITHM = {"algorithm": str, "variant": str, "reference": bool, "problems": dict}
#: Members of each ``algorithms.*.problems`` entry.
_ALGORITHM_PROBLEM = {"params": dict, "params_hash": str, "code_hash": str, "design": dict}


def _type_name(value: Any) -> str:
    return {dict: "an object", list: "a list", str: "a string", bool: "a boolean",
            int: "an integer", float: "a number", type(None): "null"}.get(
                type(value), type(value).__name__)


def validate_meta(data: Any, path: Path) -> dict[str, Any]:
    """``data`` when it is a well-formed metadata object.

    Raises
    ------
    ResultsError
        The first member of the wrong type: ``FILE: member M must be ..., got ...``.
    """
    def bad(member: str, want: str, got: Any) -> ResultsError:
        return ResultsError(f"{path}: member {member!r} must be {want}, got {_type_name(got)} "
                            "(a damaged or hand-edited file: restore it or use a new --out)")

    if not isinstance(data, dict):
        raise ResultsError(f"{path}: not a results metadata file (a JSON object is expected)")
    for key in _OBJECT_OF_OBJECTS:
        value = data.get(key, {})
        if not isinstance(value, dict):
            raise bad(key, "an object", value)
        for name, entry in value.items():
            if not isinstance(entry, dict):
                raise bad(f"{key}.{name}", "an object", entry)
    for key in _OBJECTS:
        if key in data and not isinstance(data[key], dict):
            raise bad(key, "an object", data[key])
    for key in _STRINGS:
        if key in data and data[key] is not None and not isinstance(data[key], str):
            raise bad(key, "a string", data[key])
    for key in _INTEGERS:
        v = data.get(key)
        if key in data and v is not None and (isinstance(v, bool) or not isinstance(v, int)):
            raise bad(key, "an integer", v)
    for label, entry in data.get("algorithms", {}).items():
        for member, kind in _ALGORITHM.items():
            if member in entry and not isinstance(entry[member], kind):
                raise bad(f"algorithms.{label}.{member}", _type_name(kind()), entry[member])
        for p_hash, prob in entry.get("problems", {}).items():
            where = f"algorithms.{label}.problems.{p_hash}"
            if not isinstance(prob, dict):
                raise bad(where, "an object", prob)
            for member, kind in _ALGORITHM_PROBLEM.items():
                if member in prob and prob[member] is not None and not isinstance(
                        prob[member], kind):
                    raise bad(f"{where}.{member}", _type_name(kind()), prob[member])
    return data
