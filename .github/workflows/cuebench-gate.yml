# cueing-bench regression gate for your repository: copy this file into
# .github/workflows/. It runs your CI configuration, compares the result with the committed
# baseline, writes the comparison table to the job summary and fails the job on a
# regression (exit 1 of cuebench compare). Make the baseline once, and again after every
# intended change, with:
#   cuebench run --config reports/ci.toml --rerun && cuebench baseline reports/ci
# and commit reports/baseline/ (its constraints.txt pins the numerical libraries the
# baseline was made with: the gate installs the same ones, and its pip cache is keyed on
# that file).
# Optional: set the repository variable CUEBENCH_PAGES to "true" (and Settings > Pages >
# Source: GitHub Actions) to publish the leaderboard site (cuebench site) on every push to
# the default branch, with the history of reports/history.sqlite (cuebench history add).
name: cueing-bench gate

on:
  pull_request:          # one run per pull request (its pushes re-run it)
  push:
    branches: [main]     # and the default branch after a merge
    tags: ["v*"]         # and releases (marked as such in the site's history)
  workflow_dispatch:

permissions:
  contents: read

concurrency:
  group: cuebench-gate-${{ github.event.pull_request.number || github.ref }}
  # a new push to a pull request replaces its running gate; runs on main all finish
  cancel-in-progress: ${{ github.event_name == 'pull_request' }}

env:
  CUEBENCH_CONFIG: reports/ci.toml      # your run file (algorithms, datasets, preset)
  CUEBENCH_OUT: reports/ci              # where the CI run writes
  CUEBENCH_BASELINE: reports/baseline   # the committed baseline
  CUEBENCH_HISTORY: reports/history.sqlite
  # the suite, pinned to a release (the release writes its own tag here). Once it is on
  # PyPI the same pin reads "cueing-bench==0.2.0".
  CUEBENCH_SUITE: "cueing-bench @ git+https://github.com/cueing-bench/cueing-bench@v0.2.0"
  # your algorithms: this repository as a plugin package ("-e ."), or "" when it holds
  # only run files. (In cueing-bench's own repository the suite is this checkout.)
  CUEBENCH_INSTALL: "-e ."

jobs:
  gate:
    runs-on: ubuntu-latest
    timeout-minutes: 60
    steps:
      - uses: actions/checkout@v7
      - uses: actions/setup-python@v6
        with:
          # the Python the baseline was made with (constraints.txt says which)
          python-version: "3.11"
          cache: pip
          # (the run file as a second key: a baseline older than constraints.txt still
          # installs; cuebench baseline writes the file)
          cache-dependency-path: |
            ${{ env.CUEBENCH_BASELINE }}/constraints.txt
            ${{ env.CUEBENCH_CONFIG }}
      - name: Install
        run: |
          constraints=()
          if [ -f "$CUEBENCH_BASELINE/constraints.txt" ]; then
            constraints=(-c "$CUEBENCH_BASELINE/constraints.txt")
          fi
          if grep -qs '^name = "cueing-bench"' pyproject.toml; then
            python -m pip install "${constraints[@]}" -e .
          else
            # shellcheck disable=SC2086 # CUEBENCH_INSTALL may hold several arguments
            python -m pip install "${constraints[@]}" "$CUEBENCH_SUITE" $CUEBENCH_INSTALL
          fi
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
        uses: actions/upload-artifact@v7
        with:
          name: cuebench-gate
          path: |
            cuebench-compare.md
            cuebench-compare.json
            ${{ env.CUEBENCH_OUT }}/results.csv
            ${{ env.CUEBENCH_OUT }}/results.meta.json
      - name: Build the leaderboard site
        if: vars.CUEBENCH_PAGES == 'true' && github.event_name == 'push'
        run: |
          # the committed history plus this run (a copy: commit reports/history.sqlite,
          # cuebench history add, to keep entries across runs)
          cp "$CUEBENCH_HISTORY" site-history.sqlite 2>/dev/null || true
          release=(--no-release)
          if [ "$GITHUB_REF_TYPE" = tag ]; then release=(--release "$GITHUB_REF_NAME"); fi
          cuebench history add "$CUEBENCH_OUT" --store site-history.sqlite \
            --commit "$GITHUB_SHA" "${release[@]}"
          cuebench site site --store site-history.sqlite
      - name: Keep the site for Pages
        if: vars.CUEBENCH_PAGES == 'true' && github.event_name == 'push'
        uses: actions/upload-pages-artifact@v5
        with:
          path: site

  pages:
    needs: gate
    if: vars.CUEBENCH_PAGES == 'true' && github.event_name == 'push'
    runs-on: ubuntu-latest
    permissions:
      pages: write
      id-token: write
    environment:
      name: github-pages
      url: ${{ steps.deploy.outputs.page_url }}
    steps:
      - id: deploy
        uses: actions/deploy-pages@v5
