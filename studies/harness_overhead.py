"""Study of record: the harness's own cost, this tree against a parent commit, in one run.

For each preset (``default``, ``flight``, ``realtime``, ``four_flap``) and every built-in
dataset it measures, for ``none``, ``lqr`` and ``mpc_daqp``:

- **loop overhead per step** [us]: the wall time of the closed loop (from the call of
  ``run_closed_loop`` to the start of the column computation: the warm-up, the drive, the
  feedback and the bookkeeping included) minus the timed ``observe()`` + ``step()``
  calls, divided by the control steps (warm-up included);
- **scoring time per row** [s]: everything after the loop (the exact perception
  evaluation and the frame, every metric, the parquet time-series encoding).

Then the throughput a user scales with: rows/s of a sweep at ``--jobs 1`` and ``2``, and
trials/min of a 50-trial ``lqr`` tune on the default split.

Each side runs from its own import tree (``git archive`` of the commit, laid out as the
installed package), in child processes that alternate between the two sides, so both see
the same machine; the 1-minute load average is recorded with every block. The first-call
compile cost of the flap kernel is measured with an empty cache folder.

    python studies/harness_overhead.py --parent 29e5401 --out reports/studies/harness_overhead.md
    python studies/harness_overhead.py --parent 29e5401 --presets default --datasets 5  # quick
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
import tomllib
from pathlib import Path
from typing import Any

import numpy as np

REPO = Path(__file__).resolve().parents[1]
PRESETS = ("default", "flight", "realtime", "four_flap")
ALGORITHMS = ("none", "lqr", "mpc_daqp")


# ----------------------------------------------------------------------- import trees
def build_tree(ref: str, dest: Path) -> Path:
    """The package of commit ``ref`` (``WORKTREE``: the files as they are) laid out as
    installed (``tool.setuptools.package-dir`` of its pyproject), under ``dest``."""
    src = dest / "src"
    src.mkdir(parents=True)
    if ref == "WORKTREE":
        for name in ("pyproject.toml", "benchmark", "algorithms", "datasets"):
            p = REPO / name
            (shutil.copytree if p.is_dir() else shutil.copy2)(p, src / name)
    else:
        archive = subprocess.run(["git", "-C", str(REPO), "archive", ref], check=True,
                                 capture_output=True).stdout
        subprocess.run(["tar", "-x", "-C", str(src)], input=archive, check=True)
    cfg = tomllib.loads((src / "pyproject.toml").read_text())["tool"]["setuptools"]
    tree = dest / "tree"
    mapping = sorted(cfg["package-dir"].items(), key=lambda kv: kv[0].count("."))
    for package, folder in mapping:
        target = tree.joinpath(*package.split("."))
        shutil.copytree(src / folder, target, dirs_exist_ok=True,
                        ignore=shutil.ignore_patterns("__pycache__"))
    return tree


def _child(tree: Path, args: list[str], env: dict[str, str] | None = None) -> Any:
    """Run this script's worker mode from ``tree``; its JSON answer."""
    full = {**os.environ, "PYTHONPATH": str(tree), "PYTHONHASHSEED": "0",
            "MPLBACKEND": "Agg", **(env or {})}
    out = subprocess.run([sys.executable, __file__, "--worker", *args], env=full,
                         check=True, capture_output=True, text=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


# ----------------------------------------------------------------------- worker side
def worker_rows(preset: str, datasets: list[str],
                algorithms: tuple[str, ...] = ALGORITHMS) -> list[dict[str, Any]]:
    """Loop overhead and scoring time of every (dataset, algorithm) at ``preset``."""
    from cueing_bench.data.catalog import load_dataset
    from cueing_bench.model.problem import CueingProblem
    from cueing_bench.runs import tasks
    from cueing_bench.scoring.metrics import QUALITY_COLUMNS, score
    from cueing_bench.sim import loop
    from cueing_bench.sim.algorithm_registry import get_algorithm
    from cueing_bench.sim.per_channel import build_algorithm

    seen: dict[str, Any] = {}
    columns = loop._columns

    def timed_columns(*a: Any) -> Any:
        seen["t_columns"] = time.perf_counter_ns()
        seen["step_ns"] = int(np.sum(a[9]))
        seen["n_ctrl"] = int(np.size(a[9]))
        return columns(*a)

    loop._columns = timed_columns
    problem = CueingProblem.from_preset(preset)
    out = []
    warm = True
    for name in datasets:
        ds = load_dataset(name)
        for algo_name in algorithms:
            algo = build_algorithm(get_algorithm(algo_name), problem.design_view())
            for _ in range(2 if warm else 1):  # the first row warms imports and caches
                load = os.getloadavg()[0]
                t0 = time.perf_counter_ns()
                sim = loop.run_closed_loop(problem, algo, ds)
                t_loop_end = time.perf_counter_ns()
                metrics = score(sim.frame, problem.describe(), kind=ds.kind,
                                step_time_s=ds.step_time_s, step_time_ns=sim.step_time_ns)
                blob = tasks._encode_timeseries(sim.frame, "parquet")
                t_end = time.perf_counter_ns()
                warm = False
            overhead_ns = seen["t_columns"] - t0 - seen["step_ns"]
            quality = {k: repr(metrics.get(k)) for k in QUALITY_COLUMNS}
            quality.update(violations=sim.command_violation_count,
                           failures=sim.solver_failure_count)
            frame = sim.frame.drop(columns=["step_time_us"])
            samples = hashlib.sha256(frame.to_numpy(dtype=float).tobytes())
            samples.update(",".join(frame.columns).encode())
            out.append({
                "preset": preset, "dataset": name, "algorithm": algo_name,
                "n_ctrl": seen["n_ctrl"], "load": load,
                "loop_overhead_us_per_step": overhead_ns / seen["n_ctrl"] / 1e3,
                "algorithm_us_per_step": seen["step_ns"] / seen["n_ctrl"] / 1e3,
                "scoring_s": (t_end - seen["t_columns"]) / 1e9,
                "loop_end_to_columns_s": (t_loop_end - seen["t_columns"]) / 1e9,
                "quality_sha256": hashlib.sha256(json.dumps(quality, sort_keys=True)
                                                 .encode()).hexdigest(),
                "frame_sha256": samples.hexdigest(), "parquet_bytes": len(blob),
            })
    return out


def worker_compile() -> dict[str, float]:
    """First-call compile time of the flap kernel (empty cache), then a cached load."""
    t0 = time.perf_counter()
    try:
        from cueing_bench.model import flap_kernel
    except ImportError:  # the parent has no kernel
        return {"compile_s": 0.0, "import_s": time.perf_counter() - t0}
    t_import = time.perf_counter() - t0
    return {"compile_s": flap_kernel.ensure_compiled(), "import_s": t_import}


def worker_cli(args: list[str], workdir: str) -> dict[str, float]:
    """Wall time of one ``cuebench`` command [s] (its output discarded)."""
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "cueing_bench", *args], cwd=workdir, check=True,
                   capture_output=True)
    return {"wall_s": time.perf_counter() - t0, "load": os.getloadavg()[0]}


