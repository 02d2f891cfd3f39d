"""The package's shape: imports point down its layers with no circle, an import inside a function
says why, a long module says why it is one, and the command line loads no torch until it trains
(docs/layout.md). The facts come from ``scripts/structure_facts.py``, which reads the source."""

import ast
import importlib.util
import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).parents[1]
SRC = ROOT / "src"


def _load_facts_module():
    spec = importlib.util.spec_from_file_location("structure_facts", ROOT / "scripts" / "structure_facts.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules["structure_facts"] = module  # dataclasses look their module up by name
    spec.loader.exec_module(module)
    return module


sf = _load_facts_module()


@pytest.fixture(scope="module")
def facts():
    return sf.facts(SRC)


def test_no_import_circles(facts):
    assert facts.circles == []


def test_imports_point_down_the_layers(facts):
    assert [f"{i.source}:{i.line} -> {i.target}" for i in facts.back_arrows] == []


def test_every_part_of_the_package_has_a_layer():
    parts = {p.stem if p.is_file() else p.name for p in (SRC / "arrl").iterdir()
             if (p.suffix == ".py" or (p / "__init__.py").is_file())}
    assert parts - set(sf.LAYERS) == set()


def test_an_import_inside_a_function_says_why(facts):
    silent = [f"{i.source}:{i.line} -> {i.target}" for i in facts.in_function_imports if not i.comment]
    assert silent == []


def test_a_long_module_says_why_it_is_one():
    long = []
    for path in sorted((SRC / "arrl").rglob("*.py")):
        text = path.read_text()
        if len(text.splitlines()) > sf.LONG_MODULE_LINES and "Why one module:" not in (ast.get_docstring(ast.parse(text)) or ""):
            long.append(f"{path.relative_to(SRC)} ({len(text.splitlines())} lines)")
    assert long == []


def _toy_package(root: Path) -> Path:
    files = {
        "arrl/__init__.py": "",
        "arrl/limits.py": "",
        "arrl/sim/__init__.py": "",
        "arrl/sim/a.py": "from arrl.cli import b\n",  # up the layers, and round to itself
        "arrl/cli/__init__.py": "",
        "arrl/cli/b.py": "import arrl.sim.a\n\n\ndef f():\n    from arrl import limits\n\n\ndef g():\n"
                         "    from arrl import limits  # torch: only when g runs\n",
    }
    for name, text in files.items():
        (root / name).parent.mkdir(parents=True, exist_ok=True)
        (root / name).write_text(text)
    return root


def test_the_facts_see_a_circle_an_upward_import_and_a_silent_lazy_one(tmp_path):
    found = sf.facts(_toy_package(tmp_path))
    assert found.circles == [["arrl.cli.b", "arrl.sim.a"]]
    assert [(i.source, i.target) for i in found.back_arrows] == [("arrl.sim.a", "arrl.cli.b")]
    assert [(i.line, i.comment) for i in found.in_function_imports] == [(5, ""), (9, "torch: only when g runs")]


def test_the_command_line_loads_no_torch_until_it_trains(exported):
    """``arrl --help`` and ``arrl deploy`` run on a machine without torch: the command line and the
    runtime import neither torch nor SB3, even while deploying an export in simulation."""
    code = ("import sys, json\n"
            "from arrl.cli.main import main\n"
            "loaded = lambda: [m for m in ('torch', 'stable_baselines3') if m in sys.modules]\n"
            "at_import = loaded()\n"
            "code = main(['deploy', sys.argv[1], '--target', 'sim', '--seconds', '0.2', '--json'])\n"
            "print(json.dumps({'code': code, 'at_import': at_import, 'after_deploy': loaded()}))")
    done = subprocess.run([sys.executable, "-c", code, str(exported[1])], capture_output=True, text=True, cwd=ROOT)
    assert done.returncode == 0, done.stderr
    result = json.loads(done.stdout.strip().splitlines()[-1])
    assert result == {"code": 0, "at_import": [], "after_deploy": []}
