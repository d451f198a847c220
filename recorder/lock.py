"""One writer per dataset folder: an exclusive lock on ROOT/.cdpr_lock that a recorder, a resume, a re-render or a
merge holds while it writes (or recovers) the dataset.

The lock is an `fcntl.flock` on the file, which holds the holder's pid: a second process is refused in one line
naming the root and that pid, and a lock left by a process that died (SIGKILL, a crash) is free again, since the
kernel drops a process's flocks with it, so the next writer takes it over. The file is removed on release.
"""

from __future__ import annotations

import errno
import fcntl
import os
from pathlib import Path

from recorder import RecorderError
from recorder.files import LOCK_FILE

__all__ = ["RootLock"]


class RootLock:
    """The lock on one dataset folder; `RootLock(root, create=True)` takes it (creating root if asked), `release()`
    (or leaving a `with` block) gives it back. RecorderError when root cannot be created or written, is a file, or
    is held by another process."""

    def __init__(self, root: str | Path, create: bool = True) -> None:
        self.root = Path(root)
        if self.root.exists() and not self.root.is_dir():
            raise RecorderError(f"{self.root}: is a file, not a dataset folder")
        self.created = create and not self.root.exists()
        if self.created:
            try:
                self.root.mkdir(parents=True)
            except OSError as exc:
                raise RecorderError(f"{self.root}: cannot create the dataset folder ({exc.strerror})") from None
        elif not self.root.exists():
            raise RecorderError(f"{self.root}: no such dataset folder")
        self.path = self.root / LOCK_FILE
        self._fd = self._take()

    def _take(self) -> int:
        while True:
            try:
                fd = os.open(self.path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
            except OSError as exc:
                self._undo()
                raise RecorderError(f"{self.root}: cannot write in the dataset folder ({exc.strerror})") from None
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError as exc:
                holder = os.pread(fd, 64, 0).decode(errors="replace").strip() or "?"
                os.close(fd)
                if exc.errno not in (errno.EAGAIN, errno.EACCES):
                    raise
                raise RecorderError(f"{self.root}: in use by another recorder or merge (pid {holder}); wait for it "
                                    f"to end or stop it") from None
            try:  # the file we locked is still the one at the path (not one a releasing holder just removed)
                same = os.fstat(fd).st_ino == os.stat(self.path).st_ino
            except FileNotFoundError:
                same = False
            if same:
                os.ftruncate(fd, 0)
                os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
                return fd
            os.close(fd)

    def _undo(self) -> None:
        if self.created:
            try:
                self.root.rmdir()
            except OSError:
                pass

    def release(self, remove_if_empty: bool = False) -> None:
        """Give the lock back (idempotent); remove_if_empty: also remove root when this lock created it and it is
        empty (a session that failed before writing anything)."""
        if self._fd is None:
            return
        try:
            os.unlink(self.path)
        except FileNotFoundError:
            pass
        os.close(self._fd)
        self._fd = None
        if remove_if_empty:
            self._undo()

    def __enter__(self) -> RootLock:
        return self

    def __exit__(self, *exc) -> None:
        self.release()
