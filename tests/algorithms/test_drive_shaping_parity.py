"""SPEC 12.5: moving the command shaping from the MPCs into the drive changes no MPC score
at ``default`` (and at ``realtime`` on three limit-binding sets): mpc_daqp under the
drive's shaping scores within 1 % of mpc_daqp with its former private drive target
(``own_drive_target.OwnTargetDaqp``, run with ``drive_shaping = false``) on every
built-in dataset."""

from __future__ import annotations

import pytest
from cueing_bench import CueingProblem, simulate
from cueing_bench.algorithms.mpc_daqp import MPCDaqp
from cueing_bench.data.catalog import builtin_datasets, load_dataset
from cueing_bench.scoring.metrics import score
from own_drive_target import OwnTargetDaqp


def _cue(prob: CueingProblem, algo, ds) -> float:
    frame = simulate(prob, algo, ds)
    return float(score(frame, prob.describe(), kind=ds.kind, step_time_s=ds.step_time_s,
                       step_time_ns=[0])["cue_nrmse"])


_CASES = [("default", d.name) for d in builtin_datasets()] + [
    ("realtime", n) for n in ("thesis_step", "step_8mps2", "square_0p2hz")]


@pytest.mark.parametrize("preset, name", _CASES)
def test_drive_shaping_matches_the_mpcs_own_target(preset: str, name: str) -> None:
    """At 1 kHz the shaping decides whether the flap moves at all (a move of one period
    from rest is under half a quantum): the three limit-binding sets check it there."""
    ds = load_dataset(name)
    shaped = CueingProblem.from_preset(preset)
    own = CueingProblem.from_preset(preset, drive_shaping=False)
    a = _cue(shaped, MPCDaqp(shaped), ds)
    b = _cue(own, OwnTargetDaqp(own), ds)
    assert abs(a / b - 1.0) < 0.01, (a, b)
