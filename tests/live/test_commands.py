"""The command queue with a plain worker thread: results and errors reach the caller, a full queue and
a timeout refuse, a timed-out command is never applied, pending commands fail on close."""

from __future__ import annotations

import threading

import pytest

from app.live.commands import CommandQueue, LoopUnavailableError


def _worker(q: CommandQueue[int], stop: threading.Event) -> threading.Thread:
    def run() -> None:
        while not stop.is_set():
            q.wait(0.01)
        q.drain()

    t = threading.Thread(target=run, daemon=True)
    t.start()
    return t


def test_a_command_runs_in_the_owner_thread_and_returns_what_settle_gives() -> None:
    applied: list[str] = []
    settled: list[str] = []

    def settle() -> int:
        settled.append(threading.current_thread().name)
        return len(applied)

    q: CommandQueue[int] = CommandQueue(settle)
    stop = threading.Event()
    t = _worker(q, stop)
    try:
        assert q.submit(lambda: applied.append(threading.current_thread().name)) == 1
        assert q.submit(lambda: applied.append("x")) == 2
    finally:
        stop.set()
        t.join(2)
    assert applied[0] == t.name and settled == [t.name, t.name]


def test_a_failing_command_raises_in_the_caller_and_is_settled() -> None:
    settled: list[int] = []
    q: CommandQueue[int] = CommandQueue(lambda: settled.append(1) or 0)
    stop = threading.Event()
    t = _worker(q, stop)

    def bad() -> None:
        raise ValueError("no")

    try:
        with pytest.raises(ValueError, match="no"):
            q.submit(bad)
        assert q.submit(lambda: None) == 0  # the owner goes on
    finally:
        stop.set()
        t.join(2)
    assert settled == [1, 1]


def test_full_queue_and_timeout_refuse_and_a_timed_out_command_never_runs() -> None:
    ran: list[int] = []
    q: CommandQueue[int] = CommandQueue(lambda: 0, maxsize=1, timeout_s=0.05)
    with pytest.raises(LoopUnavailableError, match=r"within 0\.05 s"):
        q.submit(lambda: ran.append(1))  # nobody applies it
    with pytest.raises(LoopUnavailableError, match="busy"):
        q.submit(lambda: ran.append(2))  # the cancelled one still holds the only slot
    q.drain()
    assert ran == []  # cancelled before the owner reached it


def test_fail_pending_hands_the_error_to_every_waiting_caller() -> None:
    q: CommandQueue[int] = CommandQueue(lambda: 0, timeout_s=5.0)
    errors: list[BaseException] = []

    def call() -> None:
        try:
            q.submit(lambda: None)
        except LoopUnavailableError as exc:
            errors.append(exc)

    callers = [threading.Thread(target=call) for _ in range(3)]
    for c in callers:
        c.start()
    while q._queue.qsize() < 3:  # all three callers are waiting
        threading.Event().wait(0.005)
    q.wake()
    q.fail_pending(LoopUnavailableError("stopped"))
    for c in callers:
        c.join(2)
    assert [str(e) for e in errors] == ["stopped"] * 3
