"""``report.md``, ``report.html``, ``leaderboard.json``, ``figures/`` and ``tables/`` of a
results directory.

qpbenchmark's report layout: a written summary, a header (date, suite version, git commit,
CPU, package versions), the problem settings and algorithm parameters, one leaderboard per
problem configuration (shifted geometric mean of ``cue_nrmse``, best = 1.0, with
bootstrap intervals, group scores, mean ranks and success rates), the aggregation
sensitivity and rank tests, one titled table per metric, the figures, and known
limitations. The report is built as a list of blocks rendered to both Markdown and one
self-contained HTML file (figures embedded), from the results files alone, so
``cuebench report DIR`` rebuilds it.

User-provided text (dataset and algorithm names, messages, parameters) is escaped for
each output: HTML and Markdown in ``report.md``, HTML in ``report.html``, LaTeX in
``tables/*.tex``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pandas as pd
from cueing_bench.errors import ResultsError
from cueing_bench.report.escape import md_escape
from cueing_bench.report.figures import draw_all
from cueing_bench.report.leaderboard import FAILURE_PENALTY, SHIFT, build_leaderboard
from cueing_bench.report.page import Block, Inline, Link, Text, render_html, render_md
from cueing_bench.report.studies import REPOSITORY_URL, STUDIES_OF_RECORD
from cueing_bench.report.tables import (
    aggregation_frame,
    class_frame,
    fmt,
    interval,
    leaderboard_frame,
    metric_frame,
    pathway_frame,
    sensitivity_frame,
    write_latex_tables,
)
from cueing_bench.results.table import atomic_write, read_meta, read_results, row_label
from cueing_bench.scoring.metrics import METRICS
from cueing_bench.scoring.stats import BOOTSTRAP_RESAMPLES, TIE_RTOL

__all__ = ["KNOWN_LIMITATIONS", "build_report", "md_escape", "metric_definitions"]

KNOWN_LIMITATIONS = [
    "The single-channel presets simulate one equivalent heave channel (the two seat-pan "
    "flaps acting together); preset four_flap simulates the four flaps, with channels that "
    "are linear combinations of the flap forces (lateral = (F_L - F_R)/2): no model of "
    "pressure distribution under the pilot backs that choice.",
    "The perception models are linear; the contact-loss floor and the cam map are the only "
    "plant nonlinearities. No human-in-the-loop validation backs the scores.",
    "Step times are comparable only between runs with --jobs 1 on the same machine; the "
    "Python call overhead is part of every algorithm's time (reports/studies/mpc_step.md).",
    "The cam map is the stand-in u + 0.15 sin(pi u) unless a measured table is given.",
    "Linear MPC with prediction='preview' minimises the design cost (which also weighs "
    "flap angle and rate), not sensed_nrmse: it is an upper bound on that cost, not always "
    "on sensed_nrmse.",
    "The bootstrap intervals resample the datasets, which are a chosen set, not a random "
    "sample of flights: read an interval as how much a score depends on which datasets "
    "are in the set.",
]


def _p(*parts: str | Text | Link) -> Block:
    return ("p", tuple(parts))


def _table(frame: pd.DataFrame) -> Block:
    return ("table", ([str(c) for c in frame.columns],
                      [[str(v) for v in row] for row in frame.itertuples(index=False)]))


def metric_definitions() -> list[Inline]:
    """One paragraph per metric, from the :data:`~cueing_bench.scoring.metrics.METRICS` records."""
    out: list[Inline] = []
    for m in METRICS:
        better = {"lower": "lower is better", "higher": "higher is better",
                  "abs_lower": "closer to 0 is better", "none": "informative"}[m.better]
        scope = "; step datasets only" if m.applies_to == "step" else ""
        gate = m.describe_gate() if m.kind == "quality" else "timing, never gated"
        out.append((f"**{m.name}** [{m.unit}; {better}; gate {gate}{scope}]: {m.doc}",))
    return out


def _best_sentence(entries: list[dict[str, Any]], group: str | None, n_datasets: int
                   ) -> Inline | None:
    """``Best on <group> N datasets: **label** with SGM x (95 % interval lo-hi)``; tied
    leaders are all named."""
    def part(e: dict[str, Any]) -> dict[str, Any]:
        if group is None:
            return {"rank": e.get("rank"), "sgm": e.get("sgm_cue_nrmse"),
                    "sgm_ci95": e.get("sgm_ci95")}
        return e.get("groups", {}).get(group, {})

    ranked = [e for e in entries if not e.get("reference") and part(e).get("rank") == 1]
    if not ranked:
        return None
    first = part(ranked[0])
    names: list[str | Text] = []
    for i, e in enumerate(ranked):
        if i:
            names.append(" and " if i == len(ranked) - 1 else ", ")
        names += ["**", Text(e["label"]), "**"]
    tie = f" (tied within {100 * TIE_RTOL:g} %)" if len(ranked) > 1 else ""
    extra = ""
    if group is None:
        corr = ", ".join(dict.fromkeys(fmt(e.get("median_sensed_corr"), 3) for e in ranked))
        lag = ", ".join(dict.fromkeys(fmt(e.get("median_lag_s"), 3) for e in ranked))
        extra = f"; median sensed_corr {corr}, median lag_s {lag} s"
    where = "all" if group is None else group
    return (f"Best on {where} {n_datasets} datasets: ", *names, tie,
            f" with SGM cue_nrmse {fmt(first.get('sgm'), 3)} (95 % bootstrap interval "
            f"{interval(first.get('sgm_ci95'))}){extra}.")


def _summary(lb: dict[str, Any], out: Path, multi: bool) -> list[Block]:
    b: list[Block] = [("h2", "Summary")]
    for info in lb.get("problems", []):
        p_hash = info["problem_hash"]
        entries = [e for e in lb["ranking"] if e["problem_hash"] == p_hash]
        groups = info.get("datasets", {})
        counts = ", ".join(f"{len(v)} {g}" for g, v in groups.items())
        refs = info.get("references", [])
        head: list[str | Text] = [f"Preset **{info['preset']}**"
                                  + (f" (problem {p_hash[:8]})" if multi else "")
                                  + f": {len(info.get('ranked', []))} algorithms ranked on "
                                    f"{info['n_datasets']} datasets ({counts})"]
        if refs:
            head += ["; reference ", Text(", ".join(refs)), " shown, not ranked"]
        head.append(".")
        b.append(_p(*head))
        lines: list[Inline] = []
        for group in (None, *groups):
            n = info["n_datasets"] if group is None else len(groups[group])
            s = _best_sentence(entries, group, n)
            if s:
                lines.append(s)
        fr = info.get("friedman") or {}
        if fr.get("p_value") is not None:
            verdict = "differ significantly" if fr["p_value"] < fr["alpha"] else (
                "do not differ significantly")
            lines.append((f"Friedman test over {fr['n_datasets']} datasets: chi2 = "
                          f"{fmt(fr['statistic'], 3)}, p = {fmt(fr['p_value'], 2)}: the "
                          f"algorithms' ranks {verdict} at alpha {fr['alpha']:g}; Nemenyi "
                          f"critical difference {fmt(fr['critical_difference'], 3)} ranks.",))
        elif info.get("ranked"):
            lines.append(("No Friedman test: it needs at least 3 ranked algorithms on 2 "
                          "datasets with some differences.",))
        agg = info.get("aggregation") or []
        if agg:
            keys = ("rank_sgm", "rank_mean", "rank_median", "rank_mean_rank")
            same = all(len({a[k] for k in keys}) == 1 for a in agg)
            lines.append(("The ranking is the same under the geometric mean, the arithmetic "
                          "mean, the median and the mean rank." if same else
                          "The ranking depends on the average chosen: see the aggregation "
                          "sensitivity table.",))
        b.append(("list", lines))
    b.append(_p("Everything above is measured by this run. The suite's own studies are "
                "listed, not quoted, under Studies of record."))
    return b


def _blocks(out: Path, results: pd.DataFrame, meta: dict[str, Any], lb: dict[str, Any],
            figs: dict[str, Any], tex: list[str]) -> list[Block]:
    b: list[Block] = []
    problems = sorted(results["problem_hash"].unique())
    multi = len(problems) > 1
    git = meta.get("git", {}) or {}
    machine = meta.get("machine", {}) or {}
    b.append(("h1", "cueing-bench report"))
    b += _summary(lb, out, multi)
    b.append(("h2", "Run"))
    b.append(("table", (["item", "value"], [
        ["date", str(machine.get("date", "-"))],
        ["suite version", str(meta.get("code_version", "-"))],
        ["git commit", f"{git.get('commit') or '-'}" + (" (dirty)" if git.get("dirty") else "")],
        ["CPU", f"{machine.get('cpu', '-')} ({machine.get('cores', '-')} cores)"],
        ["OS / Python", f"{machine.get('os', '-')} / {machine.get('python', '-')}"],
        ["jobs", str(meta.get("jobs", "-")) + " (timings comparable only at 1)"],
        ["packages", ", ".join(f"{k} {v}" for k, v in
                               (meta.get("packages", {}) or {}).items() if v)],
    ])))
    b.append(("h2", "Problem settings"))
    for p_hash, prob in sorted((meta.get("problems", {}) or {}).items()):
        if p_hash not in set(problems) or not isinstance(prob, dict):
            continue
        overrides = ", ".join(f"{k}={v}" for k, v in (prob.get("overrides", {}) or {}).items())
        b.append(_p("Preset **", Text(str(prob.get("preset", "?"))), f"** (problem {p_hash[:8]}",
                    *(("; ", Text(overrides)) if overrides else ()),
                    "): control period dt = ", Text(str(prob.get("dt_s"))),
                    " s, simulation period ", Text(str(prob.get("sim_dt_s"))), " s, servo ",
                    Text(str(prob.get("servo"))), ", command lead ",
                    Text(str(prob.get("command_lead_s"))), " s, perception ",
                    Text(str(prob.get("perception"))), " (Pade ",
                    Text(str(prob.get("pade_order"))), " for design), quantisation ",
                    Text(str(prob.get("quantize"))), ", acceleration limit ",
                    Text(str(prob.get("accel_max_radps2"))), " rad/s^2."))
        b.append(("table", (["parameter", "value"], [[str(k), fmt(v)] for k, v in prob.items()
                                                      if k not in ("seat", "true_seat")])))
        seat = prob.get("true_seat") or prob.get("seat")
        if isinstance(seat, dict):
            b += _seat_blocks(seat, prob)
    b.append(("h2", "Algorithms and parameters"))
    rows = []
    labels = set(results["label"])
    for label, entry in sorted((meta.get("algorithms", {}) or {}).items()):
        if label not in labels or not isinstance(entry, dict):
            continue
        for p_hash, pe in sorted((entry.get("problems", {}) or {}).items()):
            params = ", ".join(f"{k}={fmt(v)}" for k, v in (pe.get("params", {}) or {}).items())
            rows.append([label + (" (reference)" if entry.get("reference") else ""),
                         p_hash[:8], str(pe.get("params_hash", "-")), params or "(none)"])
    b.append(("table", (["algorithm", "problem", "params hash", "parameters"], rows)))
    notes = _preset_default_notes(results, meta)
    if notes:
        b.append(_p("Per-preset defaults (SPEC 12.6) in these rows:"))
        b.append(("list", [(Text(n),) for n in notes]))

    b.append(("h2", "Leaderboard"))
    b.append(_p(f"Ranked by the shifted geometric mean (SGM, shift {SHIFT}) of cue_nrmse, "
                "the RMS of the onset pathway (sensed_nrmse) and the sustained pathway "
                "(sustained_force_nrmse), over the datasets with something to cue, "
                "normalised so the best algorithm scores 1.0; a row that "
                f"failed counts as {FAILURE_PENALTY:g} x the worst cue_nrmse of its "
                f"dataset. Intervals: 95 % percentile bootstrap over datasets "
                f"({BOOTSTRAP_RESAMPLES} resamples, fixed seed). Scores within "
                f"{100 * TIE_RTOL:g} % of each other tie and share a rank. Reference rows "
                "(ref.) are shown but not normalised or ranked. Mean rank: over the "
                "datasets, ties averaged (Friedman). Success: status ok and p99 step time "
                "under the control period (the timing part is not gated in CI)."))
    for p_hash in problems:
        info = next(p for p in lb["problems"] if p["problem_hash"] == p_hash)
        b.append(("h3", f"Preset {info['preset']}, problem {p_hash[:8]}"))
        head = info.get("headline") or {}
        if head.get("suite") == "v2":
            b.append(_p(f"Suite v2 (SPEC 12.6): the headline (score, SGM and their "
                        f"intervals) is over the {len(head.get('datasets', []))} flights "
                        "with something to cue, each weighted once, with a bootstrap that "
                        "resamples within each manoeuvre class; the synthetic sets are a "
                        "diagnostic group, shown apart (synthetic SGM and the class table) "
                        "and not in the headline."))
        frame = leaderboard_frame(lb, p_hash)
        b.append(("leaderboard", ([str(c) for c in frame.columns],
                                  [[str(v) for v in row]
                                   for row in frame.itertuples(index=False)])))
        by_class = class_frame(lb, p_hash)
        if not by_class.empty:
            b.append(_p("Per manoeuvre class (number of datasets with something to cue): "
                        "SGM of cue_nrmse and its 95 % bootstrap interval."))
            b.append(_table(by_class))
        idle = info.get("nothing_to_cue") or []
        if idle:
            b.append(_p("Left out of the scores, nothing to cue (both of the no-cue "
                        "pathways below their just-noticeable floors): ",
                        Text(", ".join(idle)), "."))
        paths = pathway_frame(results, p_hash)
        if not paths.empty:
            b.append(_p("**Both pathways**: each algorithm's SGM of the onset pathway, of "
                        "the sustained pathway and of the headline, over the same datasets "
                        "(ok rows)."))
            b.append(_table(paths))
        for kind, text in (
                ("weights", "**Weight sensitivity**: SGM (rank) of cue_nrmse_w = sqrt(("
                 "sensed_nrmse^2 + w sustained_force_nrmse^2) / (1 + w)) for each weight w "
                 "of the sustained pathway (w = 0: onset only, inf: sustained only), and "
                 "Kendall's tau of each ranking against the headline (w = 1)."),
                ("models", "**Perception-model sensitivity**: SGM (rank) of cue_nrmse with "
                 "the onset pathway scored under each built-in perception model (the "
                 "algorithms still design on the problem's model), and Kendall's tau "
                 "against the headline.")):
            frame = sensitivity_frame(lb, p_hash, kind)
            if not frame.empty:
                b.append(_p(text))
                b.append(_table(frame))
        agg = aggregation_frame(lb, p_hash)
        if not agg.empty:
            b.append(_p("**Aggregation sensitivity**: each algorithm's rank under four "
                        "averages of its scored cue_nrmse values."))
            b.append(_table(agg))
        for name, caption in figs["problems"].get(p_hash, []):
            if name.startswith(("scores_", "critical_difference", "heatmap_", "pathways",
                                "accuracy_compute", "performance_profile")):
                b.append(("img", (name, caption)))
    failed = results[results["status"] != "ok"]
    if len(failed):
        b.append(("h3", "Rows that are not ok"))
        b.append(("table", (["dataset", "algorithm", "problem", "status", "message"],
                            [[str(r.dataset), str(r.label), str(r.problem_hash)[:8],
                              str(r.status), str(r.message)] for r in failed.itertuples()])))

    b.append(("h2", "Metrics"))
    b.append(("list", metric_definitions()))
    for p_hash in problems:
        for m in METRICS:
            frame = metric_frame(results, m.name, p_hash)
            if frame.empty:
                continue
            b.append(("h3", m.name + (f" (problem {p_hash[:8]})" if multi else "")))
            b.append(_table(frame))

    b.append(("h2", "Figures"))
    if not figs["timeseries"]:
        b.append(_p("This run was made with --timeseries none: the time-history figures "
                    "(sensed pressure, error, flap angle/rate, responses, compute-time "
                    "distribution) are skipped."))
    for p_hash in problems:
        for name, caption in figs["problems"].get(p_hash, []):
            if name.startswith(("step_time", "frequency_response")):
                b.append(("h3", caption))
                b.append(("img", (name, caption)))
    for name, caption in figs["run"]:
        b.append(("h3", caption))
        b.append(("img", (name, caption)))
    for (p_hash, ds), items in figs["datasets"].items():
        b.append(("h3", f"Dataset {ds}" + (f" (problem {p_hash[:8]})" if multi else "")))
        for name, caption in items:
            b.append(("img", (name, caption)))
    if tex:
        b.append(("h2", "LaTeX tables"))
        b.append(_p("Booktabs tables (\\usepackage{booktabs}) of the leaderboard "
                    "(leaderboard.tex fits one column of a two-column article; "
                    "leaderboard_full.tex is the whole table), the aggregation "
                    "sensitivity and every metric are in tables/: ",
                    Text(", ".join(tex)), "."))
    b.append(("h2", "Studies of record"))
    b.append(_p("The suite's own measurements, in its repository ", Text(REPOSITORY_URL),
                ", not findings of this run (each regenerated by the command given):"))
    b.append(("list", [(Link(s.path, f"{REPOSITORY_URL}/blob/main/{s.path}"),
                        f": {s.shows} (command: ", Text(s.command), ")")
                       for s in STUDIES_OF_RECORD]))
    b.append(("h2", "Known limitations"))
    b.append(("list", [(x,) for x in KNOWN_LIMITATIONS]))
    return b


def _seat_blocks(seat: dict[str, Any], prob: dict[str, Any]) -> list[Block]:
    """The four-flap seat of a problem: its flaps and its channels (SPEC 11.6)."""
    preload = prob.get("preload_rad")
    deg = f"{float(preload) * 180.0 / 3.141592653589793:g}" if preload is not None else "0"
    out: list[Block] = [_p(
        "**Four-flap seat** (SPEC 11.6): flap angle = neutral (preload ", Text(deg),
        " deg) + the sum of its channels' commands (seat_left = heave + lateral, "
        "seat_right = heave - lateral, backrest = surge); each flap is a section-3 plant "
        "on its own cushion patch. The leaderboard ranks cue_nrmse from the pathways "
        "pooled over the channels with something to cue, sqrt(sum RMS(e_c)^2 / sum "
        "max(RMS(y_a,c), floor_c)^2), each channel with its own just-noticeable floors; "
        "the other unsuffixed columns are the heave channel's, the per-channel scores "
        "are sensed_nrmse_heave, _lateral, _surge.")]
    out.append(("table", (["flap", "mass [kg]", "k [N/m]", "c_s [N s/m]", "r [m/rad]",
                           "theta_max [deg]"],
                          [[str(f.get("name")), fmt(f.get("mass_kg")),
                            fmt(f.get("stiffness_Npm")), fmt(f.get("damping_Nspm")),
                            fmt(f.get("lever_m_per_rad")),
                            fmt(float(f.get("theta_max_rad") or 0.0) * 180.0
                                / 3.141592653589793)]
                           for f in seat.get("flaps", [])])))
    out.append(("table", (["channel", "flaps", "force", "target mass [kg]"],
                          [[str(ch), ", ".join(map(str, c.get("flaps", []))),
                            " + ".join(f"{w:g} F_{n}" for w, n in zip(
                                c.get("force_weights", []),
                                [f.get("name") for f in seat.get("flaps", [])],
                                strict=False) if w),
                            fmt(c.get("mass_kg"))]
                           for ch, c in (seat.get("channels") or {}).items()])))
    return out


def _preset_default_notes(results: pd.DataFrame, meta: dict[str, Any]) -> list[str]:
    """Where the defaults of each (algorithm, preset) in the run come from, for the
    algorithms whose class declares a table for that preset (SPEC 12.6: a tuned default
    names its tune file); an algorithm that cannot be loaded here is left out."""
    from cueing_bench.errors import CueingBenchError
    from cueing_bench.sim.algorithm_registry import get_algorithm

    presets = {h: str(p.get("preset")) for h, p in (meta.get("problems", {}) or {}).items()
               if isinstance(p, dict)}
    out = []
    for name, p_hash in sorted(set(zip(results["algorithm"], results["problem_hash"],
                                       strict=True))):
        preset = presets.get(p_hash, "")
        try:
            cls = get_algorithm(str(name))
        except CueingBenchError:  # a plugin not installed where the report is built
            continue
        if preset in getattr(cls, "preset_defaults", {}):
            source = getattr(cls, "preset_defaults_source", {}).get(preset, "not stated")
            out.append(f"{name} on {preset}: {source}")
    return out


def build_report(out: Path, *, figure_formats: tuple[str, ...] = ("png",)) -> Path:
    """(Re)build ``leaderboard.json``, figures, LaTeX tables, ``report.md`` and
    ``report.html`` of a results directory.

    Parameters
    ----------
    out : Path
        The results directory.
    figure_formats : tuple of str
        Figure formats besides PNG (which is always written): ``svg``, ``pdf``.

    Returns
    -------
    Path
        ``out/report.md``.

    Raises
    ------
    ResultsError
        The directory has no (valid) results.
    ConfigError
        An unknown figure format.
    """
    out = Path(out)
    meta = read_meta(out)
    for sub in ("figures", "tables"):
        if (out / sub).exists() and not (out / sub).is_dir():
            raise ResultsError(f"{out / sub}: exists and is not a directory (the report "
                               "writes its figures and tables there); move it away")
    lb = build_leaderboard(out)  # writes leaderboard.json with the hash of results.csv
    results = read_results(out, meta)
    results = results.assign(label=[row_label(a, v) for a, v in
                                    zip(results["algorithm"], results["variant"], strict=True)])
    figs = draw_all(out, results, meta, lb, formats=tuple(figure_formats))
    tex = write_latex_tables(out, results, lb)
    blocks = _blocks(out, results, meta, lb, figs, tex)
    md = render_md(blocks)
    page = render_html(blocks, out / "figures")
    atomic_write(out / "report.md", lambda p: p.write_text(md, encoding="utf-8"))
    atomic_write(out / "report.html", lambda p: p.write_text(page, encoding="utf-8"))
    return out / "report.md"
