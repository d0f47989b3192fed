"""Numbers in the README and docs/*.md come from generated blocks (`<!-- NAME:begin -->` ...
`<!-- NAME:end -->`, written by examples/*.py), never typed: typed results go stale.

What counts as a number: a figure in the prose, outside code (commands, versions and names go in
`code`), outside links and pictures, not a list marker and not a reference ("Table 1", "Fig. 6",
"Figs 7-11", "Appendix C"). The README has none. docs/*.md still hold the prose moved out of the
README, with its typed numbers: tests/data/doc_numbers.json lists them per page (a ratchet). Any
number not listed there fails, so a changed or new one must come from a generated block; the list
only shrinks (remove a number from the prose, then `python tests/test_docs_numbers.py --update`)."""

from __future__ import annotations

import json
import re
import sys
from collections import Counter
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
PENDING = REPO / "tests" / "data" / "doc_numbers.json"

BLOCK = re.compile(r"<!--\s*([\w-]+):begin\s*-->.*?<!--\s*\1:end\s*-->", re.S)
FENCE = re.compile(r"^```.*?^```", re.S | re.M)
CODE = re.compile(r"`[^`\n]*`")
COMMENT = re.compile(r"<!--.*?-->", re.S)
TAG = re.compile(r"<[^>\n]+>")
LINK_TARGET = re.compile(r"\]\([^)\s]*\)")
LIST_MARKER = re.compile(r"^\s*\d+\.\s", re.M)
REFERENCE = re.compile(r"\b(?:Tables?|Figs?\.?|Figures?|Appendix|Eqs?\.?|Sections?|issues?)\s+"
                       r"\d+[A-Za-z]?(?:\s*(?:[-–]|,|and|&)\s*\d+[A-Za-z]?)*")
NUMBER = re.compile(r"(?<![\w.\-/])[-+−±]?\d+(?:[.,]\d+)*(?![\w])")


def prose(text: str) -> str:
    """The text with generated blocks, code, comments, tags, link targets, list markers and
    references taken out."""
    for pattern in (BLOCK, FENCE, COMMENT, CODE, TAG, LINK_TARGET, LIST_MARKER, REFERENCE):
        text = pattern.sub(" ", text)
    return text


def numbers(text: str) -> list[str]:
    return NUMBER.findall(prose(text))


def pages() -> list[Path]:
    return [REPO / "README.md", *sorted((REPO / "docs").glob("*.md"))]


def _found() -> dict[str, list[str]]:
    return {p.relative_to(REPO).as_posix(): numbers(p.read_text()) for p in pages()}


def test_readme_has_no_typed_number():
    found = numbers((REPO / "README.md").read_text())
    assert not found, f"README.md: numbers outside generated blocks: {found[:20]}"


def test_docs_numbers_come_from_generated_blocks():
    pending = json.loads(PENDING.read_text())
    bad = {}
    for page, found in _found().items():
        extra = Counter(found) - Counter(pending.get(page, []))
        if extra:
            bad[page] = sorted(extra.elements())[:20]
    assert not bad, ("numbers typed outside a generated block (make them come from examples/*.py, or write "
                     f"them without digits): {bad}")


def test_the_check_catches_a_typed_number():
    text = ("Fig. 6 and Table 2 are references; `--seconds 2` is code.\n\n<!-- x:begin -->\n40 pairs\n"
            "<!-- x:end -->\n\n1. a list\n\nThe median error is 7.4 % over 108 pairs.\n")
    assert numbers(text) == ["7.4", "108"]


if __name__ == "__main__" and sys.argv[1:] == ["--update"]:
    PENDING.write_text(json.dumps({k: sorted(v) for k, v in _found().items() if v and k != "README.md"},
                                  indent=1, ensure_ascii=False) + "\n")
    print(f"wrote {PENDING}: {sum(len(v) for k, v in _found().items() if k != 'README.md')} pending numbers")
