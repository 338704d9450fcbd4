"""The report as one self-contained HTML page: the tables, the problem list and the figures as
``data:`` URIs, inline CSS, no scripts, no external references (it opens offline).
``html_dom_ids`` names the element ids a (browser) test can look for."""

from __future__ import annotations

import base64
import html
import re
from collections.abc import Iterable
from pathlib import Path

from steerlab.reporting.cells import paper_text
from steerlab.reporting.selection import Problem
from steerlab.reporting.tables import ReportTable, slug

#: the id of the HTML section holding the closed-loop table
CLOSED_LOOP_SECTION = "closed-loop"
#: the id of the HTML section holding the comparison with the reference row
COMPARISON_SECTION = "comparison"
#: the section of the held-out camera table
HELD_OUT_SECTION = "held-out-camera"
CSS = """
body { font-family: system-ui, sans-serif; margin: 2em; color: #1d1d1f; max-width: 1400px; }
h1 { font-size: 1.5em; } h2 { font-size: 1.2em; margin-top: 2em; }
table { border-collapse: collapse; margin: 1em 0; font-size: 0.9em; }
th, td { border: 1px solid #c8c8cc; padding: 0.3em 0.6em; }
thead th { background: #f0f0f3; }
td { text-align: right; white-space: nowrap; }
th[scope=row] { text-align: left; font-weight: normal; white-space: nowrap; }
td.paper-value { color: #555; background: #fafafa; }
td.incomplete, td.missing { background: #ffe9d6; color: #8a3b00; font-weight: bold; }
td.partial { background: #fff6d6; }
tr.baseline-row th, tr.baseline-row td { color: #555; font-style: italic; }
.status-complete { color: #1a6b2a; } .status-incomplete { color: #8a3b00; font-weight: bold; }
p.note { font-size: 0.85em; color: #444; max-width: 60em; }
img.report-figure { max-width: 100%; border: 1px solid #ddd; }
"""


def _html_table(table: ReportTable) -> str:
    esc = html.escape
    head = "".join(f'<th scope="col">{esc(h)}</th>' for h in table.header())
    lines = [
        f'<table id="{table.name}-table" class="report-table">',
        f"<thead><tr>{head}</tr></thead>",
        "<tbody>",
    ]
    for row in table.rows:
        cls = f"{row.kind}-row {'complete' if row.complete else 'incomplete'}"
        ds = f' data-dataset="{esc(row.dataset)}"' if row.dataset else ""
        cells = "".join(f'<th scope="row">{esc(label)}</th>' for label in row.labels)
        for col in table.columns:
            c = row.cells[col.key]
            dataset = col.dataset or row.dataset or ""
            cells += (
                f'<td class="cell {c.status}" data-dataset="{esc(dataset)}" '
                f'data-metric="{esc(col.metric)}">{esc(c.text)}</td>'
            )
            if col.paper:
                cells += (
                    f'<td class="paper-value" data-dataset="{esc(dataset)}" '
                    f'data-metric="{esc(col.metric)}">{esc(paper_text(col.metric, c.paper))}</td>'
                )
        lines.append(
            f'<tr id="{esc(row.id)}" class="{cls}" data-row="{esc(row.key)}"{ds}>{cells}</tr>'
        )
    lines.append("</tbody></table>")
    lines += [f'<p class="note">{esc(n)}</p>' for n in table.notes]
    return "\n".join(lines)


def _figure_id(name: str) -> str:
    return f"fig-{slug(Path(name).stem)}"


