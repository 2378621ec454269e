"""Files the suite writes into a folder it shares with the user (``figures/``, ``tables/``).

A rebuild deletes only what the suite itself wrote before, as listed in the folder's
manifest (``.cuebench-manifest.json``), never a user's own files. A manifest entry that is
not a plain file name inside the folder is ignored (a tampered manifest cannot make the
suite delete anything elsewhere).
"""

from __future__ import annotations

import json
from pathlib import Path

from cueing_bench.results.table import write_json

__all__ = ["MANIFEST", "SuiteFiles"]

#: Name of the manifest file in each output folder.
MANIFEST = ".cuebench-manifest.json"


class SuiteFiles:
    """The suite's files of one output folder, rewritten as a set.

    Parameters
    ----------
    folder : Path
        The folder (created if missing).

    Examples
    --------
    >>> files = SuiteFiles(out / "figures")   # doctest: +SKIP
    >>> files.clear_previous()                # deletes last build's files only
    >>> fig.savefig(files.path("heatmap.png"))
    >>> files.commit()                        # writes the new manifest
    """

    def __init__(self, folder: Path) -> None:
        self.folder = Path(folder)
        self.folder.mkdir(parents=True, exist_ok=True)
        self.names: list[str] = []

    def previous(self) -> list[str]:
        """Names listed by the folder's manifest (empty when there is none)."""
        p = self.folder / MANIFEST
        try:
            data = json.loads(p.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            return []
        names = data.get("files", []) if isinstance(data, dict) else []
        return [n for n in names if isinstance(n, str) and _plain(n)]

    def clear_previous(self) -> None:
        """Delete the files the previous build listed (and nothing else)."""
        for name in self.previous():
            target = self.folder / name
            if target.is_symlink() or target.is_file():  # a link itself, not its target
                target.unlink()

    def path(self, name: str) -> Path:
        """Record ``name`` as a suite file and return its path in the folder."""
        if not _plain(name):
            raise ValueError(f"not a plain file name: {name!r}")
        if name not in self.names:
            self.names.append(name)
        return self.folder / name

    def commit(self) -> None:
        """Write the manifest of this build's files."""
        write_json(self.folder / MANIFEST, {"written_by": "cueing-bench",
                                            "files": sorted(self.names)})


def _plain(name: str) -> bool:
    return (bool(name) and name not in (".", "..", MANIFEST) and "/" not in name
            and "\\" not in name and "\0" not in name)
