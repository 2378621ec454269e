"""A static leaderboard site (``cuebench site OUT``): ``index.html`` with the current
leaderboard (the latest history entry's, or a results directory's) as one table per
problem configuration and one per dataset group and class, the history plot and each
label's history as a small table, and links to the results directory's reports.

The page needs no network: the tables sort when a header is clicked (an inline vanilla
script; ``index.html#sort=KEY`` or ``#sort=KEY:desc`` sorts every table with that column
on load) and it reports ``data-images-loaded="ok/total"`` and ``data-sort-applied`` on
``<body>`` for the headless-browser test. Every string from the results is escaped.

The site is built in a temporary folder beside ``OUT`` and moved in only when complete: a
new ``OUT`` is one rename; an existing one (a site the suite wrote before, listed in its
``.cuebench-manifest.json``) gets the new files by rename, then only the files the previous
build listed and this one did not write are deleted. A folder that is not empty and holds
no manifest is refused, so a user's folder is never overwritten.
"""

from __future__ import annotations

import math
import os
import shutil
import tempfile
from collections.abc import Iterable
from pathlib import Path
from typing import Any
from urllib.parse import quote

from cueing_bench.errors import ConfigError, ResultsError
from cueing_bench.report.escape import html_escape
from cueing_bench.report.history_plot import write_history_plot
from cueing_bench.report.history_table import interval_text
from cueing_bench.report.leaderboard import build_leaderboard, load_leaderboard
from cueing_bench.report.manifest import MANIFEST, SuiteFiles
from cueing_bench.results.history import DEFAULT_STORE, History, read_history

__all__ = ["build_site"]

_STYLE = ("body{font-family:sans-serif;max-width:1100px;margin:2em auto;padding:0 1em;"
          "color:#222}table{border-collapse:collapse;margin:0.6em 0 1.2em;font-size:0.85em}"
          "td,th{border:1px solid #bbb;padding:2px 6px;text-align:left;white-space:nowrap}"
          "th{background:#eee;cursor:pointer;user-select:none}"
          "th[aria-sort=ascending]::after{content:' \\25B2'}"
          "th[aria-sort=descending]::after{content:' \\25BC'}"
          "img.figure{max-width:100%}.note{color:#555;font-size:0.9em}")
_SCRIPT = """(function(){
function num(td){var v=td.getAttribute('data-v');return (v===null||v===''||isNaN(+v))?null:+v;}
function sortBy(th){
 var table=th.closest('table'),body=table.tBodies[0];
 var col=Array.prototype.indexOf.call(th.parentNode.children,th);
 var dir=th.getAttribute('aria-sort')==='ascending'?'descending':'ascending';
 var s=dir==='ascending'?1:-1;
 Array.prototype.forEach.call(th.parentNode.children,function(h){h.removeAttribute('aria-sort');});
 th.setAttribute('aria-sort',dir);
 var rows=Array.prototype.slice.call(body.rows);
 rows.sort(function(a,b){var x=a.cells[col],y=b.cells[col],p=num(x),q=num(y);
  if(p!==null&&q!==null)return s*(p-q);if(p!==null)return -1;if(q!==null)return 1;
  return s*x.textContent.localeCompare(y.textContent);});
 rows.forEach(function(r){body.appendChild(r);});
 table.setAttribute('data-sorted',th.getAttribute('data-key')+':'+(s>0?'asc':'desc'));}
document.addEventListener('click',function(e){
 var th=e.target.closest?e.target.closest('table.sortable th'):null;if(th)sortBy(th);});
document.addEventListener('keydown',function(e){
 var th=e.target.closest?e.target.closest('table.sortable th'):null;
 if(th&&(e.key==='Enter'||e.key===' ')){e.preventDefault();sortBy(th);}});
window.addEventListener('load',function(){
 var im=document.images,ok=0,n=0;
 for(var i=0;i<im.length;i++){if(im[i].complete&&im[i].naturalWidth>0)ok++;}
 document.body.setAttribute('data-images-loaded',ok+'/'+im.length);
 var m=/(?:^#|&)sort=([A-Za-z0-9_-]+)(?::(asc|desc))?/.exec(location.hash);
 if(m){var ths=document.querySelectorAll('table.sortable th[data-key="'+m[1]+'"]');
  for(var j=0;j<ths.length;j++){ths[j].click();if(m[2]==='desc')ths[j].click();n++;}}
 document.body.setAttribute('data-sort-applied',String(n));});
})();"""


