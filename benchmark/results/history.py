"""The leaderboard history: one append-only SQLite file of the leaderboards of many runs
(commits, releases), as asv and pytest-benchmark keep theirs.

Each entry is one results directory's leaderboard, keyed by its ``results_hash`` (the
SHA-256 of its ``results.csv``) and recorded with the suite version, the code version,
the git commit (and whether the checkout was dirty), the run date and the numerical
libraries' versions from ``results.meta.json``. The scores of every label are stored per
problem configuration for the headline and for each dataset group and class, with their
95 % bootstrap intervals; the leaderboard's ``ranking`` list is kept as JSON beside them.

The file is append-only: rows are inserted, never updated or deleted (triggers refuse
``UPDATE`` and ``DELETE``). It carries the SQLite ``application_id`` :data:`APPLICATION_ID`
and the schema version :data:`SCHEMA_VERSION` (``user_version`` and the ``store_info``
table) and is checked whenever it is opened: a file that is not SQLite, another
application's database, a newer schema or a damaged file is a
:class:`~cueing_bench.errors.ResultsError` naming the file, and the file is left as it
was (it is read through a read-only connection until the checks pass). An add is one
``BEGIN IMMEDIATE`` transaction with a busy timeout, so concurrent adds queue instead of
corrupting the file; the rollback journal (not WAL) keeps the store one file.
"""

from __future__ import annotations

import json
import sqlite3
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from cueing_bench.errors import ResultsError
from cueing_bench.results.table import finite_or_none, json_text, read_meta

__all__ = [
    "APPLICATION_ID",
    "BUSY_TIMEOUT_S",
    "DEFAULT_STORE",
    "SCHEMA_VERSION",
    "History",
    "HistoryEntry",
    "HistoryScore",
    "add_run",
    "check_store",
    "default_release",
    "read_history",
]

#: Default store: one file in the repository.
DEFAULT_STORE = Path("reports") / "history.sqlite"
#: Version of the store's tables (``PRAGMA user_version``).
SCHEMA_VERSION = 1
#: SQLite ``application_id`` of a cueing-bench history store ("CBHS").
APPLICATION_ID = 0x43424853
#: How long an add waits for another writer's lock (seconds).
BUSY_TIMEOUT_S = 60.0
_HEADER = b"SQLite format 3\x00"
_SCOPES = ("overall", "group", "class")

_SCHEMA = f"""
CREATE TABLE store_info (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE entries (
    id INTEGER PRIMARY KEY AUTOINCREMENT,
    results_hash TEXT NOT NULL UNIQUE,
    suite_version TEXT NOT NULL,
    code_version TEXT NOT NULL,
    git_commit TEXT,
    git_dirty INTEGER,
    run_date_utc TEXT NOT NULL,
    added_utc TEXT NOT NULL,
    release_tag TEXT,
    metric TEXT NOT NULL,
    leaderboard_format INTEGER,
    ranking_json TEXT NOT NULL
);
CREATE INDEX entries_by_date ON entries (run_date_utc, id);
CREATE TABLE packages (
    entry_id INTEGER NOT NULL REFERENCES entries (id),
    name TEXT NOT NULL,
    version TEXT,
    PRIMARY KEY (entry_id, name)
);
CREATE TABLE scores (
    entry_id INTEGER NOT NULL REFERENCES entries (id),
    preset TEXT NOT NULL,
    problem_hash TEXT NOT NULL,
    label TEXT NOT NULL,
    algorithm TEXT NOT NULL,
    variant TEXT NOT NULL,
    reference INTEGER NOT NULL,
    scope TEXT NOT NULL CHECK (scope IN {_SCOPES!r}),
    scope_name TEXT NOT NULL,
    rank INTEGER,
    n_datasets INTEGER,
    score REAL, score_lo REAL, score_hi REAL,
    sgm REAL, sgm_lo REAL, sgm_hi REAL,
    PRIMARY KEY (entry_id, problem_hash, label, scope, scope_name)
);
""" + "".join(
    f"CREATE TRIGGER {t}_no_{op.lower()} BEFORE {op} ON {t} BEGIN "
    f"SELECT RAISE(ABORT, 'the cueing-bench history is append-only'); END;\n"
    for t in ("store_info", "entries", "packages", "scores") for op in ("UPDATE", "DELETE"))

