"""docs/decisions/index.md lists every decision page, and every page it links exists."""

import re
from pathlib import Path

DECISIONS = Path(__file__).resolve().parents[1] / "docs" / "decisions"


def test_the_index_lists_every_decision_page_and_no_missing_one():
    linked = set(re.findall(r"\]\(([\w.-]+\.md)\)", (DECISIONS / "index.md").read_text()))
    pages = {p.name for p in DECISIONS.glob("*.md")} - {"index.md"}
    assert linked - pages == set(), "index.md links pages that do not exist"
    assert pages - linked == set(), "decision pages missing from index.md"
