"""Which datasets of a run get per-dataset figures in the report (a suite run of 79 sets
draws one dataset per manoeuvre class, not 79: the report stays readable and fast; every
row's time series stays in ``timeseries/``)."""

from __future__ import annotations

import pandas as pd

__all__ = ["MAX_DATASET_FIGURES", "figure_datasets"]


#: Above this many datasets, the per-dataset figures are drawn for one dataset per
#: manoeuvre class (the first by name); every row's time series stays in timeseries/.
MAX_DATASET_FIGURES = 24


def figure_datasets(rows: pd.DataFrame) -> list[str]:
    """The datasets that get per-dataset figures: all of them up to
    :data:`MAX_DATASET_FIGURES`, else the first of each ``dataset_class`` (a suite run of
    79 sets draws 10 datasets' figures, not 79)."""
    names = sorted(rows["dataset"].unique())
    if len(names) <= MAX_DATASET_FIGURES or "dataset_class" not in rows:
        return names
    picked: dict[str, str] = {}
    for name, klass in sorted(zip(rows["dataset"], rows["dataset_class"].fillna(""),
                                  strict=True)):
        key = str(klass)
        if key in ("", "file"):  # no class to stand for it (a file, a migrated row)
            key = f"\0{name}"
        picked.setdefault(key, str(name))
    return sorted(set(picked.values()))
