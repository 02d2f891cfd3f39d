"""``arrl sweep``: every trial of a :class:`~arrl.experiments.sweep.grid.SweepSpec` as one
``arrl train`` subprocess, on a local pool or on a Ray cluster, resumable, with a manifest.

Sweep folder::

    SWEEP/sweep.json          the manifest: the spec, and per trial its status and attempts
                              (start, wall time, exit code, resumed or not, error, host);
                              written atomically by the sweep alone
    SWEEP/configs/NAME.json   the --config file of the trial's ``arrl train``
    SWEEP/trials/NAME/        the trial's run folder (see arrl.learning.rundir)
    SWEEP/logs/NAME.log       the trial's output, every attempt appended
    SWEEP/.lock               held while a sweep runs here: a second one is refused (rundir.RunLock)

A trial is finished when its run folder holds ``summary.json`` (the trainer writes it last) for
the trial's step budget. Running the same command again skips finished trials and continues
every other one from its last checkpoint with its original arguments plus ``--resume``. A trial
that fails is recorded with its error and tried once more; the others go on. Each trial runs
in a subprocess of its own session, so a crash takes down that trial only, and Ctrl-C reaches
the trials through the sweep, which stops them (SIGINT: the trainer keeps its last checkpoint)
and records them as interrupted.

Why one module: the backends, the manifest and the resume rules are one protocol over a sweep
folder; each part is small and reads the others' state.
"""

from __future__ import annotations

import collections
import concurrent.futures
import datetime as dt
import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

from arrl.experiments.sweep.grid import SweepSpec, Trial
from arrl.learning.rundir import RunLock, atomic_write_bytes, atomic_write_json
from arrl.experiments.sweep.overview import Overview

MANIFEST = "sweep.json"
ATTEMPTS_PER_RUN = 2  # a failing trial is tried once more in the same sweep
STOP_GRACE_S = 30.0  # after SIGINT, how long a trial may take to stop before it is killed
WRITER_WAIT_S = 60.0  # how long an attempt waits for a trial's previous process to let go of its run folder
ERROR_LINES = 6  # lines of a failed attempt's output kept in the manifest
# thread pools of numpy / BLAS / OpenMP (torch's intra-op threads follow OMP_NUM_THREADS and
# RLConfig.torch_threads): capped per trial, so W trials do not oversubscribe the cores
THREAD_VARIABLES = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS", "NUMEXPR_NUM_THREADS",
                    "VECLIB_MAXIMUM_THREADS")


class SweepInterrupted(Exception):
    """Ctrl-C: the running trials were stopped and recorded; the same command resumes them."""


@dataclass
class Paths:
    """Where one trial's files are inside the sweep folder."""

    root: Path
    name: str

    @property
    def run(self) -> Path:
        return self.root / "trials" / self.name

    @property
    def config(self) -> Path:
        return self.root / "configs" / f"{self.name}.json"

    @property
    def log(self) -> Path:
        return self.root / "logs" / f"{self.name}.log"


def now() -> str:
    return dt.datetime.now(dt.timezone.utc).isoformat(timespec="seconds")


# --- one attempt of one trial (runs in a local thread or in a Ray task) -------------------
def train_argv(spec: SweepSpec, trial: Trial, paths: Paths, resume: bool) -> list[str]:
    """Python arguments of one attempt: ``-m arrl.cli.main train ...``; a resumed attempt has
    exactly the first one's arguments plus ``--resume``."""
    argv = ["-m", "arrl.cli.main", "train", *spec.train_args(trial), "--config", str(paths.config),
            "--out", str(paths.run), "--no-progress", "--json"]
    return argv + (["--resume"] if resume else [])


# Every trial's interpreter starts through this stub: it asks Linux to SIGKILL it when the thread
# (local) or Ray worker that started it dies, then execs the real command; so a sweep killed
# outright leaves no orphaned trial writing into its run folder (whose checkpoints are atomic).
# It also restores SIGINT's default, which a sweep started in the background (nohup, `&`) passes
# on as ignored: the trial must stop at a checkpoint on the sweep's SIGINT.
_DIE_WITH_PARENT = ("import ctypes, os, signal, sys\n"
                    "signal.signal(signal.SIGINT, signal.SIG_DFL)\n"
                    "try:\n"
                    "    ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG\n"
                    "except (AttributeError, OSError):\n"
                    "    pass\n"
                    "os.execv(sys.executable, [sys.executable, *sys.argv[1:]])\n")


