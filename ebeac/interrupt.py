"""Ctrl-C and SIGTERM as a request to stop at the next step, with a checkpoint there; a file, at the next checkpoint.

:class:`StopRequest` turns SIGINT and SIGTERM into a flag that the training loop polls after every env step (after
every round with collector processes); the loop then writes a checkpoint at that step and raises
:class:`Interrupted`, which the command lines turn into one line and exit status 128 + signal (130 for SIGINT, 143
for SIGTERM). A second signal before the checkpoint is written stops at once (``KeyboardInterrupt``): every file is
written atomically, so that loses the work since the last checkpoint, never a file.

A file named :data:`STOP_FILE` in the run directory is the third way to stop: the trainer stops after its next
checkpoint (at a segment boundary, where the resumed run goes on exactly as an uninterrupted one), deletes the file
and raises :class:`Interrupted` with ``at_checkpoint`` set (exit status :data:`STOPPED_AT_CHECKPOINT`). A scheduler
that must free a machine by a deadline uses it: nothing is cut, and nothing past that checkpoint is lost.

Worker processes (collectors, vector-env workers) ignore both signals (:func:`ignore_stop_signals`): a Ctrl-C in a
terminal reaches the whole process group, and the trainer, not its workers, decides when to stop; they exit when
the trainer closes their pipes.
"""

from __future__ import annotations

import logging
import signal
import threading
from pathlib import Path
from types import FrameType

log = logging.getLogger(__name__)

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)

STOP_FILE = "stop-at-checkpoint"
"""``RUN_DIR/stop-at-checkpoint``: while it exists, the trainer stops after its next checkpoint (and deletes it)."""

STOPPED_AT_CHECKPOINT = 75
"""``ebeac-train``'s exit status when :data:`STOP_FILE` stopped it (``EX_TEMPFAIL``: not finished, go on later)."""


class Interrupted(Exception):
    """Training stopped after writing a checkpoint at ``env_steps``: on a signal (``signum``), or, with
    ``at_checkpoint``, at a segment boundary because :data:`STOP_FILE` asked (``signum`` 0)."""

    def __init__(self, signum: int, env_steps: int, run_dir: Path | str, at_checkpoint: bool = False) -> None:
        self.signum, self.env_steps, self.run_dir = int(signum), int(env_steps), Path(run_dir)
        self.at_checkpoint = at_checkpoint
        if at_checkpoint:
            text = (
                f"stopped at its checkpoint at env_steps={self.env_steps}, as {self.run_dir / STOP_FILE} asked; "
                f"ebeac-train --resume {self.run_dir} goes on exactly"
            )
        else:
            text = f"interrupted at env_steps={self.env_steps}; resume with: ebeac-train --resume {self.run_dir}"
        super().__init__(text)

    @property
    def exit_status(self) -> int:
        """128 + the signal number, as a shell reports a process killed by it (130 SIGINT, 143 SIGTERM);
        :data:`STOPPED_AT_CHECKPOINT` for a stop asked by :data:`STOP_FILE`."""
        return STOPPED_AT_CHECKPOINT if self.at_checkpoint else 128 + self.signum


def stop_file_asks(run_dir: Path | str, env_steps: int) -> bool:
    """Whether ``RUN_DIR/stop-at-checkpoint`` (:data:`STOP_FILE`) asks to stop at the checkpoint just written at
    ``env_steps`` (the trainer deletes the file when it stops or finishes: the request is used up)."""
    path = Path(run_dir) / STOP_FILE
    if asks := path.exists():
        log.warning("%s: stopping at this checkpoint (env_steps=%d), as asked", path, env_steps)
    return asks


class StopNow(KeyboardInterrupt):
    """A second signal: stop at once, without a checkpoint at this step (exit status 128 + :attr:`signum`)."""

    def __init__(self, signum: int) -> None:
        super().__init__(f"signal {signum} again: stopping without a checkpoint at this step")
        self.signum = int(signum)


class StopRequest:
    """A context manager: inside it, SIGINT/SIGTERM set :attr:`signum` instead of stopping the process.

    Only the main thread can install signal handlers; elsewhere (a trainer in a thread) it installs nothing and
    :attr:`signum` stays None. The previous handlers come back on exit. A signal that arrives while a stop is already
    requested raises :class:`StopNow` at once, unless ``escalate`` is False: a sweep's trial is stopped by the driver's
    ``ray.cancel`` (Ray interrupts the worker's main thread, which arrives as SIGINT), and its driver escalates on its
    own (a forced cancel after ``STOP_GRACE_S``). Ray workers run in process groups of their own, so a signal to the
    sweep's process group does not reach them; it reaches the local raylet, which sends each worker SIGTERM and
    SIGKILL at once, before the trainer can act on the SIGTERM.
    """

    def __init__(self, escalate: bool = True) -> None:
        self.signum: int | None = None
        self.escalate = escalate
        self._previous: dict[int, object] = {}
        self._depth = 0

    @property
    def requested(self) -> bool:
        return self.signum is not None

    def _handle(self, signum: int, frame: FrameType | None) -> None:
        if self.signum is not None:
            if self.escalate:
                raise StopNow(signum)
            log.warning("%s again: already stopping after this step", signal.strsignal(signum))
            return
        self.signum = signum
        log.warning("%s: stopping after this step, with a checkpoint (again to stop at once)", signal.strsignal(signum))

    def __enter__(self) -> StopRequest:
        # Re-entrant: the command line enters it before it prints "run dir:", and Trainer.train() again; only the
        # outermost entry installs the handlers and its exit restores the previous ones.
        self._depth += 1
        if self._depth == 1 and threading.current_thread() is threading.main_thread():
            self._previous = {sig: signal.signal(sig, self._handle) for sig in STOP_SIGNALS}
        return self

    def __exit__(self, *exc: object) -> None:
        self._depth -= 1
        if self._depth:
            return
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)  # type: ignore[arg-type]
        self._previous = {}


def ignore_stop_signals() -> None:
    """In a worker process: ignore SIGINT and SIGTERM (its parent stops it by closing its pipe)."""
    for sig in STOP_SIGNALS:
        signal.signal(sig, signal.SIG_IGN)
