"""docs/paper_claims.md is what the generator writes from the code now (it is never edited by hand)."""

from __future__ import annotations

import pytest
from pathlib import Path

from hb_analysis.generated_text import differences
from hb_analysis.paper_claims import all_claims, render_markdown

ROOT = Path(__file__).resolve().parent.parent
FIGURE_TOLERANCE = 0.02
"""Relative difference allowed between a committed figure and the one computed here. The paper's pure SFC
has near-coincident poles (-84, -84.001, ...): its pole-placement gain depends on the machine's rounding
(measured on two machines: offset 15.965 against 15.955 um, 2 % settling 87 against 88 ms)."""


@pytest.mark.slow
def test_committed_paper_claims_report_is_generated_from_the_code():
    committed = (ROOT / "docs" / "paper_claims.md").read_text()
    problems = differences(committed, render_markdown(all_claims()), FIGURE_TOLERANCE)
    assert not problems, ["run: source scripts/env.sh && python -m hb_analysis.paper_claims", *problems]


def test_readme_and_the_model_doc_link_the_report():
    assert "docs/paper_claims.md" in (ROOT / "README.md").read_text()
    text = (ROOT / "docs" / "model_and_control.md").read_text()
    assert "## What the paper's numbers say" in text and "(paper_claims.md)" in text
