"""Tables and figures of a sweep directory (``sweep.json`` + ``results.csv``).

Per point (an algorithm's parameter set on one problem configuration): the shifted
geometric mean of ``cue_nrmse`` over all, synthetic and flight datasets (failed rows at
the leaderboard's failure penalty) and the flap usage (mean ``rate_peak_frac`` and
``limit_active_frac``): ``sweep_points.csv``. Figures: the score against each swept key,
per dataset group, one line per combination of the other keys; the Pareto front of the
score against flap usage, each point labelled with its parameters. Figures are drawn per
algorithm and problem point (a problem grid is another plant: its points are never mixed
into another point's curves or front); linear axes use scientific tick labels.
``sweep.md`` lists both. Drawn from the files only, with
explicit matplotlib figures (no global state).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import matplotlib as mpl
import matplotlib.ticker
import numpy as np
import pandas as pd
from cueing_bench.errors import ResultsError
from cueing_bench.report.leaderboard import FAILURE_PENALTY, shifted_geometric_mean
from cueing_bench.report.palette import algorithm_style
from cueing_bench.results.table import atomic_write, read_meta, read_results, row_label, safe_slug
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

__all__ = ["LABEL_ALL_MAX", "build_sweep_report", "format_number", "pareto_front",
           "point_table"]

_GROUPS = ("all", "synthetic", "flight")
_STYLE: dict[str, Any] = {"figure.dpi": 110, "axes.grid": True, "grid.alpha": 0.3, "font.size": 9,
          "legend.fontsize": 7}


def pareto_front(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Indices of the points not dominated in (lower x, lower y), sorted by x."""
    order = np.lexsort((y, x))
    front: list[int] = []
    best = math.inf
    for i in order:
        if y[i] < best:
            front.append(int(i))
            best = float(y[i])
    return np.array(front, dtype=int)


def point_table(results: pd.DataFrame, meta: dict[str, Any], sweep: dict[str, Any]
                ) -> pd.DataFrame:
    """One row per sweep point: its keys, scores per dataset group and flap usage."""
    groups = {d: v.get("group", "file") for d, v in meta.get("datasets", {}).items()}
    res = results.assign(label=[row_label(a, v) for a, v in
                                zip(results["algorithm"], results["variant"], strict=True)])
    if sweep.get("datasets"):  # rows of an earlier spec's datasets are not this sweep's
        res = res[res["dataset"].isin(set(sweep["datasets"]))]
    # datasets with nothing to cue are left out, as the leaderboard leaves them out
    if "nothing_to_cue" in res.columns:
        idle = set(res.loc[pd.to_numeric(res["nothing_to_cue"], errors="coerce") == 1.0,
                           "dataset"])
        res = res[~res["dataset"].isin(idle)]
    ok = res[(res["status"] == "ok") & res["cue_nrmse"].notna()]
    worst = ok.groupby("dataset")["cue_nrmse"].max().to_dict()
    rows = []
    for pt in sweep["points"]:
        sel = res[(res["label"] == pt["label"]) & (res["problem_hash"] == pt["problem_hash"])]
        rec: dict[str, Any] = {"algorithm": pt["algorithm"], "variant": pt["variant"],
                               "problem_hash": pt["problem_hash"]}
        rec.update({k: v for k, v in pt["swept"].items()})
        rec.update({f"problem.{k}": v for k, v in pt["problem_swept"].items()})
        for group in _GROUPS:
            part = sel if group == "all" else sel[sel["dataset"].map(groups) == group]
            vals = [float(r.cue_nrmse) if r.status == "ok" and not pd.isna(r.cue_nrmse)
                    else FAILURE_PENALTY * worst.get(r.dataset, 1.0)
                    for r in part.itertuples()]
            rec[f"sgm_cue_nrmse_{group}"] = shifted_geometric_mean(vals) if vals else math.nan
        rec["rate_peak_frac_mean"] = float(sel["rate_peak_frac"].mean())
        rec["limit_active_frac_mean"] = float(sel["limit_active_frac"].mean())
        rec["rows"] = len(sel)
        rec["ok"] = int((sel["status"] == "ok").sum())
        rows.append(rec)
    return pd.DataFrame(rows)


def _save(fig: Figure, path: Path, formats: tuple[str, ...] = ("png",)) -> str:
    """Save the figure as ``path`` (PNG) and beside it in every other format asked."""
    FigureCanvasAgg(fig)
    fig.tight_layout()
    for ext in ("png", *[f for f in formats if f != "png"]):
        target = path.with_suffix(f".{ext}")
        meta: dict[str, Any] = ({"Date": None} if ext == "svg" else
                                {"CreationDate": None, "ModDate": None} if ext == "pdf"
                                else {})
        kwargs: dict[str, Any] = {"format": ext, **({"metadata": meta} if meta else {})}

        def write(p: Path, kwargs: dict[str, Any] = kwargs) -> None:
            fig.savefig(p, **kwargs)

        atomic_write(target, write)
    return path.name


