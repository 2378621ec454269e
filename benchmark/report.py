"""``report.md``, ``report.html`` and ``leaderboard.json`` of a results directory.

qpbenchmark's report layout: a header (date, suite version, git commit, CPU, package
versions), the problem settings and algorithm parameters, a leaderboard ranked by the
shifted geometric mean of ``sensed_nrmse`` (best = 1.0) with success rates, one titled
table per metric, the figures, and known limitations. The report is built as a list of
blocks rendered to both Markdown and one self-contained HTML file (figures embedded), from
the results files alone, so ``cuebench report DIR`` rebuilds it.
"""

from __future__ import annotations

import base64
import html
import math
from pathlib import Path
from typing import Any

import pandas as pd

from benchmark.errors import ResultsError
from benchmark.figures import draw_all
from benchmark.leaderboard import FAILURE_PENALTY, SHIFT, leaderboard
from benchmark.metrics import QUALITY_COLUMNS, TIMING_COLUMNS
from benchmark.results import atomic_write, read_meta, read_results, row_label, write_json

__all__ = ["METRIC_DOCS", "build_report"]

#: One line per metric (also in the README).
METRIC_DOCS: dict[str, str] = {
    "sensed_rmse": "RMS of the sensed error e = y_s - y_a (perception model units)",
    "sensed_nrmse": "sensed_rmse / RMS(y_a): 0 is perfect, 1 is as bad as no cue at all",
    "sensed_peak_error": "largest |e|",
    "sensed_corr": "Pearson correlation of seat and vehicle sensed pressure",
    "lag_s": "lag maximising the cross-correlation of y_s with y_a in [-0.5, 1.5] s "
             "(positive: seat late)",
    "false_cue_frac": "fraction of samples where seat and vehicle are sensed with opposite "
                      "signs, both above 5 % of max |y_a|",
    "theta_peak_frac": "peak flap angle / angle limit",
    "rate_peak_frac": "peak flap rate / rate limit",
    "accel_peak_frac": "peak flap acceleration (between control segments) / its limit",
    "limit_active_frac": "fraction of samples where the plant clipped a command (any limit)",
    "command_violation_count": "control steps whose command left the angle limits",
    "solver_failure_count": "control steps whose solver failed or hit its limit",
    "rise_time_s": "step datasets: 10-90 % rise time of the flap angle",
    "overshoot_frac": "step datasets: overshoot of the flap angle over its final value",
    "settling_time_s": "step datasets: last entry into the 2 % band after the step",
    "setup_time_s": "offline construction time (design, QP set-up)",
    "step_time_median_us": "median wall time of step()",
    "step_time_p99_us": "99th percentile wall time of step()",
    "step_time_max_us": "largest wall time of step()",
    "deadline_miss_frac": "fraction of steps slower than the control period",
}

KNOWN_LIMITATIONS = [
    "One equivalent heave channel is simulated (the two seat-pan flaps acting together); "
    "backrest (surge) cueing is described by the seat configuration but not scored yet.",
    "The perception models are linear; the contact-loss floor and the cam map are the only "
    "plant nonlinearities. No human-in-the-loop validation backs the scores.",
    "Step times are comparable only between runs with --jobs 1 on the same machine; the "
    "Python call overhead (5-20 us) is part of every algorithm's time.",
    "The cam map is the stand-in u + 0.15 sin(pi u) unless a measured table is given.",
    "Linear MPC with prediction='preview' minimises the design cost (which also weighs "
    "flap angle and rate), not sensed_nrmse: it is an upper bound on that cost, not always "
    "on sensed_nrmse.",
    "On small-signal trajectories (AH-1S, +-0.3 m/s^2) every algorithm scores worse than no "
    "cue (sensed_nrmse > 1): one 0.1 deg disk step, made within a control period, is a "
    "9 N damping-force pulse against 6 N RMS of vehicle force.",
]

Block = tuple[str, Any]


def _fmt(v: Any) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "-"
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


