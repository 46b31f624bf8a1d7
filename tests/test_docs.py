"""The README stays a short user's guide whose set-up commands are the Makefile's, and every
link to a study in docs/RESULTS.md (from the README, the configs, the code, the docs) names a
heading that exists there."""

from __future__ import annotations

import re
from pathlib import Path

from tests.commands import REPO

README = REPO / "README.md"
RESULTS = REPO / "docs" / "RESULTS.md"
MAX_README_LINES = 250
LINK = re.compile(r"docs/RESULTS\.md#([A-Za-z0-9_-]+)")
LOCAL_LINK = re.compile(r"\]\(#([A-Za-z0-9_-]+)\)")


def github_anchor(heading: str) -> str:
    """The anchor GitHub gives a Markdown heading: lower case, punctuation dropped, spaces
    as hyphens (``The embedded default: make run`` -> ``the-embedded-default-make-run``)."""
    return re.sub(r"[^\w\- ]", "", heading.strip().lower()).replace(" ", "-")


def anchors(markdown: str) -> set[str]:
    """The anchors of every heading of a Markdown text, outside code blocks; a repeated
    heading gets GitHub's ``-1``, ``-2`` suffixes."""
    seen: dict[str, int] = {}
    found: set[str] = set()
    in_code = False
    for line in markdown.splitlines():
        if line.startswith("```"):
            in_code = not in_code
        match = None if in_code else re.match(r"#{1,6} (.+)", line)
        if match:
            slug = github_anchor(match.group(1))
            count = seen.get(slug, 0)
            seen[slug] = count + 1
            found.add(slug if count == 0 else f"{slug}-{count}")
    return found


def linking_files() -> list[Path]:
    files = [README, REPO / "docs" / "ARCHITECTURE.md"]
    files += sorted((REPO / "conf").rglob("*.yaml"))
    files += sorted((REPO / "vo").rglob("*.py"))
    return files


def test_github_anchor_matches_hand_computed_cases() -> None:
    assert github_anchor("The embedded default: make run") == "the-embedded-default-make-run"
    assert github_anchor("Memory and hard frames (issue 26)") == "memory-and-hard-frames-issue-26"
    assert (
        github_anchor("Ablation benchmark: streets, nine seeds against the paper's Table 3")
        == "ablation-benchmark-streets-nine-seeds-against-the-papers-table-3"
    )
    assert anchors("# A\n```\n# not a heading\n```\n## A\n") == {"a", "a-1"}


def test_readme_is_a_short_guide() -> None:
    lines = README.read_text().splitlines()
    assert len(lines) <= MAX_README_LINES, (
        f"README.md has {len(lines)} lines (at most {MAX_README_LINES}): measurements belong "
        "in docs/RESULTS.md"
    )
    assert "](docs/RESULTS.md" in README.read_text()


def test_readme_set_up_commands_are_make_targets() -> None:
    makefile = (REPO / "Makefile").read_text()
    readme = README.read_text()
    for target, runs in (("run", "python -m vo.train"), ("test", "-m pytest")):
        assert re.search(rf"^{target}: ", makefile, re.MULTILINE), target
        assert re.search(rf"^make {target} ", readme, re.MULTILINE), target
        recipe = makefile.split(f"\n{target}: ", 1)[1].split("\n\n", 1)[0]
        assert runs in recipe.replace("$(BIN)/python", "python"), (target, recipe)
    assert "`make run` is `python -m vo.train`" in readme


def test_every_results_link_names_a_heading() -> None:
    results = RESULTS.read_text()
    known = anchors(results)
    broken = []
    for path in linking_files():
        for lineno, line in enumerate(path.read_text().splitlines(), 1):
            for anchor in LINK.findall(line):
                if anchor not in known:
                    broken.append(f"{path.relative_to(REPO)}:{lineno}: #{anchor}")
    for lineno, line in enumerate(results.splitlines(), 1):
        for anchor in LOCAL_LINK.findall(line):
            if anchor not in known:
                broken.append(f"docs/RESULTS.md:{lineno}: #{anchor}")
    assert not broken, "links to no heading of docs/RESULTS.md:\n" + "\n".join(broken)


def test_results_links_are_used() -> None:
    """The configs link their defaults' studies (the check above is not vacuous)."""
    linked = [p for p in linking_files() if LINK.search(p.read_text())]
    assert README in linked
    assert any(p.suffix == ".yaml" for p in linked) and any(p.suffix == ".py" for p in linked)