def _numeric(values: pd.Series) -> bool:
    return bool(pd.to_numeric(values, errors="coerce").notna().all())


def _point_label(variant: str) -> str:
    """A sweep point's parameters as a label (its variant name, ``default`` for none)."""
    return "defaults" if variant == "default" else variant.replace(",", ", ")


def _sci_axis(ax: Any, axis: str) -> None:
    """Scientific tick labels on a linear axis (``5.5e7``, never ``55000000.0``); a log
    axis keeps matplotlib's ``10^k`` labels."""
    if (ax.get_xscale() if axis == "x" else ax.get_yscale()) == "linear":
        ax.ticklabel_format(axis=axis, style="sci", scilimits=(-3, 4), useMathText=True)


def _key_figures(table: pd.DataFrame, algo: str, where: str, suffix: str, keys: list[str],
                 fig_dir: Path, formats: tuple[str, ...] = ("png",)
                 ) -> list[tuple[str, str]]:
    out = []
    table = table.copy()
    for k in keys:  # text keys as text, numbers (and bools) as they are
        if not _numeric(table[k].dropna()) or table[k].map(
                lambda v: isinstance(v, bool)).any():
            table[k] = table[k].astype(str)
    for key in keys:
        if table[key].nunique() < 2:
            continue
        others = [k for k in keys if k != key and table[k].nunique() > 1]
        fig = Figure(figsize=(8.0, 3.2))
        axes = fig.subplots(1, 2, sharey=True)
        numeric = _numeric(table[key].dropna())
        for ax, group in zip(axes, ("synthetic", "flight"), strict=True):
            col = f"sgm_cue_nrmse_{group}"
            combos = table.groupby(others, dropna=False) if others else [((), table)]
            for n, (combo, part) in enumerate(combos):
                if n >= 10:
                    break
                part = part.sort_values(key)
                x = part[key].astype(float) if numeric else part[key].astype(str)
                lbl = ", ".join(f"{k}={format_number(v)}" for k, v in zip(
                    others, combo if isinstance(combo, tuple) else (combo,), strict=True))
                ax.plot(x, part[col], marker="o", lw=1.2, label=lbl or algo)
            vals = table[key].dropna().astype(float) if numeric else None
            if vals is not None and (vals > 0).all() and vals.max() / vals.min() >= 20:
                ax.set_xscale("log")
            if numeric:
                _sci_axis(ax, "x")
            ax.set(xlabel=key, title=f"{group} datasets")
        axes[0].set_ylabel("SGM cue_nrmse (lower is better)")
        if others or len(axes[0].lines) > 1:
            axes[1].legend(loc="best")
        fig.suptitle(f"{algo}: score against {key} ({where})", fontsize=10)
        name = _save(fig, fig_dir / f"sweep_{safe_slug(algo)}_{safe_slug(key)}{suffix}.png",
                     formats)
        out.append((name, f"{algo}: SGM cue_nrmse against {key} ({where})"))
    return out


def format_number(v: Any) -> str:
    """A parameter value for a label: ``5.5e+07``, ``0.25``, ``True``, text as is."""
    if isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, float, np.number)):
        return str(v)
    return f"{float(v):.4g}"


#: Above this many points only the Pareto front's points carry a label.
LABEL_ALL_MAX = 30


