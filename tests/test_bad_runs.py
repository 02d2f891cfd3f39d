"""The bad-input battery's run and sweep cases: a run remembers what it is, a sweep refuses to mix
settings, unfinished trials are marked, and faults of the system (a non-UTF-8 locale, a damaged log)
come back as one line naming the file. Real tiny runs and sweeps (60-step episodes, seconds each)."""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from arrl.cli.main import main


TINY = {"eval_every": 60, "checkpoint_every": 60, "eval_episodes": 1, "video_seconds": 0,
        "env_kwargs": {"max_steps": 60}}
TOML = """preset = "paper"
steps = 120
seeds = 2
[[grid]]
agents = ["none"]
optimisers = ["cmaes"]
gaits = ["sine"]
[overrides]
eval_every = 60
checkpoint_every = 60
eval_episodes = {eval_episodes}
env_kwargs = {{ max_steps = 60 }}
"""


def _one_line(capsys, code: int, *names: str) -> str:
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1 and lines[0].startswith("arrl: error:") and "Traceback" not in err, err
    assert all(name in lines[0] for name in names), (names, lines[0])
    return lines[0]


@pytest.fixture(scope="module")
def tiny_bb_run(tmp_path_factory) -> Path:
    """A finished pure black-box run (CMA on Rose, 120 steps)."""
    root = tmp_path_factory.mktemp("runs")
    (root / "tiny.json").write_text(json.dumps(TINY))
    run = root / "run"
    assert main(["train", "--agent", "none", "--optimiser", "cmaes", "--gait", "rose", "--steps", "120",
                 "--config", str(root / "tiny.json"), "--out", str(run), "--no-progress", "--json"]) == 0
    return run


@pytest.fixture(scope="module")
def tiny_sweep(tmp_path_factory) -> tuple[Path, Path]:
    """(TOML file, sweep folder) of a finished 2-trial sweep (pure CMA on Sine, seeds 0 and 1)."""
    root = tmp_path_factory.mktemp("sweep")
    toml = root / "sweep.toml"
    toml.write_text(TOML.format(eval_episodes=1))
    sweep = root / "out"
    assert main(["sweep", str(toml), "--workers", "1", "--out", str(sweep), "--plain", "--json"]) == 0
    return toml, sweep


def test_a_hand_edited_config_is_refused_on_resume_by_name(tiny_bb_run, tmp_path, capsys):
    run = tmp_path / "run"
    shutil.copytree(tiny_bb_run, run)
    config = json.loads((run / "config.json").read_text())
    config["gait"] = "sine"  # rose's checkpoint and theta' would resume, and export, labelled sine
    (run / "config.json").write_text(json.dumps(config))
    before = {p: p.stat().st_mtime_ns for p in run.rglob("*") if p.is_file()}
    code = main(["train", "--resume", "--out", str(run), "--steps", "180", "--no-progress"])
    _one_line(capsys, code, "config.json", "gait", "'sine'", "'rose'")
    assert {p: p.stat().st_mtime_ns for p in run.rglob("*") if p.is_file()} == before  # nothing touched


def test_a_run_checkpointed_before_a_config_field_existed_resumes(tiny_bb_run, tmp_path):
    run = tmp_path / "run"
    shutil.copytree(tiny_bb_run, run)
    for path in [run / "config.json", *(run / "checkpoints").glob("ckpt-*/config.json")]:
        data = json.loads(path.read_text())
        fields = data.get("config", data)
        del fields["rl"]["off_policy"]["overlap_updates"]  # as an older version wrote them
        if "sha256" in data:
            data["sha256"] = "0" * 64  # its hash was of the older field set
        path.write_text(json.dumps(data))
        manifest = path.parent / "manifest.json"
        if path.parent.name.startswith("ckpt-") and manifest.exists():  # as that version's manifest had it
            from arrl.learning.rundir import sha256

            entries = json.loads(manifest.read_text())
            entries["files"]["config.json"] = {"size": path.stat().st_size, "sha256": sha256(path)}
            manifest.write_text(json.dumps(entries))
    assert main(["train", "--resume", "--out", str(run), "--steps", "180", "--no-progress"]) == 0
    assert json.loads((run / "config.json").read_text())["history"][-1]["steps"] == [120, 180]


