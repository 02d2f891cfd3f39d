"""Nothing lost: kills at random moments of every phase and of checkpoint writes, broken checkpoints,
one writer per run folder, and resumes that must continue the same run."""

import csv
import json
import os
import pickle
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from arrl.cli.main import main
from arrl.learning.config import TrainConfig, applicable, default_config
from arrl.learning.rundir import RunDir, RunError
from arrl.learning.checkpoints import Checkpointer
from arrl.learning.metrics import RunMetrics
from arrl.learning.trainer import Trainer

EPISODE = 60
BASE = {  # a warm start of 6 episodes, then 480 RL steps; a checkpoint every episode or so
    "agent": "td3", "optimiser": "cmaes", "seed": 5, "steps": 480, "eval_every": 120, "checkpoint_every": 60,
    "eval_episodes": 1, "episodes_per_update": 2, "optimiser_warmup_episodes": 0, "optimiser_budget": 30,
    "bb_warmstart_episodes": 6, "video_seconds": 0, "env_kwargs": {"max_steps": EPISODE},
    "rl": {"learning_starts": 60, "batch_size": 16, "net_arch": [8, 8], "buffer_size": 2000},
}
LOGS = ("episodes.csv", "evals.csv", "optimiser.csv")


def read(path: Path) -> list[dict]:
    with open(path, newline="") as f:
        return [{k: v for k, v in row.items() if k != "steps_per_s"} for row in csv.DictReader(f)]


def train_cmd(out: Path, config_file: Path, *extra) -> list[str]:
    return [sys.executable, "-m", "arrl.cli.main", "train", "--config", str(config_file), "--out", str(out),
            "--no-progress", *extra]


def write_config(tmp_path: Path, **changes) -> Path:
    path = tmp_path / "config.json"
    path.write_text(json.dumps({**BASE, **changes}))
    return path


def straight_run(tmp_path: Path, config_file: Path) -> Path:
    out = tmp_path / "straight"
    subprocess.run(train_cmd(out, config_file), check=True, capture_output=True, timeout=300)
    return out


def assert_same_metrics(run: Path, reference: Path) -> None:
    assert (run / "summary.json").exists(), "the resumed run did not finish"
    for name in LOGS:
        assert read(run / name) == read(reference / name), name


