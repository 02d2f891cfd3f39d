"""A run's folder: resolved config, metrics (CSV + TensorBoard), atomic checkpoints.

Layout::

    RUN/config.json            the resolved TrainConfig
    RUN/episodes.csv           one row per training episode
    RUN/evals.csv              one row per evaluation (return, best so far, steps/s)
    RUN/optimiser.csv          one row per optimiser step (theta', fitness)
    RUN/tb/                    TensorBoard events of the same numbers
    RUN/best/                  best policy (agent.zip) and its theta' (theta.json)
    RUN/checkpoints/ckpt-N/    everything needed to continue, with manifest.json (size and SHA-256 of
                               each file) and config.json (the config it was made with, hashed: a
                               resume refuses a config.json edited since); RUN/checkpoints/latest
                               names the newest
    RUN/set-aside/             metric rows written after the checkpoint a resume continued from
                               (moved here, never deleted)
    RUN/.lock                  the PID and host of the one process writing the run

``ARRL_FAILPOINT=NAME:N[:SIGNAL]`` (tests only) sends the process SIGKILL (or SIGNAL) the N-th
time it passes the failpoint NAME: ``checkpoint-files``, ``checkpoint-commit``, ``checkpoint-latest``
(:meth:`RunDir.commit_checkpoint`), ``bb-episode`` and ``rl-step`` (the trainer).

Why one module: the folder's layout, its atomic writes, its checkpoints and its lock are one
contract with every reader of a run folder (resume, evaluate, export, sweep), kept in one place.
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import os
import pickle
import shutil
import signal
import socket
import time
from pathlib import Path

MANIFEST = "manifest.json"
_failpoint_hits: dict[str, int] = {}


def failpoint(name: str) -> None:
    """Kill this process here when ``ARRL_FAILPOINT`` names this point (crash tests)."""
    spec = os.environ.get("ARRL_FAILPOINT")
    if not spec or not spec.startswith(name + ":"):
        return
    parts = spec.split(":")
    _failpoint_hits[name] = _failpoint_hits.get(name, 0) + 1
    if _failpoint_hits[name] == int(parts[1]):
        os.kill(os.getpid(), getattr(signal, parts[2]) if len(parts) > 2 else signal.SIGKILL)


class RunError(Exception):
    """A run folder that cannot be used as asked (locked, broken, contradicting); one line."""


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Write-then-rename, so a crash leaves the old file or the new one, never half of one."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp")
    with open(tmp, "wb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def atomic_write_json(path: Path, obj) -> None:
    atomic_write_bytes(path, (json.dumps(obj, indent=2, sort_keys=True) + "\n").encode())


def read_json(path: Path) -> dict:
    """A JSON object file; anything else is a ``ValueError`` naming the file."""
    try:
        data = json.loads(Path(path).read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
        raise ValueError(f"{path} is not a readable JSON file ({type(error).__name__}: {error})") from None
    if not isinstance(data, dict):
        raise ValueError(f"{path} does not hold a JSON object")
    return data


class CsvLog:
    """Append-only CSV with a fixed header; flushed per row so a killed run keeps its rows."""

    def __init__(self, path: Path, fields: list[str]):
        self.path = Path(path)
        self.fields = list(fields)
        if not self.path.exists():
            with open(self.path, "w", newline="") as f:
                csv.writer(f).writerow(self.fields)
        self.rows = self._count_rows()
        self._file = open(self.path, "a", newline="")
        self._writer = csv.DictWriter(self._file, fieldnames=self.fields, extrasaction="ignore")

    def _count_rows(self) -> int:
        try:
            with open(self.path, newline="") as f:
                table = csv.reader(f)
                header = next(table, None)
                if header is not None and header != self.fields:
                    raise RunError(f"{self.path}: its header is not this trainer's ({len(header)} columns)")
                return sum(1 for _ in table)
        except (UnicodeDecodeError, csv.Error) as error:
            raise RunError(f"{self.path} is not a readable CSV ({error})") from None

    def append(self, row: dict) -> None:
        self._writer.writerow(row)
        self._file.flush()
        self.rows += 1

    def truncate(self, rows: int) -> None:
        """Keep the header and the first ``rows`` rows (rows a checkpoint had seen)."""
        self._file.close()
        with open(self.path, newline="") as f:
            kept = list(csv.reader(f))[: rows + 1]
        tmp = self.path.with_name(f".{self.path.name}.tmp")
        with open(tmp, "w", newline="") as f:
            csv.writer(f).writerows(kept)
        os.replace(tmp, self.path)
        self.rows = len(kept) - 1
        self._file = open(self.path, "a", newline="")
        self._writer = csv.DictWriter(self._file, fieldnames=self.fields, extrasaction="ignore")

    def set_aside(self, rows: int, folder: Path, stamp: str) -> int:
        """Move the rows after the first ``rows`` into ``folder`` (a CSV of their own); the count moved."""
        self._file.close()
        with open(self.path, newline="") as f:
            table = list(csv.reader(f))
        extra = table[rows + 1:]
        if extra:
            folder.mkdir(parents=True, exist_ok=True)
            aside = folder / f"{self.path.stem}-{stamp}.csv"
            with open(aside, "w", newline="") as f:
                csv.writer(f).writerows([table[0]] + extra)
                f.flush()
                os.fsync(f.fileno())
        self._file = open(self.path, "a", newline="")
        self.truncate(rows)
        return len(extra)

    def sync(self) -> None:
        self._file.flush()
        os.fsync(self._file.fileno())

    def close(self) -> None:
        self._file.close()


class RunDir:
    """Paths and checkpoint bookkeeping of one run folder."""

    def __init__(self, root: str | Path):
        self.root = Path(root)
        self.checkpoints = self.root / "checkpoints"
        self.best = self.root / "best"
        self.tb = self.root / "tb"

    def create(self) -> None:
        for folder in (self.root, self.checkpoints, self.best, self.tb):
            folder.mkdir(parents=True, exist_ok=True)

    @property
    def config_path(self) -> Path:
        return self.root / "config.json"

    def latest_checkpoint(self) -> Path | None:
        """The newest complete checkpoint (None: none)."""
        for folder, problem in self.checkpoint_candidates():
            if problem is None:
                return folder
        return None

    def checkpoint_candidates(self):
        """Every checkpoint folder, newest step first, with what is wrong with it (None: complete),
        checked one at a time as the caller goes on (each check hashes the folder's files).

        A folder is complete once its manifest is in and it was renamed into place, so the newest
        complete one is used whatever ``latest`` says (a run killed between the rename and the
        pointer, or a pointer that was lost, loses nothing).
        """
        found = sorted(self.checkpoints.glob("ckpt-*"), reverse=True) if self.checkpoints.is_dir() else []
        for folder in found:
            yield folder, checkpoint_problem(folder)

    def remove_partial_checkpoints(self) -> None:
        """Folders a killed checkpoint write left half filled (never a complete checkpoint, never metrics)."""
        for tmp in self.checkpoints.glob(".tmp-ckpt-*"):
            shutil.rmtree(tmp, ignore_errors=True)

    def new_checkpoint_folder(self, step: int) -> Path:
        """A temporary folder to fill; :meth:`commit_checkpoint` makes it the latest."""
        tmp = self.checkpoints / f".tmp-ckpt-{step:012d}"
        if tmp.exists():
            shutil.rmtree(tmp)
        tmp.mkdir(parents=True)
        return tmp

    def commit_checkpoint(self, tmp: Path, step: int, keep: int = 2) -> Path:
        final = self.checkpoints / f"ckpt-{step:012d}"
        if final.exists():
            shutil.rmtree(final)
        files = {}
        for f in sorted(tmp.iterdir()):  # make the contents durable before they become visible
            with open(f, "rb") as handle:
                os.fsync(handle.fileno())
            files[f.name] = {"size": f.stat().st_size, "sha256": sha256(f)}
        failpoint("checkpoint-files")
        atomic_write_json(tmp / MANIFEST, {"step": step, "files": files})  # written last: marks it complete
        os.replace(tmp, final)
        failpoint("checkpoint-commit")
        atomic_write_bytes(self.checkpoints / "latest", final.name.encode())
        failpoint("checkpoint-latest")
        older = sorted(p for p in self.checkpoints.glob("ckpt-*") if p != final)
        for old in older[: max(len(older) - (keep - 1), 0)]:
            shutil.rmtree(old, ignore_errors=True)
        return final


def sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def checkpoint_problem(folder: Path) -> str | None:
    """What makes a checkpoint folder unusable (None: complete and unchanged since it was written)."""
    manifest = folder / MANIFEST
    if not manifest.is_file():  # written before checkpoints had manifests: complete by its atomic rename
        return None if (folder / "trainer.pkl").is_file() else "incomplete (no manifest.json, no trainer.pkl)"
    try:
        files = json.loads(manifest.read_text())["files"]
    except (OSError, ValueError, KeyError, TypeError):
        return "manifest.json is unreadable"
    for name, expected in files.items():
        path = folder / name
        if not path.is_file():
            return f"{name} is missing"
        if path.stat().st_size != expected["size"]:
            return f"{name} is truncated ({path.stat().st_size} of {expected['size']} bytes)"
        if sha256(path) != expected["sha256"]:
            return f"{name} is corrupted (SHA-256 differs from the manifest)"
    return None


# modules that moved since a run folder may have been written, (old prefix, new prefix), most
# specific first: a checkpoint made before a move still unpickles
MOVED_MODULES = (("arrl.robot.model", "arrl.model.builder"), ("arrl.robot.", "arrl.model."),
                 ("arrl.robots.profiles", "arrl.sim.profiles"), ("arrl.robots.sim_robot", "arrl.sim.sim_robot"))


class _Unpickler(pickle.Unpickler):
    def find_class(self, module: str, name: str):
        for old, new in MOVED_MODULES:
            if module == old or module.startswith(old if old.endswith(".") else old + "."):
                module = new + module[len(old):]
                break
        return super().find_class(module, name)


def loads(data: bytes):
    """``pickle.loads`` that reads what a run wrote before a module moved (:data:`MOVED_MODULES`)."""
    return _Unpickler(io.BytesIO(data)).load()


def load_pickle(path: Path):
    """A pickle the run wrote; a damaged one is a :class:`RunError` naming the file."""
    try:
        with open(path, "rb") as f:
            return _Unpickler(f).load()
    except (OSError, EOFError, pickle.UnpicklingError, AttributeError, ImportError, ValueError, TypeError) as error:
        raise RunError(f"{path} cannot be read ({type(error).__name__}: {error})") from None


def _process_start(pid: int) -> str | None:
    """The kernel's start time of ``pid`` (tells a reused PID from the lock's owner); None if unknown."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[19]
    except (OSError, IndexError):
        return None


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


