"""The Nemenyi post-hoc test and the critical-difference cliques on scipy alone (issue 27,
item 8): the same pairwise p-values, to 1e-9, and the same cliques as scikit-posthocs
0.19.0 (``posthoc_nemenyi_friedman`` and the maximal cliques of its
``critical_difference_diagram``), which the suite used before, on a fixed score table.
The expected numbers were computed with scikit-posthocs 0.19.0 from this table."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from cueing_bench.scoring.stats import (
    friedman_nemenyi,
    nemenyi_cliques,
    nemenyi_friedman_pvalues,
)

#: 6 algorithms x 12 datasets (lower is better), two ties (a0/a1 on d3, a2/a3 on d7).
SCORES = [
    [0.16, 0.13, 0.14, 0.07, 0.14, 0.09, 0.09, 0.15, 0.09, 0.06, 0.08, 0.07],
    [0.06, 0.11, 0.14, 0.07, 0.12, 0.13, 0.13, 0.08, 0.11, 0.11, 0.14, 0.08],
    [0.34, 0.42, 0.13, 0.32, 0.18, 0.28, 0.24, 0.47, 0.31, 0.4, 0.21, 0.35],
    [0.51, 0.24, 0.39, 0.37, 0.3, 0.2, 0.34, 0.47, 0.38, 0.41, 0.53, 0.23],
    [0.68, 0.64, 0.51, 0.62, 0.52, 0.63, 0.57, 0.41, 0.52, 0.63, 0.37, 0.43],
    [1.43, 1.01, 0.72, 0.74, 1.48, 1.06, 0.46, 1.08, 0.66, 0.87, 0.52, 0.82],
]
#: scikit_posthocs.posthoc_nemenyi_friedman(np.array(SCORES).T), version 0.19.0
SCIKIT_POSTHOCS_P = [
    [1.0, 0.9999325188569447, 0.22085829841611893, 0.016256629874689565,
     0.00018501901063550097, 2.0901750563684374e-07],
    [0.9999325188569447, 1.0, 0.3316007562698269, 0.03222876521476248,
     0.0004840657456878228, 7.292750837661899e-07],
    [0.22085829841611893, 0.3316007562698269, 1.0, 0.9238210549532774,
     0.27288372330462807, 0.007753380227242146],
    [0.016256629874689565, 0.03222876521476248, 0.9238210549532774, 1.0,
     0.8622245005115496, 0.13776160061506915],
    [0.00018501901063550097, 0.0004840657456878228, 0.27288372330462807,
     0.8622245005115496, 1.0, 0.7800505435053727],
    [2.0901750563684374e-07, 7.292750837661899e-07, 0.007753380227242146,
     0.13776160061506915, 0.7800505435053727, 1.0],
]
#: scikit_posthocs._plotting._find_maximal_cliques at alpha 0.05, version 0.19.0
SCIKIT_POSTHOCS_CLIQUES = [{"a0", "a1", "a2"}, {"a2", "a3", "a4"}, {"a3", "a4", "a5"}]
LABELS = [f"a{i}" for i in range(6)]


def test_the_pairwise_p_values_are_scikit_posthocs_to_1e_9() -> None:
    p = nemenyi_friedman_pvalues(np.array(SCORES).T)
    np.testing.assert_allclose(p, SCIKIT_POSTHOCS_P, rtol=0, atol=1e-9)
    assert np.array_equal(p, p.T) and np.all(np.diag(p) == 1.0)


def test_the_cliques_are_scikit_posthocs_cliques() -> None:
    cliques = nemenyi_cliques(LABELS, SCIKIT_POSTHOCS_P, 0.05)
    assert sorted(map(sorted, cliques)) == sorted(map(sorted, SCIKIT_POSTHOCS_CLIQUES))
    # every clique is maximal and joined: no p-value inside it below alpha
    p = np.array(SCIKIT_POSTHOCS_P)
    for c in cliques:
        idx = [LABELS.index(x) for x in c]
        assert all(p[i, j] >= 0.05 for i in idx for j in idx)
        for other in set(LABELS) - c:
            j = LABELS.index(other)
            assert any(p[i, j] < 0.05 for i in idx)


@pytest.mark.parametrize("pvalues, expected", [
    (np.ones((3, 3)), [{"a", "b", "c"}]),  # nothing separated: one bar
    (np.eye(3), [{"a"}, {"b"}, {"c"}]),  # everything separated: no bar of two
])
def test_the_extreme_cases(pvalues, expected) -> None:
    assert nemenyi_cliques(["a", "b", "c"], pvalues, 0.05) == expected


def test_friedman_nemenyi_reports_them() -> None:
    matrix = pd.DataFrame(SCORES, index=LABELS, columns=[f"d{j}" for j in range(12)])
    tests = friedman_nemenyi(matrix, rtol=0.0)
    np.testing.assert_allclose(tests["nemenyi_p"], SCIKIT_POSTHOCS_P, rtol=0, atol=1e-9)


def test_the_diagram_draws_one_bar_per_clique_and_keeps_its_text_inside(tmp_path) -> None:
    from cueing_bench.report.cd_diagram import critical_difference_figure
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    matrix = pd.DataFrame(SCORES, index=LABELS, columns=[f"d{j}" for j in range(12)])
    fig = critical_difference_figure(friedman_nemenyi(matrix, rtol=0.0), "")
    assert fig is not None
    ax = fig.axes[0]
    bars = [ln for ln in ax.lines if ln.get_linewidth() == 2]
    assert len(bars) == 3
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    frame = fig.bbox
    for text in ax.texts:
        box = text.get_window_extent(canvas.get_renderer())
        assert frame.x0 <= box.x0 and box.x1 <= frame.x1, text.get_text()
    named = {tok for t in ax.texts for tok in t.get_text().split() if not tok.startswith("(")}
    assert named == set(LABELS)  # every algorithm labelled once