def _stop(proc: subprocess.Popen, grace_s: float) -> int:
    """SIGINT to the trial's process group (the trainer stops at its last checkpoint), then SIGKILL."""
    for sig, wait in ((signal.SIGINT, grace_s), (signal.SIGKILL, None)):
        try:
            os.killpg(proc.pid, sig)
        except ProcessLookupError:
            pass
        try:
            return proc.wait(timeout=wait)
        except subprocess.TimeoutExpired:
            continue
    return proc.wait()


def _tail(path: Path, offset: int, lines: int = ERROR_LINES) -> str:
    with open(path, "rb") as f:
        f.seek(offset)
        text = f.read().decode(errors="replace")
    kept = [line for line in text.splitlines() if line.strip() and not line.startswith("== attempt")]
    return "\n".join(kept[-lines:])


def execute(argv: list[str], env: dict, log: str, should_stop: Callable[[], bool] | None = None,
            grace_s: float = STOP_GRACE_S) -> dict:
    """Run ``python argv`` (this process's interpreter) with ``env`` added to the environment,
    output appended to ``log``; returns the attempt's outcome. A KeyboardInterrupt (Ray's
    cancel) or ``should_stop()`` stops the trial."""
    log_path = Path(log)
    log_path.parent.mkdir(parents=True, exist_ok=True)
    if "--out" in argv:  # a killed sweep's trial may still be stopping: let it go before resuming it
        lock, deadline = RunLock(argv[argv.index("--out") + 1]), time.monotonic() + WRITER_WAIT_S
        while lock.path.exists() and lock.live_owner() is not None and time.monotonic() < deadline:
            time.sleep(0.2)
    start = time.perf_counter()
    interrupted = False
    with open(log_path, "ab") as out:
        offset = out.tell()
        out.write(f"== attempt {now()} on {socket.gethostname()}: python {' '.join(argv)}\n".encode())
        out.flush()
        proc = subprocess.Popen([sys.executable, "-c", _DIE_WITH_PARENT, *argv], stdout=out, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                env={**os.environ, "PYTHONUNBUFFERED": "1", **env}, start_new_session=True)
        try:
            while True:
                try:
                    code = proc.wait(timeout=0.2)
                    break
                except subprocess.TimeoutExpired:
                    if should_stop is not None and should_stop():
                        interrupted, code = True, _stop(proc, grace_s)
                        break
        except KeyboardInterrupt:
            interrupted, code = True, _stop(proc, grace_s)
        except BaseException:
            _stop(proc, grace_s)
            raise
    return {"exit_code": code, "wall_s": time.perf_counter() - start, "interrupted": interrupted,
            "host": socket.gethostname(), "pid": os.getpid(), "error": None if code == 0 else _tail(log_path, offset)}


