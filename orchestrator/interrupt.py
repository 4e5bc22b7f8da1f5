"""SIGTERM and SIGINT during a run: an exception raised where it is safe to stop.

A Python signal handler runs between two bytecodes, and while a pythonfmu FMU steps those are
the FMU's own Python code: an exception raised there crosses pythonfmu's C++ layer, which
reports the FMU as failed and frees its Python objects twice. So inside ``deferred_signals()``
a signal only takes note; ``check()``, called by the run between steps, raises
``Interrupted``, and the run then closes its FMUs and files as after any failure. A second
signal while the first waits acts at once, as it would without this module (a hung FMU can
still be stopped).
"""

from __future__ import annotations

import os
import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager

SIGNALS = (signal.SIGTERM, signal.SIGINT)
_pending: list[int] = []


class Interrupted(BaseException):
    """The process was asked to stop (not an ``Exception``, like ``KeyboardInterrupt``)."""

    def __init__(self, signum: int) -> None:
        self.signum = signum
        super().__init__(f"interrupted by {signal.Signals(signum).name}")


@contextmanager
def deferred_signals() -> Iterator[None]:
    """Within the block, SIGTERM and SIGINT wait for ``check()`` (main thread only)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {s: signal.getsignal(s) for s in SIGNALS}

    def note(signum: int, frame: object) -> None:
        if _pending:  # asked twice: act now, as the handler before ours would have
            for s, handler in previous.items():
                signal.signal(s, handler)
            os.kill(os.getpid(), signum)
            return
        _pending.append(signum)

    for s in SIGNALS:
        signal.signal(s, note)
    try:
        yield
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
        late = _pending[:]
        _pending.clear()
    if late:  # a signal that came after the last check still ends the process
        raise Interrupted(late[0])


def check() -> None:
    """Raise ``Interrupted`` if a signal came since the last check."""
    if _pending:
        raise Interrupted(_pending.pop())
