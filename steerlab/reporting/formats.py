"""A report table as GitHub Markdown, a LaTeX ``tabular`` and CSV in long form.

pandas writes the CSV. Markdown and LaTeX are written here: pandas' ``to_markdown`` pads the
columns (and needs ``tabulate``), and its LaTeX writer has no rule before the reference rows."""

from __future__ import annotations

import re
from collections.abc import Iterable
from pathlib import Path

from steerlab.files import write_text
from steerlab.reporting.selection import Problem
from steerlab.reporting.tables import ReportTable


def incomplete_lines(problems: Iterable[Problem]) -> list[str]:
    """The problems that make a report incomplete (missing, failed, unfinished runs)."""
    return [str(p) for p in problems if p.kind in Problem.INCOMPLETE]


def to_markdown(table: ReportTable, problems: bool = True) -> str:
    """The table as GitHub Markdown, with its notes and (``problems``) the incomplete runs."""

    def line(cells: list[str]) -> str:
        return "| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |"

    head = table.header()
    align = ["---"] * len(table.index) + ["---:"] * (len(head) - len(table.index))
    out = [line(head), "|" + "|".join(align) + "|"]
    out += [line(cells) for cells in table.body()]
    out += [""] + table.notes
    bad = incomplete_lines(table.problems) if problems else []
    if bad:
        out += ["", f"INCOMPLETE: {len(bad)} expected runs did not finish:"]
        out += [f"- {p}" for p in bad]
    return "\n".join(out) + "\n"


_LATEX_SPECIAL = {
    "\\": r"\textbackslash{}",
    "&": r"\&",
    "%": r"\%",
    "$": r"\$",
    "#": r"\#",
    "_": r"\_",
    "{": r"\{",
    "}": r"\}",
    "~": r"\textasciitilde{}",
    "^": r"\textasciicircum{}",
    "|": r"\textbar{}",
    ">=": r"$\geq$",
}
_LATEX_PATTERN = re.compile(
    "|".join(re.escape(k) for k in sorted(_LATEX_SPECIAL, key=len, reverse=True))
)


def _latex(text: str) -> str:
    text = _LATEX_PATTERN.sub(lambda m: _LATEX_SPECIAL[m.group(0)], text)
    return text.replace("±", r"$\pm$")


def to_latex(table: ReportTable) -> str:
    """The table as a LaTeX ``tabular`` (needs ``\\usepackage{booktabs}``), notes as comments,
    a rule before the reference rows."""
    head = table.header()
    spec = "l" * len(table.index) + "r" * (len(head) - len(table.index))
    out = [f"% steerlab report: {table.experiment}, {table.name} table ({table.title})"]
    out += [f"% {n}" for n in table.notes]
    out += [f"% {p}" for p in incomplete_lines(table.problems)]
    out += [f"\\begin{{tabular}}{{{spec}}}", r"\toprule"]
    out.append(" & ".join(_latex(h) for h in head) + r" \\")
    out.append(r"\midrule")
    previous = None
    for row, cells in zip(table.rows, table.body(), strict=True):
        if row.kind == "baseline" and previous != "baseline":
            out.append(r"\midrule")
        previous = row.kind
        out.append(" & ".join(_latex(c) for c in cells) + r" \\")
    out += [r"\bottomrule", r"\end{tabular}"]
    return "\n".join(out) + "\n"


def to_csv(table: ReportTable, path: str | Path | None = None) -> str:
    """The table in long form (one line per cell: ``table, row_id, row, label, dataset, metric,
    unit, mean, std, n, expected, status, text, paper``; the comparison table: its
    ``long_form``); written to ``path`` if given."""
    frame = table.tidy() if table.long_form is None else table.long_form
    text = frame.to_csv(index=False)
    if path is not None:
        write_text(path, text)
    return text