def html_report(
    paper: ReportTable,
    extended: ReportTable,
    figures: dict[str, Path],
    meta: dict[str, str] | None = None,
    closed_loop: ReportTable | None = None,
    comparison: ReportTable | None = None,
    held_out: ReportTable | None = None,
) -> str:
    """One self-contained HTML page: the tables (the comparison with the reference row, when
    given, in ``<section id="comparison">`` after the paper table; the closed-loop table, when
    there is one, in ``<section id="closed-loop">`` after that; the held-out camera table in
    ``<section id="held-out-camera">`` after that), the problem list, the figures as
    ``data:`` URIs; inline CSS, no scripts, no external references (``html_dom_ids`` names its
    ids)."""
    esc = html.escape
    problems = paper.problems
    bad = [p for p in problems if p.kind in Problem.INCOMPLETE]
    notes = [p for p in problems if p.kind not in Problem.INCOMPLETE]
    state = "incomplete" if bad else "complete"
    parts = [
        "<!DOCTYPE html>",
        '<html lang="en"><head><meta charset="utf-8">',
        f"<title>steerlab report: {esc(paper.experiment)}</title>",
        f"<style>{CSS}</style></head><body>",
        f"<h1>steerlab report: {esc(paper.experiment)}</h1>",
        f"<p>{esc(paper.title)}</p>",
    ]
    if meta:
        items = "".join(f"<li>{esc(k)}: {esc(str(v))}</li>" for k, v in meta.items())
        parts.append(f'<ul id="report-meta">{items}</ul>')
    summary = (
        f"INCOMPLETE: {len(bad)} expected runs did not finish; their cells say so"
        if bad
        else "complete: every expected run finished"
    )
    parts.append(f'<p id="report-status" class="status-{state}">{esc(summary)}</p>')
    if problems:
        items = "".join(
            f'<li class="problem {esc(p.kind)}">{esc(str(p))}</li>' for p in [*bad, *notes]
        )
        parts.append(f'<ul id="problems">{items}</ul>')
    parts += ["<h2>Paper table</h2>", _html_table(paper)]
    if comparison is not None:
        parts += [
            f'<section id="{COMPARISON_SECTION}">',
            "<h2>Against the reference row</h2>",
            _html_table(comparison),
            "</section>",
        ]
    if closed_loop is not None:
        parts += [
            f'<section id="{CLOSED_LOOP_SECTION}">',
            "<h2>Closed-loop table</h2>",
            _html_table(closed_loop),
            "</section>",
        ]
    if held_out is not None:
        parts += [
            f'<section id="{HELD_OUT_SECTION}">',
            "<h2>Held-out camera table</h2>",
            _html_table(held_out),
            "</section>",
        ]
    parts += ["<h2>Extended table</h2>", _html_table(extended)]
    parts.append("<h2>Figures</h2>")
    for name, path in figures.items():
        data = base64.b64encode(Path(path).read_bytes()).decode("ascii")
        fid = _figure_id(name)
        parts.append(
            f'<figure id="{fid}"><img id="img-{fid[4:]}" class="report-figure" '
            f'alt="{esc(Path(name).stem)}" src="data:image/png;base64,{data}">'
            f"<figcaption>{esc(Path(name).name)}</figcaption></figure>"
        )
    parts.append("</body></html>")
    return "\n".join(parts) + "\n"


def html_dom_ids(
    paper: ReportTable,
    extended: ReportTable,
    figures: Iterable[str],
    closed_loop: ReportTable | None = None,
    comparison: ReportTable | None = None,
    held_out: ReportTable | None = None,
) -> dict:
    """The element ids ``html_report`` writes, for a (browser) test to look for::

    {"tables": ["paper-table", "extended-table"], "status": "report-status",
     "rows": {"paper-table": [...], "extended-table": [...]},  # <tr id=...>
     "figures": [...], "images": [...]}  # <figure id="fig-X">, <img id="img-X" src="data:...">

    With a comparison table, "tables" and "rows" also hold ``comparison-table`` (after
    ``paper-table``) and "sections" holds ``comparison``; with a closed-loop table they hold
    ``closed_loop-table`` (after those) and ``closed-loop`` (else "sections" is []).

    Rows carry ``class="run-row|baseline-row complete|incomplete"`` and ``data-row``; cells
    ``class="cell <status>"`` (``Cell.status``) with ``data-dataset`` and ``data-metric``;
    paper values ``class="paper-value"``; the problem list is ``<ul id="problems">`` with
    ``<li class="problem <kind>">``.
    """
    figs = [_figure_id(n) for n in figures]
    tables = [t for t in (paper, comparison, closed_loop, held_out, extended) if t is not None]
    sections = [COMPARISON_SECTION] if comparison is not None else []
    sections += [CLOSED_LOOP_SECTION] if closed_loop is not None else []
    sections += [HELD_OUT_SECTION] if held_out is not None else []
    return {
        "tables": [f"{t.name}-table" for t in tables],
        "status": "report-status",
        "rows": {f"{t.name}-table": [r.id for r in t.rows] for t in tables},
        "sections": sections,
        "figures": figs,
        "images": [f"img-{f[4:]}" for f in figs],
    }


def external_references(page: str) -> list[str]:
    """The ``src``/``href``/``url(...)`` targets in ``page`` that are not ``data:`` URIs or
    in-page anchors (an offline page has none)."""
    refs = re.findall(r"""(?:src|href)\s*=\s*["']?([^"'\s>]+)""", page, flags=re.I)
    refs += re.findall(r"""url\(\s*["']?([^"')]+)""", page, flags=re.I)
    refs += re.findall(r"@import\s+[\"']?([^\"';\s]+)", page, flags=re.I)
    return [r for r in refs if not r.startswith(("data:", "#"))]