def _pareto_figure(table: pd.DataFrame, algo: str, where: str, suffix: str, fig_dir: Path,
                   formats: tuple[str, ...] = ("png",)) -> tuple[str, str]:
    """The score against flap usage of one algorithm's points on one problem point."""
    fig = Figure(figsize=(8.0, 3.8))
    axes = fig.subplots(1, 2, sharey=True)
    y = table["sgm_cue_nrmse_all"].to_numpy(dtype=float)
    labels = [_point_label(str(v)) for v in table["variant"]]
    style = algorithm_style(algo)  # the algorithm's colour and marker, as everywhere
    for ax, col, xl in zip(axes, ("rate_peak_frac_mean", "limit_active_frac_mean"),
                           ("mean peak flap rate / limit", "mean fraction of samples "
                            "at a limit"), strict=True):
        x = table[col].to_numpy(dtype=float)
        ax.scatter(x, y, s=18, color="0.55", label="sweep points")
        finite = np.isfinite(x) & np.isfinite(y)
        idx = np.flatnonzero(finite)
        front = idx[pareto_front(x[finite], y[finite])]
        ax.step(x[front], y[front], where="post", color=style["color"], lw=1.4,
                label="Pareto front")
        ax.scatter(x[front], y[front], s=30, color=style["color"], marker=style["marker"],
                   zorder=3)
        shown = idx if len(idx) <= LABEL_ALL_MAX else front
        for i in shown:
            ax.annotate(labels[i], (x[i], y[i]), fontsize=6, xytext=(3, 3),
                        textcoords="offset points",
                        color=style["color"] if i in front else "0.3")
        ax.set(xlabel=xl)
        _sci_axis(ax, "x")
        ax.xaxis.set_major_locator(mpl.ticker.MaxNLocator(5))
    axes[0].set_ylabel("SGM cue_nrmse, all datasets")
    axes[0].legend(loc="best")
    fig.suptitle(f"{algo}: cue error against flap usage ({where})", fontsize=10)
    name = _save(fig, fig_dir / f"pareto_{safe_slug(algo)}{suffix}.png", formats)
    return name, (f"{algo}: Pareto front of the score against flap usage ({where}"
                  + ("" if len(idx) <= LABEL_ALL_MAX else "; front points labelled") + ")")


def _problem_point(part: pd.DataFrame) -> str:
    """The problem point of a group of sweep points, as ``key=value, ...``."""
    first = part.iloc[0]
    swept = [f"{c.removeprefix('problem.')}={format_number(first[c])}" for c in part.columns
             if c.startswith("problem.") and not pd.isna(first[c])]
    return ", ".join(swept) if swept else "the preset's problem"


def build_sweep_report(out: Path, formats: tuple[str, ...] = ("png",)) -> Path:
    """Write ``sweep_points.csv``, the sweep figures (PNG, and each of ``formats``) and
    ``sweep.md`` of a sweep directory.

    Raises
    ------
    ResultsError
        No ``sweep.json`` or no readable results.
    """
    out = Path(out)
    try:
        sweep = json.loads((out / "sweep.json").read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise ResultsError(f"{out / 'sweep.json'}: not a sweep description ({exc})") from None
    meta = read_meta(out)
    results = read_results(out, meta)
    table = point_table(results, meta, sweep)
    atomic_write(out / "sweep_points.csv",
                 lambda p: table.to_csv(p, index=False, float_format="%.6g"))
    fig_dir = out / "figures"
    fig_dir.mkdir(parents=True, exist_ok=True)
    figs: list[tuple[str, str]] = []
    with mpl.rc_context(_STYLE):  # type: ignore[arg-type]
        for algo, by_algo in table.groupby("algorithm", sort=True):
            n_problems = by_algo["problem_hash"].nunique()
            # one set of figures per problem point: a point of another plant is never
            # drawn beside (or on the front of) this one's
            for p_hash, part in by_algo.groupby("problem_hash", sort=True):
                where = _problem_point(part)
                suffix = f"__{str(p_hash)[:8]}" if n_problems > 1 else ""
                keys = [c for c in part.columns if c not in (
                    "algorithm", "variant", "problem_hash", "rows", "ok")
                    and not c.startswith(("sgm_", "rate_peak", "limit_active", "problem."))
                    and part[c].notna().any()]
                figs += _key_figures(part, str(algo), where, suffix, keys, fig_dir, formats)
                if len(part) >= 2:
                    figs.append(_pareto_figure(part, str(algo), where, suffix, fig_dir,
                                               formats))
    lines = [f"# Sweep: {len(table)} points", "",
             f"Source: `{sweep.get('source', '-')}`, preset {sweep.get('preset', '-')}, "
             f"{len(sweep.get('datasets', []))} datasets. Score: shifted geometric mean "
             f"(shift 0.01) of cue_nrmse; a failed row counts as {FAILURE_PENALTY:g} x "
             "the worst cue_nrmse of its dataset in the sweep.", ""]
    cols = [c for c in table.columns if c not in ("problem_hash",)]
    lines.append("| " + " | ".join(cols) + " |")
    lines.append("|" + "---|" * len(cols))
    for rec in table.sort_values("sgm_cue_nrmse_all").itertuples(index=False):
        cells = [f"{v:.4g}" if isinstance(v, float) else str(v) for v in rec]
        keep = [c for c, name in zip(cells, table.columns, strict=True) if name in cols]
        lines.append("| " + " | ".join(x.replace("|", "/") for x in keep) + " |")
    lines.append("")
    for name, caption in figs:
        lines += [f"## {caption}", "", f"![{caption}](figures/{name})", ""]
    text = "\n".join(lines)
    atomic_write(out / "sweep.md", lambda p: p.write_text(text, encoding="utf-8"))
    return out / "sweep.md"
