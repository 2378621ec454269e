"""Escaping of user-provided text (dataset and algorithm names, messages, parameters) for
the suite's Markdown and HTML outputs."""

from __future__ import annotations

import html
import re
from typing import Any

__all__ = ["html_escape", "md_escape"]

_MD_SPECIAL = re.compile(r"([\\`*\[|#~])")
_MD_UNDERSCORE = re.compile(r"(?<![A-Za-z0-9])_|_(?![A-Za-z0-9])")


def md_escape(text: Any) -> str:
    """``text`` safe inside Markdown (paragraphs, headings, table cells).

    No raw HTML (``& < >`` become entities), no markup (backslash before
    ``\\ ` * [ | # ~``, which leaves no link, image, code span, emphasis, strike-through,
    table cell or heading syntax, and before ``_`` where it could open or close emphasis;
    an underscore inside a word, as in ``thesis_step``, stays as it is), one line.
    """
    s = " ".join(str(text).split())
    s = _MD_SPECIAL.sub(r"\\\1", s)
    s = _MD_UNDERSCORE.sub(r"\\_", s)
    return s.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")


def html_escape(text: Any) -> str:
    """``text`` safe inside HTML text and attribute values, on one line."""
    return html.escape(" ".join(str(text).split()), quote=True)
