"""`arrl sweep`, `arrl report`, `arrl sim2real` end to end: the paper's grid, real tiny trainings
through the local pool and a local Ray instance, a sweep killed mid-way and run again, a failing
trial recorded and retried."""

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from arrl.cli.main import main
from arrl.experiments.sweep import runner
from arrl.experiments.sweep.grid import PAPER_GAITS, load_spec
from arrl.experiments.sweep.results import paper_real_robot, paper_sim_best

TINY_OVERRIDES = """
[overrides]
eval_every = 120
checkpoint_every = 120
eval_episodes = 1
episodes_per_update = 2
optimiser_warmup_episodes = 0
optimiser_budget = 30
env_kwargs = { max_steps = 60 }
rl = { learning_starts = 60, batch_size = 16, net_arch = [8, 8], buffer_size = 2000 }
"""


def sweep_file(tmp_path: Path, methods: list[tuple[str, str, str]], steps: int = 240, seeds: int = 2) -> Path:
    """A TOML sweep of (agent, optimiser, gait) methods at a tiny budget (60-step episodes)."""
    blocks = "".join(f'\n[[grid]]\nagents = ["{a}"]\noptimisers = ["{o}"]\ngaits = ["{g}"]\n' for a, o, g in methods)
    path = tmp_path / "sweep.toml"
    path.write_text(f'preset = "paper"\nsteps = {steps}\nseeds = {seeds}\n{blocks}{TINY_OVERRIDES}')
    return path


def json_tail(output: str) -> dict:
    """The JSON summary printed after the overview's plain lines."""
    return json.loads(output[output.index("\n{") + 1:] if not output.startswith("{") else output)


def manifest(sweep: Path) -> dict:
    return json.loads((sweep / "sweep.json").read_text())


def read(path: Path) -> list[dict]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def check_report_and_tables(sweep: Path, out: Path, capsys) -> None:
    """Every figure and table file exists and holds every trial of the sweep."""
    trials = manifest(sweep)["trials"]
    assert main(["report", str(sweep), "--out", str(out / "report"), "--json"]) == 0
    written = json.loads(capsys.readouterr().out)
    for name in ("fig5_pure_rl", "fig6_black_box", "fig7_arrl"):
        assert Path(written[name]).stat().st_size > 10_000, name  # a drawn PNG
    plotted = set()
    for name in ("fig5_pure_rl", "fig6_black_box", "fig7_arrl"):
        rows = read(Path(written[f"{name}_csv"]))
        plotted |= {r["trial"] for r in rows}
        families = {trials[r["trial"]]["family"] for r in rows}
        assert families <= {"fig5_pure_rl": {"rl"}, "fig6_black_box": {"bb"}, "fig7_arrl": {"arrl"}}[name]
    assert plotted == set(trials)
    per_trial = read(out / "report" / "trials.csv")
    assert {r["trial"] for r in per_trial} == set(trials)
    assert all(float(r["wall_s"]) > 0 and int(r["env_steps"]) > 0 for r in per_trial)
    table = read(out / "report" / "table.csv")
    assert {(r["method"], r["gait"]) for r in table} == {(t["method"], t["gait"] or "none") for t in trials.values()}
    assert all(int(r["trials"]) == 2 for r in table)
    markdown = (out / "report" / "table.md").read_text()
    assert all(name in markdown for name in trials) and "±" in markdown

    assert main(["sim2real", str(sweep), "--profile", "real_robot", "--episodes", "1", "--out", str(out / "real"),
                 "--json"]) == 0
    written = json.loads(capsys.readouterr().out)
    deployed = read(Path(written["trials_csv"]))
    deployments = {"direct"} | ({"progressive"} if written["progressive"] == "produced" else set())
    assert {(r["trial"], r["deployment"]) for r in deployed} == {(n, d) for n in trials for d in deployments}
    for table_name in ("table1_direct", "table2_progressive"):
        text = (out / "real" / f"{table_name}.md").read_text()
        assert all(t["method"] in text for t in trials.values()), table_name
        rows = read(out / "real" / f"{table_name}.csv")
        assert all(r["paper_return"] for r in rows)  # the paper's number beside every one of ours
        if table_name == "table1_direct" or written["progressive"] == "produced":
            assert all(int(r["trials"]) == 2 for r in rows)


