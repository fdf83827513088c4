"""A run directory: its default name, claiming a new one, and the lock held while a trainer writes it."""

from __future__ import annotations

import contextlib
import errno
import logging
import os
import time
from datetime import datetime
from pathlib import Path

from ebeac.config import TrainConfig
from ebeac.errors import UserInputError

log = logging.getLogger(__name__)


def default_run_dir(config: TrainConfig) -> Path:
    env = config.env_id.replace("/", "_").replace(":", "_")
    return Path("runs") / f"{config.algo}-{env}-s{config.seed}-{datetime.now():%Y%m%d-%H%M%S}"


def claim_new_dir(base: Path) -> Path:
    """Create ``base`` (or ``base-2``, ``base-3``, ... if taken): two runs started in one second get two folders."""
    base.parent.mkdir(parents=True, exist_ok=True)
    for k in range(1, 1000):
        path = base if k == 1 else base.with_name(f"{base.name}-{k}")
        try:
            path.mkdir()
            return path
        except FileExistsError:
            continue
    raise UserInputError(f"{base}: 999 run directories of that name already exist; give --run-dir")


RUN_FILES = ("config.json", "metrics.csv", "episodes.csv", "agent.pt", "checkpoints")
"""What a run directory's training writes: a folder holding any of them holds a run."""


def check_new_run_dir(run_dir: Path) -> None:
    """Refuse to start a new run in ``run_dir`` if it already holds a run's files: its checkpoint (to resume), or,
    with none, the records of a run that would be overwritten (a committed trial copy, or a run killed before its
    first checkpoint)."""
    from ebeac.checkpoint import STATE_FILE

    if (run_dir / "checkpoints" / STATE_FILE).exists():
        raise UserInputError(f"{run_dir} already holds a run; use --resume {run_dir} or a new --run-dir")
    held = [name for name in RUN_FILES if (run_dir / name).exists()]
    if held:
        raise UserInputError(
            f"{run_dir} already holds a run's files ({', '.join(held)}) but no checkpoint to resume (a copy of a "
            "run, or one stopped before its first checkpoint): give a new --run-dir, or move that folder away"
        )


class RunDirInUse(UserInputError):
    """Another process (or another trainer in this one) holds the run directory's lock."""


_BAD_FOLDER = {errno.ENOTDIR, errno.EEXIST, errno.EACCES, errno.EPERM, errno.EROFS, errno.ENAMETOOLONG, errno.ENOENT}
"""Errors creating a run folder or its lock that a different --run-dir avoids."""

_HELD_LOCK_FDS: set[int] = set()


def _close_held_locks_in_child() -> None:
    # A forked child (collector, env worker) inherits the lock's descriptor, and flock is shared by inherited
    # descriptors: an orphaned child would hold the lock after the trainer died. Children never need it.
    for fd in list(_HELD_LOCK_FDS):
        with contextlib.suppress(OSError):
            os.close(fd)
    _HELD_LOCK_FDS.clear()


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_close_held_locks_in_child)


_HELD = (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES)
"""The errors of a non-blocking ``flock`` on a file that another open file description has locked."""

_LOCK_POLL_S = 0.5
_sleep = time.sleep  # the wait's own name for it: tests replace it without touching other threads' sleeps


def _flock_by(fcntl, fd: int, deadline: float) -> bool:
    """Take the exclusive ``flock`` on ``fd``, trying again every :data:`_LOCK_POLL_S` while it is held elsewhere,
    until ``deadline`` (``time.monotonic``); then the last error is raised. Returns whether it had to wait. It never
    blocks waiting for the holder (``LOCK_NB``), so a wait can be interrupted and ends on time."""
    waited = False
    while True:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            return waited
        except OSError as exc:
            left = deadline - time.monotonic()
            if exc.errno not in _HELD or left <= 0:
                raise
            _sleep(min(_LOCK_POLL_S, left))
            waited = True


class RunDirLock:
    """An exclusive advisory lock (``flock``) on ``run_dir/.lock``, held while a trainer writes the run.

    Released by :meth:`release`, when the object is collected, or when the process dies (a killed run leaves no
    stale lock; forked children close their inherited copy at once). Raises :class:`RunDirInUse` if the folder is
    locked, at once or, with ``wait_s``, if it is still locked that many seconds later (:attr:`waited` then says
    whether it found the lock held first). Where ``flock`` is unavailable (not POSIX) or unsupported by the file
    system, it locks nothing.
    """

    def __init__(self, run_dir: Path, wait_s: float = 0.0) -> None:
        self.fd: int | None = None
        self.waited = False
        deadline = time.monotonic() + wait_s
        self._pid = os.getpid()
        try:
            import fcntl
        except ImportError:  # pragma: no cover - not POSIX
            return
        path = run_dir / ".lock"
        for attempt in range(5):
            try:
                run_dir.mkdir(parents=True, exist_ok=True)
                fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
            except OSError as exc:
                if isinstance(exc, FileNotFoundError) and attempt < 4:
                    continue  # the folder was moved away meanwhile (a discarded trial): make it again
                if exc.errno not in _BAD_FOLDER:
                    raise  # the machine's error (a full disk, too many open files): not the user's
                raise UserInputError(f"{run_dir}: cannot create the run folder or its .lock file ({exc.strerror}); "
                                     "give a folder that can be written") from None  # fmt: skip
            try:
                self.waited = _flock_by(fcntl, fd, deadline) or self.waited
            except BaseException as exc:  # an OSError, or an interrupt while it waits: the descriptor goes
                os.close(fd)
                if not isinstance(exc, OSError):
                    raise
                if exc.errno in _HELD:
                    waited = f", still after waiting {wait_s:g} s" if wait_s > 0 else ""
                    raise RunDirInUse(
                        f"{run_dir} is in use by another training process (or resume){waited}; wait for it or use "
                        "a new --run-dir"
                    ) from None
                log.warning("%s: cannot lock the run directory (%s); going on unlocked", run_dir, exc)
                return
            try:
                same = os.fstat(fd).st_ino == os.stat(path).st_ino
            except FileNotFoundError:
                same = False
            except BaseException:  # an interrupt here must not leave the lock held by a lost descriptor
                os.close(fd)
                raise
            if same:  # not a lock file that was moved away (a discarded trial) or replaced meanwhile
                self.fd = fd
                _HELD_LOCK_FDS.add(fd)
                return
            os.close(fd)
        raise RunDirInUse(f"{run_dir}: its lock file keeps being replaced; is another process moving it?")

    def release(self) -> None:
        fd, self.fd = self.fd, None
        if fd is not None and self._pid == os.getpid():  # a forked child's inherited copy was closed at the fork
            _HELD_LOCK_FDS.discard(fd)
            os.close(fd)  # closing the descriptor releases the flock

    def __del__(self) -> None:
        self.release()
