"""`pacerplus run` as a process: one run per folder, a clean end on SIGTERM / SIGINT, and the
run folder's write problems as one line.

- `RunFolderLock`: an exclusive `flock` on RUN/.snakemake/pacerplus-run.lock for the driver's
  life, with the holder's pid in it. A second run on the folder is refused naming that pid; a lock
  whose holder died is released by the kernel, so a killed run never blocks the next one. A
  Snakemake left running by a driver killed with SIGKILL is found by its recorded pid and refused
  the same way. Only with the lock held are Snakemake's own stale locks cleared.
- `ProcessTree`: Snakemake runs in a session of its own; on SIGTERM or SIGINT the driver sends
  SIGTERM to that whole process group (Snakemake and every job), waits `GRACE_S`, then SIGKILLs
  what is left, so no job outlives the run. Jobs cut short are rerun by the next run
  (``--rerun-incomplete``).
"""

from __future__ import annotations

import errno
import fcntl
import os
import signal
import subprocess
import time
from pathlib import Path
from types import FrameType
from typing import IO

from pacerplus.core.errors import EXIT_SIGINT, EXIT_SIGTERM, EnvironmentProblem

LOCK_FILE = "pacerplus-run.lock"
SNAKEMAKE_PID = "pacerplus-snakemake.pid"
GRACE_S = 10.0  # seconds jobs get to exit after SIGTERM before SIGKILL
WRITE_ERRNOS = {errno.EROFS: "read-only file system", errno.ENOSPC: "no space left on device",
                errno.EACCES: "permission denied", errno.EDQUOT: "disk quota exceeded", errno.EPERM: "not permitted"}


def folder_problem(exc: OSError, path: Path | str | None = None) -> EnvironmentProblem:
    """An OSError writing under the run folder as one line naming the path."""
    where = exc.filename or path
    why = WRITE_ERRNOS.get(exc.errno or 0, exc.strerror or str(exc))
    hint = " (free space and rerun: the run resumes)" if exc.errno == errno.ENOSPC else ""
    return EnvironmentProblem(f"{where}: cannot write: {why}{hint}")


def _alive(signal_zero, target: int) -> bool:  # noqa: ANN001 - os.kill or os.killpg
    """Whether a process (os.kill) or process group (os.killpg) exists: signal 0 sends nothing."""
    try:
        signal_zero(target, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _pid_alive(pid: int) -> bool:
    return _alive(os.kill, pid)


def _is_snakemake(pid: int) -> bool:
    try:
        return b"snakemake" in Path(f"/proc/{pid}/cmdline").read_bytes()
    except OSError:
        return _pid_alive(pid)


class RunFolderLock:
    """Held while a driver uses RUN; see the module docstring."""

    def __init__(self, run_dir: Path) -> None:
        self.run_dir = run_dir
        self.meta = run_dir / ".snakemake"
        self._file: IO[str] | None = None

    def __enter__(self) -> "RunFolderLock":
        try:
            self.meta.mkdir(parents=True, exist_ok=True)
            f = open(self.meta / LOCK_FILE, "a+")
        except OSError as exc:
            raise folder_problem(exc, self.meta) from None
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            f.seek(0)
            holder = f.read().strip() or "unknown"
            f.close()
            raise EnvironmentProblem(f"{self.run_dir}: another `pacerplus run` (pid {holder}) is using this run folder; "
                                     f"wait for it to end or stop it") from None
        self._file = f
        orphan = self._orphan_snakemake()
        if orphan is not None:
            self.__exit__(None, None, None)
            raise EnvironmentProblem(f"{self.run_dir}: a Snakemake of an earlier `pacerplus run` (pid {orphan}) is still "
                                     f"running on this folder; wait for it to end or stop it (kill {orphan})")
        try:
            f.truncate(0)
            f.write(str(os.getpid()))
            f.flush()
        except OSError as exc:
            raise folder_problem(exc, self.meta / LOCK_FILE) from None
        self._clear_snakemake_locks()
        return self

    def __exit__(self, *exc: object) -> None:
        if self._file is not None:
            fcntl.flock(self._file, fcntl.LOCK_UN)
            self._file.close()
            self._file = None

    def _orphan_snakemake(self) -> int | None:
        path = self.meta / SNAKEMAKE_PID
        try:
            pid = int(path.read_text().strip())
        except (OSError, ValueError):
            return None
        return pid if pid != os.getpid() and _is_snakemake(pid) else None

    def _clear_snakemake_locks(self) -> None:
        """Snakemake's own locks, left by a run that was killed (none can be live: we hold the lock)."""
        locks = self.meta / "locks"
        if locks.is_dir():
            for lock in locks.iterdir():
                lock.unlink(missing_ok=True)

    def record_snakemake(self, pid: int | None) -> None:
        path = self.meta / SNAKEMAKE_PID
        if pid is None:
            path.unlink(missing_ok=True)
        else:
            path.write_text(str(pid))


class Interrupted(Exception):
    """The driver got SIGTERM or SIGINT; the process tree has been ended."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum

    @property
    def exit_code(self) -> int:
        return EXIT_SIGINT if self.signum == signal.SIGINT else EXIT_SIGTERM


class ProcessTree:
    """Starts a command in its own session and ends its whole process group on SIGTERM / SIGINT."""

    def __init__(self, cmd: list[str], env: dict[str, str], on_start=None) -> None:  # noqa: ANN001
        self.cmd, self.env, self.on_start = cmd, env, on_start
        self.proc: subprocess.Popen[str] | None = None
        self.signum: int | None = None
        self._old: dict[int, object] = {}

    def __enter__(self) -> subprocess.Popen[str]:
        self.proc = subprocess.Popen(self.cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=self.env,
                                     bufsize=1, start_new_session=True)
        if self.on_start is not None:
            self.on_start(self.proc.pid)
        try:
            for sig in (signal.SIGTERM, signal.SIGINT):
                self._old[sig] = signal.signal(sig, self._handle)
        except ValueError:  # not the main thread: no handlers (the caller's own handling applies)
            self._old.clear()
        return self.proc

    def _handle(self, signum: int, frame: FrameType | None) -> None:
        if self.signum is None:
            self.signum = signum
            self.terminate()

    def terminate(self) -> None:
        """SIGTERM to the whole group, SIGKILL to what is left after GRACE_S."""
        if self.proc is None:
            return
        pgid = self.proc.pid
        _signal_group(pgid, signal.SIGTERM)
        deadline = time.monotonic() + GRACE_S
        while time.monotonic() < deadline and (self.proc.poll() is None or _group_alive(pgid)):
            time.sleep(0.1)
        _signal_group(pgid, signal.SIGKILL)

    def __exit__(self, *exc: object) -> None:
        for sig, old in self._old.items():
            signal.signal(sig, old)  # type: ignore[arg-type]
        if self.proc is not None:
            if self.proc.poll() is None and exc[0] is not None:
                self.terminate()
            if self.proc.stdout is not None:
                self.proc.stdout.close()
            self.proc.wait()


def _signal_group(pgid: int, sig: int) -> None:
    try:
        os.killpg(pgid, sig)
    except (ProcessLookupError, PermissionError):
        pass


def _group_alive(pgid: int) -> bool:
    return _alive(os.killpg, pgid)
