"""The output folder of one run, all or nothing: staging, a manifest of what avsm wrote, commit by renames.

The folder belongs to the user. :class:`OutputFolder` is how a run writes into it:

1. **Before any work** it refuses an empty ``--out`` and a path that is not a folder, creates
   the folder if needed, takes its lock (:class:`~avsm_torch.pipeline.lock.FolderLock`: a
   second run fails at once naming the first), cleans what a killed run left, reads the
   manifest ``.avsm-manifest.json`` of the previous run and refuses a run whose outputs would
   replace a file avsm cannot prove it wrote (not in the manifest, or changed since). It
   creates the staging folder ``.avsm-staging-<pid>-<token>/`` inside the output folder (on
   the same file system, so the commit is renames), which also proves the folder writable.
2. **The run** writes every output into the staging folder (:meth:`OutputFolder.path`).
3. **The commit** moves the previous run's files (those the manifest proves) aside into the
   staging folder, moves the new files in (``summary.json`` last) and writes the new manifest
   last; SIGINT/SIGTERM wait until it is done, an error on the way puts everything back.
4. **Whatever happens** the staging folder is removed, the lock dropped, a folder the run
   created removed again if it stayed empty: after a failure, Ctrl-C or SIGTERM the folder
   holds what it held before. A run killed outright (SIGKILL) leaves its staging folder and a
   stale lock; the next run undoes or finishes its commit from the journal and removes them.

Files never named in a manifest are never replaced, moved or deleted.
"""
from __future__ import annotations

import json
import os
import secrets
import shutil
import signal
import threading
import time
from pathlib import Path
from typing import Any, Callable, Dict, Iterable, List, Optional, Sequence

from .errors import PipelineError, Terminated, UsageError
from .lock import LOCK_NAME, FolderLock

__all__ = ["MANIFEST_NAME", "STAGING_PREFIX", "OutputFolder", "out_path", "read_manifest"]

#: The manifest of the files the last avsm run wrote into the folder.
MANIFEST_NAME = ".avsm-manifest.json"
#: Prefix of a run's staging folder inside the output folder.
STAGING_PREFIX = ".avsm-staging-"
_MARKER = ".avsm-staging"  # inside a staging folder: proves avsm made it
_JOURNAL = ".journal.json"  # inside a staging folder during a commit
_ASIDE = ".replaced"  # inside a staging folder: the previous run's files during a commit
_FORMAT = "avsm-manifest/1"


def out_path(value: Any) -> Path:
    """``--out`` as a path; an empty value is a :class:`UsageError` (``Path("")`` would be the current folder)."""
    if value is None or not isinstance(value, (str, os.PathLike)) or str(value).strip() == "":
        raise UsageError(f"--out: expected a folder, got {value!r} (write '.' for the current folder)")
    return Path(value)


def _stat(p: Path) -> Dict[str, int]:
    st = p.stat()
    return {"size": int(st.st_size), "mtime_ns": int(st.st_mtime_ns)}


