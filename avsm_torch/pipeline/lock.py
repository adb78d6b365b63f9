"""An advisory lock per output folder: one ``avsm`` run writes into a folder at a time.

The lock is the file ``.avsm.lock`` inside the folder, held with ``flock`` (POSIX) or
``msvcrt.locking`` (Windows) for the whole run, and holding the holder's pid, host, command and
start time so that a second run can name it. The operating system drops the lock of a process
that dies, however it dies, so a lock file left by a killed run is *stale*: the next run takes
it over and says so (:attr:`FolderLock.stale`, the dead run's record).
"""
from __future__ import annotations

import json
import os
import socket
import time
from pathlib import Path
from typing import Any, Dict, Optional

from .errors import PipelineError

__all__ = ["LOCK_NAME", "FolderLock"]

#: The lock file's name inside the output folder.
LOCK_NAME = ".avsm.lock"

try:  # POSIX
    import fcntl

    def _try_lock(fd: int) -> bool:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            return False
        return True

except ImportError:  # pragma: no cover - Windows
    import msvcrt

    def _try_lock(fd: int) -> bool:
        try:
            os.lseek(fd, 0, os.SEEK_SET)
            msvcrt.locking(fd, msvcrt.LK_NBLCK, 1)
        except OSError:
            return False
        return True


def _read(fd: int) -> Dict[str, Any]:
    os.lseek(fd, 0, os.SEEK_SET)
    raw = b""
    while True:
        chunk = os.read(fd, 65536)
        if not chunk:
            break
        raw += chunk
    try:
        info = json.loads(raw.decode("utf-8")) if raw.strip() else {}
    except (UnicodeDecodeError, ValueError):
        info = {}
    return info if isinstance(info, dict) else {}


class FolderLock:
    """The lock of output folder ``folder`` (which must exist), held from :meth:`acquire` to :meth:`release`.

    Args:
        folder: the output folder.
        command: what holds it (named to a second run), e.g. ``"avsm run clip.mp4"``.

    Attributes:
        stale: the record of a run that died holding the folder (taken over), else None.
    """

    def __init__(self, folder: Path, command: str) -> None:
        self.folder = Path(folder)
        self.path = self.folder / LOCK_NAME
        self.command = command
        self.stale: Optional[Dict[str, Any]] = None
        self._fd: Optional[int] = None

    def acquire(self, extra: Optional[Dict[str, Any]] = None) -> "FolderLock":
        """Take the lock at once or raise :class:`PipelineError` naming the process that holds it."""
        for _ in range(20):  # the file can be replaced between open and lock by a finishing run
            try:
                fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
            except OSError as e:
                raise PipelineError(f"--out: cannot write into the folder '{self.folder}': {e.strerror or e}") from None
            if not _try_lock(fd):
                info = _read(fd)
                os.close(fd)
                who = ", ".join(str(v) for v in (
                    f"pid {info['pid']}" if "pid" in info else None,
                    f"on {info['host']}" if info.get("host") and info.get("host") != socket.gethostname() else None,
                    repr(info["command"]) if info.get("command") else None,
                    f"started {info['started']}" if info.get("started") else None) if v)
                raise PipelineError(
                    f"--out: '{self.folder}' is in use by another avsm run ({who or 'process unknown'}); "
                    "wait for it to finish or choose another --out"
                )
            try:
                same = os.fstat(fd).st_ino == os.stat(self.path).st_ino
            except FileNotFoundError:
                same = False
            if not same:  # the previous holder removed the file after we opened it: lock the new one
                os.close(fd)
                continue
            old = _read(fd)
            self.stale = old if old else None
            record = {"pid": os.getpid(), "host": socket.gethostname(), "command": self.command,
                      "started": time.strftime("%Y-%m-%d %H:%M:%S"), **(extra or {})}
            os.ftruncate(fd, 0)
            os.lseek(fd, 0, os.SEEK_SET)
            os.write(fd, (json.dumps(record) + "\n").encode("utf-8"))
            os.fsync(fd)
            self._fd = fd
            return self
        raise PipelineError(f"--out: could not lock '{self.folder}' (its lock file keeps changing)")

    def release(self) -> None:
        """Remove the lock file and drop the lock (no-op when not held)."""
        if self._fd is None:
            return
        try:
            self.path.unlink()
        except OSError:
            pass
        os.close(self._fd)
        self._fd = None

    @property
    def held(self) -> bool:
        return self._fd is not None
