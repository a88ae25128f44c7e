"""The README and the results record: the result files they name exist, their links resolve, their tables are whole."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ("README.md", "benchmarks/results/README.md", *(str(p.relative_to(ROOT)) for p in sorted((ROOT / "docs").glob("*.md"))))
#: words of a lab notebook, not of docs about what the project is
NARRATION = re.compile(r"\bsessions?\b|in progress|no result yet|in the last check|shared/reference", re.IGNORECASE)


def expand_braces(pattern: str) -> list[str]:
    """``a.{json,png}`` -> ``["a.json", "a.png"]`` (shell brace expansion, nested braces not needed)."""
    match = re.search(r"\{([^{}]*)\}", pattern)
    if match is None:
        return [pattern]
    head, tail = pattern[: match.start()], pattern[match.end() :]
    return [path for option in match.group(1).split(",") for path in expand_braces(head + option + tail)]


def named_result_files(text: str) -> set[str]:
    """Every ``benchmarks/results/...`` path a text names, except a command's ``--output`` (it may not have run)."""
    text = re.sub(r"--output\s+\S+", "", text)
    names = re.findall(r"benchmarks/results/[\w.{},*\-]+", text)
    return {path for name in names for path in expand_braces(name.rstrip(".,-"))}


def test_expand_braces() -> None:
    assert expand_braces("a.{json,*.png}") == ["a.json", "a.*.png"]
    assert expand_braces("a_{1,2}.{x,y}") == ["a_1.x", "a_1.y", "a_2.x", "a_2.y"]
    assert expand_braces("plain.json") == ["plain.json"]


def test_named_result_files_skips_outputs() -> None:
    text = "see `benchmarks/results/a.{json,png}`; `learning.py --output benchmarks/results/b.json`."
    assert named_result_files(text) == {"benchmarks/results/a.json", "benchmarks/results/a.png"}


@pytest.mark.parametrize("doc", DOCS)
def test_result_files_named_in_docs_exist(doc: str) -> None:
    missing = [path for path in named_result_files((ROOT / doc).read_text()) if not list(ROOT.glob(path))]
    assert not missing, f"{doc} names result files that do not exist: {sorted(missing)}"


def github_anchor(heading: str) -> str:
    """The anchor GitHub gives a markdown heading: lower case, punctuation dropped, spaces as ``-``."""
    return re.sub(r"[^\w\- ]", "", heading.strip().lower()).replace(" ", "-")


def test_github_anchor() -> None:
    assert github_anchor("ML1-Reach") == "ml1-reach"
    assert github_anchor("Quick start: the two commands") == "quick-start-the-two-commands"


@pytest.mark.parametrize("doc", [*DOCS, "CHANGELOG.md"])
def test_docs_do_not_narrate_status_or_cite_outside_files(doc: str) -> None:
    found = [
        (k + 1, m.group(0)) for k, line in enumerate((ROOT / doc).read_text().splitlines()) for m in NARRATION.finditer(line)
    ]
    assert not found, f"{doc}: status narration or a citation outside the repository at (line, text) {found}"


def test_code_does_not_cite_files_outside_the_repository() -> None:
    files = [*ROOT.glob("sb3_trmrl/**/*.py"), *ROOT.glob("benchmarks/**/*.py"), *ROOT.glob("zoo_configs/*.yml")]
    citing = [str(path.relative_to(ROOT)) for path in files if "shared/reference" in path.read_text()]
    assert not citing, f"these files cite shared/reference, which is not in the repository: {citing}"
    narrating = [str(path.relative_to(ROOT)) for path in ROOT.glob("zoo_configs/*.yml") if NARRATION.search(path.read_text())]
    assert not narrating, f"these configs narrate status: {narrating}"


def test_readme_is_short() -> None:
    assert len((ROOT / "README.md").read_bytes()) <= 12_500


@pytest.mark.parametrize("doc", DOCS)
def test_links_in_docs_resolve(doc: str) -> None:
    path = ROOT / doc
    text = path.read_text()
    anchors = {github_anchor(heading) for heading in re.findall(r"^#+ (.+)$", text, flags=re.MULTILINE)}
    links = re.findall(r"\]\(([^)\s]+)\)", text)
    assert links or doc.startswith("docs/"), f"{doc} has no links to check"
    broken = []
    for link in links:
        target, _, anchor = link.partition("#")
        if "://" in target:
            continue
        if target and not (path.parent / target).exists():
            broken.append(link)
        elif not target and anchor not in anchors:
            broken.append(link)
    assert not broken, f"{doc} has links to missing files or headings: {broken}"


def table_row_widths(text: str) -> list[tuple[int, int, int]]:
    """``(line number, cells, header cells)`` of every markdown table row, a ``|`` inside a code span not counted."""

    def width(row: str) -> int:
        return len(re.sub(r"`[^`]*`", "", row).replace("\\|", "").strip().strip("|").split("|"))

    lines = text.split("\n")
    rows = []
    for k in range(1, len(lines)):
        if re.fullmatch(r"\s*\|[\s:|-]+\|\s*", lines[k]) and lines[k - 1].lstrip().startswith("|"):
            header = width(lines[k - 1])
            end = k + 1
            while end < len(lines) and lines[end].lstrip().startswith("|"):
                rows.append((end + 1, width(lines[end]), header))
                end += 1
    return rows


def test_table_row_widths() -> None:
    text = "| a | b |\n|---|---|\n| `x | y` | 2 |\n| 3 |\n"
    assert table_row_widths(text) == [(3, 2, 2), (4, 1, 2)]


@pytest.mark.parametrize("doc", DOCS)
def test_table_rows_match_their_header(doc: str) -> None:
    rows = table_row_widths((ROOT / doc).read_text())
    assert rows or doc.startswith("docs/"), f"{doc} has no tables to check"
    wrong = [(line, cells, header) for line, cells, header in rows if cells != header]
    assert not wrong, f"{doc}: rows (line, cells, header cells) whose width differs from their header: {wrong}"
