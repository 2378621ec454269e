"""How to cite cueing-bench: ``cuebench cite`` prints BibTeX.

The same facts are in ``CITATION.cff`` at the top of the repository (a test checks that
the two agree); the version is the installed distribution's.
"""

from __future__ import annotations

__all__ = ["AUTHORS", "REPOSITORY_URL", "THESIS", "TITLE", "bibtex"]

#: Title of the software.
TITLE = "cueing-bench: an open benchmark suite for G-seat force cueing algorithms"
#: Authors (an entity until individual authors are listed).
AUTHORS = "cueing-bench developers"
#: Source repository (also in pyproject.toml and CITATION.cff).
REPOSITORY_URL = "https://github.com/cueing-bench/cueing-bench"
#: The thesis whose models the suite implements (and corrects, SPEC section 7).
THESIS = {
    "author": "Nazzaro, Davide",
    "title": "Development of a G-Seat Force Cueing Algorithm for Motion Simulation",
    "institution": "Deutsches Zentrum f{\\\"u}r Luft- und Raumfahrt (DLR), Institut f{\\\"u}r "
                   "Flugsystemtechnik, Braunschweig",
    "type": "Thesis (DLR internal report)",
}
LICENSE = "BSD-3-Clause"


def _braced(text: str) -> str:
    return "{" + text + "}"


def bibtex() -> str:
    """BibTeX entries for the suite (``@software``) and the thesis it builds on."""
    from cueing_bench.results.provenance import suite_version

    version = suite_version()
    suite = (
        "@software{cueing_bench,\n"
        f"  author  = {{{_braced(AUTHORS)}}},\n"
        f"  title   = {_braced(TITLE)},\n"
        f"  version = {_braced(version)},\n"
        f"  url     = {_braced(REPOSITORY_URL)},\n"
        f"  license = {_braced(LICENSE)},\n"
        f"  note    = {_braced('Python package cueing-bench, version ' + version)},\n"
        "}"
    )
    thesis = (
        "@thesis{nazzaro_gseat,\n"
        f"  author      = {_braced(THESIS['author'])},\n"
        f"  title       = {_braced(THESIS['title'])},\n"
        f"  institution = {_braced(THESIS['institution'])},\n"
        f"  type        = {_braced(THESIS['type'])},\n"
        "}"
    )
    return suite + "\n\n" + thesis