def _blocks(results: pd.DataFrame, meta: dict[str, Any], lb: dict[str, Any],
            figs: dict[str, Any]) -> list[Block]:
    b: list[Block] = []
    git = meta.get("git", {})
    machine = meta.get("machine", {})
    b.append(("h1", "cueing-bench report"))
    b.append(("table", (["item", "value"], [
        ["date", machine.get("date", "-")],
        ["suite version", meta.get("code_version", "-")],
        ["git commit", f"{git.get('commit') or '-'}" + (" (dirty)" if git.get("dirty") else "")],
        ["CPU", f"{machine.get('cpu', '-')} ({machine.get('cores', '-')} cores)"],
        ["OS / Python", f"{machine.get('os', '-')} / {machine.get('python', '-')}"],
        ["jobs", str(meta.get("jobs", "-")) + " (timings comparable only at 1)"],
        ["packages", ", ".join(f"{k} {v}" for k, v in meta.get("packages", {}).items() if v)],
    ])))
    b.append(("h2", "Problem settings"))
    for p_hash, prob in sorted(meta.get("problems", {}).items()):
        if p_hash not in set(results["problem_hash"]):
            continue
        preset = prob.get("preset", "?")
        overrides = ", ".join(f"{k}={v}" for k, v in prob.get("overrides", {}).items())
        b.append(("p", f"Preset **{preset}** (problem {p_hash[:8]}"
                       f"{'; ' + overrides if overrides else ''}): control period "
                       f"dt = {prob.get('dt_s')} s, "
                       f"simulation period {prob.get('sim_dt_s')} s, servo "
                       f"{prob.get('servo')}, command lead {prob.get('command_lead_s')} s, "
                       f"perception {prob.get('perception')} (Pade "
                       f"{prob.get('pade_order')} for design), quantisation "
                       f"{prob.get('quantize')}, acceleration limit "
                       f"{prob.get('accel_max_radps2')} rad/s^2."))
        b.append(("table", (["parameter", "value"], [[k, _fmt(v)] for k, v in prob.items()])))
    b.append(("h2", "Algorithms and parameters"))
    rows = []
    labels = set(results["label"])
    for label, entry in sorted(meta.get("algorithms", {}).items()):
        if label not in labels:
            continue
        for p_hash, pe in sorted(entry.get("problems", {}).items()):
            params = ", ".join(f"{k}={_fmt(v)}" for k, v in pe.get("params", {}).items())
            rows.append([label, p_hash[:8], pe.get("params_hash", "-"), params or "(none)"])
    b.append(("table", (["algorithm", "problem", "params hash", "parameters"], rows)))

    b.append(("h2", "Leaderboard"))
    b.append(("p", f"Ranked by the shifted geometric mean (shift {SHIFT}) of sensed_nrmse "
                   "over the datasets, normalised so the best algorithm scores 1.0; a row "
                   f"that failed counts as {FAILURE_PENALTY:g} x the worst sensed_nrmse of "
                   "its dataset. Success: status ok, no command violation and p99 step time "
                   "under the control period (the timing part is not gated in CI)."))
    b.append(("table", (["rank", "algorithm", "preset", "problem", "score", "SGM sensed_nrmse",
                         "success rate", "ok rows", "median step [us]", "worst p99 [us]"],
                        [[str(i + 1), e["label"], e["preset"], e["problem_hash"][:8],
                          f"{e['score']:.3f}",
                          f"{e['sgm_sensed_nrmse']:.4g}", f"{100 * e['success_rate']:.0f} %",
                          f"{e['ok']}/{e['rows']}", _fmt(e["step_time_median_us"]),
                          _fmt(e["step_time_p99_us"])]
                         for i, e in enumerate(lb["ranking"])])))
    failed = results[results["status"] != "ok"]
    if len(failed):
        b.append(("h3", "Rows that are not ok"))
        b.append(("table", (["dataset", "algorithm", "status", "message"],
                            [[r.dataset, r.label, r.status, str(r.message)]
                             for r in failed.itertuples()])))
    b.append(("img", figs["run"][0]))

    b.append(("h2", "Metrics"))
    b.append(("list", [f"**{k}**: {v}" for k, v in METRIC_DOCS.items()]))
    for metric in QUALITY_COLUMNS + TIMING_COLUMNS:
        table = results.pivot_table(index="dataset", columns="label", values=metric,
                                    aggfunc="first", dropna=False)
        if table.isna().all().all():
            continue
        b.append(("h3", metric))
        b.append(("table", (["dataset", *map(str, table.columns)],
                            [[str(ds), *(_fmt(v) for v in table.loc[ds])]
                             for ds in table.index])))

    b.append(("h2", "Figures"))
    if not figs["timeseries"]:
        b.append(("p", "This run was made with --timeseries none: the time-history figures "
                       "(sensed pressure, error, flap angle/rate, responses, compute-time "
                       "distribution) are skipped."))
    for name, caption in figs["run"][1:]:
        b.append(("h3", caption))
        b.append(("img", (name, caption)))
    for ds, items in figs["datasets"].items():
        b.append(("h3", f"Dataset {ds}"))
        for name, caption in items:
            b.append(("img", (name, caption)))
    b.append(("h2", "Known limitations"))
    b.append(("list", KNOWN_LIMITATIONS))
    return b