#: Columns each table must have (the check of an opened store).
_COLUMNS = {
    "store_info": {"key", "value"},
    "entries": {"id", "results_hash", "suite_version", "code_version", "git_commit",
                "git_dirty", "run_date_utc", "added_utc", "release_tag", "metric",
                "leaderboard_format", "ranking_json"},
    "packages": {"entry_id", "name", "version"},
    "scores": {"entry_id", "preset", "problem_hash", "label", "algorithm", "variant",
               "reference", "scope", "scope_name", "rank", "n_datasets", "score",
               "score_lo", "score_hi", "sgm", "sgm_lo", "sgm_hi"},
}


@dataclass(frozen=True)
class HistoryEntry:
    """One added run (``index``: its 1-based position in date order)."""

    index: int
    id: int
    results_hash: str
    suite_version: str
    code_version: str
    commit: str | None
    dirty: bool | None
    date_utc: str
    added_utc: str
    release: str | None
    metric: str
    packages: dict[str, str | None]
    ranking: list[dict[str, Any]]

    @property
    def short_commit(self) -> str:
        """Seven hex digits of the commit (``+dirty`` appended), ``-`` when unknown."""
        if not self.commit:
            return "-"
        return self.commit[:7] + ("+dirty" if self.dirty else "")


@dataclass(frozen=True)
class HistoryScore:
    """One label's score of one entry, problem configuration and scope (``overall``: the
    headline; ``group`` or ``class``: ``scope_name``'s datasets)."""

    entry_id: int
    preset: str
    problem_hash: str
    label: str
    algorithm: str
    variant: str
    reference: bool
    scope: str
    scope_name: str
    rank: int | None
    n_datasets: int | None
    score: float | None
    score_lo: float | None
    score_hi: float | None
    sgm: float | None
    sgm_lo: float | None
    sgm_hi: float | None

    def value(self, metric: str) -> tuple[float | None, float | None, float | None]:
        """``(value, lo, hi)`` of ``metric``: ``sgm`` (SGM of cue_nrmse) or ``score``."""
        if metric == "score":
            return self.score, self.score_lo, self.score_hi
        return self.sgm, self.sgm_lo, self.sgm_hi


@dataclass(frozen=True)
class History:
    """A store's entries in date order (ties in the order they were added), scores."""

    path: Path
    entries: list[HistoryEntry]
    scores: list[HistoryScore]

    def config_of(self, score: HistoryScore) -> str:
        """The name a score's series is kept under across entries: its preset, plus
        eight digits of the problem hash when that entry has several configurations of
        the preset."""
        hashes = {s.problem_hash for s in self.scores
                  if s.entry_id == score.entry_id and s.preset == score.preset}
        return score.preset if len(hashes) <= 1 else f"{score.preset} ({score.problem_hash[:8]})"

    def series(self, metric: str = "sgm", scope: str = "overall", scope_name: str = ""
               ) -> dict[str, dict[str, dict[int, tuple[float | None, float | None,
                                                          float | None]]]]:
        """``{config: {label: {entry index: (value, lo, hi)}}}`` of one scope."""
        index = {e.id: e.index for e in self.entries}
        out: dict[str, dict[str, dict[int, Any]]] = {}
        for s in self.scores:
            if s.scope == scope and s.scope_name == scope_name:
                out.setdefault(self.config_of(s), {}).setdefault(s.label, {})[
                    index[s.entry_id]] = s.value(metric)
        return {c: dict(sorted(v.items())) for c, v in sorted(out.items())}

    def latest(self) -> HistoryEntry | None:
        """The most recent entry by date (None for an empty store)."""
        return self.entries[-1] if self.entries else None


# ---------------------------------------------------------------------- opening
def _damaged(path: Path, what: object) -> ResultsError:
    return ResultsError(f"{path}: damaged or unreadable history store ({what}); it was "
                        "left unchanged")


def _check_header(path: Path) -> bool:
    """True when ``path`` exists (False: a new store); refuse a non-SQLite file."""
    if not path.exists():
        return False
    if not path.is_file():
        raise ResultsError(f"{path}: not a history store (not a regular file)")
    try:
        with path.open("rb") as fh:
            head = fh.read(len(_HEADER))
    except OSError as exc:
        raise ResultsError(f"{path}: cannot read the history store ({exc.strerror})") from None
    if head and head != _HEADER:
        raise ResultsError(f"{path}: not a cueing-bench history store (not an SQLite "
                           "file); it was left unchanged")
    return True


