"""The figures of ``tune.md``: each study's optimisation history and parameter importances.

Both are Optuna's own matplotlib visualisation (``optuna.visualization.matplotlib``),
drawn inside :func:`matplotlib.rc_context` (Optuna switches the style sheet to ggplot
globally; the context restores it) and closed after saving, so a tune leaves no pyplot
figure or style behind. A figure Optuna cannot draw (parameter importances need two
finished trials with different values of some parameter) is left out, and ``tune.md``
says why.
"""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import Any

import matplotlib
from cueing_bench.results.table import atomic_write, safe_slug
from matplotlib.ticker import MaxNLocator

__all__ = ["draw_tune_figures"]


def _title(ax: Any, title: str) -> None:
    """Replace Optuna's title (it may sit at any of the three positions) with ours."""
    for loc in ("left", "center", "right"):
        ax.set_title("", loc=loc)
    ax.set_title(title, loc="left")


def _save(ax: Any, path: Path, formats: tuple[str, ...]) -> None:
    """Save as ``path`` (PNG) and beside it in every other format, then close it."""
    import matplotlib.pyplot as plt

    fig = ax.figure
    try:
        fig.set_size_inches(7.0, 3.8)
        for ext in ("png", *[f for f in formats if f != "png"]):
            meta = ({"metadata": {"Date": None}} if ext == "svg" else
                    {"metadata": {"CreationDate": None, "ModDate": None}} if ext == "pdf"
                    else {})
            kwargs: dict[str, Any] = {"format": ext, "dpi": 110, "bbox_inches": "tight", **meta}

            def write(p: Path, kwargs: dict[str, Any] = kwargs) -> None:
                fig.savefig(p, **kwargs)

            atomic_write(path.with_suffix(f".{ext}"), write)
    finally:
        plt.close(fig)


def draw_tune_figures(out: Path, studies: dict[str, Any], algorithms: list[str],
                      formats: tuple[str, ...] = ("png",)) -> list[str]:
    """Draw every study's figures into ``out/figures`` and return ``tune.md``'s section.

    Parameters
    ----------
    out : Path
        The tune's out directory.
    studies : dict
        The finished Optuna study of each algorithm.
    algorithms : list of str
        The order of the sections.
    formats : tuple of str
        Formats besides PNG (always written): ``svg``, ``pdf``.
    """
    import optuna
    from optuna.visualization import matplotlib as ovm

    fig_dir = Path(out) / "figures"
    fig_dir.mkdir(parents=True, exist_ok=True)
    lines = ["", "## Optimisation history and parameter importances", "",
             "Optuna's plots of each study: the objective of every trial with the best so "
             "far (trial 0 is the defaults where they lie inside the search space), and the "
             "importance of each tuned parameter (Optuna's default fANOVA evaluator).", ""]
    for algo in algorithms:
        study = studies.get(algo)
        if study is None:
            continue
        slug = safe_slug(algo)
        drawn = []
        with matplotlib.rc_context(), warnings.catch_warnings():
            warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
            name = f"tune_history_{slug}.png"
            ax = ovm.plot_optimization_history(study, target_name="SGM cue_nrmse")
            _title(ax, f"{algo}: optimisation history (training objective)")
            ax.xaxis.set_major_locator(MaxNLocator(integer=True))
            _save(ax, fig_dir / name, formats)
            drawn.append((name, f"{algo}: optimisation history"))
            name = f"tune_importance_{slug}.png"
            try:
                ax = ovm.plot_param_importances(study)
            except (RuntimeError, ValueError) as exc:
                lines.append(f"- {algo}: no parameter-importance figure ({exc})")
            else:
                _title(ax, f"{algo}: parameter importances (fANOVA)")
                _save(ax, fig_dir / name, formats)
                drawn.append((name, f"{algo}: parameter importances"))
        for name, caption in drawn:
            lines += ["", f"![{caption}](figures/{name})"]
    return lines
