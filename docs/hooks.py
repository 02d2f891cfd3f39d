"""MkDocs hooks: pages made from the tree rather than kept as copies in docs/.

- ``index.md`` is the README, and ``changelog.md`` the CHANGELOG, with their links rewritten
  from the repository root to the site's (``docs/x.md`` -> ``x.md``);
- ``api/<package>.md`` is one page per package of ``src/arrl``, one ``:::`` block (mkdocstrings)
  per module, so a new module is documented without editing docs/.
"""

from __future__ import annotations

import re
from pathlib import Path

from mkdocs.structure.files import File

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "src" / "arrl"
API_SKIP = {"cli", "lcm_types", "assets"}  # the CLI is documented by --help; lcm-gen's generated types
_LINK = re.compile(r"\]\((?:\./)?docs/")


def _from_root(text: str) -> str:
    """A root-level Markdown file's links as seen from the site's root (docs/)."""
    text = _LINK.sub("](", text)
    return text.replace("](CHANGELOG.md)", "](changelog.md)").replace("](README.md)", "](index.md)")


def api_pages() -> dict[str, str]:
    """{page path: Markdown} for every package of arrl (and one for the top-level modules)."""
    pages = {}
    top = sorted(p.stem for p in PACKAGE.glob("*.py") if p.stem != "__init__")
    pages["api/arrl.md"] = "# arrl\n\n::: arrl\n\n" + "".join(f"::: arrl.{m}\n\n" for m in top)
    for pkg in sorted(p for p in PACKAGE.iterdir() if (p / "__init__.py").exists() and p.name not in API_SKIP):
        modules = []
        for path in sorted(pkg.rglob("*.py")):
            rel = path.relative_to(PACKAGE).with_suffix("")
            if any(part in API_SKIP for part in rel.parts):
                continue
            parts = rel.parts[:-1] if rel.name == "__init__" else rel.parts
            modules.append("arrl." + ".".join(parts))
        body = "".join(f"::: {m}\n\n" for m in modules)
        pages[f"api/{pkg.name}.md"] = f"# arrl.{pkg.name}\n\n{body}"
    return pages


def on_files(files, config):
    docs = {
        "index.md": _from_root((ROOT / "README.md").read_text()),
        "changelog.md": _from_root((ROOT / "CHANGELOG.md").read_text()),
        **api_pages(),
    }
    for path, content in docs.items():
        files.append(File.generated(config, path, content=content))
    return files
