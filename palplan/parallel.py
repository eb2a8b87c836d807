"""Independent pieces of work shared between this process and one forked child (the machine's
other core): both take the next piece from one shared counter, so neither waits while work is
left. The child inherits everything with the fork; only its results travel back. Where fork is
not available, or when PALPLAN_WORKERS=1, the parent does all of it. A result depends only on its
piece, so who did it does not change it.

A child ends with its parent: on Linux the kernel kills it the moment the parent ends (prctl
PR_SET_PDEATHSIG), elsewhere it looks between pieces, and while it waits, whether its parent is
still there. It prints nothing but the progress its work reports: its work's errors go back to
the parent, a parent gone ends it without a word, and Ctrl-C (SIGINT, which reaches the whole
process group) ends it at once.
"""

from __future__ import annotations

import ctypes
import multiprocessing
import os
import signal
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager, suppress
from multiprocessing.reduction import ForkingPickler
from typing import Any

_ENV = "PALPLAN_WORKERS"
_PARENT_POLL_S = 0.5  # a child waiting for its parent looks this often whether it is still there
_PR_SET_PDEATHSIG = 1  # prctl's option: the signal this process gets when its parent ends


def forking() -> bool:
    """Whether work is shared: fork available, not switched off, and not already in a child of
    multiprocessing's (a daemon process may not start one)."""
    return ("fork" in multiprocessing.get_all_start_methods() and os.environ.get(_ENV, "2") != "1"
            and not multiprocessing.current_process().daemon)


class SharedWork:
    """fn(item) for every item, started at once in a forked child; results() takes the parent's
    share, then the child's results (the child is not waited for: it ends on its own, and is
    reaped at the next fork or at exit)."""

    def __init__(self, fn: Callable[[Any], Any], items: Sequence[Any], hold_from: int | None = None,
                 on_done: Callable[[int, int], None] | None = None) -> None:
        """hold_from: the child starts the items from this one on only once the parent joins in
        (results()): work nobody waits for yet, such as plots, leaves the core to the parent's
        other work meanwhile, such as the checks. on_done(done, total) is called in whichever
        process finished an item, with the count of items both have finished."""
        self._fn, self._items = fn, list(items)
        self._on_done = on_done
        self._finished = 0  # items done, where no child takes part
        self._hold_from = len(self._items) if hold_from is None else hold_from
        self.child_seconds = 0.0
        self.finished_at: list[float] = []  # per item, once results() is in: when it was done (perf_counter)
        self._process = None
        if not forking() or len(self._items) < 2:
            return
        context = multiprocessing.get_context("fork")
        self._parent = os.getpid()  # a child whose parent is gone (killed: no exit handlers) stops
        self._next = context.Value("i", 0)  # the next item to take, with its lock
        self._done = context.Value("i", 0)  # items either process has finished
        self._joined = context.Event()  # set once the parent is in results()
        self._receive, send = context.Pipe(duplex=False)
        self._process = context.Process(target=self._child, args=(send,), daemon=True)
        with _interrupts_held():
            self._process.start()
        send.close()

    @property
    def shared(self) -> bool:
        """Whether a child takes part."""
        return self._process is not None

    def _take(self) -> int | None:
        if self._process is None:
            raise AssertionError("no shared counter without a child")
        with self._next.get_lock():
            index = self._next.value
            self._next.value += 1
        return index if index < len(self._items) else None

    def _work(self, child: bool = False) -> dict[int, tuple[bool, Any, float]]:
        done: dict[int, tuple[bool, Any, float]] = {}
        while (index := self._take()) is not None:
            if child:
                while index >= self._hold_from and not self._joined.wait(_PARENT_POLL_S):
                    if self._orphaned():
                        return done
                if self._orphaned():
                    return done
            done[index] = self._run(index)
        return done

    def _orphaned(self) -> bool:
        return os.getppid() != self._parent

    def _run(self, index: int) -> tuple[bool, Any, float]:
        """(ok, result or exception, when it was done: perf_counter, one clock for both processes)."""
        try:
            return True, self._fn(self._items[index]), time.perf_counter()
        except Exception as exc:  # handed to the caller, in item order
            return False, exc, time.perf_counter()
        finally:
            self._count_done()

    def _count_done(self) -> None:
        if self._on_done is None:
            return
        if self._process is None:
            self._finished += 1
            done = self._finished
        else:
            with self._done.get_lock():
                self._done.value += 1
                done = self._done.value
        self._on_done(min(done, len(self._items)), len(self._items))

    def _child(self, send) -> None:
        """The child's whole life, silent whatever happens (module docstring)."""
        _die_with_parent()
        _end_quietly_on_interrupt()
        if self._orphaned():  # the parent ended before the kernel was asked to signal it
            return
        began = time.perf_counter()
        # the parent's end of the pipe, closed here: with the parent gone, sending fails at once
        # instead of waiting for a reader that this process itself would be
        self._receive.close()
        try:
            message = (self._work(child=True), time.perf_counter() - began)
        except Exception:  # the parent redoes the work
            message = ({}, 0.0)
        _send_quietly(send, message)

    def results(self) -> list[Any]:
        """Every result in item order; the first failing item's exception is raised."""
        if self._process is None:
            out = []
            for index in range(len(self._items)):
                out.append(self._fn(self._items[index]))
                self.finished_at.append(time.perf_counter())
                self._count_done()
            return out
        self._joined.set()
        try:
            done = self._work()
            theirs, seconds = self._received()
        except BaseException:  # Ctrl-C here: the child's work is for no one now
            self.cancel()
            raise
        # not waited for: the child ends on its own once it has sent its results (the kernel
        # tears down its copy of the address space meanwhile); multiprocessing reaps it at the
        # next fork or at exit
        self.child_seconds = seconds
        done |= theirs
        out = []
        for index in range(len(self._items)):
            ok, value, finished = done[index] if index in done else self._run(index)  # lost with a dead child
            if not ok:
                raise value
            out.append(value)
            self.finished_at.append(finished)
        return out

    def _received(self) -> tuple[dict[int, tuple[bool, Any, float]], float]:
        """The child's results and its time on them; none from a dead child (EOFError) or with a
        result that cannot be rebuilt here: that work is redone."""
        try:
            return self._receive.recv()
        except Exception:
            return {}, 0.0

    def cancel(self) -> None:
        if self._process is not None and self._process.is_alive():
            self._process.kill()
            self._process.join()


