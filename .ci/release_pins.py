"""The release pins of cueing-bench: the package's version and the suite pin of the gate
workflow (``@v{version}``), which users copy into their repositories.

``python .ci/release_pins.py --check vX.Y.Z`` exits 1 unless the tag, ``pyproject.toml``'s
version, CITATION.cff's version and every pin of the suite in the gate workflow, the
README and docs/ci.md agree (the release workflow runs it on the tag).
``python .ci/release_pins.py --write X.Y.Z`` sets all of them to X.Y.Z (run it when
bumping the version, before tagging).
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
#: Files that pin the suite by URL (``...cueing-bench@vX.Y.Z``) or by name (``==X.Y.Z``).
PINNED = (".github/workflows/cuebench-gate.yml", "README.md", "docs/ci.md")
_URL = re.compile(r"(git\+https://github\.com/cueing-bench/cueing-bench@v)"
                  r"([0-9]+(?:\.[0-9A-Za-z]+)*)")
_NAME = re.compile(r"(cueing-bench==)([0-9]+(?:\.[0-9A-Za-z]+)*)")
_PYPROJECT = re.compile(r'(?m)^(version = ")([^"]+)(")')
_CITATION = re.compile(r'(?m)^(version: "?)([^"\n]+?)("?)$')


def pins() -> dict[str, list[str]]:
    """Every version pinned, per file."""
    out = {"pyproject.toml": [m.group(2) for m in _PYPROJECT.finditer(
        (ROOT / "pyproject.toml").read_text())]}
    citation = ROOT / "CITATION.cff"
    if citation.is_file():
        out["CITATION.cff"] = [m.group(2) for m in _CITATION.finditer(citation.read_text())]
    for name in PINNED:
        p = ROOT / name
        if p.is_file():
            text = p.read_text()
            out[name] = [m.group(2) for m in (*_URL.finditer(text), *_NAME.finditer(text))]
    return out


def check(tag: str) -> int:
    """0 when the tag and every pin agree, else 1 (each mismatch printed)."""
    version = tag.removeprefix("v")
    bad = [f"{name}: {v}" for name, found in pins().items() for v in found if v != version]
    if not pins().get(".github/workflows/cuebench-gate.yml"):
        bad.append(".github/workflows/cuebench-gate.yml: no pin of the suite")
    for line in bad:
        print(f"release pins: {line} differs from the tag {tag}", file=sys.stderr)
    if not bad:
        print(f"release pins: every pin is {version}")
    return 1 if bad else 0


def write(version: str) -> None:
    """Set every pin to ``version``."""
    p = ROOT / "pyproject.toml"
    p.write_text(_PYPROJECT.sub(rf"\g<1>{version}\g<3>", p.read_text(), count=1))
    c = ROOT / "CITATION.cff"
    if c.is_file():
        c.write_text(_CITATION.sub(rf"\g<1>{version}\g<3>", c.read_text(), count=1))
    for name in PINNED:
        f = ROOT / name
        if f.is_file():
            text = _URL.sub(rf"\g<1>{version}", f.read_text())
            f.write_text(_NAME.sub(rf"\g<1>{version}", text))


#: A release version (PEP 440 public versions: 1.2.3, 1.2.3rc1, 1.2.3.post1).
_VERSION = re.compile(r"^[0-9]+\.[0-9]+\.[0-9]+(?:(?:a|b|rc)[0-9]+)?(?:\.post[0-9]+)?$")


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    g = p.add_mutually_exclusive_group(required=True)
    g.add_argument("--check", metavar="TAG", help="the release tag, e.g. v0.2.0")
    g.add_argument("--write", metavar="VERSION", help="the new version, e.g. 0.3.0")
    args = p.parse_args()
    if args.write:
        version = args.write.removeprefix("v")
        if not _VERSION.match(version):
            print(f"release pins: {args.write!r} is not a release version (X.Y.Z)",
                  file=sys.stderr)
            return 2
        write(version)
        return check(f"v{version}")
    return check(args.check)


if __name__ == "__main__":
    sys.exit(main())