def _render_md(blocks: list[Block]) -> str:
    lines: list[str] = []
    for kind, val in blocks:
        if kind in ("h1", "h2", "h3"):
            lines += ["#" * int(kind[1]) + " " + val, ""]
        elif kind == "p":
            lines += [val, ""]
        elif kind == "list":
            lines += [f"- {item}" for item in val] + [""]
        elif kind == "table":
            head, rows = val
            lines.append("| " + " | ".join(head) + " |")
            lines.append("|" + "---|" * len(head))
            for r in rows:
                lines.append("| " + " | ".join(str(c).replace("|", "/") for c in r) + " |")
            lines.append("")
        elif kind == "img":
            name, caption = val
            lines += [f"![{caption}](figures/{name})", ""]
    return "\n".join(lines)


def _html_inline(text: str) -> str:
    esc = html.escape(text)
    parts = esc.split("**")
    return "".join(f"<strong>{p}</strong>" if i % 2 else p for i, p in enumerate(parts))


def _render_html(blocks: list[Block], fig_dir: Path) -> str:
    body: list[str] = []
    for kind, val in blocks:
        if kind in ("h1", "h2", "h3"):
            body.append(f"<{kind}>{html.escape(val)}</{kind}>")
        elif kind == "p":
            body.append(f"<p>{_html_inline(val)}</p>")
        elif kind == "list":
            body.append("<ul>" + "".join(f"<li>{_html_inline(i)}</li>" for i in val) + "</ul>")
        elif kind == "table":
            head, rows = val
            th = "".join(f"<th>{html.escape(h)}</th>" for h in head)
            trs = "".join("<tr>" + "".join(f"<td>{html.escape(str(c))}</td>" for c in r)
                          + "</tr>" for r in rows)
            body.append(f"<table><thead><tr>{th}</tr></thead><tbody>{trs}</tbody></table>")
        elif kind == "img":
            name, caption = val
            data = base64.b64encode((fig_dir / name).read_bytes()).decode()
            body.append(f'<figure><img class="figure" alt="{html.escape(caption)}" '
                        f'src="data:image/png;base64,{data}"><figcaption>'
                        f"{html.escape(caption)}</figcaption></figure>")
    style = ("body{font-family:sans-serif;max-width:1100px;margin:2em auto;padding:0 1em;"
             "color:#222}table{border-collapse:collapse;margin:0.6em 0;font-size:0.85em}"
             "td,th{border:1px solid #bbb;padding:2px 6px;text-align:left}"
             "th{background:#eee}img.figure{max-width:100%}figure{margin:1em 0}"
             "figcaption{font-size:0.85em;color:#555}")
    script = ("window.addEventListener('load',function(){var im=document.images,ok=0;"
              "for(var i=0;i<im.length;i++){if(im[i].complete&&im[i].naturalWidth>0)ok++;}"
              "document.body.setAttribute('data-images-loaded',ok+'/'+im.length);});")
    return ("<!DOCTYPE html><html lang=\"en\"><head><meta charset=\"utf-8\">"
            "<title>cueing-bench report</title><style>" + style + "</style></head><body>"
            + "\n".join(body) + "<script>" + script + "</script></body></html>\n")


def build_report(out: Path) -> Path:
    """(Re)build figures, ``report.md``, ``report.html`` and ``leaderboard.json``.

    Raises
    ------
    ResultsError
        The directory has no (valid) results.
    """
    out = Path(out)
    meta = read_meta(out)
    results = read_results(out, meta)
    if results.empty:
        raise ResultsError(f"{out}: the results table is empty")
    results = results.assign(label=[row_label(a, v) for a, v in
                                    zip(results["algorithm"], results["variant"], strict=True)])
    dt_by_problem = {p: float(v.get("dt_s", math.nan))
                     for p, v in meta.get("problems", {}).items()}
    refs = {lb for lb, e in meta.get("algorithms", {}).items() if e.get("reference")}
    lb = leaderboard(results, dt_by_problem, refs)
    write_json(out / "leaderboard.json", lb)
    figs = draw_all(out, results, meta)
    blocks = _blocks(results, meta, lb, figs)
    md = _render_md(blocks)
    page = _render_html(blocks, out / "figures")
    atomic_write(out / "report.md", lambda p: p.write_text(md))
    atomic_write(out / "report.html", lambda p: p.write_text(page))
    return out / "report.md"
