"""The paper-claims report rendered: Markdown (docs/paper_claims.md) and a CSV summary (no ROS import)."""

from __future__ import annotations

import csv
import io

from hb_analysis.paper_claim_result import ClaimResult

def _cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def render_markdown(results: list[ClaimResult]) -> str:
    """The report: summary table, then one section per claim."""
    lines = ["# What the paper's numbers say", "",
             "Generated from the code by `python -m hb_analysis.paper_claims` (console script "
             "`paper_claims_report`); do not edit by hand. Each numeric claim of Chuang, Chen & Tu, *Active "
             "control of multi-input hydraulic journal bearing system*, checked against the repository's model "
             "(`hb_model.bearing`, `hb_model.valve`, `hb_controller.design`, the in-process loop "
             "`hb_analysis.reference`).", "",
             "| # | claim | paper | model | verdict |", "|---|---|---|---|---|"]
    lines += [f"| {i} | [{_cell(r.title)}](#{i}-{r.key.replace('_', '-')}) | {_cell(r.paper)} | {_cell(r.model)} | "
              f"**{r.verdict.value}** |" for i, r in enumerate(results, 1)]
    for i, r in enumerate(results, 1):
        lines += ["", f"<a id=\"{i}-{r.key.replace('_', '-')}\"></a>", f"## {i}. {r.title}", "",
                  f"- where: {r.where}", f"- paper: {r.paper}", f"- model: {r.model}",
                  f"- verdict: **{r.verdict.value}**", "", r.explanation]
        if r.details:
            lines += ["", *r.details]
    return "\n".join(lines) + "\n"


def render_csv(results: list[ClaimResult]) -> str:
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(["key", "claim", "where", "paper", "model", "verdict"])
    for r in results:
        writer.writerow([r.key, r.title, r.where, r.paper, r.model, r.verdict.value])
    return buf.getvalue()
