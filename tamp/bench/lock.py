"""One writer per results file: an advisory lock that dies with its holder.

``tamp bench`` holds ``episodes.jsonl.lock`` (beside the results) while it writes. The lock is
a POSIX record lock (``fcntl.lockf``) on that file: the kernel drops it when the holding
process ends, however it ends (SIGKILL included), so a stale file never blocks anyone; and
unlike ``flock`` it is not inherited by forked worker processes, which might outlive their
parent. The file keeps the holder's pid, only to name it in the refusal. On systems without
``fcntl`` the lock is a no-op (documented in the README).
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator
from pathlib import Path


class LockedError(ValueError):
    """Another live process holds the lock; the message is one line for the user."""


@contextlib.contextmanager
def exclusive(path: Path, what: str) -> Iterator[None]:
    """Hold the lock file ``path`` for the duration, or raise :class:`LockedError` at once.

    Parameters
    ----------
    path : Path
        The lock file (created if missing; a symbolic link there is refused, not followed).
    what : str
        The resource it guards, for the message (e.g. the results file).
    """
    try:
        import fcntl
    except ImportError:  # not POSIX: no locking
        yield
        return
    try:
        fd = os.open(path, os.O_RDWR | os.O_CREAT | getattr(os, "O_NOFOLLOW", 0), 0o644)
    except OSError as exc:
        raise LockedError(f"cannot create the lock file {path} ({exc.strerror})") from None
    try:
        try:
            fcntl.lockf(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            holder = os.pread(fd, 32, 0).decode(errors="replace").strip() or "unknown"
            raise LockedError(f"{what} is being written by another tamp bench (pid {holder}); "
                              "wait for it to finish or use another --out") from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        yield
    finally:
        os.close(fd)  # releases the lock
