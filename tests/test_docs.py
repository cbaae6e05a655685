"""The documentation: docs/results.md is generated from the committed summary files, and every link resolves."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from benchmark_scripts import load_benchmark

REPO = Path(__file__).resolve().parent.parent
DOC_FILES = [REPO / "README.md", *sorted((REPO / "docs").glob("*.md"))]


results_doc = load_benchmark("results_doc")


# ------------------------------------------------------------------------------------------- docs/results.md


def test_results_doc_is_up_to_date() -> None:
    """docs/results.md is what `python benchmarks/results_doc.py` writes from the template and the summaries."""
    problem = results_doc.check()
    assert problem is None, problem


def _tree(root: Path, template: str, files: dict[str, str]) -> Path:
    for name, text in files.items():
        (root / name).parent.mkdir(parents=True, exist_ok=True)
        (root / name).write_text(text)
    (root / "docs").mkdir(exist_ok=True)
    (root / "docs" / "results.template.md").write_text(template)
    return root


def test_generator_replaces_placeholders_and_check_sees_staleness(tmp_path: Path) -> None:
    table = "| a | b |\n|---|---|\n| 1 | 2 |\n"
    root = _tree(
        tmp_path,
        "# Results\n\nBefore.\n\n{{include benchmarks/results/lane/summary.md}}\n\nAfter.\n",
        {"benchmarks/results/lane/summary.md": table},
    )
    text = results_doc.generate(root)
    assert text.startswith(results_doc.HEADER)
    assert "Before.\n\n| a | b |\n|---|---|\n| 1 | 2 |\n\nAfter.\n" in text
    assert "{{include" not in text

    assert "missing" in results_doc.check(root)
    results_doc.write(root)
    assert results_doc.check(root) is None
    # A summary file changes (a new run): the generated page is stale until it is written again
    (root / "benchmarks/results/lane/summary.md").write_text(table.replace("| 2 |", "| 3 |"))
    problem = results_doc.check(root)
    assert problem is not None and "docs/results.md is stale" in problem


def test_check_mode_exits_1_naming_the_file(tmp_path: Path, monkeypatch, capsys) -> None:
    root = _tree(tmp_path, "{{include benchmarks/results/s.md}}\n", {"benchmarks/results/s.md": "| x |\n"})
    monkeypatch.setattr(results_doc, "REPO", root)
    assert results_doc.main(["--check"]) == 1
    assert "docs/results.md" in capsys.readouterr().out
    assert results_doc.main([]) == 0
    assert results_doc.main(["--check"]) == 0


def test_missing_include_is_an_error_naming_it(tmp_path: Path) -> None:
    root = _tree(tmp_path, "text\n{{include benchmarks/results/gone/summary.md}}\n", {})
    with pytest.raises(results_doc.IncludeError, match=r"results\.template\.md:2.*benchmarks/results/gone/summary\.md"):
        results_doc.generate(root)


@pytest.mark.parametrize(
    "line",
    [
        "{{include benchmarks/results/../../README.md}}",
        "{{include README.md}}",
        "{{include /etc/hostname.md}}",
        "{{include benchmarks/results/log.txt}}",
        "{{inclde benchmarks/results/s.md}}",
    ],
)
def test_bad_placeholders_are_errors(tmp_path: Path, line: str) -> None:
    root = _tree(tmp_path, f"{line}\n", {"benchmarks/results/s.md": "| x |\n", "README.md": "x\n"})
    with pytest.raises(results_doc.IncludeError):
        results_doc.generate(root)


# ------------------------------------------------------------------------------------------------ links

FENCE = re.compile(r"^(```|~~~).*?^\1", re.MULTILINE | re.DOTALL)
LINK = re.compile(r"\]\(\s*([^)\s]+)(?:\s+\"[^\"]*\")?\s*\)")
HEADING = re.compile(r"^(#{1,6})\s+(.*?)\s*#*\s*$", re.MULTILINE)


def _without_code_blocks(text: str) -> str:
    return FENCE.sub("", text)


def _anchors(path: Path) -> set[str]:
    """GitHub's heading anchors of a markdown file: lower case, punctuation dropped, spaces to hyphens, repeats
    numbered."""
    seen: dict[str, int] = {}
    anchors = set()
    for match in HEADING.finditer(_without_code_blocks(path.read_text())):
        slug = re.sub(r"[^\w\- ]", "", match.group(2).strip().lower()).replace(" ", "-")
        count = seen.get(slug, 0)
        seen[slug] = count + 1
        anchors.add(slug if count == 0 else f"{slug}-{count}")
    return anchors


def _links(path: Path) -> list[str]:
    return LINK.findall(_without_code_blocks(path.read_text()))


def test_doc_files_are_found() -> None:
    names = {p.name for p in DOC_FILES}
    assert {"README.md", "algorithm.md", "reliability.md", "results.md", "results.template.md"} <= names


@pytest.mark.parametrize("path", DOC_FILES, ids=lambda p: str(p.relative_to(REPO)))
def test_no_path_outside_the_repository(path: Path) -> None:
    text = path.read_text()
    assert "../" not in text, f"{path.relative_to(REPO)} refers to a path outside the repository"
    for target in _links(path):
        assert not target.startswith("/"), f"{path.relative_to(REPO)}: absolute link {target}"


@pytest.mark.parametrize("path", DOC_FILES, ids=lambda p: str(p.relative_to(REPO)))
def test_relative_links_point_to_existing_files(path: Path) -> None:
    broken = []
    for target in _links(path):
        if re.match(r"^[a-z][a-z0-9+.-]*:", target):  # https:, mailto:, ...
            continue
        file_part, _, anchor = target.partition("#")
        linked = (path.parent / file_part).resolve() if file_part else path
        if not linked.is_relative_to(REPO) or not linked.exists():
            broken.append(f"{target} (no such file)")
        elif anchor and linked.suffix == ".md" and anchor not in _anchors(linked):
            broken.append(f"{target} (no heading with anchor #{anchor} in {linked.name})")
    assert not broken, f"{path.relative_to(REPO)}: broken links: {broken}"
