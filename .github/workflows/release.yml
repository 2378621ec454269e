# Release of cueing-bench: on a tag vX.Y.Z, check that the tag is the package's version
# and that the gate workflow installs that tag, build the sdist and the wheel, check them
# (twine check --strict) and publish them to PyPI with trusted publishing (no token: the
# PyPI project trusts this workflow and its "pypi" environment). Bump a release with
#   python .ci/release_pins.py --write X.Y.Z   (pyproject's version, the gate's pin)
name: release

on:
  push:
    tags: ["v*"]

permissions:
  contents: read

concurrency:
  group: release-${{ github.ref }}
  cancel-in-progress: false

jobs:
  build:
    runs-on: ubuntu-latest
    steps:
      - uses: actions/checkout@v7
      - uses: actions/setup-python@v6
        with:
          python-version: "3.12"
      - name: The tag is the version, and the gate installs it
        run: python .ci/release_pins.py --check "$GITHUB_REF_NAME"
      - name: Build and check
        run: |
          python -m pip install build twine
          python -m build
          python -m twine check --strict dist/*
      - uses: actions/upload-artifact@v7
        with:
          name: dist
          path: dist/

  publish:
    needs: build
    runs-on: ubuntu-latest
    environment:
      name: pypi
      url: https://pypi.org/p/cueing-bench
    permissions:
      id-token: write   # trusted publishing
    steps:
      - uses: actions/download-artifact@v8
        with:
          name: dist
          path: dist/
      - uses: pypa/gh-action-pypi-publish@release/v1
