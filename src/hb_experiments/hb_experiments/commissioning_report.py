"""The commissioning report: one HTML page, a section a stage, from a run folder's record (no ROS import).

Each stage's section holds its verdict and reason, every figure with its uncertainty, limit and
pass/fail, and its files (PNG figures shown, other files linked), all relative to the run folder, so
the folder can be moved or archived whole. Written after every stage, so an interrupted run leaves a
report of what was done.
"""

from __future__ import annotations

import html
from pathlib import Path

from hb_experiments.commissioning import STAGES, CommissioningRecord, Figure, StageOutcome, Verdict

__all__ = ["REPORT_FILE", "render_report", "write_report"]

REPORT_FILE = "commissioning.html"

_STYLE = """body{font-family:sans-serif;max-width:60em;margin:auto}table{border-collapse:collapse}
td,th{border:1px solid #bbb;padding:2px 6px;text-align:left}.passed{color:#060}.failed,.error{color:#a00}
.interrupted{color:#a60}.stage{page-break-before:always}img{max-width:100%}"""


def _number(value: float | None) -> str:
    return "" if value is None else f"{value:.4g}"


def _figure_row(name: str, f: Figure) -> str:
    verdict = "" if f.passed is None else ("passed" if f.passed else "failed")
    cells = (name, _number(f.value), _number(f.uncertainty), f.unit, f.limit, verdict)
    return "<tr>" + "".join(f"<td class='{verdict}'>{html.escape(c)}</td>" for c in cells) + "</tr>"


def _file_item(name: str) -> str:
    ref = html.escape(name, quote=True)
    if name.endswith(".png"):
        return f"<figure><img src='{ref}' alt='{ref}'><figcaption>{ref}</figcaption></figure>"
    return f"<li><a href='{ref}'>{ref}</a></li>"


def _section(number: int, title: str, outcome: StageOutcome | None) -> str:
    head = f"<section class='stage'><h2>{number}. {html.escape(title)}</h2>"
    if outcome is None:
        return head + "<p>not run</p></section>"
    verdict = html.escape(outcome.verdict)
    parts = [head, f"<p class='{verdict}'><b>{verdict}</b>"
             + (f": {html.escape(outcome.reason)}" if outcome.reason else "")
             + f" (took {outcome.wall_time:.1f} s)</p>"]
    if outcome.figures:
        parts.append("<table><tr><th>figure</th><th>value</th><th>uncertainty</th><th>unit</th><th>limit</th>"
                     "<th></th></tr>" + "".join(_figure_row(n, f) for n, f in outcome.figures.items()) + "</table>")
    images = [f for f in outcome.files if f.endswith(".png")]
    others = [f for f in outcome.files if not f.endswith(".png")]
    parts += [_file_item(f) for f in images]
    if others:
        parts.append("<ul>" + "".join(_file_item(f) for f in others) + "</ul>")
    return "".join(parts) + "</section>"


def render_report(record: CommissioningRecord) -> str:
    """The report of ``record`` as one HTML document: a summary table, then a section per stage (its latest run)."""
    latest = {s.key: record.latest(s.key) for s in STAGES}
    rows = "".join(f"<tr><td>{i}</td><td>{html.escape(s.title)}</td>"
                   f"<td class='{(o.verdict if o else '')}'>{html.escape(o.verdict if o else 'not run')}</td></tr>"
                   for i, (s, o) in enumerate(((s, latest[s.key]) for s in STAGES), start=1))
    done = all(o is not None and o.verdict == Verdict.PASSED for o in latest.values())
    summary = "commissioned" if done else "not commissioned"
    body = "".join(_section(i, s.title, latest[s.key]) for i, s in enumerate(STAGES, start=1))
    return (f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>hbrig commissioning</title>"
            f"<style>{_STYLE}</style></head><body><h1>Commissioning: {summary}</h1>"
            f"<p>run folder {html.escape(str(record.folder))}</p>"
            f"<table><tr><th>#</th><th>stage</th><th>verdict</th></tr>{rows}</table>{body}</body></html>")


def write_report(record: CommissioningRecord) -> Path:
    """Write ``commissioning.html`` into the record's folder; returns its path."""
    path = record.folder / REPORT_FILE
    path.write_text(render_report(record))
    return path
