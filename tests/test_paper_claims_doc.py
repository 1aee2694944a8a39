"""docs/paper_claims.md is what the generator writes from the code now (it is never edited by hand)."""

from __future__ import annotations

from pathlib import Path

from hb_analysis.paper_claims import all_claims, render_markdown

ROOT = Path(__file__).resolve().parent.parent


def test_committed_paper_claims_report_is_generated_from_the_code():
    committed = (ROOT / "docs" / "paper_claims.md").read_text()
    assert committed == render_markdown(all_claims()), \
        "run: source scripts/env.sh && python -m hb_analysis.paper_claims"


def test_readme_and_the_model_doc_link_the_report():
    assert "docs/paper_claims.md" in (ROOT / "README.md").read_text()
    text = (ROOT / "docs" / "model_and_control.md").read_text()
    assert "## What the paper's numbers say" in text and "(paper_claims.md)" in text
