"""A plugin module that edits a built-in's class attribute when it is imported."""

from cueing_bench import get_algorithm

from cueing_bench_dummy.broken import Good

_lqr = get_algorithm("lqr")
_lqr.defaults["Q"] = _lqr.defaults["Q"] * 1e-3


class ImportMutator(Good):
    """Good's static map (gain) from a module that edits lqr's defaults on import."""
