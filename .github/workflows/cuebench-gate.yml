# cueing-bench regression gate for your repository: copy this file into
# .github/workflows/. It runs your CI configuration, compares the result with the committed
# baseline, writes the comparison table to the job summary and fails the job on a
# regression (exit 1 of cuebench compare). Make the baseline once, and again after every
# intended change, with:
#   cuebench run --config reports/ci.toml --rerun && cuebench baseline reports/ci
# and commit reports/baseline/.
name: cueing-bench gate

on:
  push:
  pull_request:

env:
  CUEBENCH_CONFIG: reports/ci.toml      # your run file (algorithms, datasets, preset)
  CUEBENCH_OUT: reports/ci              # where the CI run writes
  CUEBENCH_BASELINE: reports/baseline   # the committed baseline
  # your algorithms: this repository itself (a plugin package), or e.g. "cueing-bench"
  CUEBENCH_INSTALL: "-e ."

jobs:
  gate:
    runs-on: ubuntu-latest
    timeout-minutes: 60
    steps:
      - uses: actions/checkout@v4
      - uses: actions/setup-python@v5
        with:
          python-version: "3.12"
      - name: Install
        run: python -m pip install $CUEBENCH_INSTALL
      - name: Run the CI configuration
        run: |
          status=0
          cuebench run --config "$CUEBENCH_CONFIG" --out "$CUEBENCH_OUT" --rerun --no-report || status=$?
          # 1: the run finished but some rows failed; compare reports those as regressions
          if [ "$status" -gt 1 ]; then exit "$status"; fi
      - name: Compare with the baseline
        run: |
          status=0
          cuebench compare "$CUEBENCH_BASELINE" "$CUEBENCH_OUT" --format md > cuebench-compare.md || status=$?
          cuebench compare "$CUEBENCH_BASELINE" "$CUEBENCH_OUT" --format json > cuebench-compare.json || true
          cat cuebench-compare.md >> "$GITHUB_STEP_SUMMARY"
          exit "$status"
      - name: Keep the comparison and the results
        if: always()
        uses: actions/upload-artifact@v4
        with:
          name: cuebench-gate
          path: |
            cuebench-compare.md
            cuebench-compare.json
            ${{ env.CUEBENCH_OUT }}/results.csv
            ${{ env.CUEBENCH_OUT }}/results.meta.json
