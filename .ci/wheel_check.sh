#!/usr/bin/env bash
# Packaging check: build sdist and wheel, check them, install the wheel in a fresh venv and
# run a small benchmark from a directory outside the clone (inside a user's own git
# repository: the suite must record its own version, not that repository's commit).
set -euo pipefail
cd "$(dirname "$0")/.."
python3 -m pip install -q --upgrade build twine check-wheel-contents
rm -rf dist
python3 -m build -q --outdir dist . >/dev/null
check-wheel-contents dist/*.whl
# one import name (SPEC 12.8): the wheel's top level is cueing_bench/ and its dist-info only
python3 - dist/*.whl <<'PY'
import sys, zipfile
top = sorted({n.split("/")[0] for n in zipfile.ZipFile(sys.argv[1]).namelist()})
assert top[0] == "cueing_bench" and len(top) == 2 and top[1].endswith(".dist-info"), top
print("wheel top level:", ", ".join(top))
PY
twine check --strict dist/*
# (the listing is read whole: `grep -q` closing the pipe early fails tar under pipefail)
sdist_files=$(tar -tzf dist/*.tar.gz)
grep -q "/tests/guarantees/test_provenance.py" <<<"$sdist_files" || { echo "the sdist lacks the tests"; exit 1; }
scratch=$(mktemp -d)
python3 -m venv "$scratch/venv"
"$scratch/venv/bin/python" -m pip install -q dist/*.whl
mkdir "$scratch/user_repo"
cd "$scratch/user_repo"
git init -q . && git -c user.email=ci@example.org -c user.name=ci commit -q --allow-empty -m "a user's repo"
"$scratch/venv/bin/cuebench" --version
"$scratch/venv/bin/cuebench" run --algorithms lqr,none,mpc_unconstrained \
    --datasets thesis_step,jsbsim_c172_elevator_doublet --out out --no-report -q
"$scratch/venv/bin/python" - <<'PY'
import json
from importlib import metadata
meta = json.load(open("out/results.meta.json"))
assert meta["git"]["commit"] is None, meta["git"]
assert meta["suite_version"] == metadata.version("cueing-bench"), meta["suite_version"]
assert meta["code_version"] == meta["suite_version"], meta["code_version"]
print("wheel install OK:", meta["suite_version"], "no foreign commit recorded")
PY
# PyPI's `algorithms` (a top-level algorithms/ package) installed next to cueing-bench:
# nothing is merged or overwritten, and the default run's scores are the same with and
# without it (every quality column, value for value)
"$scratch/venv/bin/python" -m pip install -q "algorithms==1.0.1"
"$scratch/venv/bin/python" -c "import algorithms, cueing_bench.algorithms as a; \
assert 'cueing_bench' not in algorithms.__file__ and 'cueing_bench' in a.__file__"
"$scratch/venv/bin/cuebench" run --out with_pypi_algorithms --no-report --timeseries none -q --jobs 2
"$scratch/venv/bin/python" -m pip uninstall -q -y algorithms
"$scratch/venv/bin/python" -c "import cueing_bench.algorithms.lqr"  # still whole
"$scratch/venv/bin/cuebench" run --out without --no-report --timeseries none -q --jobs 2
"$scratch/venv/bin/python" - <<'PY'
import pandas as pd
from cueing_bench.scoring.metrics import QUALITY_COLUMNS
key = ["dataset", "algorithm", "variant", "preset"]
a, b = (pd.read_csv(f"{d}/results.csv", dtype=str, keep_default_na=False).set_index(key)
        .sort_index() for d in ("with_pypi_algorithms", "without"))
assert a.index.equals(b.index), "different rows"
cols = [c for c in QUALITY_COLUMNS if c in a.columns] + ["status"]
diff = int((a[cols] != b[cols]).to_numpy().sum())
assert diff == 0, f"{diff} values differ with PyPI's algorithms installed"
print(f"PyPI algorithms beside cueing-bench: {len(a)} default-run rows, 0 changed values")
PY
rm -rf "$scratch"