# --- the grid -----------------------------------------------------------------------------------
def test_the_paper_grid_is_its_38_methods_times_3_trials():
    spec = load_spec("paper")
    methods = spec.methods()
    assert len(methods) == 38 and len(spec.trials()) == 114
    families = [m.family for m in methods]
    assert (families.count("rl"), families.count("bb"), families.count("arrl")) == (2, 12, 24)
    ours = {(m.label, m.gait or "none") for m in methods}
    assert {(method, gait) for _, method, gait in paper_real_robot()} == ours  # every row of Tables I and II
    assert set(paper_sim_best()) <= ours
    assert {m.gait for m in methods} == set(PAPER_GAITS) | {None}
    config = spec.train_config(spec.trials()[0])
    assert config.steps == 3_000_000 and config.video_seconds == 0
    assert load_spec("paper", steps=5000, seeds=2).train_config(spec.trials()[-1]).steps == 5000


@pytest.mark.parametrize("text, message", [
    ('seeds = 2\n[[grid]]\nagents = ["td3"]\noptimisers = ["adam"]\n', "unknown optimiser 'adam'"),
    ('[[grid]]\nagents = ["td3"]\n', "needs optimisers"),
    ('grid = "paper"\n[overrides]\nlearning_rate = 1\n', "unknown TrainConfig fields in overrides: learning_rate"),
    ('grid = "paper"\n[overrides]\nseed = 1\n', "must not set seed"),
    ('grid = "paper"\n[overrides.rl]\nlr = 1\n', "unknown RLConfig fields in overrides.rl: lr"),
    ('grids = "paper"\n', "unknown keys"),
    ('grid = "paper"\nseeds = 0\n', "seeds must be >= 1"),
    ('[[grid]]\nagents = ["none"]\noptimisers = ["none"]\n', "trains nothing"),
    ('steps = [\n', "cannot read sweep file"),
])
def test_bad_sweep_files_are_refused_on_one_line(tmp_path, capsys, text, message):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    assert main(["sweep", str(path), "--out", str(tmp_path / "never")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("arrl: error:") and message in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "never").exists()


def test_cli_refuses_bad_arguments(tmp_path, capsys):
    for argv in (["sweep", "paper"], ["sweep", "paper", "--out", str(tmp_path), "--address", "x:1"],
                 ["sweep", "paper", "--out", str(tmp_path), "--workers", "0"],
                 ["report", str(tmp_path / "missing"), "--out", str(tmp_path)],
                 ["report", str(tmp_path), "--out", str(tmp_path / "r")],
                 ["sim2real", str(tmp_path), "--out", str(tmp_path / "r")]):
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert err.startswith("arrl: error:") and len(err.strip().splitlines()) == 1, argv


# --- the local pool -------------------------------------------------------------------------------
def test_a_sweep_killed_mid_way_resumes_without_redoing_finished_trials_then_reports(tmp_path, capsys):
    """2 methods x 2 seeds (pure CMAES, TD3 + CMAES): killed once one trial is finished and the
    next has a checkpoint, run again, then the report and both tables."""
    toml = sweep_file(tmp_path, [("none", "cmaes", "sine"), ("td3", "cmaes", "sine")], steps=600)
    sweep = tmp_path / "sweep"
    command = [sys.executable, "-m", "arrl.cli.main", "sweep", str(toml), "--workers", "1", "--out", str(sweep)]
    proc = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    first, second = sweep / "trials" / "none-cmaes-sine-s0", sweep / "trials" / "td3-cmaes-sine-s0"
    deadline = time.time() + 120
    while time.time() < deadline and not ((first / "summary.json").exists() and
                                          (second / "checkpoints" / "latest").exists()):
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)  # the sweep dies at once; its trial dies with it
    output = proc.communicate()[0]
    assert (first / "summary.json").exists() and not (second / "summary.json").exists(), output
    assert "done 1/4" in output  # plain overview lines: stdout is a pipe
    finished_at = (first / "summary.json").stat().st_mtime_ns
    before = manifest(sweep)["trials"]
    assert before["none-cmaes-sine-s0"]["status"] == "done" and before["td3-cmaes-sine-s0"]["status"] == "running"

    assert main(["sweep", str(toml), "--workers", "2", "--out", str(sweep), "--plain", "--json"]) == 0
    summary = json_tail(capsys.readouterr().out)
    trials = manifest(sweep)["trials"]
    assert all(t["status"] == "done" for t in trials.values()) and len(trials) == 4
    assert (first / "summary.json").stat().st_mtime_ns == finished_at  # not redone
    assert len(trials["none-cmaes-sine-s0"]["attempts"]) == 1
    resumed = trials["td3-cmaes-sine-s0"]["attempts"]
    assert [a["resumed"] for a in resumed] == [False, True] and resumed[-1]["exit_code"] == 0
    headers = [line for line in (sweep / "logs" / "td3-cmaes-sine-s0.log").read_text().splitlines()
               if line.startswith("== attempt")]
    assert len(headers) == 2 and headers[1].endswith(" --resume") and headers[0].split("python ")[1] + " --resume" \
        == headers[1].split("python ")[1]  # the original arguments plus --resume
    assert summary["done"] == 4 and summary["skipped_finished"] == 1
    assert all(a["pid"] == os.getpid() for t in trials.values() for a in t["attempts"][1:])
    check_report_and_tables(sweep, tmp_path, capsys)


