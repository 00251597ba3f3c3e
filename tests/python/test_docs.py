"""The documentation is self-contained: code and docs cite only what a clone holds (the
paper's equations and sections, vendor manuals, pages of docs/), and every docs/ page and
section they cite exists."""

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]

#: What a citation may point into, besides the paper and the manuals.
SOURCE_DIRS = ("python", "cpp", "include", "docs", "tests", "scripts", ".ci", "bench")
SOURCE_FILES = ("README.md", "CMakeLists.txt", "pyproject.toml", ".clang-format")
TEXT_SUFFIXES = {
    ".py",
    ".hpp",
    ".cpp",
    ".h",
    ".md",
    ".toml",
    ".txt",
    ".cmake",
    ".sh",
    ".yml",
    ".yaml",
    ".cfg",
    ".ini",
    ".json",
    ".in",
}
SKIP_PARTS = {"__pycache__", ".pytest_cache", "build", ".venv"}

#: A specification document that is not part of the repository, cited by name, or a
#: numbered request of a tracker a clone does not hold ("issue 6").
OUTSIDE_DOCUMENT = re.compile(r"\bSPEC\b|\bSPEC\.md\b|(?i:\bspec\.md\b|\bissues? #?[0-9]+\b)")
#: A docs/ page cited from anywhere (docs/<page>.md).
DOCS_PAGE = re.compile(r"docs/([A-Za-z0-9_.-]+?\.md)\b")
#: A docs/ page with the section cited by name: docs/<page>.md, "Section" or (…, ("Section")).
DOCS_SECTION = re.compile(r'docs/([A-Za-z0-9_.-]+?\.md)(?:,[\s/#*]*|[\s/#*]*\()\\?"([^"\\]+)\\?"')
#: Comment leaders inside a section name that a comment wraps over two lines.
COMMENT_LEADER = re.compile(r"\s*\n\s*(?:///|//|#)?\s*")
#: A relative Markdown link from one page to another: [text](name.md) or [text](name.md#x).
MD_LINK = re.compile(r"\]\(([^)#:\s]+\.md)(?:#[^)]*)?\)")


def source_files():
    files = [ROOT / f for f in SOURCE_FILES if (ROOT / f).is_file()]
    for d in SOURCE_DIRS:
        for p in sorted((ROOT / d).rglob("*")):
            rel = p.relative_to(ROOT)
            if p.is_file() and p.suffix in TEXT_SUFFIXES and not SKIP_PARTS & set(rel.parts):
                files.append(p)
    return files


def read(path):
    return path.read_text(encoding="utf-8", errors="replace")


def headings(page):
    """Section titles of a Markdown page, without the leading #s."""
    return [m.group(1).strip() for m in re.finditer(r"^#+\s+(.*)$", read(page), re.M)]


def test_the_sources_are_found():
    names = {p.relative_to(ROOT).as_posix() for p in source_files()}
    assert "README.md" in names
    assert "docs/conventions.md" in names
    assert "include/ptinav/frames.hpp" in names
    assert "python/ptinav/core/__init__.py" in names
    assert "tests/python/test_docs.py" in names


def test_no_document_outside_the_repository_is_cited():
    hits = []
    for path in source_files():
        if path == Path(__file__).resolve():
            continue
        for n, line in enumerate(read(path).splitlines(), 1):
            if OUTSIDE_DOCUMENT.search(line):
                hits.append(f"{path.relative_to(ROOT)}:{n}: {line.strip()}")
    assert not hits, "cite the paper, a manual or a docs/ page (docs/conventions.md) instead:\n" + "\n".join(
        hits
    )


@pytest.mark.parametrize("directory", ["python", "cpp", "include", "docs"])
def test_the_letters_of_that_citation_appear_nowhere_in_the_core_directories(directory):
    # The plain substring, case-sensitive, as a reviewer would grep for it: an identifier
    # that merely contains it would hide a citation from that grep.
    letters = "SP" + "EC"
    hits = [
        f"{p.relative_to(ROOT)}:{n}"
        for p in source_files()
        if p.relative_to(ROOT).parts[0] == directory
        for n, line in enumerate(read(p).splitlines(), 1)
        if letters in line
    ]
    assert not hits, hits


def test_every_cited_docs_page_exists():
    missing = []
    for path in source_files():
        for n, line in enumerate(read(path).splitlines(), 1):
            for name in DOCS_PAGE.findall(line):
                if not (ROOT / "docs" / name).is_file():
                    missing.append(f"{path.relative_to(ROOT)}:{n}: docs/{name}")
    assert not missing, "\n".join(missing)


def test_every_relative_link_between_pages_resolves():
    broken = []
    pages = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
    for page in pages:
        for n, line in enumerate(read(page).splitlines(), 1):
            for target in MD_LINK.findall(line):
                if not (page.parent / target).resolve().is_file():
                    broken.append(f"{page.relative_to(ROOT)}:{n}: {target}")
    assert not broken, "\n".join(broken)


def test_every_cited_docs_section_exists():
    missing = []
    found = 0
    for path in source_files():
        for m in DOCS_SECTION.finditer(read(path)):
            name, section = m.group(1), " ".join(COMMENT_LEADER.sub(" ", m.group(2)).split())
            page = ROOT / "docs" / name
            if not page.is_file():
                continue  # reported by test_every_cited_docs_page_exists
            found += 1
            if not any(re.match(re.escape(section) + r"(\W|$)", h) for h in headings(page)):
                n = read(path).count("\n", 0, m.start()) + 1
                missing.append(f'{path.relative_to(ROOT)}:{n}: docs/{name}, "{section}"')
    assert found > 10  # the pattern still finds the citations
    assert not missing, "\n".join(missing)


def test_conventions_page_states_what_the_code_relies_on():
    text = read(ROOT / "docs" / "conventions.md")
    for needed in (
        "REP-103",
        "Rz(ψ)·Ry(θ)·Rx(φ)",
        "[0, 2π)",
        "nose down",
        "β_i = (i − 90)°",
        "13.3 ms",
        "Rows go with +y",
        "Eq. 15",
        "Where the paper is silent",
    ):
        assert needed in text, needed
