import os
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import pytest  # noqa: E402

from arrl.sim.simulator import Simulator  # noqa: E402
from runs import tiny_run  # noqa: E402


@pytest.fixture
def sim() -> Simulator:
    return Simulator()


@pytest.fixture(scope="session")
def exported(tmp_path_factory) -> tuple[Path, Path]:
    """(run folder, export folder) of the tiny run, read only; a fixed folder of the session (one
    per xdist worker) lets ``tiny_run``'s cache build and export the run once."""
    root = tmp_path_factory.getbasetemp() / "tiny"
    root.mkdir(exist_ok=True)
    run = tiny_run(str(root))
    return run, root / "export"


@pytest.hookimpl(tryfirst=True)  # before pytest-xdist reads the groups (--dist loadgroup, scripts/test.sh)
def pytest_collection_modifyitems(config, items):
    """Tests that share one of our module- or session-scoped fixtures (the tiny exported run, a
    reference run, the local Ray instance) run on one xdist worker, so it is built once, not once
    per worker (the tiny exported run's `exported` groups every test that reads it)."""
    for item in items:
        info = getattr(item, "_fixtureinfo", None)
        if info is None:
            continue
        shared = set()
        for name in item.fixturenames:
            definitions = info.name2fixturedefs.get(name)
            if not definitions:
                continue
            fixture = definitions[-1]  # the one this test gets
            if fixture.baseid and fixture.scope in ("module", "session"):  # ours, not a plugin's
                shared.add(fixture.func.__module__)  # the module that defines it
        if shared:
            item.add_marker(pytest.mark.xdist_group("+".join(sorted(shared))))