def _check_schema(conn: sqlite3.Connection, path: Path) -> bool:
    """Check an open store; False for an empty database (no tables yet)."""
    app = conn.execute("PRAGMA application_id").fetchone()[0]
    version = conn.execute("PRAGMA user_version").fetchone()[0]
    tables = {r[0] for r in conn.execute("SELECT name FROM sqlite_master WHERE type='table'")}
    if app == 0 and version == 0 and not tables:
        return False
    if app != APPLICATION_ID:
        raise ResultsError(f"{path}: not a cueing-bench history store (an SQLite database "
                           f"of another application, application_id {app}); it was left "
                           "unchanged")
    if version > SCHEMA_VERSION:
        raise ResultsError(f"{path}: history schema version {version} is newer than this "
                           f"cueing-bench reads ({SCHEMA_VERSION}); upgrade cueing-bench")
    for table, columns in _COLUMNS.items():
        have = {r[1] for r in conn.execute(f"PRAGMA table_info({table})")}
        if not columns <= have:
            missing = ", ".join(sorted(columns - have)) if have else "the whole table"
            raise _damaged(path, f"table {table}: missing {missing}")
    info = dict(conn.execute("SELECT key, value FROM store_info").fetchall())
    if version != SCHEMA_VERSION or info.get("schema_version") != str(version):
        raise _damaged(path, f"schema version {version}, store_info says "
                             f"{info.get('schema_version')!r}")
    check = conn.execute("PRAGMA quick_check").fetchone()[0]
    if check != "ok":
        raise _damaged(path, f"SQLite quick_check: {check}")
    return True


@contextmanager
def _read_only(path: Path) -> Iterator[sqlite3.Connection]:
    try:
        conn = sqlite3.connect(f"{path.resolve().as_uri()}?mode=ro", uri=True,
                               timeout=BUSY_TIMEOUT_S)
    except sqlite3.Error as exc:
        raise _damaged(path, exc) from None
    try:
        yield conn
    except sqlite3.DatabaseError as exc:
        if _journal(path).is_file():  # a hot journal needs a writer to roll it back
            raise ResultsError(f"{path}: an interrupted add left {_journal(path).name} "
                               f"({exc}); the next cuebench history add recovers it") from None
        raise _damaged(path, exc) from None
    finally:
        conn.close()


def _journal(path: Path) -> Path:
    return path.with_name(path.name + "-journal")


def check_store(path: Path, *, writer: bool = False) -> bool:
    """Check a store file without changing it; False when it does not exist yet (or is
    empty). ``writer``: the caller adds next, in a transaction that checks the store again
    (a rollback journal left by an interrupted add is then left to SQLite to recover).

    Raises
    ------
    ResultsError
        Not SQLite, another application's database, a newer schema, or damaged.
    """
    path = Path(path)
    if not _check_header(path) or path.stat().st_size == 0:
        return False
    if writer and _journal(path).is_file():
        return True  # checked in the writer's transaction, after SQLite's recovery
    with _read_only(path) as conn:
        return _check_schema(conn, path)


# ---------------------------------------------------------------------- adding
def default_release(suite_version: str, code_version: str, dirty: bool | None) -> str | None:
    """The release tag an entry gets by default: the suite version when the run's code
    is a release checkout (its code version is the bare suite version, with no
    ``+commit`` local part, and a git checkout said it was clean), else None. A suite
    installed from a wheel records no checkout (``dirty`` None): its entries are no
    release of their own (every run of a user's repository would be), so the gate
    passes ``--release TAG`` on its tags and ``--no-release`` otherwise."""
    if "+" in suite_version or code_version != suite_version or dirty is not False:
        return None
    return suite_version


def _text(meta: Mapping[str, Any], key: str, where: Path) -> str:
    value = meta.get(key)
    if not isinstance(value, str) or not value.strip():
        raise ResultsError(f"{where}: member {key!r} missing or not a string")
    return value


def _utc(text: Any, where: Path) -> str:
    try:
        when = datetime.fromisoformat(str(text))
    except ValueError:
        raise ResultsError(f"{where}: machine.date {text!r} is not an ISO 8601 date") from None
    if when.tzinfo is None:
        when = when.replace(tzinfo=UTC)
    return when.astimezone(UTC).strftime("%Y-%m-%dT%H:%M:%SZ")


def _ci(v: Any) -> tuple[float | None, float | None]:
    if isinstance(v, (list, tuple)) and len(v) == 2:
        return finite_or_none(v[0]), finite_or_none(v[1])
    return None, None


