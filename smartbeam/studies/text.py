"""Plain-text tables for the command line and the report."""
from __future__ import annotations

__all__ = ["table"]


def table(headers, rows) -> str:
    """A right-aligned text table with a dashed rule under the headers.

    Parameters
    ----------
    headers : sequence
        The column headers (each shown with ``str``).
    rows : iterable of sequence
        The rows, one cell per header (each shown with ``str``).

    Returns
    -------
    str
        The table's lines (no trailing newline).
    """
    cells = [[str(h) for h in headers]] + [[str(c) for c in r] for r in rows]
    widths = [max(len(r[i]) for r in cells) for i in range(len(headers))]
    line = "  ".join("-" * w for w in widths)
    out = ["  ".join(c.rjust(w) for c, w in zip(cells[0], widths)), line]
    out += ["  ".join(c.rjust(w) for c, w in zip(r, widths)) for r in cells[1:]]
    return "\n".join(out)
