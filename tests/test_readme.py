"""The README runs as written: every ```python block, its size, and every relative link (and its anchor).

Each python block runs in a fresh interpreter (a subprocess, working directory a temporary folder), so a snippet
must import what it uses and cannot lean on another snippet's state. Shell blocks (```bash and the like) are the
only blocks not run: they install, test or train for minutes. The docs/ pages' links are checked the same way.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
import unicodedata
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
README = REPO / "README.md"
#: The README is a user's guide; results, benchmarks and formats live in docs/.
README_MAX_BYTES = 12_500
#: Fenced blocks that are not run: shell commands.
SHELL_LANGUAGES = ("bash", "sh", "shell", "console")
#: Seconds one snippet may take (each is meant to take a few seconds; a loaded 2-core machine is slower).
SNIPPET_TIMEOUT_S = 300

FENCE = re.compile(r"^```([A-Za-z0-9_+-]*)[ \t]*\n(.*?)^```[ \t]*$", re.S | re.M)
#: [text](target) and ![alt](target); the target ends at whitespace or the closing parenthesis.
LINK = re.compile(r"!?\[[^\]]*\]\(\s*([^)\s]+)(?:\s+\"[^\"]*\")?\s*\)")


def fenced_blocks(text: str) -> list[tuple[str, int, str]]:
    """(language, first line number, code) of every fenced block of ``text``."""
    return [(m.group(1).lower(), text.count("\n", 0, m.start()) + 1, m.group(2)) for m in FENCE.finditer(text)]


def without_fences(text: str) -> str:
    """``text`` with fenced blocks blanked, line count kept (a ``# comment`` in a shell block is not a heading)."""
    return FENCE.sub(lambda m: "\n" * m.group(0).count("\n"), text)


def without_code(text: str) -> str:
    """``text`` with fenced blocks and inline code spans blanked, so that links are read from prose only."""
    return re.sub(r"`[^`\n]*`", "``", without_fences(text))


def github_anchor(heading: str) -> str:
    """The anchor GitHub gives a Markdown heading: lower case, punctuation but ``-`` and ``_`` dropped, spaces
    to hyphens (``## The `paper` preset, 3 seeds`` -> ``the-paper-preset-3-seeds``)."""
    text = heading.strip().lower()
    text = "".join(c for c in text if c in " -_" or unicodedata.category(c)[0] in "LN")
    return text.replace(" ", "-")


def anchors_of(page: Path) -> set[str]:
    """The heading anchors of a Markdown page (a repeated heading gets -1, -2, ... as on GitHub)."""
    seen: dict[str, int] = {}
    out = set()
    for line in without_fences(page.read_text(encoding="utf-8")).splitlines():
        m = re.match(r"^#{1,6}\s+(.*?)\s*#*\s*$", line)
        if not m:
            continue
        base = github_anchor(m.group(1))
        n = seen.get(base, 0)
        seen[base] = n + 1
        out.add(base if n == 0 else f"{base}-{n}")
    return out


def relative_links(page: Path) -> list[str]:
    """Every link target of ``page`` that is not a URL (``http:``, ``mailto:`` ...)."""
    targets = LINK.findall(without_code(page.read_text(encoding="utf-8")))
    return [t for t in targets if not re.match(r"^[a-zA-Z][a-zA-Z0-9+.-]*:", t)]


def broken_links(page: Path) -> list[str]:
    """The relative links of ``page`` whose file is missing, or whose #anchor names no heading of that page."""
    bad = []
    for target in relative_links(page):
        path_part, _, anchor = target.partition("#")
        dest = (page.parent / path_part).resolve() if path_part else page
        if not dest.exists():
            bad.append(f"{target} (no file {dest})")
        elif anchor and dest.suffix == ".md" and anchor not in anchors_of(dest):
            bad.append(f"{target} (no heading #{anchor} in {dest.name})")
    return bad


README_TEXT = README.read_text(encoding="utf-8")
PYTHON_BLOCKS = [(line, code) for lang, line, code in fenced_blocks(README_TEXT) if lang in ("python", "py")]
DOC_PAGES = sorted((REPO / "docs").glob("*.md"))


def test_readme_is_a_short_guide() -> None:
    size = len(README.read_bytes())
    assert size <= README_MAX_BYTES, f"README.md is {size} bytes, more than {README_MAX_BYTES}: move detail to docs/"


def test_every_fenced_block_is_python_or_shell() -> None:
    """Only shell blocks may go unrun, so every other block must be a ```python block that the tests run."""
    others = [(lang or "(no language)", line) for lang, line, _ in fenced_blocks(README_TEXT)
              if lang not in ("python", "py", *SHELL_LANGUAGES)]
    assert not others, f"README.md blocks that are neither python nor shell (language, line): {others}"
    assert PYTHON_BLOCKS, "README.md has no python block"


@pytest.mark.parametrize("line, code", PYTHON_BLOCKS, ids=[f"README.md:{line}" for line, _ in PYTHON_BLOCKS])
def test_readme_python_block_runs(line: int, code: str, tmp_path: Path) -> None:
    env = {**os.environ, "MUJOCO_GL": "egl", "PYOPENGL_PLATFORM": "egl", "OMP_NUM_THREADS": "1",
           "PYTHONPATH": os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")]).rstrip(os.pathsep)}
    proc = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=env, capture_output=True, text=True,
                          timeout=SNIPPET_TIMEOUT_S)
    assert proc.returncode == 0, f"README.md block at line {line} failed:\n{code}\n--- stderr ---\n{proc.stderr[-4000:]}"


@pytest.mark.parametrize("page", [README, *DOC_PAGES], ids=lambda p: str(p.relative_to(REPO)))
def test_relative_links_point_to_existing_files(page: Path) -> None:
    assert not broken_links(page), f"{page.relative_to(REPO)}: broken links {broken_links(page)}"


def test_link_checker_sees_links_and_anchors(tmp_path: Path) -> None:
    """The checker itself: it finds a missing file and a missing anchor, and ignores URLs and code."""
    (tmp_path / "a.md").write_text("# Top\n\n## The `paper` preset, 3 seeds\n\n## S_u size\n", encoding="utf-8")
    page = tmp_path / "p.md"
    page.write_text("[ok](a.md#the-paper-preset-3-seeds) [top](#intro) [gone](b.md) [bad](a.md#nope) [u](a.md#s_u-size)\n"
                    "![img](a.md) [web](https://example.com/x.md) `[code](c.md)`\n\n# Intro\n\n"
                    "```bash\n[in](d.md)\n```\n", encoding="utf-8")
    assert relative_links(page) == ["a.md#the-paper-preset-3-seeds", "#intro", "b.md", "a.md#nope", "a.md#s_u-size",
                                    "a.md"]
    assert [b.split(" ")[0] for b in broken_links(page)] == ["b.md", "a.md#nope"]


def test_the_scripts_under_docs_are_frozen_at_a_commit_and_excluded_from_lint() -> None:
    """Each script of docs/results/scripts/ names, in its first line, the commit it ran at (a commit of this
    repository, where it has its history), and pyproject.toml excludes the folder from ruff and mypy."""
    import re
    import subprocess

    scripts = sorted((REPO / "docs" / "results" / "scripts").glob("*.py"))
    assert scripts
    has_history = (REPO / ".git").exists()
    for script in scripts:
        first = script.read_text(encoding="utf-8").splitlines()[0]
        m = re.match(r"# Frozen at commit ([0-9a-f]{40}) \(\d{4}-\d{2}-\d{2}\)", first)
        assert m, f"{script.name}: the first line does not name the commit it ran at: {first!r}"
        if has_history:
            found = subprocess.run(["git", "-C", str(REPO), "cat-file", "-e", f"{m.group(1)}^{{commit}}"],
                                   capture_output=True)
            assert found.returncode == 0, f"{script.name}: {m.group(1)} is no commit of this repository"
    pyproject = (REPO / "pyproject.toml").read_text(encoding="utf-8")
    assert '"docs/results/scripts"' in pyproject and '"^docs/results/scripts/"' in pyproject


def test_the_results_page_holds_current_results_only() -> None:
    """docs/results.md is at most 15 KB and keeps no dated history ("earlier status"): that is in docs/notebook/."""
    page = REPO / "docs" / "results.md"
    text = page.read_text(encoding="utf-8")
    assert len(page.read_bytes()) <= 15_000, f"docs/results.md is {len(page.read_bytes())} bytes"
    assert "earlier status" not in text.lower()
    assert (REPO / "docs" / "notebook" / "results_history.md").is_file()
