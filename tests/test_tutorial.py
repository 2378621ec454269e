"""The tutorial notebook (docs/tutorial.ipynb) runs from top to bottom (issue 26, item 3),
and what it prints agrees with the same computation done here."""

from __future__ import annotations

from pathlib import Path

import pytest

NOTEBOOK = Path(__file__).resolve().parents[1] / "docs" / "tutorial.ipynb"


def _text(nb) -> str:
    out = []
    for cell in nb.cells:
        for o in cell.get("outputs", []):
            out.append(o.get("text", "") or o.get("data", {}).get("text/plain", ""))
    return "\n".join(out)


def test_the_tutorial_notebook_executes_and_prints_what_the_suite_computes(tmp_path) -> None:
    nbformat = pytest.importorskip("nbformat")
    nbclient = pytest.importorskip("nbclient")
    nb = nbformat.read(NOTEBOOK, as_version=4)
    assert not any(c.get("outputs") for c in nb.cells if c.cell_type == "code"), \
        "commit the notebook without outputs (CI executes it)"
    nbclient.NotebookClient(nb, timeout=600, kernel_name="python3",
                            resources={"metadata": {"path": str(tmp_path)}}).execute()
    text = _text(nb)
    from cueing_bench import CueingProblem, get_algorithm, load_dataset, simulate_result

    problem = CueingProblem.from_preset("default")
    lqr = simulate_result(problem, get_algorithm("lqr")(problem), load_dataset("thesis_step"))
    assert f"cue_nrmse {lqr.score()['cue_nrmse']:.4f}" in text
    assert "StaticGain: OK" in text  # the plugin defined in the notebook passes check
    board = [ln.split()[1] for ln in text.splitlines() if " score " in ln]
    assert sorted(board) == ["classical", "lqr", "none"]  # the comparison's leaderboard
    images = [o for c in nb.cells for o in c.get("outputs", [])
              if "image/png" in o.get("data", {})]
    assert images, "the plot cell shows the figure"
