"""docs/README.md indexes every document in docs/, and every document it names exists."""

import re
from pathlib import Path

DOCS = Path(__file__).resolve().parents[1] / "docs"


def test_the_docs_index_names_every_document_and_only_existing_ones():
    linked = set(re.findall(r"\]\(([^)#]+)\)", (DOCS / "README.md").read_text()))
    present = {
        str(p.relative_to(DOCS))
        for p in DOCS.rglob("*")
        if p.is_file() and p.name != "README.md" and "__pycache__" not in p.parts
    }
    assert sorted(present - linked) == [], "documents missing from docs/README.md"
    assert sorted(linked - present) == [], "docs/README.md links documents that do not exist"
