"""Structure facts of the ``arrl`` package, read from its source with ``ast`` (nothing is imported).

    python scripts/structure_facts.py [--src src] [--json]

Reports the largest modules by line count, the arrl imports made inside functions (and where),
the import circles between modules, and the imports that point from a lower layer to a higher one.
The layers are the package's direction of import (docs/layout.md):

    limits, typed -> robots, model -> sim -> controllers -> modes, a robot's robot.py -> envs
                  -> learning, deploy -> experiments -> cli

A robot's ``robot.py`` (its controllers' settings) sits above the controllers it configures; the
registry in ``arrl.robots`` loads it by path when a definition is asked for, never by an import.

``tests/test_structure.py`` holds the package to these facts.
"""

from __future__ import annotations

import argparse
import ast
import json
import sys
from dataclasses import asdict, dataclass, field
from pathlib import Path

# rank of each top-level subpackage or module of arrl: an import may only point to an equal or lower rank
LAYERS = {"__init__": 0, "limits": 0, "typed": 0, "robots": 1, "model": 1, "sim": 2, "controllers": 3,
          "modes": 4, "envs": 5, "learning": 6, "deploy": 6, "experiments": 7, "cli": 8}
DEFINITION_LAYER = 4  # arrl.robots.<name>.robot
# the one import that points up, and why: the package registers its gymnasium env on import
# (``import arrl; gym.make("arrl/BipedalWalk-v0")``), and arrl/envs/__init__.py imports gymnasium alone
ALLOWED_UPWARD = {("arrl", "arrl.envs")}
# a module says why it is longer than this at its top (docs/layout.md)
LONG_MODULE_LINES = 350


@dataclass
class Import:
    source: str  # importing module, dotted
    target: str  # imported arrl module, dotted
    line: int
    in_function: bool
    # the comment on the import's line or the line above it (why a lazy import is lazy)
    comment: str = ""


@dataclass
class Facts:
    modules: int = 0
    lines: int = 0
    largest: list = field(default_factory=list)  # [(module, lines)], largest first
    in_function_imports: list = field(default_factory=list)  # [Import]
    circles: list = field(default_factory=list)  # [[module, ...]]: strongly connected groups of modules
    back_arrows: list = field(default_factory=list)  # [Import] from a lower layer to a higher one


def module_name(path: Path, src: Path) -> str:
    parts = list(path.relative_to(src).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def layer_of(module: str) -> int | None:
    parts = module.split(".")
    if parts[0] != "arrl":
        return None
    if len(parts) == 4 and parts[1] == "robots" and parts[3] == "robot":
        return DEFINITION_LAYER
    return LAYERS.get(parts[1] if len(parts) > 1 else "__init__")


def _resolve(node: ast.ImportFrom, module: str, is_package: bool) -> str:
    if not node.level:
        return node.module or ""
    base = module.split(".")
    base = base if is_package else base[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def _targets(node: ast.AST, module: str, is_package: bool, known: set[str]) -> list[str]:
    """The arrl modules an import statement loads (``from a import b`` names module a.b where it is one)."""
    if isinstance(node, ast.Import):
        return [alias.name for alias in node.names if alias.name.split(".")[0] == "arrl"]
    base = _resolve(node, module, is_package)
    if base.split(".")[0] != "arrl":
        return []
    out = []
    for alias in node.names:
        sub = f"{base}.{alias.name}"
        out.append(sub if sub in known else base)
    return sorted(set(out))


def _imports(path: Path, src: Path, known: set[str]) -> list[Import]:
    text = path.read_text()
    lines = text.splitlines()
    tree = ast.parse(text, filename=str(path))
    module = module_name(path, src)
    is_package = path.name == "__init__.py"
    found = []

    def comment_near(lineno: int) -> str:
        for index in (lineno - 1, lineno - 2):
            if 0 <= index < len(lines) and "#" in lines[index]:
                return lines[index].split("#", 1)[1].strip()
        return ""

    def visit(node: ast.AST, in_function: bool, guarded: bool) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, (ast.Import, ast.ImportFrom)) and not guarded:
                for target in _targets(child, module, is_package, known):
                    if target != module:
                        found.append(Import(module, target, child.lineno, in_function,
                                            comment_near(child.lineno) if in_function else ""))
            # `if TYPE_CHECKING:` imports are for the type checker and never run
            type_only = isinstance(child, ast.If) and "TYPE_CHECKING" in ast.unparse(child.test)
            visit(child, in_function or isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)),
                  guarded or type_only)

    visit(tree, False, False)
    return found


