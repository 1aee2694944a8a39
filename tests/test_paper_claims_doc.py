"""docs/paper_claims.md is what the generator writes from the code now (it is never edited by hand)."""

from __future__ import annotations

from pathlib import Path

from hb_experiments.paper_claims import all_claims, render_markdown

ROOT = Path(__file__).resolve().parent.parent


def test_committed_paper_claims_report_is_generated_from_the_code():
    committed = (ROOT / "docs" / "paper_claims.md").read_text()
    assert committed == render_markdown(all_claims()), \
        "run: source scripts/env.sh && python -m hb_experiments.paper_claims"


def test_readme_links_the_report():
    text = (ROOT / "README.md").read_text()
    assert "## What the paper's numbers say" in text and "docs/paper_claims.md" in text
