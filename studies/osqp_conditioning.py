#!/usr/bin/env python3
"""Where mpc_osqp's ADMM iterations go (issue 15, item 4): the measurements behind the cause.

On every built-in dataset at ``default`` (100 Hz, N = 50, mpc_osqp's defaults):

1. mpc_osqp's own closed loop, every step's QP captured (its initial state gives ``q, l,
   u``) with the iterations OSQP took;
2. every captured QP solved exactly by DAQP: primal ``z*``, duals ``y*`` (OSQP's sign
   convention: > 0 on an active upper bound) and so its active set;
3. per step, the rows whose activity (lower / inactive / upper) differs from the
   previous step's exact answer shifted one block (what the warm start assumes): the
   Spearman rank correlation of that count with OSQP's iterations
   (``scipy.stats.spearmanr``) and the iterations on steps with and without a change;
4. on the hard steps (at least ``--hard-iter`` iterations in the loop; at most
   ``--hard`` of them per dataset, evenly spread), a fresh OSQP with mpc_osqp's settings
   warm-started from (a) the previous step's exact answer shifted one block (the default
   warm start at its best), (b) this QP's own exact primal and dual, (c) shifted primal
   with the exact dual, (d) the exact primal with the shifted dual, (e) zeros; and (f)
   adaptive rho off, each fixed rho of 1e-3 .. 1e3 from (a): the fewest iterations;
   (g) eps 1e-3 with OSQP's solution polishing from (a): iterations and whether the
   first move is within 1e-6 of the exact one (relative to the rate limit);
5. the condition number of the active rows in the Hessian's metric, ``A_act H^-1
   A_act'`` (the matrix ADMM's dual iteration works on), on hard and other steps.

Writes ``reports/studies/osqp_conditioning.md``.

Usage::

    python studies/osqp_conditioning.py            # every built-in dataset, minutes
    python studies/osqp_conditioning.py --datasets sine_5hz,step_10mps2
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

import daqp
import numpy as np
import osqp
from scipy.stats import spearmanr

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "studies"))

from cueing_bench import CueingProblem, load_dataset, simulate  # noqa: E402
from cueing_bench.algorithms.mpc_osqp import MPCOsqp, shifted_warm_start  # noqa: E402
from cueing_bench.data.catalog import builtin_datasets  # noqa: E402
from cueing_bench.results.provenance import machine_info, package_versions  # noqa: E402
from mpc_step import _Capture, _vectors, dense_qp, first_move_error  # noqa: E402

COMMAND = "python studies/osqp_conditioning.py"
RHOS = np.logspace(-3, 3, 13)
ACTIVE_TOL = 1e-9


def _fresh_result(mm: Any, settings: dict[str, Any], q: np.ndarray, lo: np.ndarray,
                  up: np.ndarray, x: np.ndarray, y: np.ndarray, **over: Any) -> Any:
    """A fresh OSQP's result on one QP from the warm start ``(x, y)``."""
    s = osqp.OSQP()
    s.setup(P=mm.P, q=q, A=mm.A, l=lo, u=up, warm_starting=True, verbose=False,
            **{**settings, **over})
    s.warm_start(x=x, y=y)
    return s.solve()


def _fresh(mm: Any, settings: dict[str, Any], q: np.ndarray, lo: np.ndarray,
           up: np.ndarray, x: np.ndarray, y: np.ndarray, **over: Any) -> tuple[int, bool]:
    """Iterations and success of a fresh OSQP on one QP from the warm start ``(x, y)``."""
    res = _fresh_result(mm, settings, q, lo, up, x, y, **over)
    return int(res.info.iter), res.info.status_val == int(osqp.SolverStatus.OSQP_SOLVED)


def _activity(y: np.ndarray) -> np.ndarray:
    return np.where(y > ACTIVE_TOL, 1, np.where(y < -ACTIVE_TOL, -1, 0))