SWEEP = """out = "{out}"
datasets = ["thesis_step", "sine_2hz", "jsbsim_c172_elevator_doublet", "step_8mps2"]
jobs = {jobs}
timeseries = "parquet"

[[sweep]]
algorithm = "lqr"
grid = {{ Q = [5.5e5, 1.7e6, 5.5e6], r1 = [1.25e3, 1.25e4] }}

[[sweep]]
algorithm = "classical"
grid = {{ omega_radps = [4.0, 8.0, 16.0] }}
"""
SWEEP_ROWS = 4 * (6 + 3)

TUNE = """out = "{out}"
preset = "default"
algorithms = ["lqr"]
trials = 50
seed = 1
timeseries = "none"
jobs = 2
"""


# ----------------------------------------------------------------------- driver side
def _median(xs: list[float]) -> float:
    return float(np.median(xs)) if xs else float("nan")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--parent", default="HEAD~1", help="the commit to compare against")
    ap.add_argument("--result", default="WORKTREE", help="the commit measured (default: "
                    "the working tree)")
    ap.add_argument("--presets", default=",".join(PRESETS),
                    help="comma-separated; 'none' measures only the throughput")
    ap.add_argument("--datasets", default="all", help="all, or the first N built-ins")
    ap.add_argument("--repeats", type=int, default=1)
    ap.add_argument("--no-throughput", action="store_true", help="skip the sweep and tune")
    ap.add_argument("--algorithms", default=",".join(ALGORITHMS),
                    help="comma-separated (identity checks of other algorithms)")
    ap.add_argument("--out", default=None, help="Markdown report (default: stdout); the "
                    "measurements go to the same name with .json, after every block")
    ap.add_argument("--from-log", default=None, metavar="JSON",
                    help="write the report of an earlier (or interrupted) run's log "
                    "(several: comma-separated, merged)")
    if len(sys.argv) > 2 and sys.argv[1] == "--worker":  # a child (its args are its own)
        mode, *rest = sys.argv[2:]
        if mode == "rows":
            algos = tuple(rest[2].split(",")) if len(rest) > 2 else ALGORITHMS
            print(json.dumps(worker_rows(rest[0], rest[1].split(","), algos)))
        elif mode == "compile":
            print(json.dumps(worker_compile()))
        elif mode == "cli":
            print(json.dumps(worker_cli(rest[1:], rest[0])))
        return 0
    ns = ap.parse_args()

    sys.path.insert(0, str(REPO))
    from cueing_bench.data.catalog import builtin_datasets

    names = [getattr(d, "name", d) for d in builtin_datasets()]
    if ns.datasets != "all":
        names = names[:int(ns.datasets)]
    presets = [p for p in ns.presets.split(",") if p and p != "none"]  # none: throughput
    log_path = Path(ns.out).with_suffix(".json") if ns.out else None
    if ns.from_log:  # one log, or several (comma-separated) merged
        parts = [json.loads(Path(f).read_text()) for f in ns.from_log.split(",")]
        log = {"rows": [r for p in parts for r in p["rows"]],
               "sweep": [r for p in parts for r in p["sweep"]],
               "tune": [r for p in parts for r in p["tune"]],
               "compile": next((p["compile"] for p in parts if p["compile"]), {}),
               "started": parts[0].get("started", "?")}
        presets = [p for p in presets if any(r["preset"] == p for r in log["rows"])]
        text = report(log, ns, names, presets, log.get("started", "?"))
        (Path(ns.out).write_text(text) if ns.out else print(text))
        return 0
    tmp = Path(tempfile.mkdtemp(prefix="harness_overhead_"))
    sides = {"parent": build_tree(ns.parent, tmp / "parent"),
             "result": build_tree(ns.result, tmp / "result")}
    started = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())
    log: dict[str, Any] = {"rows": [], "compile": {}, "sweep": [], "tune": [],
                           "started": started}

    def save() -> None:
        if log_path is not None:
            log_path.write_text(json.dumps(log, separators=(",", ":")))

    for side, tree in sides.items():
        log["compile"][side] = _child(tree, ["compile"],
                                      {"CUEBENCH_CACHE_DIR": str(tmp / f"cache_{side}")})
    for rep in range(ns.repeats):
        order = list(sides) if rep % 2 == 0 else list(sides)[::-1]
        for preset in presets:
            for side in order:
                t0 = time.perf_counter()
                rows = _child(sides[side], ["rows", preset, ",".join(names), ns.algorithms],
                              {"CUEBENCH_CACHE_DIR": str(tmp / f"cache_{side}")})
                for r in rows:
                    r.update(side=side, repeat=rep)
                log["rows"] += rows
                print(f"[{rep}] {preset} {side}: {len(rows)} rows in "
                      f"{time.perf_counter() - t0:.0f} s", file=sys.stderr)
                save()
        if ns.no_throughput:
            continue
        for side in order:
            env = {"CUEBENCH_CACHE_DIR": str(tmp / f"cache_{side}")}
            for jobs in (1, 2):
                d = tmp / f"sweep_{side}_{rep}_{jobs}"
                d.mkdir()
                (d / "sweep.toml").write_text(SWEEP.format(out=d / "out", jobs=jobs))
                r = _child(sides[side], ["cli", str(d), "sweep", "sweep.toml", "--quiet"], env)
                log["sweep"].append({"side": side, "jobs": jobs, "repeat": rep, **r,
                                     "rows_per_s": SWEEP_ROWS / r["wall_s"]})
                print(f"[{rep}] sweep {side} jobs={jobs}: {r['wall_s']:.0f} s",
                      file=sys.stderr)
            d = tmp / f"tune_{side}_{rep}"
            d.mkdir()
            (d / "tune.toml").write_text(TUNE.format(out=d / "out"))
            r = _child(sides[side], ["cli", str(d), "tune", "tune.toml", "--quiet"], env)
            log["tune"].append({"side": side, "repeat": rep, **r,
                                "trials_per_min": 50 / (r["wall_s"] / 60)})
            print(f"[{rep}] tune {side}: {r['wall_s']:.0f} s", file=sys.stderr)
            save()
    save()
    text = report(log, ns, names, presets, started)
    (Path(ns.out).write_text(text) if ns.out else print(text))
    return 0