def _processes_writing(run: Path) -> list[int]:
    """PIDs whose command line names the run folder."""
    pids = []
    for proc in Path("/proc").iterdir():
        try:
            if proc.name.isdigit() and str(run).encode() in (proc / "cmdline").read_bytes():
                pids.append(int(proc.name))
        except OSError:
            continue
    return pids


@pytest.mark.integration  # a real sweep each; the default suite keeps the killed-mid-way one
def test_ctrl_c_stops_the_running_trials_at_their_checkpoint_and_records_them(tmp_path):
    toml = sweep_file(tmp_path, [("td3", "cmaes", "sine")], steps=600, seeds=1)
    sweep, run = tmp_path / "sweep", tmp_path / "sweep" / "trials" / "td3-cmaes-sine-s0"
    proc = subprocess.Popen([sys.executable, "-m", "arrl.cli.main", "sweep", str(toml), "--out", str(sweep)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))  # even under nohup
    deadline = time.time() + 120
    while time.time() < deadline and not (run / "checkpoints" / "latest").exists():
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)  # what Ctrl-C sends
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130 and "run the same command to resume" in err
    trial = manifest(sweep)["trials"]["td3-cmaes-sine-s0"]
    assert trial["status"] == "interrupted" and trial["attempts"][0]["interrupted"]
    assert not (run / "summary.json").exists() and (run / "checkpoints" / "latest").exists()
    assert _processes_writing(run) == []  # the trial stopped with the sweep