def measure(problem: CueingProblem, name: str, n_hard: int, hard_iter: int) -> dict[str, Any]:
    """Every measurement of the module docstring on one dataset."""
    algo = MPCOsqp(problem)
    cap = _Capture(algo)
    simulate(problem, algo, load_dataset(name))
    mm = algo.mpc
    settings = dict(algo.backend._settings)  # type: ignore[attr-defined]
    H, A = dense_qp(mm)
    Hinv = np.linalg.inv(H)
    m = A.shape[0]
    row_kept = (mm.successor_row >= 0).astype(float)
    iters = np.asarray(cap.iterations)
    K = len(cap.x0)
    zs: list[np.ndarray | None] = []
    ys: list[np.ndarray | None] = []
    vecs = []
    stationarity = 0.0
    for x0 in cap.x0:
        q, lo, up = _vectors(mm, x0)
        vecs.append((q, lo, up))
        z, _, flag, info = daqp.solve(H, q, A, up.copy(), lo.copy(), np.zeros(m, dtype=np.int32))
        if flag not in (1, 2):
            zs.append(None)
            ys.append(None)
            continue
        y = np.asarray(info["lam"], dtype=float)
        stationarity = max(stationarity, float(np.max(np.abs(H @ z + q + A.T @ y))))
        zs.append(np.asarray(z, dtype=float))
        ys.append(y)

    def shifted(k: int) -> tuple[np.ndarray, np.ndarray] | None:
        zp, yp = zs[k - 1], ys[k - 1]
        if zp is None or yp is None:
            return None
        xs, ys_ = np.empty_like(zp), np.empty_like(yp)
        shifted_warm_start(mm, zp, yp, xs, ys_, row_kept)  # mpc_osqp's own warm start
        return xs, ys_

    changes = np.full(K, -1)
    for k in range(1, K):
        sh = shifted(k)
        if sh is None or ys[k] is None:
            continue
        changes[k] = int(np.sum(_activity(ys[k]) != _activity(sh[1])))  # type: ignore[arg-type]
    ok = changes >= 0
    if np.ptp(changes[ok]) > 0 and np.ptp(iters[ok]) > 0:
        rho_s, p_s = spearmanr(iters[ok], changes[ok])
    else:  # no active-set change (or constant iterations): no rank correlation
        rho_s, p_s = np.nan, np.nan
    hard_all = [k for k in np.flatnonzero(iters >= hard_iter)
                if k > 0 and changes[k] >= 0]
    pick = (np.unique(np.linspace(0, len(hard_all) - 1, n_hard).round().astype(int))
            if hard_all else np.zeros(0, dtype=int))
    hard = [hard_all[i] for i in pick]
    cols: dict[str, list[float]] = {c: [] for c in
                                    ("shifted", "exact", "exact_dual", "exact_primal",
                                     "cold", "best_rho", "best_rho_value", "polish",
                                     "polish_exact", "us_per_iter")}
    rate = problem.plant.limits.rate_max_radps
    for k in hard:
        q, lo, up = vecs[k]
        z, y = zs[k], ys[k]
        sh = shifted(k)
        assert z is not None and y is not None and sh is not None
        zsh, ysh = sh
        res_a = _fresh_result(mm, settings, q, lo, up, zsh, ysh)
        cols["shifted"].append(int(res_a.info.iter))
        cols["us_per_iter"].append(1e6 * res_a.info.solve_time / max(res_a.info.iter, 1))
        cols["exact"].append(_fresh(mm, settings, q, lo, up, z, y)[0])
        cols["exact_dual"].append(_fresh(mm, settings, q, lo, up, zsh, y)[0])
        cols["exact_primal"].append(_fresh(mm, settings, q, lo, up, z, ysh)[0])
        cols["cold"].append(_fresh(mm, settings, q, lo, up, np.zeros_like(z),
                                   np.zeros_like(y))[0])
        best, best_rho = np.inf, np.nan
        for rho in RHOS:
            it, solved = _fresh(mm, settings, q, lo, up, zsh, ysh, rho=float(rho),
                                adaptive_rho=False)
            if solved and it < best:
                best, best_rho = it, float(rho)
        cols["best_rho"].append(best)
        cols["best_rho_value"].append(best_rho)
        pol = _fresh_result(mm, settings, q, lo, up, zsh, ysh, eps_abs=1e-3, eps_rel=1e-3,
                            polishing=True, polish_refine_iter=3)
        cols["polish"].append(int(pol.info.iter))
        cols["polish_exact"].append(float(first_move_error(mm, pol.x, z, rate) <= 1e-6))

    def cond(ks: list[int]) -> float:
        vals = []
        for k in ks:
            y = ys[k]
            if y is None:
                continue
            act = np.flatnonzero(np.abs(y) > ACTIVE_TOL)
            if act.size:
                Aa = A[act]
                vals.append(float(np.linalg.cond(Aa @ Hinv @ Aa.T)))
        return float(np.median(vals)) if vals else float("nan")

    easy = [k for k in np.flatnonzero(iters < hard_iter) if k > 0]
    easy = [easy[i] for i in np.unique(np.linspace(0, len(easy) - 1, 200).round().astype(int))
            ] if easy else []
    return {
        "steps": K, "n_hard": len(hard_all), "hard": hard, "spearman": float(rho_s),
        "spearman_p": float(p_s), "stationarity": stationarity,
        "iter_nochange": float(np.median(iters[ok & (changes == 0)]))
        if np.any(ok & (changes == 0)) else float("nan"),
        "iter_change": float(np.median(iters[ok & (changes > 0)]))
        if np.any(ok & (changes > 0)) else float("nan"),
        "frac_change": float(np.mean(changes[ok] > 0)),
        "hard_with_change": float(np.mean([changes[k] > 0 for k in hard_all]))
        if hard_all else float("nan"),
        "loop_hard": [float(iters[k]) for k in hard],
        "cols": cols, "cond_hard": cond(hard), "cond_easy": cond(easy),
        "iter_p99": float(np.percentile(iters, 99)),
    }