@contextmanager
def _interrupts_held() -> Iterator[None]:
    """SIGINT held back in this thread while it forks, so that the child never gets one before it
    sets its own handler (it unblocks it then); one that came meanwhile reaches the parent after."""
    if not hasattr(signal, "pthread_sigmask"):
        yield
        return
    before = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, before)


def _die_with_parent() -> None:
    """On Linux, the kernel kills this process the moment the thread that forked it ends (results()
    is called by the thread that made the work); elsewhere the polling in _work stops it instead."""
    if not sys.platform.startswith("linux"):
        return
    with suppress(OSError, AttributeError):  # no libc or no prctl: the polling stays
        ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, ctypes.c_ulong(signal.SIGKILL), 0, 0, 0)


def _end_quietly_on_interrupt() -> None:
    """SIGINT's default action, ending the process without a traceback, then SIGINT let through
    (_interrupts_held blocked it across the fork)."""
    with suppress(ValueError):  # not the main thread: the inherited handling stays
        signal.signal(signal.SIGINT, signal.SIG_DFL)
    if hasattr(signal, "pthread_sigmask"):
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})


def _send_quietly(send, message: Any) -> None:
    """The message to the parent; where it cannot be pickled, an empty one (the parent redoes the
    work); where the parent is gone (a broken pipe), nothing, without a word."""
    try:
        data = ForkingPickler.dumps(message)
    except Exception:
        data = ForkingPickler.dumps(({}, 0.0))
    with suppress(OSError):
        send.send_bytes(data)
        send.close()
