"""Ctrl-C and SIGTERM during long work: stop soon, cleanly, and say so.

CasADi turns a SIGINT that arrives inside IPOPT into a failed solver call, and
the staged solve would carry on with its next stage. Instead, while
:func:`handle_stop_signals` is active, a signal only records that a stop was
asked for; IPOPT's iteration callback (every iteration, a few tens of
milliseconds), the solve's steps between stages and the wait on CasADi's
first solver build (:meth:`StopRequest.wait_for`) see the request and end the
work with :class:`Interrupted`, which the command line turns into exit status
128 + the signal's number (130 for SIGINT, 143 for SIGTERM) before anything is
written.
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import TypeVar

T = TypeVar("T")

#: seconds between the stop checks of :meth:`StopRequest.wait_for`
WAIT_POLL = 0.05

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


class Interrupted(Exception):
    """The work was stopped by a signal; ``where`` says what was running."""

    def __init__(self, signum: int, where: str):
        self.signum, self.where = signum, where
        name = signal.Signals(signum).name
        super().__init__(f"interrupted by {name} during {where}")

    @property
    def exit_code(self) -> int:
        return 128 + self.signum


class StopRequest:
    """Whether a stop signal has arrived (set by the handler, read by the work)."""

    def __init__(self) -> None:
        self.signum: int | None = None

    @property
    def requested(self) -> bool:
        return self.signum is not None

    def check(self, where: str) -> None:
        """Raise :class:`Interrupted` if a stop was requested."""
        if self.signum is not None:
            raise Interrupted(self.signum, where)

    def wait_for(self, work: Callable[[], T], where: str) -> T:
        """``work()``, run in a daemon thread while this thread checks for a
        stop every :data:`WAIT_POLL` seconds: a long call into C++ that checks
        nothing itself (CasADi differentiating the NLP for the first IPOPT
        solver, several seconds) can then be stopped at once. On a stop the
        thread is left to finish on its own; the process is about to exit."""
        result: list[T] = []
        failure: list[BaseException] = []

        def run() -> None:
            try:
                result.append(work())
            except BaseException as exc:  # handed to the waiting thread
                failure.append(exc)

        worker = threading.Thread(target=run, name="trajopt-work", daemon=True)
        worker.start()
        while worker.is_alive():
            self.check(where)
            worker.join(WAIT_POLL)
        if failure:
            raise failure[0]
        return result[0]


#: the process's stop request (one process, one request)
STOP = StopRequest()


@contextmanager
def handle_stop_signals() -> Iterator[StopRequest]:
    """Record SIGINT and SIGTERM in :data:`STOP` instead of raising; restore on exit.

    A second signal of the same kind while a stop is pending raises
    ``KeyboardInterrupt`` at once (for a stop that would otherwise wait on a
    long call outside IPOPT).
    """
    previous = {sig: signal.getsignal(sig) for sig in STOP_SIGNALS}

    def record(signum, frame):
        if STOP.signum == signum:
            raise KeyboardInterrupt
        STOP.signum = signum

    STOP.signum = None
    for sig in STOP_SIGNALS:
        signal.signal(sig, record)
    try:
        yield STOP
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
