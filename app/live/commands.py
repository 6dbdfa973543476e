"""The live loop's command queue: other threads hand the loop thread a closure and wait on a
:class:`concurrent.futures.Future` for the state it produced; the loop thread applies queued commands
between batches of samples (and sleeps *on the queue*, so an idle or waiting loop applies one at once).

Also the errors a command can raise besides validation errors.
"""

from __future__ import annotations

import contextlib
import queue
from collections.abc import Callable, Iterator
from concurrent.futures import Future
from concurrent.futures import TimeoutError as FutureTimeout
from typing import Generic, TypeVar

COMMAND_TIMEOUT_S = 10.0  # a caller waits at most this long for the loop to apply its command
QUEUE_LEN = 1000  # pending commands beyond this are refused (the loop is busy)

R = TypeVar("R")


class LoopError(Exception):
    """Base of the errors a command can raise besides validation errors."""


class LoopConflictError(LoopError):
    """The command does not fit the run state (for example ``resume`` while in ``fault``)."""

    def __init__(self, field: str, message: str) -> None:
        self.field = field
        self.message = message
        super().__init__(message)


class LoopUnavailableError(LoopError):
    """The loop thread is not running, is busy beyond the timeout, or has stopped."""


class CommandQueue(Generic[R]):
    """Closures queued by any thread, applied by the owning thread.

    ``settle`` runs in the owning thread after every command, whether it raised or not (the loop logs
    the command's events and publishes a snapshot); its value is the result of a command that
    succeeded. A command that raises hands its exception to the caller; the owner goes on.
    """

    def __init__(
        self,
        settle: Callable[[], R],
        *,
        maxsize: int = QUEUE_LEN,
        timeout_s: float = COMMAND_TIMEOUT_S,
    ) -> None:
        self._settle = settle
        self.timeout_s = timeout_s
        self._queue: queue.Queue[tuple[Callable[[], None], Future[R]] | None] = queue.Queue(maxsize=maxsize)

    # -- any thread ---------------------------------------------------------------------------------
    def submit(self, fn: Callable[[], None]) -> R:
        """Queue ``fn`` and wait for the owner to apply it; its result, or the exception it raised.
        LoopUnavailableError when the queue is full or the command is not applied within ``timeout_s``
        (it is then cancelled and never applied)."""
        fut: Future[R] = Future()
        try:
            self._queue.put_nowait((fn, fut))
        except queue.Full:
            raise LoopUnavailableError("the loop is busy; too many pending commands") from None
        try:
            return fut.result(timeout=self.timeout_s)
        except FutureTimeout:
            fut.cancel()
            msg = f"the loop did not apply the command within {self.timeout_s:g} s"
            raise LoopUnavailableError(msg) from None

    def wake(self) -> None:
        """Wake an owner sleeping in :meth:`wait` without a command."""
        with contextlib.suppress(queue.Full):
            self._queue.put_nowait(None)

    def fail_pending(self, exc: Exception) -> None:
        """Fail every queued command with ``exc`` (nobody will apply them any more)."""
        for item in self._pending():
            if item is not None and item[1].set_running_or_notify_cancel():  # skip what callers gave up
                item[1].set_exception(exc)

    def empty(self) -> bool:
        return self._queue.empty()

    # -- the owning thread ----------------------------------------------------------------------------
    def wait(self, timeout: float) -> None:
        """Sleep up to ``timeout`` s, waking at once to apply a command."""
        try:
            item = self._queue.get(timeout=max(0.0, timeout))
        except queue.Empty:
            return
        self._apply(item)

    def drain(self) -> None:
        """Apply every queued command."""
        for item in self._pending():
            self._apply(item)

    def _pending(self) -> Iterator[tuple[Callable[[], None], Future[R]] | None]:
        """Take queued items without waiting until there are none."""
        while True:
            try:
                yield self._queue.get_nowait()
            except queue.Empty:
                return

    def _apply(self, item: tuple[Callable[[], None], Future[R]] | None) -> None:
        if item is None:  # a wake-up
            return
        fn, fut = item
        if not fut.set_running_or_notify_cancel():
            return
        try:
            fn()
        except Exception as exc:  # validation or conflict: the caller gets it; the loop goes on
            fut.set_exception(exc)
            self._settle()
            return
        fut.set_result(self._settle())


__all__ = [
    "COMMAND_TIMEOUT_S", "CommandQueue", "LoopConflictError", "LoopError", "LoopUnavailableError",
]  # fmt: skip