def read_manifest(folder: Path) -> Dict[str, Dict[str, int]]:
    """The files the manifest of ``folder`` lists that are unchanged since (name → size, mtime); {} without one."""
    try:
        data = json.loads((Path(folder) / MANIFEST_NAME).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {}
    files = data.get("files") if isinstance(data, dict) and data.get("format") == _FORMAT else None
    if not isinstance(files, dict):
        return {}
    proven: Dict[str, Dict[str, int]] = {}
    for name, rec in files.items():
        if not isinstance(name, str) or "/" in name or os.sep in name or name in ("", ".", ".."):
            continue
        p = Path(folder) / name
        try:
            if p.is_file() and not p.is_symlink() and isinstance(rec, dict) and _stat(p) == {
                    "size": rec.get("size"), "mtime_ns": rec.get("mtime_ns")}:
                proven[name] = _stat(p)
        except OSError:
            continue
    return proven


class _Deferred:
    """SIGINT/SIGTERM held back while a block runs (a commit), delivered after it."""

    def __init__(self) -> None:
        self.caught: List[int] = []
        self.old: Dict[int, Any] = {}

    def __enter__(self) -> "_Deferred":
        if threading.current_thread() is threading.main_thread():
            for s in (signal.SIGINT, signal.SIGTERM):
                try:
                    self.old[s] = signal.signal(s, lambda n, f: self.caught.append(n))
                except (ValueError, OSError):  # pragma: no cover
                    pass
        return self

    def __exit__(self, *exc: Any) -> None:
        for s, h in self.old.items():
            signal.signal(s, h)
        if self.caught and exc[0] is None:
            if signal.SIGTERM in self.caught:
                raise Terminated("terminated")
            raise KeyboardInterrupt


def _on_sigterm(signum: int, frame: Any) -> None:
    raise Terminated("terminated")


class OutputFolder:
    """One run's transaction on output folder ``folder`` (a context manager).

    Args:
        folder: the output folder (``--out``); created if missing.
        planned: the names of the files the run will write (checked against the folder before any work).
        command: what runs, for the lock and the manifest (e.g. ``"avsm run clip.mp4"``).
        note: receives what the folder preparation found (a stale lock taken over, leftovers removed).

    Example:
        >>> with OutputFolder(Path("out"), ["a.npy", "summary.json"], "avsm image x.png") as of:  # doctest: +SKIP
        ...     np.save(of.path("a.npy"), a); ...; of.commit()
    """

    def __init__(self, folder: Any, planned: Iterable[str], command: str,
                 note: Optional[Callable[[str], None]] = None) -> None:
        self.folder = out_path(folder)
        self.planned = list(dict.fromkeys(planned))
        self.command = command
        self.note = note or (lambda m: None)
        self.staging: Optional[Path] = None
        self.committed = False
        self._created = False
        self._lock: Optional[FolderLock] = None
        self._old_handler: Any = None

    # ------------------------------------------------------------------ open
    def __enter__(self) -> "OutputFolder":
        try:
            self._open()
        except BaseException:
            self._close()
            raise
        return self

    def _open(self) -> None:
        f = self.folder
        if f.exists() and not f.is_dir():
            raise PipelineError(f"--out: '{f}' exists and is not a folder")
        if not f.exists():
            try:
                f.mkdir(parents=True)
                self._created = True
            except FileExistsError:
                pass
            except OSError as e:
                raise PipelineError(f"--out: cannot create the folder '{f}': {e.strerror or e}") from None
        self._lock = FolderLock(f, self.command)
        token = f"{os.getpid()}-{secrets.token_hex(4)}"
        self._lock.acquire({"staging": STAGING_PREFIX + token})
        if self._lock.stale:
            self.note(f"--out: took over the lock of an avsm run that is no longer running "
                      f"(pid {self._lock.stale.get('pid', '?')}, {self._lock.stale.get('command', '?')!r})")
        self._recover()
        self.proven = read_manifest(f)
        theirs = [n for n in self.planned if (f / n).exists() and n not in self.proven]
        if theirs:
            raise PipelineError(
                f"--out: '{f}' holds {', '.join(repr(n) for n in theirs)} that avsm did not write (or that changed "
                "since); this run would replace it: move it away or choose another --out"
            )
        staging = f / (STAGING_PREFIX + token)
        try:
            staging.mkdir()
            (staging / _MARKER).write_text(json.dumps({"pid": os.getpid(), "command": self.command}) + "\n")
        except OSError as e:
            raise PipelineError(f"--out: cannot write into the folder '{f}': {e.strerror or e}") from None
        self.staging = staging
        if threading.current_thread() is threading.main_thread() and signal.getsignal(signal.SIGTERM) == signal.SIG_DFL:
            self._old_handler = signal.signal(signal.SIGTERM, _on_sigterm)

    def _recover(self) -> None:
        """Undo (or finish) the commit of a run killed during it and remove its staging folder."""
        for st in sorted(self.folder.glob(STAGING_PREFIX + "*")):
            if not (st.is_dir() and (st / _MARKER).is_file()):
                continue
            journal = st / _JOURNAL
            if journal.is_file():
                try:
                    j = json.loads(journal.read_text(encoding="utf-8"))
                except (OSError, ValueError):
                    j = None
                if isinstance(j, dict):
                    self._undo(st, j)
            shutil.rmtree(st, ignore_errors=True)
            self.note(f"--out: removed the leftovers of an interrupted avsm run ({st.name})")

    def _undo(self, st: Path, j: Dict[str, Any]) -> None:
        f, aside = self.folder, st / _ASIDE
        try:
            done = json.loads((f / MANIFEST_NAME).read_text(encoding="utf-8")).get("token") == j.get("token")
        except (OSError, ValueError, AttributeError):
            done = False
        if done:  # the commit completed; only the clean-up was missed
            return
        for name, rec in (j.get("new") or {}).items():
            p = f / name
            if not (st / name).exists() and p.is_file() and _stat(p) == rec:
                p.unlink()
        for name in j.get("old") or []:
            if (aside / name).exists() and not (f / name).exists():
                os.replace(aside / name, f / name)

    # ----------------------------------------------------------------- write
    def path(self, name: str) -> Path:
        """Where the run writes output ``name`` (inside the staging folder)."""
        if self.staging is None:
            raise RuntimeError("OutputFolder: not open")
        return self.staging / name

    def commit(self) -> List[str]:
        """Move the staged files into the folder (``summary.json`` last, the manifest after it); returns their names.

        The previous run's files (proven by its manifest) are replaced or removed; nothing else is touched.
        """
        if self.staging is None or self.committed:
            raise RuntimeError("OutputFolder: not open, or already committed")
        f, st = self.folder, self.staging
        # outputs are never hidden: a dot name in staging is bookkeeping or a writer's temporary file
        new = sorted((p.name for p in st.iterdir() if p.is_file() and not p.name.startswith(".")),
                     key=lambda n: (n == "summary.json", n))
        reserved = {MANIFEST_NAME, LOCK_NAME}
        bad = [n for n in new if n in reserved or n.startswith(STAGING_PREFIX)]
        if bad:
            raise RuntimeError(f"OutputFolder: reserved output name(s) {bad}")
        proven = read_manifest(f)
        theirs = [n for n in new if (f / n).exists() and n not in proven]
        if theirs:
            raise PipelineError(f"--out: '{f}' holds {', '.join(repr(n) for n in theirs)} that avsm did not write; "
                                "nothing was changed")
        token = secrets.token_hex(8)
        staged = {n: _stat(st / n) for n in new}  # rename keeps size and mtime
        old = [n for n in proven if (f / n).exists()] + ([MANIFEST_NAME] if (f / MANIFEST_NAME).exists() else [])
        aside = st / _ASIDE
        moved_old: List[str] = []
        moved_new: List[str] = []
        with _Deferred():
            try:
                aside.mkdir()
                _write_json(st / _JOURNAL, {"token": token, "old": old, "new": staged})
                for n in [MANIFEST_NAME] + [n for n in old if n != MANIFEST_NAME]:  # the old claim goes first
                    if n in old:
                        os.replace(f / n, aside / n)
                        moved_old.append(n)
                for n in new:
                    os.replace(st / n, f / n)
                    moved_new.append(n)
                manifest = {"format": _FORMAT, "token": token, "command": self.command,
                            "written": time.strftime("%Y-%m-%d %H:%M:%S"), "files": staged}
                _write_json(st / MANIFEST_NAME, manifest)
                os.replace(st / MANIFEST_NAME, f / MANIFEST_NAME)
            except BaseException:
                for n in reversed(moved_new):
                    os.replace(f / n, st / n)
                for n in reversed(moved_old):
                    os.replace(aside / n, f / n)
                raise
            self.committed = True
        return new

    # ----------------------------------------------------------------- close
    def __exit__(self, *exc: Any) -> None:
        self._close()

    def _close(self) -> None:
        if self._old_handler is not None:
            signal.signal(signal.SIGTERM, self._old_handler)
            self._old_handler = None
        if self.staging is not None:
            shutil.rmtree(self.staging, ignore_errors=True)
            self.staging = None
        if self._lock is not None:
            self._lock.release()
            self._lock = None
        if self._created and not self.committed:
            try:
                self.folder.rmdir()  # only if it stayed empty
            except OSError:
                pass


def _write_json(p: Path, obj: Any) -> None:
    with open(p, "w", encoding="utf-8") as fh:
        fh.write(json.dumps(obj, indent=1) + "\n")
        fh.flush()
        os.fsync(fh.fileno())
