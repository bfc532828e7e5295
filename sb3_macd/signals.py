"""What stops a training run: SIGINT, SIGTERM, SIGHUP, and an output pipe whose reader went away. Each sets a
flag that the training callback reads at the next step; the run then saves its checkpoint (:mod:`sb3_macd.runs`)."""

from __future__ import annotations

import contextlib
import os
import signal
import sys
import threading
from collections.abc import Iterator
from typing import Any

#: what stops a run and saves its checkpoint (SIGHUP: the terminal closed); SIGPIPE stands for a broken pipe
STOP_SIGNALS = tuple(getattr(signal, name) for name in ("SIGINT", "SIGTERM", "SIGHUP") if hasattr(signal, name))


class StopRequest:
    """:data:`STOP_SIGNALS` and a broken output pipe (:class:`PipeGuard`) set a flag (the training callback stops at
    the next step); later signals are ignored."""

    #: the request installed in this process, which a broken pipe sets
    active: StopRequest | None = None

    def __init__(self) -> None:
        self.signal: int | None = None

    def __bool__(self) -> bool:
        return self.signal is not None

    def _handle(self, signum: int, frame: Any) -> None:
        if self.signal is None:
            self.signal = signum

    @property
    def reason(self) -> str:
        if self.signal == getattr(signal, "SIGPIPE", -1):
            return "a broken output pipe"
        return signal.Signals(self.signal).name if self.signal is not None else "nothing"

    @contextlib.contextmanager
    def installed(self) -> Iterator[StopRequest]:
        if threading.current_thread() is not threading.main_thread():  # e.g. a Ray Tune trial: Tune stops it
            yield self
            return
        previous = {s: signal.getsignal(s) for s in STOP_SIGNALS}
        for s in previous:
            signal.signal(s, self._handle)
        StopRequest.active = self
        try:
            yield self
        finally:
            StopRequest.active = None
            for s, handler in previous.items():
                signal.signal(s, handler)


class PipeGuard:
    """A text stream that survives its reader: a write to a closed pipe (``train.py | tee log``, then Ctrl-C or a
    closed pager) is dropped and asks the active :class:`StopRequest` to stop, instead of raising
    ``BrokenPipeError`` inside the training loop."""

    def __init__(self, stream: Any) -> None:
        self.stream, self.broken = stream, False

    def _guard(self, call: Any, *args: Any) -> Any:
        if self.broken:
            return None
        try:
            return call(*args)
        except (BrokenPipeError, ValueError):  # ValueError: the stream was closed under us
            self.broken = True
            if StopRequest.active is not None:
                StopRequest.active._handle(getattr(signal, "SIGPIPE", 13), None)
            return None

    def write(self, text: str) -> int:
        self._guard(self.stream.write, text)
        return len(text)

    def flush(self) -> None:
        self._guard(self.stream.flush)

    def __getattr__(self, name: str) -> Any:
        return getattr(self.stream, name)


@contextlib.contextmanager
def guarded_output() -> Iterator[None]:
    """``sys.stdout`` and ``sys.stderr`` as :class:`PipeGuard` for the block; on leaving, a broken stdout is pointed
    at ``/dev/null`` so that the interpreter's last flush cannot fail either."""
    saved = sys.stdout, sys.stderr
    sys.stdout, sys.stderr = PipeGuard(sys.stdout), PipeGuard(sys.stderr)
    try:
        yield
    finally:
        guards = sys.stdout, sys.stderr
        sys.stdout, sys.stderr = saved
        for guard, stream in zip(guards, saved):
            if isinstance(guard, PipeGuard) and guard.broken:
                with contextlib.suppress(OSError, ValueError):
                    os.dup2(os.open(os.devnull, os.O_WRONLY), stream.fileno())