def _score_rows(entry_id: int, lb: Mapping[str, Any], where: Path) -> list[tuple[Any, ...]]:
    ranking = lb.get("ranking")
    if not isinstance(ranking, list) or not ranking:
        raise ResultsError(f"{where}: no 'ranking' entries")
    n_head = {str(p.get("problem_hash")): p.get("n_datasets")
              for p in lb.get("problems", []) or [] if isinstance(p, dict)}
    rows = []
    for e in ranking:
        if not isinstance(e, dict) or not all(isinstance(e.get(k), str) for k in
                                              ("preset", "problem_hash", "label")):
            raise ResultsError(f"{where}: a ranking entry lacks preset, problem_hash or label")
        key = (entry_id, e["preset"], e["problem_hash"], e["label"],
               str(e.get("algorithm", e["label"])), str(e.get("variant", "default")),
               int(bool(e.get("reference"))))
        scopes = [("overall", "", {**e, "sgm": e.get("sgm_cue_nrmse"),
                                   "n_datasets": n_head.get(e["problem_hash"])})]
        for scope, member in (("group", "groups"), ("class", "classes")):
            scopes += [(scope, str(name), v) for name, v in sorted(
                (e.get(member) or {}).items()) if isinstance(v, dict)]
        for scope, name, v in scopes:
            rank = v.get("rank")
            n = v.get("n_datasets")
            rows.append((*key, scope, name, rank if isinstance(rank, int) else None,
                         n if isinstance(n, int) else None, finite_or_none(v.get("score")),
                         *_ci(v.get("score_ci95")), finite_or_none(v.get("sgm")),
                         *_ci(v.get("sgm_ci95"))))
    return rows


def _create(conn: sqlite3.Connection) -> None:
    for statement in _SCHEMA.split(";\n"):
        if statement.strip():
            conn.execute(statement)
    conn.executemany("INSERT INTO store_info (key, value) VALUES (?, ?)",
                     [("format", "cueing-bench leaderboard history"),
                      ("schema_version", str(SCHEMA_VERSION))])
    conn.execute(f"PRAGMA application_id = {APPLICATION_ID}")
    conn.execute(f"PRAGMA user_version = {SCHEMA_VERSION}")


def add_run(store: Path, directory: Path, leaderboard: Mapping[str, Any], *,
            release: str | None = None, auto_release: bool = True,
            commit: str | None = None) -> HistoryEntry:
    """Append one results directory's leaderboard to a history store (created if missing).

    Parameters
    ----------
    store : Path
        The store file.
    directory : Path
        The results directory (its ``results.meta.json`` gives the versions, commit and
        date).
    leaderboard : mapping
        Its current leaderboard (``leaderboard.json``).
    release : str, optional
        Mark the entry as this release; default :func:`default_release` when
        ``auto_release``, else not a release.
    auto_release : bool
        Apply :func:`default_release` when ``release`` is not given.
    commit : str, optional
        The commit the entry is keyed by (default: the suite checkout's, from the
        metadata; a suite installed from a wheel records none, so a user's repository
        passes its own, e.g. ``$GITHUB_SHA``).

    Returns
    -------
    HistoryEntry
        The new entry (``index`` 0: its position is known once the store is read).

    Raises
    ------
    ResultsError
        A bad store (left unchanged), missing or malformed metadata or leaderboard, or
        results already in the store (the same ``results_hash``): nothing is added.
    """
    store, directory = Path(store), Path(directory)
    meta_file = directory / "results.meta.json"
    meta = read_meta(directory)
    lb_file = directory / "leaderboard.json"
    results_hash = leaderboard.get("results_hash")
    if not isinstance(results_hash, str) or not results_hash:
        raise ResultsError(f"{lb_file}: no results_hash")
    suite_version = _text(meta, "suite_version", meta_file)
    code_version = _text(meta, "code_version", meta_file)
    git = meta.get("git") or {}
    packages = meta.get("packages") or {}
    if not isinstance(git, dict) or not isinstance(packages, dict):
        raise ResultsError(f"{meta_file}: members 'git' and 'packages' must be objects")
    if commit is None:
        commit = git.get("commit") if isinstance(git.get("commit"), str) else None
    dirty = git.get("dirty") if isinstance(git.get("dirty"), bool) else None
    machine: dict[str, Any] = meta["machine"] if isinstance(meta.get("machine"), dict) else {}
    added = datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ")
    date = _utc(machine["date"], meta_file) if machine.get("date") else added
    versions = {str(k): (None if v is None else str(v)) for k, v in packages.items()}
    if isinstance(machine.get("python"), str):
        versions.setdefault("python", machine["python"])
    tag = release if release else (default_release(suite_version, code_version, dirty)
                                   if auto_release else None)
    scores = _score_rows(0, leaderboard, lb_file)  # checked before the store is touched
    check_store(store, writer=True)
    new = not store.exists()
    store.parent.mkdir(parents=True, exist_ok=True)
    try:
        conn = sqlite3.connect(store, timeout=BUSY_TIMEOUT_S, isolation_level=None)
    except sqlite3.Error as exc:
        raise _damaged(store, exc) from None
    try:
        conn.execute(f"PRAGMA busy_timeout = {int(BUSY_TIMEOUT_S * 1000)}")
        conn.execute("BEGIN IMMEDIATE")
        if not _check_schema(conn, store):  # (checked again: another add may have won)
            _create(conn)
        old = conn.execute("SELECT id FROM entries WHERE results_hash = ?",
                           (results_hash,)).fetchone()
        if old is not None:
            raise ResultsError(f"{directory}: already in {store} as entry id {old[0]} (same "
                               f"results_hash {results_hash[:12]}); nothing added")
        cur = conn.execute(
            "INSERT INTO entries (results_hash, suite_version, code_version, git_commit, "
            "git_dirty, run_date_utc, added_utc, release_tag, metric, leaderboard_format, "
            "ranking_json) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
            (results_hash, suite_version, code_version, commit,
             None if dirty is None else int(dirty), date, added, tag,
             str(leaderboard.get("metric", "cue_nrmse")),
             leaderboard.get("format") if isinstance(leaderboard.get("format"), int) else None,
             json_text(leaderboard["ranking"], indent=None)))
        entry_id = int(cur.lastrowid or 0)
        conn.executemany("INSERT INTO packages (entry_id, name, version) VALUES (?, ?, ?)",
                         [(entry_id, k, v) for k, v in sorted(versions.items())])
        conn.executemany(f"INSERT INTO scores VALUES ({', '.join('?' * 17)})",
                         [(entry_id, *row[1:]) for row in scores])
        conn.execute("COMMIT")
    except BaseException as exc:
        if conn.in_transaction:
            conn.rollback()
        if isinstance(exc, sqlite3.IntegrityError):
            raise ResultsError(f"{directory}: not added to {store} ({exc})") from None
        if isinstance(exc, sqlite3.DatabaseError):
            raise _damaged(store, exc) from None
        raise
    finally:
        conn.close()
        if new and store.is_file() and store.stat().st_size == 0:
            store.unlink()  # the empty file a failed first add left
    return HistoryEntry(0, entry_id, results_hash, suite_version, code_version, commit,
                        dirty, date, added, tag, str(leaderboard.get("metric", "cue_nrmse")),
                        versions, list(leaderboard["ranking"]))


