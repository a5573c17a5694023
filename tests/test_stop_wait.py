"""``StopRequest.wait_for``: long work that checks nothing itself (CasADi
building the first IPOPT solver) still stops at once when a stop is asked for."""

from __future__ import annotations

import signal
import threading
import time

import pytest

from trajopt.solver.interrupt import Interrupted, StopRequest


def test_wait_for_returns_the_work_s_result():
    assert StopRequest().wait_for(lambda: 6 * 7, "arithmetic") == 42


def test_wait_for_raises_the_work_s_own_error():
    def fails() -> None:
        raise ValueError("bad settings")

    with pytest.raises(ValueError, match="bad settings"):
        StopRequest().wait_for(fails, "setup")


def test_a_stop_during_the_work_ends_the_wait_long_before_the_work():
    stop, release = StopRequest(), threading.Event()

    def slow() -> str:
        release.wait(10.0)  # stands in for a C++ call that never looks at the stop
        return "done"

    def ask_for_a_stop() -> None:
        time.sleep(0.2)
        stop.signum = signal.SIGINT

    threading.Thread(target=ask_for_a_stop, daemon=True).start()
    start = time.monotonic()
    try:
        with pytest.raises(Interrupted, match="SIGINT during building its solver"):
            stop.wait_for(slow, "building its solver")
        assert time.monotonic() - start < 1.0
    finally:
        release.set()


def test_a_stop_asked_for_before_the_work_raises_at_once():
    stop = StopRequest()
    stop.signum = signal.SIGTERM
    with pytest.raises(Interrupted) as caught:
        stop.wait_for(lambda: time.sleep(5.0), "setup")
    assert caught.value.exit_code == 143
