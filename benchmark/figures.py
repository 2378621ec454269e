"""Figures of a results directory (matplotlib, Agg, PNG readable in print).

Everything is drawn from files (``results.csv``, ``results.meta.json``,
``timeseries/*``), never from live objects, so ``cuebench report DIR`` redraws the same
figures. Per dataset: vehicle vs seat sensed pressure (thesis Fig. 3.2), sensed error
(Fig. 3.4), flap angle and rate with their limits shaded (Fig. 3.3), and the flap response
to the demand (step: Fig. 3.5, trajectory: Fig. 3.6). Per run: a heat map of
``sensed_nrmse``, the per-step compute time against the control-period deadline, and the
Bode plot of the LQR filter from its stored design.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import scipy.signal

from benchmark.results import safe_slug, timeseries_file

__all__ = ["draw_all", "timeseries_path"]

_MAX_POINTS = 3000
plt.rcParams.update({"figure.dpi": 110, "axes.grid": True, "grid.alpha": 0.3,
                     "font.size": 9, "legend.fontsize": 8, "axes.titlesize": 10})


def timeseries_path(out: Path, dataset: str, algorithm: str, variant: str = "default",
                    problem_hash: str = "") -> Path | None:
    """The time-series file of a row, if it was written."""
    for ext in ("parquet", "csv"):
        p = timeseries_file(out, dataset, algorithm, ext, variant=variant,
                            problem_hash=problem_hash)
        if p.exists():
            return p
    return None


def _read_ts(path: Path) -> pd.DataFrame:
    return pd.read_parquet(path) if path.suffix == ".parquet" else pd.read_csv(path)


def _thin(df: pd.DataFrame) -> pd.DataFrame:
    step = max(1, len(df) // _MAX_POINTS)
    return df.iloc[::step]


def _save(fig: Any, path: Path) -> str:
    fig.tight_layout()
    fig.savefig(path, pil_kwargs={"compress_level": 3})
    plt.close(fig)
    return path.name


def _dataset_figures(out: Path, fig_dir: Path, dataset: str, rows: pd.DataFrame,
                     meta: dict[str, Any], p_hash: str, suffix: str) -> list[tuple[str, str]]:
    series = {}
    for rec in rows.itertuples():
        p = timeseries_path(out, dataset, str(rec.algorithm), str(rec.variant), p_hash)
        if p is not None:
            series[str(rec.label)] = _thin(_read_ts(p))
    if not series:
        return []
    algorithms = list(series)
    dataset_file = safe_slug(dataset) + suffix
    prob = meta.get("problems", {}).get(p_hash, {})
    theta_max = prob.get("theta_max_rad", 16.5 * math.pi / 180)
    rate_max = prob.get("rate_max_radps", math.nan)
    kind = meta.get("datasets", {}).get(dataset, {}).get("kind", "trajectory")
    figs = []
    colors = {a: f"C{i}" for i, a in enumerate(algorithms)}
    first = next(iter(series.values()))

    fig, ax = plt.subplots(figsize=(7.5, 3.4))
    ax.plot(first["t_s"], first["sensed_vehicle"], "k", lw=1.6, label="vehicle (target)")
    for algo, df in series.items():
        ax.plot(df["t_s"], df["sensed_seat"], color=colors[algo], lw=1.0, label=algo)
    ax.set(xlabel="time [s]", ylabel="sensed pressure [model units]",
           title=f"{dataset}: sensed pressure, vehicle vs seat")
    ax.legend(ncol=3, loc="best")
    figs.append((_save(fig, fig_dir / f"sensed_{dataset_file}.png"),
                 f"{dataset}: vehicle vs seat sensed pressure"))

    fig, ax = plt.subplots(figsize=(7.5, 3.0))
    for algo, df in series.items():
        ax.plot(df["t_s"], df["sensed_error"], color=colors[algo], lw=1.0, label=algo)
    ax.set(xlabel="time [s]", ylabel="sensed error e = y_s - y_a",
           title=f"{dataset}: sensed pressure error")
    ax.legend(ncol=3, loc="best")
    figs.append((_save(fig, fig_dir / f"error_{dataset_file}.png"), f"{dataset}: sensed error"))

    fig, (a1, a2) = plt.subplots(2, 1, figsize=(7.5, 4.6), sharex=True)
    for algo, df in series.items():
        a1.plot(df["t_s"], np.degrees(df["theta_rad"]), color=colors[algo], lw=1.0, label=algo)
        a2.plot(df["t_s"], df["theta_dot_radps"], color=colors[algo], lw=0.9)
    a1.axhspan(np.degrees(theta_max), np.degrees(theta_max) * 1.15, color="red", alpha=0.12,
               label="angle limit")
    a1.axhspan(-np.degrees(theta_max) * 0.1, 0.0, color="red", alpha=0.12)
    a1.set(ylabel="flap angle [deg]", title=f"{dataset}: flap angle and rate with limits")
    if math.isfinite(rate_max):
        a2.axhspan(rate_max, rate_max * 1.2, color="red", alpha=0.12, label="rate limit")
        a2.axhspan(-rate_max * 1.2, -rate_max, color="red", alpha=0.12)
    a2.set(xlabel="time [s]", ylabel="flap rate [rad/s]")
    a1.legend(ncol=3, loc="best")
    figs.append((_save(fig, fig_dir / f"flap_{dataset_file}.png"),
                 f"{dataset}: flap angle and rate (limits shaded)"))

    fig, (a1, a2) = plt.subplots(2, 1, figsize=(7.5, 4.4), sharex=True)
    a1.plot(first["t_s"], first["demand_mps2"], "k", lw=1.2)
    a1.set(ylabel="heave demand [m/s^2]",
           title=f"{dataset}: {'step' if kind == 'step' else 'trajectory'} response")
    for algo, df in series.items():
        a2.plot(df["t_s"], np.degrees(df["theta_rad"]), color=colors[algo], lw=1.0, label=algo)
    a2.set(xlabel="time [s]", ylabel="flap angle [deg]")
    a2.legend(ncol=3, loc="best")
    figs.append((_save(fig, fig_dir / f"response_{dataset_file}.png"),
                 f"{dataset}: flap {'step' if kind == 'step' else 'trajectory'} response"))
    return figs


def _heatmap(results: pd.DataFrame, fig_dir: Path) -> tuple[str, str]:
    table = results.pivot_table(index="dataset", columns="label", values="sensed_nrmse",
                                aggfunc="first")
    fig, ax = plt.subplots(figsize=(1.2 + 1.0 * table.shape[1], 1.0 + 0.32 * table.shape[0]))
    data = np.log10(table.to_numpy(dtype=float) + 1e-6)
    im = ax.imshow(data, cmap="viridis_r", aspect="auto")
    ax.set_xticks(range(table.shape[1]), table.columns, rotation=30, ha="right")
    ax.set_yticks(range(table.shape[0]), table.index)
    for i in range(table.shape[0]):
        for j in range(table.shape[1]):
            v: Any = table.iat[i, j]
            ax.text(j, i, "-" if pd.isna(v) else f"{float(v):.3g}", ha="center", va="center",
                    fontsize=7, color="w" if not pd.isna(v) and data[i, j] > np.nanmean(data)
                    else "k")
    fig.colorbar(im, ax=ax, label="log10 sensed_nrmse")
    ax.set_title("sensed_nrmse per algorithm and dataset (lower is better)")
    return _save(fig, fig_dir / "heatmap_sensed_nrmse.png"), "sensed_nrmse heat map"


def _step_times(out: Path, results: pd.DataFrame, fig_dir: Path, dt_s: float
                ) -> tuple[str, str] | None:
    per_algo: dict[str, list[np.ndarray]] = {}
    for rec in results.itertuples():
        p = timeseries_path(out, str(rec.dataset), str(rec.algorithm), str(rec.variant),
                            str(rec.problem_hash))
        if p is None:
            continue
        st = _read_ts(p)["step_time_us"].to_numpy()
        per_algo.setdefault(str(rec.label), []).append(st[np.isfinite(st)])
    if not per_algo:
        return None
    names = sorted(per_algo)
    data = [np.concatenate(per_algo[n]) for n in names]
    fig, ax = plt.subplots(figsize=(7.5, 3.4))
    ax.boxplot(data, whis=(1, 99), showfliers=False)
    ax.set_xticks(range(1, len(names) + 1), names, rotation=20)
    ax.set_yscale("log")
    ax.axhline(dt_s * 1e6, color="red", ls="--", label=f"deadline dt = {dt_s * 1e3:g} ms")
    ax.set(ylabel="step() wall time [us]",
           title="per-step compute time (box: quartiles, whiskers: 1-99 %)")
    ax.legend()
    return _save(fig, fig_dir / "step_time.png"), "per-step compute time vs deadline"


def _bode(meta: dict[str, Any], fig_dir: Path) -> tuple[str, str] | None:
    entry = meta.get("algorithms", {}).get("lqr", {}).get("problems", {})
    designs = [(p[:8], v["design"]) for p, v in entry.items() if v.get("design", {}).get("num")]
    if not designs:
        return None
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(7.5, 4.6), sharex=True)
    w = np.logspace(-2, 3, 600)
    for preset, d in designs:
        _, h = scipy.signal.freqs(d["num"], d["den"], worN=w)
        a1.semilogx(w / (2 * np.pi), 20 * np.log10(np.abs(h)), label=f"lqr ({preset})")
        a2.semilogx(w / (2 * np.pi), np.degrees(np.unwrap(np.angle(h))))
    a1.set(ylabel="|theta/u_a| [dB rad/(m/s^2)]", title="LQR washout filter (from the stored "
           "design)")
    a2.set(xlabel="frequency [Hz]", ylabel="phase [deg]")
    a1.legend()
    return _save(fig, fig_dir / "bode_lqr.png"), "Bode plot of the LQR filter"


def draw_all(out: Path, results: pd.DataFrame, meta: dict[str, Any]) -> dict[str, Any]:
    """Draw every figure into ``out/figures``; returns ``{"run": [...], "datasets": {...},
    "timeseries": bool}`` with ``(file name, caption)`` pairs. Without time series (a
    ``--timeseries none`` run) only the heat map and the Bode plot are drawn."""
    fig_dir = Path(out) / "figures"
    fig_dir.mkdir(parents=True, exist_ok=True)
    for old in fig_dir.glob("*.png"):
        old.unlink()
    run_figs = [_heatmap(results, fig_dir)]
    ts_dir = Path(out) / "timeseries"
    has_ts = ts_dir.exists() and any(ts_dir.iterdir())
    if not has_ts:
        bode = _bode(meta, fig_dir)
        return {"run": run_figs + ([bode] if bode else []), "datasets": {},
                "timeseries": False}
    problems = sorted(results["problem_hash"].unique())
    dt_s = float(meta.get("problems", {}).get(problems[0], {}).get("dt_s", 0.01))
    st = _step_times(out, results, fig_dir, dt_s)
    if st:
        run_figs.append(st)
    bode = _bode(meta, fig_dir)
    if bode:
        run_figs.append(bode)
    per_ds: dict[str, list[tuple[str, str]]] = {}
    for p_hash in problems:
        in_problem = results[results["problem_hash"] == p_hash]
        suffix = f"__{p_hash[:8]}" if len(problems) > 1 else ""
        for ds in sorted(in_problem["dataset"].unique()):
            rows = in_problem[in_problem["dataset"] == ds].sort_values("label")
            figs = _dataset_figures(out, fig_dir, ds, rows, meta, p_hash, suffix)
            if figs:
                title = ds if len(problems) == 1 else f"{ds} (problem {p_hash[:8]})"
                per_ds[title] = figs
    return {"run": run_figs, "datasets": per_ds, "timeseries": True}
