"""Text in figure data is plotly's: a small HTML dialect (``<br>``, ``<b>``, ``&lt;`` …), which
plotly.js parses for titles, legends, tick labels and annotations.  Text a user typed (a subject
id, a grasp label, a recording name) must reach it escaped, or ``S9 <b>`` is drawn bold and
``A&B`` loses its ampersand; the figure builders write plain text (newlines as ``\\n``) and pass
their result through :func:`plotly_text` once."""

from __future__ import annotations

import html

__all__ = ["plotly_text", "plain_text"]


def plotly_text(obj):
    """``obj`` (a figure dict, a list, a string) with every string escaped for plotly.js
    (``&``, ``<``, ``>`` as entities, which plotly decodes) and ``\\n`` as ``<br>``."""
    if isinstance(obj, str):
        return html.escape(obj, quote=False).replace("\n", "<br>")
    if isinstance(obj, dict):
        return {k: plotly_text(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [plotly_text(v) for v in obj]
    return obj


def plain_text(s: str) -> str:
    """The inverse of :func:`plotly_text` for one string: what plotly draws, as plain text
    (``<br>`` as a newline, entities decoded) — for renderers that are not plotly (the PDF)."""
    return html.unescape(s.replace("<br>", "\n"))