# --- backends ----------------------------------------------------------------------------
class LocalBackend:
    """W worker slots on this machine, each running one trial's subprocess at a time."""

    name = "local"

    def __init__(self, workers: int, cores: int | None = None):
        self.slots = workers
        self.threads = max(1, (cores or os.cpu_count() or 1) // workers)
        self._pool = concurrent.futures.ThreadPoolExecutor(workers, thread_name_prefix="trial")
        self._stop = threading.Event()
        self.running: dict = {}  # future -> trial name

    def thread_caps(self, cpus: int) -> dict:
        return {var: str(self.threads) for var in THREAD_VARIABLES}

    def submit(self, name: str, argv: list[str], env: dict, log: Path, cpus: int) -> None:
        future = self._pool.submit(execute, argv, env, str(log), self._stop.is_set)
        self.running[future] = name

    def wait(self, timeout: float) -> list[tuple[str, dict]]:
        done, _ = concurrent.futures.wait(list(self.running), timeout=timeout,
                                          return_when=concurrent.futures.FIRST_COMPLETED)
        finished = []
        for future in done:
            name = self.running.pop(future)
            try:
                finished.append((name, future.result()))
            except Exception as error:  # the subprocess could not even start
                finished.append((name, _outcome_of(error)))
        return finished

    def stop(self) -> list[tuple[str, dict]]:
        self._stop.set()
        finished = []
        while self.running:
            finished += self.wait(1.0)
        return finished

    def close(self) -> None:
        self._pool.shutdown(wait=True)


def _outcome_of(error: BaseException, interrupted: bool = False) -> dict:
    return {"exit_code": None, "wall_s": 0.0, "interrupted": interrupted, "host": None, "pid": None,
            "error": f"{type(error).__name__}: {error}"}


class RayBackend:
    """One Ray task per trial with its CPU request, on an existing cluster (``address``) or a
    local instance; the trials write into the sweep folder, which must be shared by every node."""

    name = "ray"

    def __init__(self, workers: int | None, address: str | None, cpus_per_trial: int):
        if address is None:
            # a local instance is this machine alone: keep Ray on the loopback address (it would
            # otherwise advertise the machine's network address); read when Ray is imported
            os.environ.setdefault("RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER", "0")
        try:
            import ray
        except ImportError:
            raise ValueError("the ray backend needs Ray: pip install 'arrl[ray]' (or ray>=2.9)") from None
        self.ray = ray
        self._owned = not ray.is_initialized()
        if self._owned:
            try:
                ray.init(address=address, include_dashboard=False, log_to_driver=False,
                         num_cpus=None if address else os.cpu_count())
            except (ConnectionError, RuntimeError, ValueError) as error:
                raise ValueError(f"cannot start or reach Ray at {address or 'a local instance'}: {error}") from None
        cluster_cpus = int(ray.cluster_resources().get("CPU", 1))
        self.slots = workers or max(1, cluster_cpus // cpus_per_trial)
        self._task = ray.remote(execute)
        self.running: dict = {}  # object ref -> trial name

    def thread_caps(self, cpus: int) -> dict:
        return {var: str(cpus) for var in THREAD_VARIABLES}

    def submit(self, name: str, argv: list[str], env: dict, log: Path, cpus: int) -> None:
        ref = self._task.options(num_cpus=cpus, max_retries=0, name=f"arrl-trial:{name}").remote(argv, env, str(log))
        self.running[ref] = name

    def _collect(self, refs) -> list[tuple[str, dict]]:
        finished = []
        for ref in refs:
            name = self.running.pop(ref)
            try:
                finished.append((name, self.ray.get(ref)))
            except self.ray.exceptions.TaskCancelledError as error:
                finished.append((name, _outcome_of(error, interrupted=True)))
            except self.ray.exceptions.RayError as error:  # a worker or node died
                finished.append((name, _outcome_of(error)))
        return finished

    def wait(self, timeout: float) -> list[tuple[str, dict]]:
        if not self.running:
            return []
        ready, _ = self.ray.wait(list(self.running), num_returns=1, timeout=timeout)
        if ready:  # and whatever else is ready now
            ready, _ = self.ray.wait(list(self.running), num_returns=len(self.running), timeout=0)
        return self._collect(ready)

    def stop(self) -> list[tuple[str, dict]]:
        for ref in self.running:
            self.ray.cancel(ref)  # a KeyboardInterrupt in the task: it stops its trial
        return self._collect(list(self.running))

    def close(self) -> None:
        if self._owned:
            self.ray.shutdown()


# --- the manifest --------------------------------------------------------------------------
class Manifest:
    """``sweep.json``: what ran, how often and how it ended; written atomically on every change."""

    def __init__(self, root: Path, data: dict):
        self.root = root
        self.data = data

    @classmethod
    def open(cls, root: Path, spec: SweepSpec, command: list[str]) -> "Manifest":
        path = root / MANIFEST
        data = json.loads(path.read_text()) if path.exists() else {"format": 1, "created": now(), "trials": {}}
        data.update(spec=spec.to_dict(), command=command)
        manifest = cls(root, data)
        for trial in spec.trials():
            entry = data["trials"].setdefault(trial.name, {"status": "pending", "attempts": []})
            m = trial.method
            entry.update(method=m.label, family=m.family, agent=m.agent, optimiser=m.optimiser, gait=m.gait,
                         seed=trial.seed, run=f"trials/{trial.name}", log=f"logs/{trial.name}.log",
                         config=f"configs/{trial.name}.json")
        return manifest

    def entry(self, name: str) -> dict:
        return self.data["trials"][name]

    def save(self) -> None:
        self.data["updated"] = now()
        atomic_write_json(self.root / MANIFEST, self.data)


def read_manifest(root: str | Path) -> dict:
    path = Path(root) / MANIFEST
    if not path.is_file():
        raise ValueError(f"{root} is not a sweep folder (no {MANIFEST})")
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
        if not isinstance(data, dict) or not isinstance(data.get("trials"), dict):
            raise ValueError("no trials table")
        return data
    except (UnicodeDecodeError, ValueError) as error:  # JSONDecodeError is a ValueError
        raise ValueError(f"{path} is not a sweep manifest ({type(error).__name__}: {error})") from None


def finished(paths: Paths, steps: int) -> bool:
    """The trainer's end marker (``summary.json``) for a run of ``steps`` env steps."""
    summary, config = paths.run / "summary.json", paths.run / "config.json"
    if not (summary.is_file() and config.is_file()):
        return False
    return json.loads(config.read_text()).get("steps") == steps


def _without_steps(args: list[str]) -> list[str]:
    return [a for i, a in enumerate(args) if a != "--steps" and (i == 0 or args[i - 1] != "--steps")]


def _prepare(root: Path, spec: SweepSpec, trial: Trial, entry: dict, overrides_json: str) -> None:
    """Write the trial's --config file, or check that a started trial keeps its arguments (a
    resumed run keeps its config; only --steps may grow)."""
    paths = Paths(root, trial.name)
    args = spec.train_args(trial)
    if (paths.run / "config.json").exists():
        if paths.config.exists() and paths.config.read_text() != overrides_json:
            raise ValueError(f"trial {trial.name} was started with other overrides ({paths.config}); "
                             "a resumed trial keeps its arguments: use another --out")
        if "args" in entry and _without_steps(entry["args"]) != _without_steps(args):
            raise ValueError(f"trial {trial.name} was started as `arrl train {' '.join(entry['args'])}`; "
                             "a resumed trial keeps its arguments: use another --out")
    entry["args"] = args
    if not paths.config.exists() or paths.config.read_text() != overrides_json:
        paths.config.parent.mkdir(parents=True, exist_ok=True)
        atomic_write_bytes(paths.config, overrides_json.encode())


# --- the sweep -----------------------------------------------------------------------------
@dataclass
class SweepOptions:
    """How a sweep runs (what it runs is the :class:`SweepSpec`)."""

    backend: str = "local"  # "local" (a pool of subprocesses here) or "ray"
    workers: int | None = None  # trials at once; None: cores / cpus per trial (Ray: the cluster's)
    address: str | None = None  # Ray: address of an existing cluster; None: start a local instance
    live: bool | None = None  # live overview; None: a table on a terminal, plain lines otherwise
    command: list[str] = field(default_factory=list)  # the command line, recorded in the manifest
    allow_mixed: bool = False  # keep finished trials that ran with other overrides (else refused)


def make_backend(spec: SweepSpec, options: SweepOptions):
    cpus = max(spec.cpus(t) for t in spec.trials()[:len(spec.methods())])
    if options.backend == "local":
        if options.address:
            raise ValueError("--address is for the ray backend")
        return LocalBackend(options.workers or max(1, (os.cpu_count() or 1) // cpus))
    if options.backend == "ray":
        return RayBackend(options.workers, options.address, cpus)
    raise ValueError(f"unknown backend {options.backend!r}; choose local or ray")


def run_sweep(spec: SweepSpec, out: str | Path, options: SweepOptions | None = None) -> dict:
    """Run every unfinished trial of ``spec`` into ``out``; returns the sweep's summary.

    Raises :class:`SweepInterrupted` on Ctrl-C after the running trials were stopped and recorded.
    """
    options = options or SweepOptions()
    root = Path(out).resolve()
    root.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    with RunLock(root):  # one sweep writes a sweep folder at a time
        manifest = Manifest.open(root, spec, options.command)
        trials = {t.name: t for t in spec.trials()}
        budget = {name: spec.train_config(t).steps for name, t in trials.items()}
        overrides_json = {name: json.dumps(spec.trial_overrides(t), indent=2, sort_keys=True) + "\n"
                          for name, t in trials.items()}
        done = {name for name in trials if finished(Paths(root, name), budget[name])}
        mixed = sorted(name for name in done if Paths(root, name).config.is_file()
                       and Paths(root, name).config.read_text() != overrides_json[name])
        if mixed and not options.allow_mixed:
            raise ValueError(f"{len(mixed)} finished trial{'s' if len(mixed) > 1 else ''} ran with other overrides "
                             f"than these ({Paths(root, mixed[0]).config}, ...): the sweep would mix two settings; "
                             "use another --out, or --allow-mixed to keep them beside new ones")
        todo, skipped = collections.deque(), 0
        for name, trial in trials.items():
            entry = manifest.entry(name)
            if name in mixed:
                entry["other_overrides"] = True  # kept with --allow-mixed: its configs/ file says which
            if name in done:
                skipped += 1
                entry["status"] = "done"
                continue
            _prepare(root, spec, trial, entry, overrides_json[name])
            entry["status"] = "pending"
            todo.append(name)
        manifest.save()
        if not todo:
            return _summary(root, manifest, trials, skipped, started)
        backend = make_backend(spec, options)
        overview = Overview(total=len(trials), done=len(trials) - len(todo), slots=backend.slots,
                            backend=backend.name, live=options.live)
        tries: collections.Counter = collections.Counter()
        try:
            with overview:
                while todo or backend.running:
                    while todo and len(backend.running) < backend.slots:
                        name = todo.popleft()
                        paths = Paths(root, name)
                        resume = (paths.run / "config.json").exists()
                        cpus = spec.cpus(trials[name])
                        backend.submit(name, train_argv(spec, trials[name], paths, resume),
                                       backend.thread_caps(cpus), paths.log, cpus)
                        entry = manifest.entry(name)
                        entry["status"] = "running"
                        entry["attempts"].append({"started": now(), "resumed": resume, "cpus": cpus})
                        tries[name] += 1
                        manifest.save()
                        overview.started(name)
                    for name, outcome in backend.wait(1.0):
                        status = _record(manifest, root, name, outcome, budget[name])
                        if status == "failed" and tries[name] < ATTEMPTS_PER_RUN:
                            todo.append(name)  # tried once more, after the others queued
                            status = "retrying"
                        overview.finished(name, status, outcome["wall_s"])
                    overview.refresh()
        except KeyboardInterrupt:
            for name, outcome in backend.stop():
                outcome["interrupted"] = True
                _record(manifest, root, name, outcome, budget[name])
            raise SweepInterrupted(f"interrupted: the running trials were stopped at their last checkpoint; "
                                   f"run the same command to resume ({root / MANIFEST})") from None
        finally:
            backend.close()
        return _summary(root, manifest, trials, skipped, started)


def _record(manifest: Manifest, root: Path, name: str, outcome: dict, steps: int) -> str:
    """Book one ended attempt; returns the trial's new status."""
    entry = manifest.entry(name)
    attempt = entry["attempts"][-1]
    done = outcome["exit_code"] == 0 and finished(Paths(root, name), steps)
    if outcome["exit_code"] == 0 and not done:
        outcome["error"] = (f"arrl train exited 0 but {entry['run']} has no summary.json for {steps} steps "
                            "(does `arrl train --resume` extend --steps?)")
    attempt.update(ended=now(), wall_s=round(outcome["wall_s"], 3), exit_code=outcome["exit_code"],
                   host=outcome["host"], pid=outcome["pid"], error=outcome["error"],
                   interrupted=outcome["interrupted"])
    status = "done" if done else "interrupted" if outcome["interrupted"] else "failed"
    entry["status"] = status
    entry["wall_s"] = round(sum(a.get("wall_s", 0.0) for a in entry["attempts"]), 3)
    manifest.save()
    return status


def _summary(root: Path, manifest: Manifest, trials: dict, skipped: int, started: float) -> dict:
    entries = {name: manifest.entry(name) for name in trials}
    by_status = collections.Counter(e["status"] for e in entries.values())
    return {"sweep": str(root), "manifest": str(root / MANIFEST), "trials": len(trials),
            "done": by_status["done"], "skipped_finished": skipped,
            "failed": sorted(n for n, e in entries.items() if e["status"] == "failed"),
            "retried": sorted(n for n, e in entries.items() if any(a.get("exit_code") not in (0, None) and
                                                                 not a.get("interrupted") for a in e["attempts"])),
            "wall_s": round(time.perf_counter() - started, 1)}