# ---------------------------------------------------------------------- reading
def read_history(store: Path) -> History:
    """Read a whole store (checked first; it is opened read-only).

    Raises
    ------
    ResultsError
        No store at ``store``, or a bad one.
    """
    store = Path(store)
    if not check_store(store):
        raise ResultsError(f"{store}: no history store (add a results directory with "
                           "cuebench history add DIR)")
    with _read_only(store) as conn:
        packages: dict[int, dict[str, str | None]] = {}
        for entry_id, name, version in conn.execute(
                "SELECT entry_id, name, version FROM packages ORDER BY entry_id, name"):
            packages.setdefault(int(entry_id), {})[str(name)] = version
        entries = []
        for n, r in enumerate(conn.execute(
                "SELECT id, results_hash, suite_version, code_version, git_commit, git_dirty, "
                "run_date_utc, added_utc, release_tag, metric, ranking_json FROM entries "
                "ORDER BY run_date_utc, id").fetchall(), start=1):
            try:
                ranking = json.loads(r[10])
            except (TypeError, ValueError) as exc:
                raise _damaged(store, f"entry {r[0]}: ranking_json: {exc}") from None
            entries.append(HistoryEntry(
                n, int(r[0]), r[1], r[2], r[3], r[4], None if r[5] is None else bool(r[5]),
                r[6], r[7], r[8], r[9], packages.get(int(r[0]), {}),
                ranking if isinstance(ranking, list) else []))
        scores = [HistoryScore(int(r[0]), r[1], r[2], r[3], r[4], r[5], bool(r[6]), r[7], r[8],
                               *r[9:]) for r in conn.execute(
            "SELECT entry_id, preset, problem_hash, label, algorithm, variant, reference, "
            "scope, scope_name, rank, n_datasets, score, score_lo, score_hi, sgm, sgm_lo, "
            "sgm_hi FROM scores ORDER BY entry_id, preset, problem_hash, label")]
    return History(store, entries, scores)
