"""The static leaderboard site (``cuebench site``): its tables, history and links, escaping,
rebuilding without touching a user's files, no half site after a failure, and the
headless-browser check (images load, no console error, sorting works)."""

from __future__ import annotations

import json
import shutil
import subprocess
from html.parser import HTMLParser
from pathlib import Path

import pytest
from cueing_bench.cli import main
from cueing_bench.report.manifest import MANIFEST
from cueing_bench.results.history import add_run
from helpers import headless_chromium
from history_runs import make_runs


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> dict[str, Path]:
    return make_runs(tmp_path_factory.mktemp("site_runs"))


@pytest.fixture(scope="module")
def store(runs, tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("site_store") / "history.sqlite"
    for name in ("r1", "r2", "r3"):
        assert main(["history", "add", str(runs[name]), "--store", str(path)]) == 0
    return path


@pytest.fixture(scope="module")
def site(store, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("site") / "site"
    assert main(["site", str(out), "--store", str(store)]) == 0
    return out


class _Tables(HTMLParser):
    """Tables of a page: ``{id: (header keys, rows of (data-v, text) cells)}``."""

    def __init__(self) -> None:
        super().__init__()
        self.tables: dict[str, tuple[list[str], list[list[tuple[str | None, str]]]]] = {}
        self.attrs: dict[str, dict[str, str | None]] = {}
        self._id: str | None = None
        self._cell: list[str] | None = None

    def handle_starttag(self, tag, attrs) -> None:
        a = dict(attrs)
        if tag == "table":
            self._id = a.get("id") or ""
            self.tables[self._id] = ([], [])
            self.attrs[self._id] = a
        elif tag == "th" and self._id is not None:
            self.tables[self._id][0].append(a.get("data-key") or "")
        elif tag == "tr" and self._id is not None:
            self.tables[self._id][1].append([])
        elif tag == "td" and self._id is not None:
            self._cell = [a.get("data-v"), ""]

    def handle_data(self, data) -> None:
        if self._cell is not None:
            self._cell[1] += data

    def handle_endtag(self, tag) -> None:
        if tag == "td" and self._cell is not None and self._id is not None:
            self.tables[self._id][1][-1].append((self._cell[0], self._cell[1]))
            self._cell = None
        elif tag == "table":
            self._id = None


def _tables(html: str) -> _Tables:
    p = _Tables()
    p.feed(html)
    for _head, rows in p.tables.values():
        rows[:] = [r for r in rows if r]  # the header row
    return p


def _column(parsed: _Tables, table: str, key: str) -> list[tuple[str | None, str]]:
    head, rows = parsed.tables[table]
    i = head.index(key)
    return [r[i] for r in rows]


def test_the_site_shows_the_latest_leaderboard_groups_classes_and_history(
        runs, site) -> None:
    index = (site / "index.html").read_text()
    parsed = _tables(index)
    lb = json.loads((runs["r3"] / "leaderboard.json").read_text())  # the latest entry
    labels = [t for _v, t in _column(parsed, "lb-0", "label")]
    assert labels == [e["label"] for e in lb["ranking"]]
    sgm = [float(v) for v, _t in _column(parsed, "lb-0", "sgm")]
    assert sgm == [e["sgm_cue_nrmse"] for e in lb["ranking"]]
    groups = sorted({g for e in lb["ranking"] for g in e["groups"]})
    classes = sorted({c for e in lb["ranking"] for c in e["classes"]})
    assert all(f"<h3>Dataset group {g}</h3>" in index for g in groups)
    assert all(f"<h3>Manoeuvre class {c}</h3>" in index for c in classes)
    assert "lb-0-groups-0" in parsed.tables and "lb-0-classes-0" in parsed.tables
    assert "entry 3 of 3" in index and "release 0.3.0" in index
    assert [t for _v, t in _column(parsed, "history-entries", "commit")] == [
        "aaaaaaa", "bbbbbbb+dirty", "ccccccc"]
    assert 'src="history.png"' in index and (site / "history.png").stat().st_size > 1000
    assert (site / "history.svg").read_text().lstrip().startswith("<?xml")
    manifest = json.loads((site / MANIFEST).read_text())
    assert manifest["files"] == ["history.png", "history.svg", "index.html"]
    assert "http://" not in index and "https://" not in index  # no network, no CDN


def test_the_site_links_a_results_directorys_reports(runs, store, tmp_path) -> None:
    res = tmp_path / "results" / "run one"
    shutil.copytree(runs["r2"], res)
    (res / "report.html").write_text("<html></html>")
    out = tmp_path / "pub" / "site"
    assert main(["site", str(out), "--store", str(store), "--results", str(res)]) == 0
    index = (out / "index.html").read_text()
    assert 'href="../../results/run%20one/report.html"' in index
    assert "report.md" not in index  # only the reports that exist
    assert (out / "../../results/run one/report.html").resolve() == (res / "report.html")
    lb = json.loads((res / "leaderboard.json").read_text())
    sgm = [float(v) for v, _t in _column(_tables(index), "lb-0", "sgm")]
    assert sgm == [e["sgm_cue_nrmse"] for e in lb["ranking"]]


def test_a_results_directory_alone_builds_a_site_without_history(runs, tmp_path,
                                                                 monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)  # no reports/history.sqlite here
    assert main(["site", "out", "--results", str(runs["r1"])]) == 0
    index = (tmp_path / "out" / "index.html").read_text()
    assert "lb-0" in index and "History" not in index and "<img" not in index


def test_every_string_is_escaped(runs, tmp_path) -> None:
    path = tmp_path / "h.sqlite"
    lb = json.loads((runs["r1"] / "leaderboard.json").read_text())
    evil = '<script>alert("x")</script>'
    attr = '"><img src=x onerror=alert(1)>'  # a value that would close a data-v attribute
    for e in lb["ranking"]:
        e["label"] = e["label"] + evil
        e["groups"] = {evil: next(iter(e["groups"].values())), "bad": "not a table"}
        e["ok"], e["step_time_p99_us"], e["success_rate"] = attr, attr, True
    add_run(path, runs["r1"], lb, release="<b>v1</b>")
    out = tmp_path / "site"
    assert main(["site", str(out), "--store", str(path)]) == 0
    index = (out / "index.html").read_text()
    assert evil not in index and "<b>v1</b>" not in index
    assert "&lt;script&gt;alert(&quot;x&quot;)&lt;/script&gt;" in index
    assert index.count("<script>") == 1  # the sorter only
    assert "<img src=x" not in index and "onerror=alert(1)>" not in index
    assert 'data-v="True"' not in index  # a bool is no sort key


def test_a_rebuild_keeps_the_users_files_and_a_foreign_folder_is_refused(
        store, tmp_path, capsys) -> None:
    out = tmp_path / "site"
    assert main(["site", str(out), "--store", str(store)]) == 0
    (out / "notes.txt").write_text("mine")
    (out / "old.png").write_text("written by an older build")
    manifest = json.loads((out / MANIFEST).read_text())
    (out / MANIFEST).write_text(json.dumps({**manifest,
                                            "files": [*manifest["files"], "old.png"]}))
    assert main(["site", str(out), "--store", str(store)]) == 0
    assert (out / "notes.txt").read_text() == "mine" and not (out / "old.png").exists()
    foreign = tmp_path / "mine"
    foreign.mkdir()
    (foreign / "index.html").write_text("my page")
    capsys.readouterr()
    assert main(["site", str(foreign), "--store", str(store)]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "not a site cuebench wrote" in err
    assert (foreign / "index.html").read_text() == "my page"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mine", "site"]  # no temp left


def test_a_failure_leaves_no_half_site(store, tmp_path, monkeypatch) -> None:
    import cueing_bench.report.site as site_mod

    def broken(*args, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr(site_mod, "write_history_plot", broken)
    out = tmp_path / "site"
    with pytest.raises(OSError, match="disk full"):
        site_mod.build_site(out, store=store)
    assert list(tmp_path.iterdir()) == []  # neither the site nor its temporary folder
    monkeypatch.undo()
    site_mod.build_site(out, store=store)
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    monkeypatch.setattr(site_mod, "write_history_plot", broken)
    with pytest.raises(OSError):
        site_mod.build_site(out, store=store)
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before  # the old site stays
    assert sorted(p.name for p in tmp_path.iterdir()) == ["site"]


# ---------------------------------------------------------------------- browser
@pytest.mark.browser
def test_site_renders_and_sorts_in_headless_chromium(site, tmp_path) -> None:
    browser, flags = headless_chromium(tmp_path)
    url = (site / "index.html").resolve().as_uri()
    n_img = (site / "index.html").read_text().count("<img ")
    assert n_img == 1
    plain = subprocess.run([browser, *flags, "--dump-dom", url], capture_output=True,
                           text=True, timeout=120)
    assert f'data-images-loaded="{n_img}/{n_img}"' in plain.stdout, plain.stderr[-2000:]
    assert 'data-sort-applied="0"' in plain.stdout
    console_errors = [ln for ln in plain.stderr.splitlines()
                      if "CONSOLE" in ln and ("Error" in ln or "error" in ln)]
    assert not console_errors, console_errors
    static = _tables((site / "index.html").read_text())
    # a double click (descending) on the leaderboard, one (ascending) on a history table
    for key, table in (("sgm:desc", "lb-0"), ("sgm", "history-0")):
        dom = subprocess.run([browser, *flags, "--dump-dom", f"{url}#sort={key}"],
                             capture_output=True, text=True, timeout=120)
        parsed = _tables(dom.stdout)
        order = "desc" if key.endswith(":desc") else "asc"
        n_sortable = sum("sgm" in head for head, _rows in static.tables.values())
        assert f'data-sort-applied="{n_sortable}"' in dom.stdout, dom.stderr[-2000:]
        assert parsed.attrs[table].get("data-sorted") == f"sgm:{order}"
        before = [float(v or "nan") for v, _t in _column(static, table, "sgm")]
        after = [float(v or "nan") for v, _t in _column(parsed, table, "sgm")]
        assert after == sorted(before, reverse=order == "desc")
        assert after != before  # the script really moved the rows


def test_a_site_or_plot_that_cannot_be_written_is_one_line(store, tmp_path, capsys) -> None:
    blocker = tmp_path / "a_file"
    blocker.write_text("not a folder")
    for args in (["site", str(blocker / "site"), "--store", str(store)],
                 ["history", "plot", "--store", str(store), "--out",
                  str(blocker / "h.png")],
                 ["history", "add", str(store.parent), "--store", str(blocker / "h.sqlite")]):
        capsys.readouterr()
        assert main(args) == 2, args
        err = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
        assert len(err) == 1 and err[0].startswith("cuebench "), (args, err)