def report(log: dict[str, Any], ns: argparse.Namespace, names: list[str],
           presets: list[str], started: str) -> str:
    """The Markdown tables of the study."""
    rows = log["rows"]
    lines = [
        "# Harness overhead: loop overhead per step and scoring time per row", "",
        f"Measured {started} by `python studies/harness_overhead.py --parent {ns.parent} "
        f"--result {ns.result} --presets {ns.presets} --datasets {ns.datasets} "
        f"--repeats {ns.repeats}"
        + (f" --algorithms {ns.algorithms}" if ns.algorithms != ",".join(ALGORITHMS) else "")
        + f"` on {os.cpu_count()} cores; "
        f"{len(names)} built-in datasets; medians over datasets and repeats; child "
        "processes alternate between the two sides.", "",
        "Loop overhead per step: closed-loop wall time up to the column computation minus "
        "the timed `observe()` + `step()`, per control step (warm-up included). Scoring "
        "time per row: the columns (exact perception), the frame, every metric and the "
        "parquet encoding.", "",
        "| preset | algorithm | loop overhead parent [us/step] | result [us/step] | "
        "ratio | scoring parent [s/row] | result [s/row] | ratio | load (1 min) |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for preset in presets:
        for algo in ns.algorithms.split(","):
            sel = {s: [r for r in rows if r["preset"] == preset and r["algorithm"] == algo
                       and r["side"] == s] for s in ("parent", "result")}
            ov = {s: _median([r["loop_overhead_us_per_step"] for r in v])
                  for s, v in sel.items()}
            sc = {s: _median([r["scoring_s"] for r in v]) for s, v in sel.items()}
            load = _median([r["load"] for v in sel.values() for r in v])
            lines.append(f"| {preset} | {algo} | {ov['parent']:.2f} | {ov['result']:.2f} | "
                         f"{ov['result'] / ov['parent']:.3f} | {sc['parent']:.3f} | "
                         f"{sc['result']:.3f} | {sc['result'] / sc['parent']:.3f} | "
                         f"{load:.2f} |")
    lines += ["", "Per preset over the algorithms (every row a sample):", "",
              "| preset | loop overhead ratio (median of per-row ratios) | p90 of the "
              "per-row ratios | scoring ratio (median) | p90 |", "|---|---|---|---|---|"]
    for preset in presets:
        ratios, sratios = [], []
        for algo in ns.algorithms.split(","):
            for name in names:
                pair = {r["side"]: r for r in rows if r["preset"] == preset
                        and r["algorithm"] == algo and r["dataset"] == name
                        and r["repeat"] == 0}
                if len(pair) == 2:
                    ratios.append(pair["result"]["loop_overhead_us_per_step"]
                                  / pair["parent"]["loop_overhead_us_per_step"])
                    sratios.append(pair["result"]["scoring_s"] / pair["parent"]["scoring_s"])
        if ratios:
            lines.append(f"| {preset} | {_median(ratios):.3f} | "
                         f"{float(np.percentile(ratios, 90)):.3f} | {_median(sratios):.3f} | "
                         f"{float(np.percentile(sratios, 90)):.3f} |")
    pairs: dict[tuple[str, ...], dict[str, dict[str, Any]]] = {}
    for r in rows:
        pairs.setdefault((r["preset"], r["dataset"], r["algorithm"], str(r["repeat"])),
                         {})[r["side"]] = r
    both = [p for p in pairs.values() if len(p) == 2]
    q_diff = [p for p in both if p["parent"]["quality_sha256"] != p["result"]["quality_sha256"]]
    f_diff = [p for p in both if p["parent"]["frame_sha256"] != p["result"]["frame_sha256"]]
    lines += ["", f"**Identity**: of {len(both)} rows computed by both sides, "
              f"{len(q_diff)} differ in a quality column (every column of `QUALITY_COLUMNS`, "
              "the violation and solver-failure counts, compared as `repr`) and "
              f"{len(f_diff)} in a time-series sample (every column but `step_time_us`, "
              "bit for bit)."]
    lines += [f"- differs: {p['result']['preset']} {p['result']['dataset']} "
              f"{p['result']['algorithm']}" for p in (q_diff + f_diff)[:20]]
    comp = log["compile"]
    if "result" not in comp:
        return "\n".join(lines) + "\n"
    lines += ["", "First call of the flap kernel with an empty cache (the one-time compile, "
              "then cached in the user's cache folder): "
              f"{comp['result']['compile_s']:.1f} s (result); the parent has no kernel.", ""]
    if log["sweep"] and log["tune"]:
        lines += ["| throughput | parent | result | ratio | load |", "|---|---|---|---|---|"]
        for jobs in (1, 2):
            v = {s: _median([r["rows_per_s"] for r in log["sweep"] if r["side"] == s
                             and r["jobs"] == jobs]) for s in ("parent", "result")}
            load = _median([r["load"] for r in log["sweep"] if r["jobs"] == jobs])
            lines.append(f"| sweep rows/s, --jobs {jobs} ({SWEEP_ROWS} rows) | "
                         f"{v['parent']:.2f} | {v['result']:.2f} | "
                         f"{v['result'] / v['parent']:.2f} | {load:.2f} |")
        t = {s: _median([r["trials_per_min"] for r in log["tune"] if r["side"] == s])
             for s in ("parent", "result")}
        w = {s: _median([r["wall_s"] for r in log["tune"] if r["side"] == s])
             for s in ("parent", "result")}
        lines.append(f"| tune trials/min (lqr, 50 trials, default split, 2 jobs; wall "
                     f"{w['parent']:.0f} s vs {w['result']:.0f} s) | {t['parent']:.2f} | "
                     f"{t['result']:.2f} | {t['result'] / t['parent']:.2f} | "
                     f"{_median([r['load'] for r in log['tune']]):.2f} |")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    raise SystemExit(main())
