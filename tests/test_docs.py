"""Specifications of the README and the docs/ pages: short, the two commands, links that work.

Pure file reads: no simulator, no planning.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
README = ROOT / "README.md"
PAGES = [README, *sorted((ROOT / "docs").glob("*.md")), ROOT / "docs" / "results" / "README.md"]

INSTALL_AND_DEMO = ("python3 -m venv .venv && . .venv/bin/activate && pip install -e '.[test]' "
                    "&& tamp demo")
TEST_COMMAND = "python -m pytest -q"  # .ci/run runs the same

_LINK = re.compile(r"!?\[(?:[^\]\[]|\[[^\]]*\])*\]\(([^)\s]+)\)")
_FENCE = re.compile(r"^```.*?^```", re.S | re.M)


def _slug(heading: str) -> str:
    """GitHub's anchor for a heading: lower case, punctuation dropped, spaces to hyphens."""
    text = re.sub(r"[^\w\- ]", "", heading.strip().lower())
    return text.replace(" ", "-")


def _anchors(page: Path) -> set[str]:
    text = _FENCE.sub("", page.read_text(encoding="utf-8"))
    seen: dict[str, int] = {}
    anchors = set()
    for line in text.splitlines():
        match = re.match(r"#{1,6}\s+(.*)", line)
        if match:
            slug = _slug(match.group(1))
            count = seen.get(slug, 0)
            anchors.add(slug if count == 0 else f"{slug}-{count}")
            seen[slug] = count + 1
    return anchors


def _links(page: Path) -> list[str]:
    text = _FENCE.sub("", page.read_text(encoding="utf-8"))
    return [target for target in _LINK.findall(text)
            if not re.match(r"[a-z]+:", target)]  # http:, https:, mailto: are not checked


def test_readme_is_short_and_has_the_two_commands():
    text = README.read_text(encoding="utf-8")
    assert len(text.splitlines()) <= 300
    blocks = _FENCE.findall(text)
    assert any(INSTALL_AND_DEMO in block for block in blocks)
    assert any(TEST_COMMAND in block for block in blocks)
    assert TEST_COMMAND in (ROOT / ".ci" / "run").read_text()


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_relative_links_resolve(page: Path):
    broken = []
    for target in _links(page):
        path, _, anchor = target.partition("#")
        file = (page.parent / path).resolve() if path else page
        if not file.exists() or (anchor and file.suffix == ".md"
                                 and anchor not in _anchors(file)):
            broken.append(target)
    assert not broken, f"{page.name}: broken links {broken}"


def test_readme_figures_are_small_and_made_by_a_script():
    script = (ROOT / "scripts" / "readme_figures.py").read_text(encoding="utf-8")
    images = [t for t in _links(README) if t.startswith("docs/images/")]
    assert images, "the README shows no figure"
    for target in images:
        image = ROOT / target
        assert image.stat().st_size < 2_000_000, f"{target} is {image.stat().st_size} bytes"
        assert f'"{image.name}"' in script, f"{target} is not written by scripts/readme_figures.py"


def _usage_sections() -> dict[str, str]:
    text = (ROOT / "docs" / "usage.md").read_text(encoding="utf-8")
    parts = re.split(r"^### `tamp (\w+)[^`]*`\n", text, flags=re.M)
    return {name: body.split("\n## ")[0] for name, body in zip(parts[1::2], parts[2::2],
                                                               strict=True)}


def test_usage_lists_every_command_and_option():
    from tamp.cli import main

    sections = _usage_sections()
    readme = README.read_text(encoding="utf-8")
    for name, command in main.commands.items():
        assert name in sections, f"docs/usage.md has no section for tamp {name}"
        assert f"| `tamp {name}" in readme, f"the README's command table lacks tamp {name}"
        for param in command.params:
            for opt in [*param.opts, *param.secondary_opts]:
                if opt.startswith("-") and opt not in ("--verbose", "-v"):
                    assert f"`{opt}" in sections[name], f"docs/usage.md, tamp {name}: no {opt}"