def _wait_until_it_holds_the_run(proc: subprocess.Popen, out: Path, timeout: float = 120.0) -> None:
    """Until ``proc`` owns the run folder's lock (a killed predecessor's stale lock does not count)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and proc.poll() is None:
        try:
            if json.loads((out / ".lock").read_text())["pid"] == proc.pid:
                return
        except (OSError, ValueError, KeyError):
            pass
        time.sleep(0.02)


def kill_chain(tmp_path: Path, config_file: Path, points: list[tuple], expect_rc) -> list[dict]:
    """One process per kill point, each resuming the previous one; then a last resume to the end.

    A point is ("failpoint", "NAME:N[:SIGNAL]") or ("after", seconds, signal). Returns what each
    process left: its exit code and the phase of the last episode row.
    """
    out = tmp_path / "chain"
    landed = []
    for point in points + [None]:
        resume = ["--resume"] if (out / "config.json").exists() else []
        env = {k: v for k, v in os.environ.items() if k != "ARRL_FAILPOINT"}
        if point is not None and point[0] == "failpoint":
            env["ARRL_FAILPOINT"] = point[1]
        proc = subprocess.Popen(train_cmd(out, config_file, *resume), env=env, stdout=subprocess.DEVNULL,
                                stderr=subprocess.PIPE, text=True,  # Ctrl-C as a terminal would, even under nohup
                                preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
        if point is not None and point[0] == "after":
            _wait_until_it_holds_the_run(proc, out)  # the clock starts with the run, not the interpreter
            try:
                proc.wait(timeout=point[1])
            except subprocess.TimeoutExpired:
                proc.send_signal(point[2])
        _, err = proc.communicate(timeout=300)
        if point is None:
            assert proc.returncode == 0, err
            break
        assert "Traceback" not in err, err
        assert proc.returncode in expect_rc, (point, proc.returncode, err)
        rows = read(out / "episodes.csv") if (out / "episodes.csv").exists() else []
        landed.append({"point": point, "rc": proc.returncode, "phase": rows[-1]["phase"] if rows else None,
                       "err": err})
        if proc.returncode == 0:  # finished before the kill: the rest of the chain has nothing to kill
            break
    return landed, out


@pytest.mark.integration  # 16 processes; the default suite's SIGKILL and resume: tests/test_train.py
def test_sigkill_at_random_moments_of_every_phase_and_of_checkpoint_writes(tmp_path):
    config_file = write_config(tmp_path, steps=1500, bb_warmstart_episodes=10)
    reference = straight_run(tmp_path, config_file)
    rng = np.random.default_rng(0)
    # counts are per process: each one resumes the previous one's newest complete checkpoint
    points = [  # warm-start points first while episodes remain, then the RL phase's, then the clock's
        ("failpoint", "bb-episode:2"),  # the warm start, between episodes
        ("failpoint", "checkpoint-files:1"),  # files written, no manifest yet
        ("failpoint", "checkpoint-commit:1"),  # renamed into place, 'latest' not yet updated
        ("failpoint", "checkpoint-latest:1"),  # 'latest' updated, older checkpoints not yet pruned
        ("failpoint", "bb-episode:2"),
        ("failpoint", "bb-episode:3"),
        ("failpoint", "checkpoint-files:1"),
        ("failpoint", f"rl-step:{rng.integers(30, 100)}"),  # the RL phase, mid-episode
        ("failpoint", f"checkpoint-commit:{rng.integers(2, 4)}"),
        ("failpoint", f"rl-step:{rng.integers(30, 100)}"),
        ("failpoint", f"checkpoint-files:{rng.integers(2, 4)}"),
        ("failpoint", f"rl-step:{rng.integers(30, 100)}"),
        ("failpoint", f"checkpoint-latest:{rng.integers(2, 4)}"),
        ("after", float(rng.uniform(0.5, 3.0)), signal.SIGKILL),  # wherever the clock lands in the run
        ("after", float(rng.uniform(0.5, 3.0)), signal.SIGKILL),
    ]
    landed, out = kill_chain(tmp_path, config_file, points, expect_rc=(-signal.SIGKILL, 0))
    failpoints = [p for p in landed if p["point"][0] == "failpoint"]
    assert len(failpoints) == 13 and all(p["rc"] == -signal.SIGKILL for p in failpoints), landed
    assert {"warmstart", "rl"} <= {p["phase"] for p in failpoints}, landed
    assert_same_metrics(out, reference)


@pytest.mark.integration  # 12 interrupted processes; the default suite signals a whole process group (below)
def test_sigint_and_sigterm_checkpoint_then_stop_and_the_run_resumes(tmp_path):
    config_file = write_config(tmp_path, agent="ppo", n_envs=2, steps=1600, checkpoint_every=160,
                               bb_warmstart_episodes=10, rl={"n_steps": 40, "batch_size": 20, "net_arch": [8, 8]})
    reference = straight_run(tmp_path, config_file)
    rng = np.random.default_rng(1)
    points = [
        ("failpoint", "bb-episode:1:SIGINT"),
        ("failpoint", "checkpoint-files:1:SIGINT"),  # a signal during a checkpoint write
        ("failpoint", "bb-episode:2:SIGTERM"),
        ("failpoint", "checkpoint-latest:1:SIGTERM"),
        ("failpoint", f"rl-step:{rng.integers(10, 40)}:SIGINT"),  # mid-rollout: stops at the next rollout
        ("failpoint", "checkpoint-commit:1:SIGTERM"),
        ("failpoint", f"rl-step:{rng.integers(10, 40)}:SIGTERM"),
        ("failpoint", "checkpoint-latest:1:SIGINT"),
        ("failpoint", f"rl-step:{rng.integers(10, 40)}:SIGINT"),
        ("failpoint", "checkpoint-files:1:SIGINT"),
        ("after", float(rng.uniform(0.5, 3.0)), signal.SIGINT),
        ("after", float(rng.uniform(0.5, 3.0)), signal.SIGTERM),
    ]
    landed, out = kill_chain(tmp_path, config_file, points, expect_rc=(130, 143, 0))
    failpoints = [p for p in landed if p["point"][0] == "failpoint"]
    assert len(failpoints) == 10 and all(p["rc"] in (130, 143) for p in failpoints), landed
    for p in landed:
        if p["rc"] == 0:
            continue
        last = p["err"].strip().splitlines()[-1]
        assert last.startswith("arrl: interrupted"), p
        if p["point"][0] == "failpoint":  # stopped by the trainer, after a checkpoint
            assert "checkpoint" in last and "--resume" in last, p
            assert p["rc"] == (143 if "SIGTERM" in p["point"][1] else 130), p
    assert {"warmstart", "rl"} <= {p["phase"] for p in failpoints}, landed
    assert_same_metrics(out, reference)


def _children(pid: int) -> int:
    """How many processes have ``pid`` as their parent (Linux's /proc)."""
    count = 0
    for entry in filter(str.isdigit, os.listdir("/proc")):
        try:
            stat = Path(f"/proc/{entry}/stat").read_text()
        except OSError:
            continue
        count += int(stat.rsplit(")", 1)[1].split()[1]) == pid
    return count


@pytest.mark.parametrize("sig", [signal.SIGTERM, pytest.param(signal.SIGINT, marks=pytest.mark.integration)])
def test_a_signal_to_the_whole_process_group_still_checkpoints_then_stops(tmp_path, sig):
    """Ctrl-C, Slurm's scancel and `kill -- -PGID` signal the env workers too: they must outlive it
    until the trainer has written its checkpoint."""
    config_file = write_config(tmp_path, agent="ppo", n_envs=2, steps=200_000, checkpoint_every=100_000,
                               eval_every=100_000, bb_warmstart_episodes=0, rl={"n_steps": 40, "batch_size": 20,
                                                                                "net_arch": [8, 8]})
    out = tmp_path / "run"
    proc = subprocess.Popen(train_cmd(out, config_file), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            text=True, start_new_session=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    episodes, deadline = out / "episodes.csv", time.monotonic() + 120

    def rl_episodes() -> int:  # rows are flushed one by one; no warm start, so every row is the RL phase's
        return max(len(episodes.read_text().splitlines()) - 1, 0) if episodes.exists() else 0

    while (_children(proc.pid) < 2 or rl_episodes() < 3) and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    assert proc.poll() is None and _children(proc.pid) >= 2, proc.communicate()[1]
    os.killpg(proc.pid, sig)
    _, err = proc.communicate(timeout=120)
    assert "Traceback" not in err, err
    assert proc.returncode == (143 if sig == signal.SIGTERM else 130), err
    last = err.strip().splitlines()[-1]
    assert last.startswith("arrl: interrupted") and "checkpoint" in last and "--resume" in last, err
    written = last.split("checkpoint ")[1].split(";")[0]  # taken in the RL phase, named by its step
    assert (out / "checkpoints" / written).is_dir() and int(written.split("-")[1]) > 0, err
    assert (out / "checkpoints" / "latest").read_text().strip() == written


# --- in-process runs -----------------------------------------------------------------------------
def tiny(**changes) -> TrainConfig:
    family = changes.get("agent", BASE["agent"]), changes.get("optimiser", BASE["optimiser"])
    merged = {**applicable(BASE, *family), **changes}  # BASE's ARRL-only values left out, as a preset's
    merged["rl"] = {**BASE["rl"], **changes.get("rl", {})}
    return default_config(**merged)


def _stop_after(monkeypatch, checkpoints: int) -> None:
    original, calls = Checkpointer.save, []

    def checkpoint_then_die(self):
        path = original(self)
        calls.append(path)
        if len(calls) == checkpoints:
            raise KeyboardInterrupt  # as a kill right after the write
        return path

    monkeypatch.setattr(Checkpointer, "save", checkpoint_then_die)


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    out = tmp_path_factory.mktemp("reference") / "run"
    Trainer(tiny(agent="none", steps=600), out, show_progress=False, log=lambda _: None).run()
    return out


def _interrupted(tmp_path, monkeypatch, checkpoints=5) -> Path:
    out = tmp_path / "run"
    _stop_after(monkeypatch, checkpoints)
    with pytest.raises(KeyboardInterrupt):
        Trainer(tiny(agent="none", steps=600), out, show_progress=False, log=lambda _: None).run()
    monkeypatch.undo()
    return out


def _resume(out, notes=None, **changes):
    log = (notes.append if notes is not None else (lambda _: None))
    return Trainer(tiny(agent="none", steps=600, **changes), out, resume=True, show_progress=False, log=log).run()


@pytest.mark.parametrize("damage", ["latest_missing", "latest_dangling", "trainer_truncated", "trainer_garbage",
                                    "manifest_missing_file", "newest_half_written"])
def test_resume_falls_back_to_the_newest_complete_checkpoint(tmp_path, monkeypatch, reference, damage):
    out = _interrupted(tmp_path, monkeypatch)
    ckpts = RunDir(out).checkpoints
    newest = sorted(ckpts.glob("ckpt-*"))[-1]
    if damage == "latest_missing":
        (ckpts / "latest").unlink()
    elif damage == "latest_dangling":
        (ckpts / "latest").write_text("ckpt-999999999999")
    elif damage == "trainer_truncated":
        data = (newest / "trainer.pkl").read_bytes()
        (newest / "trainer.pkl").write_bytes(data[: len(data) // 2])
    elif damage == "trainer_garbage":
        size = (newest / "trainer.pkl").stat().st_size
        (newest / "trainer.pkl").write_bytes(b"\x00" * size)  # same size, wrong content
    elif damage == "manifest_missing_file":
        (newest / "trainer.pkl").unlink()
    elif damage == "newest_half_written":
        (newest / "manifest.json").unlink()
        (newest / "trainer.pkl").write_bytes(b"")
    notes = []
    _resume(out, notes)
    for name in LOGS:
        assert read(out / name) == read(reference / name), (damage, name)
    if damage not in ("latest_missing", "latest_dangling"):
        assert any("skipped" in note and newest.name in note for note in notes), notes


def test_no_usable_checkpoint_refuses_and_keeps_every_row(tmp_path, monkeypatch):
    out = _interrupted(tmp_path, monkeypatch)
    for folder in RunDir(out).checkpoints.glob("ckpt-*"):
        (folder / "trainer.pkl").write_bytes(b"broken")
    before = {name: (out / name).read_bytes() for name in LOGS}
    with pytest.raises(RunError, match="no usable checkpoint") as error:
        _resume(out)
    assert "\n" not in str(error.value) and "ckpt-" in str(error.value)
    assert {name: (out / name).read_bytes() for name in LOGS} == before


def test_rows_after_the_checkpoint_are_set_aside_not_deleted(tmp_path, monkeypatch, reference):
    out = _interrupted(tmp_path, monkeypatch)
    with open(out / "episodes.csv", "a", newline="") as f:  # rows a killed run wrote after its checkpoint
        csv.writer(f).writerow(["99", "123456", "search", "1.0", "60", "0", "0.1"] + ["0.5"] * 7)
    _resume(out)
    assert read(out / "episodes.csv") == read(reference / "episodes.csv")
    aside = list((out / "set-aside").glob("episodes-*.csv"))
    assert len(aside) == 1 and read(aside[0])[-1]["step"] == "123456"


def test_one_writer_per_run_folder(tmp_path):
    out = tmp_path / "run"
    out.mkdir()
    owner = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        (out / ".lock").write_text(json.dumps({"pid": owner.pid, "host": os.uname().nodename, "since": "now"}))
        with pytest.raises(RunError, match=f"being written by PID {owner.pid}"):
            Trainer(tiny(agent="none", steps=60), out, show_progress=False).run()
        assert not (out / "config.json").exists()
    finally:
        owner.kill()
        owner.wait()
    notes = []  # the owner is dead now: its lock is stale
    Trainer(tiny(agent="none", steps=60), out, show_progress=False, log=notes.append).run()
    assert any(f"stale lock of PID {owner.pid}" in note for note in notes)
    assert not (out / ".lock").exists(), "the lock outlived its run"


def test_a_second_cli_writer_gets_one_line(tmp_path, capsys):
    out = tmp_path / "run"
    out.mkdir()
    owner = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        (out / ".lock").write_text(json.dumps({"pid": owner.pid, "host": os.uname().nodename, "since": "now"}))
        assert main(["train", "--agent", "none", "--steps", "60", "--out", str(out), "--no-progress"]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and f"being written by PID {owner.pid}" in err[0]
    finally:
        owner.kill()
        owner.wait()


def test_resume_refuses_contradicting_options_and_records_longer_steps(tmp_path, capsys):
    out = tmp_path / "run"
    config_file = tmp_path / "c.json"
    config_file.write_text(json.dumps({**applicable(BASE, "none", "cmaes"), "agent": "none", "steps": 120}))
    assert main(["train", "--config", str(config_file), "--out", str(out), "--no-progress", "--json"]) == 0
    capsys.readouterr()
    for extra, named in ((["--agent", "sac"], "--agent sac but the run has none"), (["--gait", "line"], "--gait line"),
                         (["--seed", "9"], "--seed 9"), (["--steps", "60"], "--steps 60"),
                         (["--preset", "paper"], "(from --preset paper) but the run has")):
        assert main(["train", "--resume", "--out", str(out), "--no-progress", *extra]) == 2, extra
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and named in err[0], (extra, err)
    assert main(["train", "--resume", "--out", str(out), "--steps", "240", "--no-progress", "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["main_steps"] >= 240
    saved = json.loads((out / "config.json").read_text())
    assert saved["steps"] == 240 and saved["history"][-1]["steps"] == [120, 240]
    # the same options as the run's are fine
    assert main(["train", "--resume", "--out", str(out), "--agent", "none", "--no-progress", "--json"]) == 0


def test_checkpoints_come_by_the_clock_too(tmp_path, monkeypatch):
    clock = [0.0]
    monkeypatch.setattr("arrl.learning.checkpoints._now", lambda: clock[0])
    original = RunMetrics.episode

    def tick(self, end, step, phase):  # every episode takes "a minute"
        clock[0] += 60.0
        return original(self, end, step, phase)

    monkeypatch.setattr(RunMetrics, "episode", tick)
    out = tmp_path / "run"
    Trainer(tiny(agent="none", steps=300, checkpoint_every=10**6, eval_every=10**6, checkpoint_minutes=2.5,
                 bb_warmstart_episodes=0), out, show_progress=False).run()
    steps = [int(p.name.split("-")[1]) for p in RunDir(out).checkpoints.glob("ckpt-*")]
    assert len(steps) == 2 and max(steps) == 300  # the last two kept: by the clock, then the final one
    with open(next(p for p in RunDir(out).checkpoints.glob("ckpt-*") if int(p.name[5:]) < 300) / "trainer.pkl",
              "rb") as f:
        assert pickle.load(f)["counters"].env_steps in (120, 180, 240)


def test_a_damaged_metric_csv_is_named(tmp_path, monkeypatch):
    out = _interrupted(tmp_path, monkeypatch)
    (out / "evals.csv").write_bytes(b"\xff\xfe\x00garbage\n")
    with pytest.raises(RunError, match="evals.csv"):
        _resume(out)


def test_a_checkpoint_pickled_before_its_modules_moved_still_loads(tmp_path):
    """Run folders from before ``arrl.robot`` became ``arrl.model`` and the profiles and SimRobot
    moved to ``arrl.sim`` resume: their pickles name the old modules (rundir.MOVED_MODULES)."""
    import pickle

    import numpy as np

    from arrl.learning.rundir import load_pickle, loads
    from arrl.robots import DEFAULT_PARAMS
    from arrl.sim.profiles import get_profile

    draw = get_profile("real_robot").draw(np.random.default_rng(0), 13)
    old = pickle.dumps({"params": DEFAULT_PARAMS, "draw": draw}, protocol=0)
    for new_name, old_name in ((b"arrl.model.params", b"arrl.robot.params"),
                               (b"arrl.sim.profiles.profile", b"arrl.robots.profiles")):
        assert new_name in old
        old = old.replace(new_name, old_name)
    with pytest.raises(ModuleNotFoundError):
        pickle.loads(old)
    (tmp_path / "trainer.pkl").write_bytes(old)
    for loaded in (loads(old), load_pickle(tmp_path / "trainer.pkl")):
        assert loaded["params"] == DEFAULT_PARAMS and loaded["draw"] == draw