def _sort_number(value: Any) -> str | None:
    """The sort key of a cell: a finite number (not a bool) as text, else None (a value
    of any other type from a file never reaches the page's attributes)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return None
    return format(float(value), ".17g") if math.isfinite(value) else None


def _cell(text: Any, sort_value: Any = None) -> str:
    key = _sort_number(sort_value)
    v = "" if key is None else f' data-v="{html_escape(key)}"'
    return f"<td{v}>{html_escape(text)}</td>"


def _table(table_id: str, head: list[tuple[str, str]], rows: Iterable[list[str]]) -> str:
    """A sortable table: ``head`` is ``(key, title)`` pairs, rows are ``<td>`` cells."""
    th = "".join(f'<th data-key="{html_escape(k)}" tabindex="0">{html_escape(t)}</th>'
                 for k, t in head)
    body = "".join("<tr>" + "".join(r) + "</tr>" for r in rows)
    return (f'<table class="sortable" id="{html_escape(table_id)}"><thead><tr>{th}</tr>'
            f"</thead><tbody>{body}</tbody></table>")


def _ci(v: Any) -> tuple[float | None, float | None]:
    return (v[0], v[1]) if isinstance(v, (list, tuple)) and len(v) == 2 else (None, None)


def _scope_cells(v: Any, label: str) -> list[str]:
    if not isinstance(v, dict):  # a malformed group or class entry: shown as empty
        v = {}
    score, sgm = v.get("score"), v.get("sgm", v.get("sgm_cue_nrmse"))
    return [_cell("-" if v.get("rank") is None else v["rank"], v.get("rank")), _cell(label),
            _cell(interval_text((score, *_ci(v.get("score_ci95")))), score),
            _cell(interval_text((sgm, *_ci(v.get("sgm_ci95")))), sgm)]


_SCOPE_HEAD = [("rank", "rank"), ("label", "algorithm"), ("score", "score [95 % CI]"),
               ("sgm", "SGM cue_nrmse [95 % CI]")]


def _leaderboard_html(ranking: list[dict[str, Any]]) -> list[str]:
    """One section per problem configuration: headline, then groups, then classes."""
    configs: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for e in ranking:
        if isinstance(e, dict):
            configs.setdefault((str(e.get("preset")), str(e.get("problem_hash"))), []).append(e)
    out: list[str] = []
    for n, ((preset, p_hash), entries) in enumerate(configs.items()):
        out.append(f"<h2>Leaderboard: preset {html_escape(preset)} "
                   f"(problem {html_escape(p_hash[:8])})</h2>")
        head = [*_SCOPE_HEAD, ("success", "success rate"), ("ok", "ok / rows"),
                ("p99_us", "p99 step time (µs)")]
        rows = []
        for e in entries:
            lb = str(e.get("label"))
            rows.append([*_scope_cells(e, lb) ,
                         _cell(f"{e['success_rate']:.0%}" if isinstance(
                             e.get("success_rate"), (int, float)) else "-",
                             e.get("success_rate")),
                         _cell(f"{e.get('ok', '-')} / {e.get('rows', '-')}", e.get("ok")),
                         _cell(f"{e['step_time_p99_us']:.3g}"
                               if _sort_number(e.get("step_time_p99_us")) is not None
                               else "-", e.get("step_time_p99_us"))])
        out.append(_table(f"lb-{n}", head, rows))
        for member, title in (("groups", "Dataset group"), ("classes", "Manoeuvre class")):
            names = sorted({str(g) for e in entries if isinstance(e.get(member), dict)
                            for g in e[member]})
            for k, name in enumerate(names):
                rows = [_scope_cells(e[member][name], str(e.get("label"))) for e in entries
                        if isinstance(e.get(member), dict) and name in e[member]]
                out.append(f"<h3>{title} {html_escape(name)}</h3>")
                out.append(_table(f"lb-{n}-{member}-{k}", _SCOPE_HEAD, rows))
    return out


def _history_html(history: History, plot_names: list[str]) -> list[str]:
    entries = {e.id: e for e in history.entries}
    n = len(history.entries)
    out = ["<h2>History</h2>",
           f'<p class="note">{n} entr{"y" if n == 1 else "ies"} of '
           f"{html_escape(history.path.name)} in date order; dashed lines mark releases.</p>"]
    if plot_names:
        out.append(f'<figure><img class="figure" id="history-plot" src="{plot_names[0]}" '
                   'alt="history of the SGM of cue_nrmse per algorithm"><figcaption>'
                   + " ".join(f'<a href="{n}">{n}</a>' for n in plot_names)
                   + "</figcaption></figure>")
    rows = [[_cell(e.index, e.index), _cell(e.date_utc), _cell(e.suite_version),
             _cell(e.code_version), _cell(e.short_commit), _cell(e.release or ""),
             _cell(e.results_hash[:12])] for e in history.entries]
    out.append(_table("history-entries", [
        ("index", "#"), ("date", "date (UTC)"), ("version", "suite version"),
        ("code", "code version"), ("commit", "commit"), ("release", "release"),
        ("results", "results hash")], rows))
    per_label: dict[tuple[str, str], list[Any]] = {}
    for s in history.scores:
        if s.scope == "overall":
            per_label.setdefault((history.config_of(s), s.label), []).append(s)
    for n, ((config, label), scores) in enumerate(sorted(per_label.items())):
        out.append(f"<h3>{html_escape(label)} ({html_escape(config)})</h3>")
        rows = []
        for s in sorted(scores, key=lambda s: entries[s.entry_id].index):
            e = entries[s.entry_id]
            rows.append([_cell(e.index, e.index), _cell(e.code_version),
                         _cell(e.short_commit), _cell(e.release or ""),
                         _cell("-" if s.rank is None else s.rank, s.rank),
                         _cell(interval_text((s.score, s.score_lo, s.score_hi)), s.score),
                         _cell(interval_text((s.sgm, s.sgm_lo, s.sgm_hi)), s.sgm)])
        out.append(_table(f"history-{n}", [
            ("index", "#"), ("code", "code version"), ("commit", "commit"),
            ("release", "release"), ("rank", "rank"), ("score", "score [95 % CI]"),
            ("sgm", "SGM cue_nrmse [95 % CI]")], rows))
    return out


def _href(target: Path, out: Path) -> str:
    """A link from the site folder to ``target`` (relative when possible)."""
    try:
        rel = os.path.relpath(target.resolve(), out.resolve())
    except ValueError:  # another drive  # pragma: no cover
        return target.resolve().as_uri()
    return quote(Path(rel).as_posix())


def _page(title: str, body: list[str]) -> str:
    return ("<!DOCTYPE html><html lang=\"en\"><head><meta charset=\"utf-8\">"
            "<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">"
            f"<link rel=\"icon\" href=\"data:,\"><title>{html_escape(title)}</title>"
            f"<style>{_STYLE}</style></head><body>\n" + "\n".join(body)
            + f"\n<script>{_SCRIPT}</script></body></html>\n")


def _check_out(out: Path) -> None:
    if out.exists() and not out.is_dir():
        raise ConfigError(f"{out}: exists and is not a folder")
    if out.is_dir() and any(out.iterdir()) and not (out / MANIFEST).is_file():
        raise ConfigError(f"{out}: a folder that is not empty and not a site cuebench wrote "
                          f"(no {MANIFEST}); choose a new or empty folder")


def _install(tmp: Path, out: Path, names: list[str]) -> None:
    """Move the built site from ``tmp`` into ``out``."""
    _check_out(out)
    if not out.exists():
        os.chmod(tmp, 0o777 & ~_umask())
        os.replace(tmp, out)
        return
    previous = SuiteFiles(out).previous()
    for name in names:
        os.replace(tmp / name, out / name)
    for name in sorted(set(previous) - set(names)):
        stale = out / name
        if stale.is_symlink() or stale.is_file():
            stale.unlink()
    os.replace(tmp / MANIFEST, out / MANIFEST)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def build_site(out: Path, *, store: Path | None = None, results: Path | None = None) -> Path:
    """Build the static leaderboard site in ``out``.

    Parameters
    ----------
    out : Path
        The site folder (new, empty, or a site built before).
    store : Path, optional
        The history store; default :data:`~cueing_bench.results.history.DEFAULT_STORE`,
        which may be missing when ``results`` is given (the site then has no history).
    results : Path, optional
        A results directory: its leaderboard is the current one (else the latest
        history entry's) and its ``report.html`` / ``report.md`` are linked.

    Returns
    -------
    Path
        ``out / "index.html"``.

    Raises
    ------
    ResultsError
        No store and no results directory, a bad store, or unreadable results.
    ConfigError
        ``out`` is a file, or a non-empty folder the suite did not write.
    """
    out = Path(out)
    _check_out(out)
    store_path = DEFAULT_STORE if store is None else Path(store)
    history: History | None = None
    if store is not None or results is None or store_path.exists():
        history = read_history(store_path)
    body = ["<h1>cueing-bench leaderboard</h1>"]
    if results is not None:
        results = Path(results)
        if not results.is_dir():
            raise ResultsError(f"{results}: not a results directory")
        try:
            lb = load_leaderboard(results)
        except ResultsError:
            lb = build_leaderboard(results, write=False)
        ranking = lb.get("ranking", [])
        body.append(f'<p class="note">Current leaderboard: results directory '
                    f"{html_escape(results.name)} (results hash "
                    f"{html_escape(str(lb.get('results_hash', ''))[:12])}).</p>")
        links = [f'<a href="{html_escape(_href(results / n, out))}">{n}</a>'
                 for n in ("report.html", "report.md") if (results / n).is_file()]
        if links:
            body.append("<p>Reports: " + ", ".join(links) + "</p>")
    else:
        assert history is not None
        latest = history.latest()
        if latest is None:
            raise ResultsError(f"{store_path}: the history store has no entries")
        ranking = latest.ranking
        body.append(f'<p class="note">Current leaderboard: history entry {latest.index} '
                    f"of {len(history.entries)}: {html_escape(latest.code_version)}, commit "
                    f"{html_escape(latest.short_commit)}, {html_escape(latest.date_utc)}"
                    + (f", release {html_escape(latest.release)}" if latest.release else "")
                    + ".</p>")
    body.append('<p class="note">Click a column header to sort; scores are the shifted '
                "geometric mean of cue_nrmse over the best algorithm's (1.0 is the best), "
                "with 95 % bootstrap intervals over datasets.</p>")
    body += _leaderboard_html(ranking)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", suffix=".tmp", dir=out.parent))
    try:
        files = SuiteFiles(tmp)
        plots: list[str] = []
        if history is not None and history.entries:
            for name in ("history.png", "history.svg"):
                write_history_plot(history, files.path(name))
                plots.append(name)
            body += _history_html(history, plots)
        index = files.path("index.html")
        index.write_text(_page("cueing-bench leaderboard", body), encoding="utf-8")
        files.commit()
        _install(tmp, out, files.names)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)  # the temporary folder only
    return out / "index.html"
