"""A wall-time budget for a whole command, post-processing included.

The command line opens one with ``wall_budget(seconds)``: a run's own monitor
stops it at the budget's end (keeping its traces), and a timer (SIGALRM, where
the platform has it) raises WallTimeExceeded in whatever Python code is running
then (figures, clearance sampling, writing), so no command runs unbounded.
"""

from __future__ import annotations

import contextlib
import math
import signal
import time


class WallTimeExceeded(RuntimeError):
    """The command's wall-time budget is spent."""


_deadline: float | None = None
_limit: float | None = None
_spent = False
"""A run stopped itself for the budget (before its end, to leave time to
write): the command is out of time, whatever remaining() says."""


def mark_spent() -> None:
    """Says that a run stopped for the command's budget."""
    global _spent
    _spent = True


def remaining() -> float:
    """Seconds left in the open budget (inf when none is open)."""
    if _deadline is None:
        return math.inf
    return _deadline - time.monotonic()


def limit() -> float | None:
    """The open budget's length, s, or None."""
    return _limit


def check(where: str) -> None:
    """Raises WallTimeExceeded if the open budget is spent; ``where`` says
    where the command stopped ("between runs")."""
    if remaining() <= 0.0 or (_spent and _deadline is not None):
        raise WallTimeExceeded(
            f"the command took more than its {_limit:g} s of wall time (stopped {where})"
        )


def _on_alarm(signum, frame):
    raise WallTimeExceeded(f"the command took more than its {_limit:g} s of wall time")


@contextlib.contextmanager
def wall_budget(seconds: float):
    """Bounds the wall time of the code inside to ``seconds``."""
    global _deadline, _limit, _spent
    _deadline, _limit, _spent = time.monotonic() + seconds, seconds, False
    timer = hasattr(signal, "setitimer")
    if timer:
        previous = signal.signal(signal.SIGALRM, _on_alarm)
        signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        if timer:
            signal.setitimer(signal.ITIMER_REAL, 0.0)
            signal.signal(signal.SIGALRM, previous)
        _deadline, _limit, _spent = None, None, False


class Terminated(BaseException):
    """SIGTERM: unwinds like Ctrl-C, so every temporary output is removed."""


_signalled: str | None = None


def signalled() -> str | None:
    """ "interrupted" (SIGINT), "terminated" (SIGTERM) or "hung up" (SIGHUP)
    once one arrived, else None.

    A signal turns into an exception in whatever Python code runs next; inside
    a pydrake callback that exception can come out changed (pybind11 reports a
    failed argument conversion as TypeError, Drake wraps some as RuntimeError),
    so code that catches errors asks here whether a signal caused them."""
    return _signalled


def raise_if_signalled() -> None:
    """Re-raises a signal that an error may have masked."""
    if _signalled in ("terminated", "hung up"):
        raise Terminated()
    if _signalled == "interrupted":
        raise KeyboardInterrupt()


TERMINATING = tuple(
    getattr(signal, name) for name in ("SIGTERM", "SIGHUP") if hasattr(signal, name)
)
"""The signals that end a command as SIGTERM does: SIGHUP is a closed terminal."""


def _on_signal(signum, frame):
    global _signalled
    if signum in TERMINATING:
        _signalled = "hung up" if signum == getattr(signal, "SIGHUP", None) else "terminated"
        raise Terminated()
    _signalled = "interrupted"
    raise KeyboardInterrupt()


@contextlib.contextmanager
def handle_signals():
    """SIGINT raises KeyboardInterrupt, SIGTERM and SIGHUP Terminated, and
    each is remembered: every temporary output is removed on the way out."""
    global _signalled
    _signalled = None
    previous = {s: signal.signal(s, _on_signal) for s in (signal.SIGINT, *TERMINATING)}
    try:
        yield
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
