"""One colour and marker per algorithm, the same in every figure that follows algorithms
over time (the history plot): the built-in algorithms have fixed styles, any other name
(a plugin, a variant such as ``lqr[Q1e5]``) is hashed into the palette, so its style does
not depend on which other algorithms a figure shows."""

from __future__ import annotations

import hashlib

__all__ = ["MARKERS", "PALETTE", "algorithm_style"]

#: Colours a name that is not built in is hashed into (matplotlib's tab20, darker first).
PALETTE = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2",
           "#bcbd22", "#17becf", "#aec7e8", "#ffbb78", "#98df8a", "#ff9896", "#c5b0d5",
           "#c49c94", "#f7b6d2", "#dbdb8d", "#9edae5")
#: Markers a name that is not built in is hashed into.
MARKERS = ("o", "s", "^", "D", "v", "P", "X", "<", ">", "h")
_BUILTIN: dict[str, dict[str, str]] = {
    "none": {"color": "#7f7f7f", "marker": "x"},
    "classical": {"color": "#8c564b", "marker": "s"},
    "lqr": {"color": "#1f77b4", "marker": "o"},
    "lqr_aw": {"color": "#17becf", "marker": "^"},
    "mpc_osqp": {"color": "#d62728", "marker": "D"},
    "mpc_casadi": {"color": "#ff7f0e", "marker": "v"},
    "mpc_casadi_nl": {"color": "#e377c2", "marker": "P"},
    "mpc_daqp": {"color": "#2ca02c", "marker": "X"},
    "mpc_qp": {"color": "#9467bd", "marker": "<"},
    "mpc_unconstrained": {"color": "#bcbd22", "marker": ">"},
}


def algorithm_style(name: str) -> dict[str, str]:
    """``{"color": ..., "marker": ...}`` of an algorithm or label, stable across runs and
    figures (a built-in name has a fixed style; others a hash of the name, not Python's
    salted ``hash``)."""
    if name in _BUILTIN:
        return dict(_BUILTIN[name])
    digest = hashlib.sha256(name.encode("utf-8", "surrogatepass")).digest()
    return {"color": PALETTE[digest[0] % len(PALETTE)],
            "marker": MARKERS[digest[1] % len(MARKERS)]}