def _med(v: list[float]) -> str:
    a = np.asarray(v, dtype=float)
    if a.size == 0:
        return ""
    return f"{np.median(a):.0f}"


def _corr(rho: float, p: float) -> str:
    return "n/a (no change)" if np.isnan(rho) else f"{rho:.2f} (p {p:.0e})"


def _fmt(v: float) -> str:
    return "-" if np.isnan(v) else f"{v:.0f}"


def _sci(v: float) -> str:
    return "-" if np.isnan(v) else f"{v:.1e}"


def _share(v: list[float]) -> str:
    return f"{np.mean(v):.2f}" if v else ""


def write_report(res: dict[str, dict[str, Any]], args: argparse.Namespace, wall_s: float) -> str:
    mi = machine_info()
    pv = package_versions()
    L = ["# Where mpc_osqp's iterations go (issue 15, item 4)", "",
         f"Rerun with: `{COMMAND}" + (f" --datasets {args.datasets}" if args.datasets else "")
         + f"` ({wall_s / 60:.0f} min here).", "",
         f"Measured on {mi.get('cpu', '?')}, Python {mi.get('python', '?')}, "
         f"{time.strftime('%Y-%m-%dT%H:%M:%S%z')}; osqp {pv.get('osqp')}, daqp "
         f"{pv.get('daqp')}.", "",
         f"`default` preset, mpc_osqp's defaults (condensed QP, contact variables, eps 1e-6, "
         f"adaptive rho, warm start from the shifted plan). *Changes*: rows whose activity "
         f"(lower / inactive / upper bound, from DAQP's exact duals) differs from the "
         f"previous step's exact answer shifted one block. *Hard* steps: at least "
         f"{args.hard_iter} iterations in the loop; the warm-start columns re-solve up to "
         f"{args.hard} of them per dataset with a fresh OSQP (medians of the iterations): "
         f"(a) shifted exact answer of the previous step, (b) this QP's exact primal and "
         f"dual, (c) shifted primal + exact dual, (d) exact primal + shifted dual, (e) zeros,"
         f" (f) adaptive rho off, the best fixed rho of 1e-3..1e3 from (a), (g) eps 1e-3 with "
         f"solution polishing from (a): iterations, and the share whose first move is "
         f"within 1e-6 of the exact one (relative to the rate limit). *cond*: median "
         f"condition number of `A_act H^-1 A_act'` over the active rows.", "",
         "| dataset | steps | hard steps | hard steps with a change | Spearman "
         "(iterations, changes) | iterations: no change / change | loop | (a) shifted | "
         "(b) exact | (c) exact dual | (d) exact primal | (e) cold | (f) best fixed rho | "
         "(g) polished: iterations, exact share | cond hard / other |",
         "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for name, r in res.items():
        c = r["cols"]
        if not r["hard"]:
            L.append(f"| {name} | {r['steps']} | 0 | - | {_corr(r['spearman'], r['spearman_p'])}"
                     f" | {r['iter_nochange']:.0f} / {_fmt(r['iter_change'])} |"
                     + " - |" * 9)
            continue
        L.append(
            f"| {name} | {r['steps']} | {r['n_hard']} | {_fmt(100 * r['hard_with_change'])} % | "
            f"{_corr(r['spearman'], r['spearman_p'])} | {r['iter_nochange']:.0f} / "
            f"{_fmt(r['iter_change'])} | {_med(r['loop_hard'])} | {_med(c['shifted'])} | "
            f"{_med(c['exact'])} | {_med(c['exact_dual'])} | {_med(c['exact_primal'])} | "
            f"{_med(c['cold'])} | {_med(c['best_rho'])} | {_med(c['polish'])}, "
            f"{_share(c['polish_exact'])} | {_sci(r['cond_hard'])} / "
            f"{_sci(r['cond_easy'])} |")
    pooled = {k: [v for r in res.values() for v in r["cols"][k]]
              for k in ("shifted", "exact", "exact_dual", "exact_primal", "cold", "best_rho",
                        "polish", "polish_exact", "us_per_iter")}
    n_hard = sum(len(r["hard"]) for r in res.values())
    L += ["", f"Pooled over the {n_hard} re-solved hard steps (median iterations): (a) "
          f"{_med(pooled['shifted'])}, (b) {_med(pooled['exact'])}, (c) "
          f"{_med(pooled['exact_dual'])}, (d) {_med(pooled['exact_primal'])}, (e) "
          f"{_med(pooled['cold'])}, (f) {_med(pooled['best_rho'])}, (g) "
          f"{_med(pooled['polish'])} with {_share(pooled['polish_exact'])} of the first moves "
          f"within 1e-6. Largest stationarity "
          f"residual of the exact answers `|H z + q + A' y|`: "
          f"{max(r['stationarity'] for r in res.values()):.1e}.", ""]
    us_it = float(np.median(pooled["us_per_iter"])) if pooled["us_per_iter"] else float("nan")
    corr = [r["spearman"] for r in res.values() if not np.isnan(r["spearman"])]
    cond_h = [r["cond_hard"] for r in res.values() if not np.isnan(r["cond_hard"])]
    L += ["## Reading", "",
          f"From its own exact answer OSQP stops after {_med(pooled['exact'])} iterations on "
          f"the hard steps (b): the QP is not badly scaled at its solution. The iterations "
          f"are spent reaching a changed active set: they rise with the number of rows whose "
          f"activity changed (Spearman median {np.median(corr):.2f} over the "
          f"{len(corr)} datasets with changes), the exact duals alone do not shorten them "
          f"((c) {_med(pooled['exact_dual'])} against (a) {_med(pooled['shifted'])}), the "
          f"exact primal halves them ((d) {_med(pooled['exact_primal'])}), and no fixed step "
          f"size brings them near what a 300 us p99 allows: at {us_it:.1f} us an iteration "
          f"(OSQP's own solve time over its iterations in (a)) that is "
          f"{300 / us_it:.0f} iterations, the best fixed rho needs {_med(pooled['best_rho'])}"
          f" (f). The active rows are moderately conditioned (median condition number "
          f"{np.median(cond_h):.0e} on the hard steps, range {min(cond_h):.0e}.."
          f"{max(cond_h):.0e}), so this is ADMM's linear convergence through an active-set "
          f"change, not an ill-conditioned row scaling. Polishing a 1e-3 answer (g) takes "
          f"{_med(pooled['polish'])} iterations but leaves "
          f"{100 * (1 - np.mean(pooled['polish_exact'])):.0f} % of the first moves off by "
          f"more than 1e-6 (a failed polish keeps the 1e-3 answer).", ""]
    return "\n".join(L) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--datasets", default="", help="comma-separated subset")
    parser.add_argument("--hard", type=int, default=40, help="hard steps re-solved per dataset")
    parser.add_argument("--hard-iter", type=int, default=100)
    parser.add_argument("--out", default=str(ROOT / "reports/studies/osqp_conditioning.md"))
    args = parser.parse_args()
    names = [d.name for d in builtin_datasets()]
    if args.datasets:
        names = [n for n in names if n in args.datasets.split(",")]
    problem = CueingProblem.from_preset("default")
    t0 = time.perf_counter()
    res = {}
    for name in names:
        res[name] = r = measure(problem, name, args.hard, args.hard_iter)
        c = r["cols"]
        print(f"{name:30s} hard {r['n_hard']:4d} spearman {r['spearman']:.2f} loop "
              f"{_med(r['loop_hard'])} shifted {_med(c['shifted'])} exact {_med(c['exact'])} "
              f"exact-dual {_med(c['exact_dual'])} exact-primal {_med(c['exact_primal'])} "
              f"cold {_med(c['cold'])} best-rho {_med(c['best_rho'])} cond "
              f"{r['cond_hard']:.1e}/{r['cond_easy']:.1e}", flush=True)
    Path(args.out).write_text(write_report(res, args, time.perf_counter() - t0))
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