def _circles(edges: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected groups of two or more modules (Tarjan's algorithm, iterative)."""
    index, low, on_stack, stack, groups = {}, {}, set(), [], []
    counter = 0
    for root in sorted(edges):
        if root in index:
            continue
        work = [(root, iter(sorted(edges.get(root, ()))))]
        index[root] = low[root] = counter
        counter += 1
        stack.append(root)
        on_stack.add(root)
        while work:
            node, children = work[-1]
            advanced = False
            for child in children:
                if child not in index:
                    index[child] = low[child] = counter
                    counter += 1
                    stack.append(child)
                    on_stack.add(child)
                    work.append((child, iter(sorted(edges.get(child, ())))))
                    advanced = True
                    break
                if child in on_stack:
                    low[node] = min(low[node], index[child])
            if advanced:
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[node])
            if low[node] == index[node]:
                group = []
                while True:
                    member = stack.pop()
                    on_stack.discard(member)
                    group.append(member)
                    if member == node:
                        break
                if len(group) > 1:
                    groups.append(sorted(group))
    return sorted(groups)


def facts(src: Path, top: int = 10) -> Facts:
    """The structure facts of the package under ``src`` (the folder holding ``arrl/``)."""
    paths = sorted((src / "arrl").rglob("*.py"))
    if not paths:
        raise FileNotFoundError(f"no arrl package under {src}")
    known = {module_name(p, src) for p in paths}
    out = Facts(modules=len(paths))
    sizes = []
    edges: dict[str, set[str]] = {}
    for path in paths:
        count = len(path.read_text().splitlines())
        out.lines += count
        sizes.append((module_name(path, src), count))
        for imp in _imports(path, src, known):
            edges.setdefault(imp.source, set()).add(imp.target)
            if imp.in_function:
                out.in_function_imports.append(imp)
            source_layer, target_layer = layer_of(imp.source), layer_of(imp.target)
            upward = source_layer is not None and target_layer is not None and target_layer > source_layer
            if upward and (imp.source, imp.target) not in ALLOWED_UPWARD:
                out.back_arrows.append(imp)
    out.largest = sorted(sizes, key=lambda item: -item[1])[:top]
    # a package's __init__ importing its own submodules is how a package is made, not a circle
    for package in [m for m in edges if any(k.startswith(m + ".") for k in known)]:
        edges[package] = {t for t in edges[package] if not t.startswith(package + ".")}
    out.circles = _circles(edges)
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--src", type=Path, default=Path(__file__).parents[1] / "src",
                        help="the folder holding the arrl package (default: this checkout's src/)")
    parser.add_argument("--json", action="store_true", help="print the facts as JSON")
    args = parser.parse_args(argv)
    try:
        found = facts(args.src)
    except (FileNotFoundError, SyntaxError) as error:
        print(f"structure_facts: error: {error}", file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps(asdict(found), indent=2))
        return 0
    print(f"{found.modules} modules, {found.lines} lines")
    print("largest: " + ", ".join(f"{name} {count}" for name, count in found.largest[:5]))
    print(f"in-function arrl imports: {len(found.in_function_imports)}")
    by_module: dict[str, int] = {}
    for imp in found.in_function_imports:
        by_module[imp.source] = by_module.get(imp.source, 0) + 1
    for name, count in sorted(by_module.items(), key=lambda item: -item[1]):
        print(f"  {name}: {count}")
    print(f"import circles: {len(found.circles)}")
    for group in found.circles:
        print("  " + " <-> ".join(group))
    print(f"imports from a lower layer to a higher one: {len(found.back_arrows)}")
    for imp in found.back_arrows:
        print(f"  {imp.source}:{imp.line} -> {imp.target}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