class RunLock:
    """``RUN/.lock``: one writer per run folder. A live owner refuses a second writer; the lock of
    a dead process (same host, PID gone or reused) is taken over with a note."""

    def __init__(self, root: str | Path):
        self.path = Path(root) / ".lock"
        self.held = False

    def _mine(self) -> dict:
        pid = os.getpid()
        return {"pid": pid, "host": socket.gethostname(), "process_start": _process_start(pid),
                "since": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}

    def acquire(self) -> str | None:
        """Take the lock; the note to show when a stale one was taken over. Raises :class:`RunError`."""
        mine = json.dumps(self._mine()).encode()
        try:
            fd = os.open(self.path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
        except FileExistsError:
            note = self._stale_note()
            tmp = self.path.with_name(f".lock.{os.getpid()}.tmp")
            tmp.write_bytes(mine)
            os.replace(tmp, self.path)
        else:
            with os.fdopen(fd, "wb") as f:
                f.write(mine)
            note = None
        self.held = True
        return note

    def _owner(self) -> dict | None:
        """The lock file's owner, None when it cannot be read (a writer that died creating it)."""
        try:
            owner = json.loads(self.path.read_text())
            return {**owner, "pid": int(owner["pid"]), "host": str(owner["host"])}
        except (OSError, ValueError, KeyError, TypeError):
            return None

    @staticmethod
    def _holds(owner: dict) -> bool:
        """Whether ``owner`` still writes: its PID lives with the start time it recorded; another
        host's process cannot be checked from here and counts as live."""
        if owner["host"] != socket.gethostname():
            return True
        pid = owner["pid"]
        reused = owner.get("process_start") and _process_start(pid) not in (None, owner.get("process_start"))
        return _alive(pid) and not reused

    def _stale_note(self) -> str | None:
        """The note for taking the existing lock over; :class:`RunError` when its owner still writes."""
        owner = self._owner()
        if owner is None:
            return f"took over the unreadable lock {self.path}"
        if owner["pid"] == os.getpid() and owner["host"] == socket.gethostname():
            return None
        if self._holds(owner):
            where = f" on host {owner['host']}" if owner["host"] != socket.gethostname() else ""
            advice = (f"if that run is dead, delete {self.path}" if where else "wait for it to finish or stop it")
            raise RunError(f"{self.path.parent} is being written by PID {owner['pid']}{where} "
                           f"(since {owner.get('since', '?')}); {advice}")
        return f"took over the stale lock of PID {owner['pid']} (no longer running)"

    def live_owner(self) -> int | None:
        """The PID of a live process on this host that holds the lock (None: free, stale or foreign)."""
        owner = self._owner()
        if owner is None or owner["host"] != socket.gethostname() or not self._holds(owner):
            return None
        return owner["pid"]

    def release(self) -> None:
        if not self.held:
            return
        try:
            if json.loads(self.path.read_text()).get("pid") == os.getpid():
                self.path.unlink()
        except (OSError, ValueError):
            pass
        self.held = False

    def __enter__(self) -> RunLock:
        self.acquire()
        return self

    def __exit__(self, *exc) -> None:
        self.release()
