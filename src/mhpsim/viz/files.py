"""Writing a Matplotlib figure so that the same drawing gives the same bytes.

Matplotlib stamps an SVG with the date and draws its element ids from a random salt, and a PDF
with its creation date: two runs with equal results would write different files.
:func:`save_figure` leaves the dates out and fixes the salt (Matplotlib's ``svg.hashsalt``); a
PNG already carries neither.
"""
from __future__ import annotations

#: the salt of the SVG element ids (any fixed string: the ids only need to be unique in a file)
SVG_SALT = "mhpsim"


def save_figure(fig, target, dpi: float, fmt: str) -> None:
    """``fig.savefig(target, dpi=dpi, format=fmt)`` with no date and fixed SVG ids.

    target: a path or a binary file object; fmt: ``"png"``, ``"svg"``, ``"pdf"`` (any format
    Matplotlib writes)."""
    import matplotlib
    fmt = fmt.lower()
    meta = {"svg": {"Date": None}, "pdf": {"CreationDate": None}}.get(fmt)
    with matplotlib.rc_context({"svg.hashsalt": SVG_SALT}):
        fig.savefig(target, dpi=dpi, format=fmt, **({"metadata": meta} if meta else {}))