def test_the_checkpoint_carries_the_hash_of_its_config(tiny_bb_run):
    from arrl.experiments.policy import load_run_config

    newest = sorted((tiny_bb_run / "checkpoints").glob("ckpt-*"))[-1]
    recorded = json.loads((newest / "config.json").read_text())
    config = load_run_config(tiny_bb_run)
    assert recorded["sha256"] == config.identity_sha256() and recorded["config"]["gait"] == "rose"
    assert "steps" not in recorded["config"]  # a resume may extend the steps


def test_someone_elses_episodes_csv_is_refused_not_moved(tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    (out / "episodes.csv").write_text("mine,not,arrl's\n1,2,3\n")
    (tmp_path / "tiny.json").write_text(json.dumps(TINY))
    code = main(["train", "--agent", "none", "--optimiser", "cmaes", "--steps", "120", "--config",
                 str(tmp_path / "tiny.json"), "--out", str(out), "--no-progress"])
    _one_line(capsys, code, "episodes.csv", "no config.json")
    assert (out / "episodes.csv").read_text() == "mine,not,arrl's\n1,2,3\n" and not (out / "set-aside").exists()


def test_a_sweep_rerun_with_other_overrides_is_refused_unless_allowed(tiny_sweep, tmp_path, capsys):
    toml, finished = tiny_sweep
    sweep = tmp_path / "out"
    shutil.copytree(finished, sweep)
    changed = tmp_path / "changed.toml"
    changed.write_text(TOML.format(eval_episodes=2))
    before = (sweep / "sweep.json").read_text()
    code = main(["sweep", str(changed), "--workers", "1", "--out", str(sweep), "--plain"])
    _one_line(capsys, code, "2 finished trials ran with other overrides", "configs", "--allow-mixed")
    assert (sweep / "sweep.json").read_text() == before
    assert main(["sweep", str(changed), "--workers", "1", "--out", str(sweep), "--plain", "--allow-mixed",
                 "--json"]) == 0
    capsys.readouterr()
    trials = json.loads((sweep / "sweep.json").read_text())["trials"]
    assert all(t["other_overrides"] for t in trials.values())
    assert main(["sweep", str(toml), "--workers", "1", "--out", str(sweep), "--plain", "--json"]) == 0  # the same
    capsys.readouterr()


@pytest.fixture
def half_finished(tiny_sweep, tmp_path) -> Path:
    """The sweep as a killed one leaves it: trial s1 still "running", with a best policy so far."""
    sweep = tmp_path / "out"
    shutil.copytree(tiny_sweep[1], sweep)
    manifest = json.loads((sweep / "sweep.json").read_text())
    manifest["trials"]["none-cmaes-sine-s1"]["status"] = "running"
    (sweep / "sweep.json").write_text(json.dumps(manifest))
    (sweep / "trials" / "none-cmaes-sine-s1" / "summary.json").unlink()
    return sweep


def test_sim2real_leaves_out_an_unfinished_trial_and_says_so(half_finished, tmp_path, capsys):
    assert main(["sim2real", str(half_finished), "--profile", "real_robot", "--episodes", "1", "--out",
                 str(tmp_path / "real"), "--json"]) == 0
    written = json.loads(capsys.readouterr().out)
    assert written["left_out_unfinished"] == ["none-cmaes-sine-s1 (running)"]
    deployed = (tmp_path / "real" / "sim2real_trials.csv").read_text()
    assert "none-cmaes-sine-s0" in deployed and "none-cmaes-sine-s1" not in deployed
    table = (tmp_path / "real" / "table1_direct.md").read_text()
    assert "**Left out**: 1 unfinished trial (none-cmaes-sine-s1: running)" in table


def test_report_marks_an_unfinished_trial(half_finished, tmp_path, capsys):
    assert main(["report", str(half_finished), "--out", str(tmp_path / "report"), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["unfinished"] == ["none-cmaes-sine-s1"]
    table = (tmp_path / "report" / "table.md").read_text()
    assert "**Unfinished**: none-cmaes-sine-s1 (running)" in table and "2 (1 unfinished)" in table


@pytest.mark.parametrize("damage", ["evals.csv", "sweep.json"])
def test_a_damaged_sweep_file_is_named(tiny_sweep, tmp_path, capsys, damage):
    sweep = tmp_path / "out"
    shutil.copytree(tiny_sweep[1], sweep)
    target = sweep / "sweep.json" if damage == "sweep.json" else sweep / "trials" / "none-cmaes-sine-s0" / "evals.csv"
    target.write_bytes(b"\xff\xfe\x00garbage,\n\x00\x01" if damage == "evals.csv" else b'{"trials": [1')
    for argv in (["report", str(sweep), "--out", str(tmp_path / "r")],
                 ["sim2real", str(sweep), "--profile", "real_robot", "--episodes", "1", "--out", str(tmp_path / "s")]):
        _one_line(capsys, main(argv), str(target))


def test_an_evals_csv_with_a_bad_number_is_named(tiny_sweep, tmp_path, capsys):
    sweep = tmp_path / "out"
    shutil.copytree(tiny_sweep[1], sweep)
    evals = sweep / "trials" / "none-cmaes-sine-s0" / "evals.csv"
    lines = evals.read_text().splitlines()
    lines[1] = ",".join("x" for _ in lines[1].split(","))
    evals.write_text("\n".join(lines) + "\n")
    _one_line(capsys, main(["report", str(sweep), "--out", str(tmp_path / "r")]), str(evals))


# --- the system's faults ----------------------------------------------------------------------
NON_UTF8 = {**os.environ, "LC_ALL": "C", "LANG": "C", "PYTHONUTF8": "0", "PYTHONCOERCECLOCALE": "0"}


def _arrl(*argv, env=NON_UTF8):
    return subprocess.run([sys.executable, "-m", "arrl.cli.main", *argv], capture_output=True, text=True, env=env,
                          timeout=300)


def test_a_non_ascii_out_under_a_non_utf8_locale_is_refused_before_any_work(tmp_path):
    (tmp_path / "tiny.json").write_text(json.dumps(TINY))
    for argv in (["train", "--agent", "none", "--steps", "120", "--config", str(tmp_path / "tiny.json")],
                 ["export", "--run", str(tmp_path)]):
        if argv[0] == "export":
            (tmp_path / "config.json").write_text("{}")
        done = _arrl(*argv, "--out", str(tmp_path / "r\u00e9sultats"))
        lines = done.stderr.strip().splitlines()
        assert done.returncode == 2 and len(lines) == 1 and "--out" in lines[0] and "locale" in lines[0], done.stderr
        assert not any(p.name.startswith("r") for p in tmp_path.iterdir())  # no folder left to block a rerun


def test_a_valid_export_in_a_non_ascii_folder_deploys_under_a_non_utf8_locale(exported, tmp_path):
    folder = tmp_path / "export-\u00e9t\u00e9"
    shutil.copytree(exported[1], folder)
    done = _arrl("deploy", str(folder), "--seconds", "0.1", "--json")
    assert done.returncode == 0, done.stderr  # was onnxruntime's message: the graph now goes as bytes
    assert json.loads(done.stdout)["steps"] > 0


@pytest.fixture
def small_mounts(tmp_path):
    """A full (1 MB) and a read-only filesystem, where this machine lets us mount them (root, in a
    container with CAP_SYS_ADMIN); skipped elsewhere."""
    mounts = {}
    for name, options in (("full", "size=1m"), ("read-only", "ro,size=1m")):
        point = tmp_path / name
        point.mkdir()
        done = subprocess.run(["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(point)], capture_output=True)
        if done.returncode != 0:
            for mounted in mounts.values():
                subprocess.run(["umount", str(mounted)])
            pytest.skip(f"cannot mount a tmpfs here ({done.stderr.decode().strip()})")
        mounts[name] = point
    yield mounts
    for point in mounts.values():
        subprocess.run(["umount", str(point)], check=True)


def test_a_full_or_read_only_out_is_refused_before_any_work(small_mounts, tiny_bb_run, exported, capsys):
    config = tiny_bb_run.parent / "tiny.json"
    for name, message in (("full", "MB free"), ("read-only", "cannot be written")):
        out = small_mounts[name] / "out"
        code = main(["train", "--agent", "none", "--steps", "120", "--config", str(config), "--out", str(out),
                     "--no-progress"])
        _one_line(capsys, code, "--out", message)
        code = main(["export", "--run", str(exported[0]), "--out", str(out)])
        _one_line(capsys, code, "--out", message)
        assert not out.exists()
