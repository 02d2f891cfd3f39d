"""The docs site builds with ``mkdocs build --strict`` (every link and anchor resolves, every page
is in the nav, the API reference renders from the docstrings), and every ``arrl`` command and
``--flag`` the README and docs/ name exists in the CLI."""

import argparse
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).parents[1]
README = ROOT / "README.md"


def _mkdocs_build(root: Path, site: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "-f", str(root / "mkdocs.yml"),
                           "-d", str(site)], capture_output=True, text=True, timeout=600, cwd=root,
                          env={"NO_MKDOCS_2_WARNING": "1", "PATH": "/usr/bin:/bin"})


def _nav_pages(nav) -> list[str]:
    pages = []
    for item in nav:
        value = next(iter(item.values())) if isinstance(item, dict) else item
        pages += _nav_pages(value) if isinstance(value, list) else [value]
    return pages


def _markdown_tables(text: str) -> int:
    """How many tables a Markdown text holds (header separator lines outside code fences)."""
    count, fenced = 0, False
    for line in text.splitlines():
        if line.lstrip().startswith("```"):
            fenced = not fenced
        elif not fenced and re.match(r"\s*\|\s*:?-{3}", line):
            count += 1
    return count


@pytest.fixture(scope="module")
def mkdocs():
    return pytest.importorskip("mkdocs", reason="mkdocs is not installed (pip install -e '.[docs]')")


def test_docs_site_builds_strict_with_every_page_and_the_api_reference(mkdocs, tmp_path):
    import yaml

    done = _mkdocs_build(ROOT, tmp_path / "site")
    assert done.returncode == 0, done.stderr[-4000:]
    config = yaml.safe_load((ROOT / "mkdocs.yml").read_text())
    nav = _nav_pages(config["nav"])
    built = sorted(p.relative_to(tmp_path / "site") for p in (tmp_path / "site").rglob("index.html"))
    expected = sorted(Path(p[:-len("index.md")] if p.endswith("index.md") else p[:-3]) / "index.html" for p in nav)
    assert built == expected  # every page in the nav is built, and no page outside it
    print(f"docs site: {len(built)} pages")
    assert len(built) >= 30
    # the API reference is rendered from the docstrings: one heading per documented object
    modes = (tmp_path / "site" / "api" / "modes" / "index.html").read_text()
    assert "ModeMachine" in modes and modes.count('class="doc doc-heading"') > 20
    for package in ("model", "sim", "robots", "controllers", "modes", "envs", "learning", "deploy", "experiments"):
        assert f"api/{package}.md" in nav, package
    # every Markdown table of every page is an HTML table (a table indented as GitHub reads it but
    # Python-Markdown does not would come out as a code block)
    sources = {p: p.relative_to(ROOT / "docs") for p in (ROOT / "docs").rglob("*.md")}
    sources[README] = Path("index.md")
    for source, rel in sources.items():
        page = tmp_path / "site" / (rel.parent if rel.name == "index.md" else rel.with_suffix("")) / "index.html"
        assert page.read_text().count("<table>") == _markdown_tables(source.read_text()), rel
    # the home page is the README, with its picture
    home = (tmp_path / "site" / "index.html").read_text()
    assert 'src="images/demo-walk.png"' in home and (tmp_path / "site" / "images" / "demo-walk.png").exists()


def test_a_broken_link_fails_the_strict_build(mkdocs, tmp_path):
    copy = tmp_path / "tree"
    for name in ("docs", "src"):
        shutil.copytree(ROOT / name, copy / name, ignore=shutil.ignore_patterns("__pycache__", "*.csv", "*.png"))
    for name in ("mkdocs.yml", "CHANGELOG.md"):
        shutil.copy(ROOT / name, copy / name)
    (copy / "README.md").write_text(README.read_text() + "\nSee [the missing page](docs/no-such-page.md).\n")
    done = _mkdocs_build(copy, tmp_path / "site")
    assert done.returncode != 0 and "no-such-page.md" in done.stderr


# --- the README's commands against the CLI -----------------------------------------------------------

_FLAG = re.compile(r"(?<![\w-])--[a-z][a-z0-9-]*")
_ARRL = re.compile(r"(?:^|[\s(])arrl ([a-z][a-z0-9-]*)(.*)")


def readme_commands(text: str) -> list[str]:
    """Every ``arrl ...`` command line of a Markdown page (the README, docs/): each line of a bash
    code block, and each inline code span (the commands table, the text)."""
    found, block = [], None
    for line in text.splitlines():
        if line.startswith("```"):
            block = line[3:].strip() if block is None else None
            continue
        if block is not None:
            if block in ("bash", "sh", "console"):
                found.append(line.split(" # ")[0].rstrip())
            continue
        found += re.findall(r"`([^`]+)`", line)
    return [cmd.replace("\\|", "|") for cmd in found if _ARRL.search(cmd)]


def cli_commands() -> dict[str, argparse.ArgumentParser]:
    from arrl.cli.main import build_parser

    parser = build_parser()
    return next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction)).choices


def cli_problems(commands: list[str]) -> list[str]:
    """What of ``commands`` the CLI does not have: unknown commands, options their parser lacks."""
    subparsers = cli_commands()
    problems = []
    for cmd in commands:
        name, rest = _ARRL.search(cmd).groups()
        if name not in subparsers:
            problems.append(f"{cmd}: no command {name!r}")
            continue
        known = subparsers[name]._option_string_actions
        problems += [f"{cmd}: {name} has no {flag}" for flag in _FLAG.findall(rest) if flag not in known]
    return problems


def test_every_arrl_command_and_flag_in_the_readme_exists_in_the_cli():
    commands = readme_commands(README.read_text())
    names = {_ARRL.search(c).group(1) for c in commands}
    assert names == set(cli_commands())  # and the README names every command the CLI has
    assert cli_problems(commands) == []


def test_every_arrl_command_and_flag_in_the_docs_exists_in_the_cli():
    pages = sorted((ROOT / "docs").rglob("*.md"))
    commands = [c for page in pages for c in readme_commands(page.read_text())]
    assert len(commands) > 50
    assert cli_problems(commands) == []


def test_the_readme_check_finds_an_unknown_command_and_flag():
    text = "```bash\narrl train --steps 10 --no-such-flag   # a comment --ignored\n```\n| `arrl fly --far` | x |\n"
    commands = readme_commands(text)
    assert commands == ["arrl train --steps 10 --no-such-flag", "arrl fly --far"]
    assert cli_problems(commands) == ["arrl train --steps 10 --no-such-flag: train has no --no-such-flag",
                                      "arrl fly --far: no command 'fly'"]
