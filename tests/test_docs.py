"""docs/ and README: nothing points outside the repository; every cited theory section exists."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_readme_and_docs_point_inside_the_repository():
    texts = {p: p.read_text(encoding="utf-8") for p in [ROOT / "README.md",
                                                        *sorted((ROOT / "docs").glob("*.md"))]}
    assert len(texts) >= 4          # README + theory, formats, guide
    for path, text in texts.items():
        assert "../shared" not in text and "FORMULAS.md" not in text, path
    readme = texts[ROOT / "README.md"]
    for doc in ("docs/theory.md", "docs/formats.md", "docs/guide.md"):
        assert doc in readme and (ROOT / doc).exists()
    for path, text in texts.items():                         # every relative link resolves
        for target in re.findall(r"\]\(([^)#:]+)(?:#[^)]*)?\)", text):
            assert (path.parent / target).exists(), f"{path.name}: broken link {target}"


def test_every_cited_section_exists_in_the_theory():
    """Docstrings cite "docs/theory.md §N" (or, until they are all updated, "docs/theory.md §N" with
    the same numbers): each cited section must be a heading of docs/theory.md."""
    theory = (ROOT / "docs" / "theory.md").read_text(encoding="utf-8")
    sections = set(re.findall(r"^#+ §(\d+[a-z]?)\b", theory, flags=re.M))
    cited = {}
    for path in [*(ROOT / "src").rglob("*.py"), *(ROOT / "planners").rglob("*.py")]:
        for sec in re.findall(r"(?:docs/theory\.md|FORMULAS(?:\.md)?)\s*§\s*(\d+[a-z]?)",
                              path.read_text(encoding="utf-8")):
            cited.setdefault(sec, path.name)
    assert cited, "no citation found: the pattern is wrong"
    missing = {s: f for s, f in cited.items() if s not in sections}
    assert not missing, f"sections cited but not in docs/theory.md: {missing}"
    assert {str(i) for i in range(1, 14)} | {"6b"} <= sections
