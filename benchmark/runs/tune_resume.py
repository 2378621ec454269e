"""The resume rule of ``cuebench tune``: a study resumes only under the spec that made it.

The spec that defines an algorithm's study (the algorithms of the tune, its search space,
fixed parameters, seed, batch, training and held-out datasets, preset and problem, the
defaults mode and the objective) is stored with the study (Optuna ``user_attrs``, key
``cuebench_spec``) when it is created. A rerun on an out directory whose ``tune.db``
holds a study compares the two before any work: identical, or differing only by a larger
``trials``, continues the study; anything else is exit 2 with one line naming what
changed and how to start afresh. A ``tune.db`` that is not a readable Optuna storage is
the same kind of error, and the file is left as it was.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from cueing_bench.errors import ResultsError

__all__ = ["OBJECTIVE", "SPEC_ATTR", "check_resume", "study_spec"]

#: ``user_attrs`` key of the stored spec.
SPEC_ATTR = "cuebench_spec"
#: The objective, as stored (a change of the suite's objective is a change of spec).
OBJECTIVE = "SGM(cue_nrmse, shift 0.01) over the training sets, failure penalty 10"


def study_spec(spec: Any, algo: str, batch: int) -> dict[str, Any]:
    """The JSON-able spec of ``algo``'s study (``trials`` included, compared apart)."""
    space = {k: {"low": t.low, "high": t.high, "log": t.log, "integer": t.integer,
                 "choices": list(t.choices) if t.choices is not None else None}
             for k, t in spec.spaces[algo].items()}
    return json.loads(json.dumps({
        "algorithms": list(spec.algorithms), "space": space,
        "params": spec.params.get(algo, {}), "seed": spec.seed, "batch": batch,
        "train": list(spec.train), "test": list(spec.test),
        "preset": str(spec.run.preset), "problem": dict(spec.run.problem),
        "defaults": spec.defaults, "objective": OBJECTIVE, "trials": spec.trials},
        sort_keys=True, default=str))


def _changes(old: dict[str, Any], new: dict[str, Any]) -> list[str]:
    out = []
    for key in sorted(set(old) | set(new)):
        if key == "trials":
            continue
        a, b = old.get(key), new.get(key)
        if a == b:
            continue
        if isinstance(a, dict) and isinstance(b, dict):
            sub = [k for k in sorted(set(a) | set(b)) if a.get(k) != b.get(k)]
            out.append(f"{key}.{', '.join(sub)}")
        else:
            out.append(f"{key} {json.dumps(a)} -> {json.dumps(b)}")
    return out


def check_resume(db: Path, specs: dict[str, dict[str, Any]]) -> None:
    """Refuse a resume whose stored studies were made under another spec.

    Parameters
    ----------
    db : Path
        ``OUT/tune.db`` (nothing to check when it does not exist).
    specs : dict
        :func:`study_spec` of every algorithm of this tune.

    Raises
    ------
    ResultsError
        ``tune.db`` is unreadable, or a study's stored spec differs (other than a larger
        ``trials``): one line naming the file, the study and what changed.
    """
    if not db.exists():
        return
    import optuna

    fresh = f"start afresh with another --out or delete {db}"
    try:
        storage = optuna.storages.RDBStorage(f"sqlite:///{db.resolve()}",
                                             skip_table_creation=True)
        studies = {s.study_name: s for s in storage.get_all_studies()}
    except Exception as exc:  # sqlalchemy / sqlite / optuna: a damaged file
        first = str(exc).strip().splitlines()[0][:160] if str(exc).strip() else ""
        raise ResultsError(f"{db}: not a readable Optuna study storage "
                           f"({type(exc).__name__}: {first}); {fresh}") from None
    for algo, new in specs.items():
        study = studies.get(algo)
        if study is None:
            continue
        old = study.user_attrs.get(SPEC_ATTR)
        if not isinstance(old, dict):
            raise ResultsError(f"{db}: study {algo!r} has no stored tune spec (made by an "
                               f"older suite or another program); {fresh}")
        changed = _changes(old, new)
        if changed:
            raise ResultsError(f"{db}: study {algo!r} was made with another tune spec "
                               f"(changed: {'; '.join(changed)}); {fresh}")
        done = len(storage.get_all_trials(study._study_id, deepcopy=False,
                                          states=(optuna.trial.TrialState.COMPLETE,)))
        if new["trials"] < done:
            raise ResultsError(f"{db}: study {algo!r} already holds {done} finished trials; "
                               f"trials = {new['trials']} would report a study larger "
                               f"than asked (raise trials to continue, or {fresh})")
