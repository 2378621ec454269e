#!/usr/bin/env bash
# Packaging check: build sdist and wheel, check them, install the wheel in a fresh venv and
# run a small benchmark from a directory outside the clone (inside a user's own git
# repository: the suite must record its own version, not that repository's commit).
set -euo pipefail
cd "$(dirname "$0")/.."
python3 -m pip install -q --upgrade build twine check-wheel-contents
rm -rf dist
python3 -m build -q --outdir dist . >/dev/null
# W009 (several top-level packages) is by design: the brief fixes benchmark/ and algorithms/
# as top-level packages; the datasets ship as cueing_bench.datasets.
check-wheel-contents --ignore W009 dist/*.whl
twine check --strict dist/*
# (the listing is read whole: `grep -q` closing the pipe early fails tar under pipefail)
sdist_files=$(tar -tzf dist/*.tar.gz)
grep -q "/tests/test_trust.py" <<<"$sdist_files" || { echo "the sdist lacks the tests"; exit 1; }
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
rm -rf "$scratch"