@pytest.mark.integration  # a real sweep each; the default suite keeps the killed-mid-way one
def test_a_failing_trial_is_recorded_and_retried_once_and_the_others_finish(tmp_path, monkeypatch, capsys):
    """Seed 0 fails on its first attempt only, seed 1 on every attempt (both injected before
    `arrl train` starts); seed 2 is left alone."""
    toml = sweep_file(tmp_path, [("none", "cmaes", "rose")], seeds=3)
    real_argv, calls = runner.train_argv, []

    def injected(spec, trial, paths, resume):
        calls.append(trial.name)
        if trial.seed == 1 or (trial.seed == 0 and calls.count(trial.name) == 1):
            return ["-c", f"import sys; print('injected failure of {trial.name}'); sys.exit(3)"]
        return real_argv(spec, trial, paths, resume)

    monkeypatch.setattr(runner, "train_argv", injected)
    sweep = tmp_path / "sweep"
    assert main(["sweep", str(toml), "--workers", "2", "--out", str(sweep), "--plain", "--json"]) == 1
    output = capsys.readouterr().out
    assert "retrying none-cmaes-rose-s0" in output and "failed none-cmaes-rose-s1" in output
    summary = json_tail(output)
    assert summary["failed"] == ["none-cmaes-rose-s1"] and summary["done"] == 2
    trials = manifest(sweep)["trials"]
    flaky, broken, fine = (trials[f"none-cmaes-rose-s{s}"] for s in range(3))
    assert [a["exit_code"] for a in flaky["attempts"]] == [3, 0] and flaky["status"] == "done"
    assert flaky["attempts"][0]["error"] == "injected failure of none-cmaes-rose-s0"
    assert [a["exit_code"] for a in broken["attempts"]] == [3, 3] and broken["status"] == "failed"
    assert "injected failure" in broken["attempts"][1]["error"]
    assert [a["exit_code"] for a in fine["attempts"]] == [0] and fine["status"] == "done"
    assert (sweep / "trials" / "none-cmaes-rose-s2" / "summary.json").exists()
    assert sorted(calls) == sorted(["none-cmaes-rose-s0"] * 2 + ["none-cmaes-rose-s1"] * 2 + ["none-cmaes-rose-s2"])

    # the next run retries the failed trial (twice more) and skips the finished ones
    monkeypatch.setattr(runner, "train_argv", real_argv)
    assert main(["sweep", str(toml), "--out", str(sweep), "--plain", "--json"]) == 0
    summary = json_tail(capsys.readouterr().out)
    assert summary["skipped_finished"] == 2 and summary["done"] == 3 and not summary["failed"]
    assert [a["exit_code"] for a in manifest(sweep)["trials"]["none-cmaes-rose-s1"]["attempts"]] == [3, 3, 0]
    # a started trial keeps its arguments: another preset on the same folder is refused before any work
    assert main(["sweep", str(toml), "--out", str(sweep), "--preset", "quick", "--steps", "480"]) == 2
    assert "was started as `arrl train --preset paper" in capsys.readouterr().err


def test_a_second_sweep_in_the_same_folder_is_refused(tmp_path, capsys):
    toml = sweep_file(tmp_path, [("none", "cmaes", "rose")], seeds=1)
    sweep = tmp_path / "sweep"
    sweep.mkdir()
    holder = subprocess.Popen([sys.executable, "-c", "import sys, time; from arrl.learning.rundir import RunLock; "
                               "RunLock(sys.argv[1]).acquire(); print('held', flush=True); time.sleep(120)", str(sweep)],
                              stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"  # another live process holds the sweep folder
        assert main(["sweep", str(toml), "--out", str(sweep)]) == 2
        err = capsys.readouterr().err
        assert f"is being written by PID {holder.pid}" in err and len(err.strip().splitlines()) == 1, err
        assert not (sweep / "sweep.json").exists()  # refused before anything was written
    finally:
        holder.kill()
        holder.wait()


# --- Ray ------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def ray_instance():
    """One local Ray instance for the module (its start is slow and memory hungry)."""
    os.environ.setdefault("RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER", "0")  # loopback only (as the backend's own instance)
    ray = pytest.importorskip("ray")
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    assert ray.util.get_node_ip_address() == "127.0.0.1"
    yield ray
    ray.shutdown()


@pytest.mark.integration  # a local Ray instance; the default suite sweeps through the local pool (above)
def test_ray_backend_runs_one_task_per_trial_then_reports(tmp_path, capsys, ray_instance):
    """2 methods x 2 seeds (pure TD3, pure TBPSA) as Ray tasks of one CPU each."""
    toml = sweep_file(tmp_path, [("td3", "none", "rose"), ("none", "tbpsa", "rose")])
    sweep = tmp_path / "sweep"
    assert main(["sweep", str(toml), "--backend", "ray", "--out", str(sweep), "--plain", "--json"]) == 0
    summary = json_tail(capsys.readouterr().out)
    assert summary["done"] == 4 and not summary["failed"]
    trials = manifest(sweep)["trials"]
    assert set(trials) == {"td3-none-s0", "td3-none-s1", "none-tbpsa-rose-s0", "none-tbpsa-rose-s1"}
    for trial in trials.values():
        (attempt,) = trial["attempts"]
        assert attempt["exit_code"] == 0 and attempt["cpus"] == 1
        assert attempt["pid"] != os.getpid()  # ran in a Ray worker, not in the sweep's process
    check_report_and_tables(sweep, tmp_path, capsys)
