"""The one fixed-width text table every command prints (results, drive report, paper table):
the first column left-aligned, the others right-aligned, two spaces between columns."""

from __future__ import annotations

from collections.abc import Sequence


def text_table(
    header: Sequence[str],
    rows: Sequence[Sequence[str]],
    *,
    min_widths: Sequence[int] = (),
    rule: str = "",
) -> str:
    """``header`` and ``rows`` (cells already formatted as text) as aligned lines.

    ``min_widths``: the narrowest each column may be (columns beyond it: their widest cell).
    ``rule``: a character repeated under the header (``"-"``), or nothing."""
    table = [list(header), *(list(r) for r in rows)]
    n = len(header)
    if any(len(r) != n for r in table):
        raise ValueError(f"every row needs {n} cells (the header's)")
    widths = [
        max([len(r[i]) for r in table] + [min_widths[i] if i < len(min_widths) else 0])
        for i in range(n)
    ]
    lines = [
        "  ".join(
            c.ljust(w) if i == 0 else c.rjust(w)
            for i, (c, w) in enumerate(zip(r, widths, strict=True))
        )
        for r in table
    ]
    if rule:
        lines.insert(1, rule * len(lines[0]))
    return "\n".join(lines)
