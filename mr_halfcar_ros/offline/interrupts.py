"""Ctrl-C that is never lost by the offline commands.

Python's default SIGINT handler raises KeyboardInterrupt wherever the main thread is. When that is
inside a weakref callback or a destructor (the import system's module-lock cleanup is one, run
while a command imports lazily), the exception is "ignored": printed and dropped, and the command
goes on to write its results and exit 0 (seen in the stress check: `mr-halfcar-analyze` given
Ctrl-C while its progress bar was up). So while a command runs (`watching`, used by
cli.run_command) SIGINT also sets a flag, and the commit points of the results
(results.publish_dir, results.write_text_file) call `check` first: an interrupt that was
swallowed is raised there, before anything is moved into place."""
from __future__ import annotations

import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from types import FrameType

_seen = False


def _on_sigint(signum: int, frame: FrameType | None) -> None:
    global _seen
    _seen = True
    raise KeyboardInterrupt


@contextmanager
def watching() -> Iterator[None]:
    """SIGINT sets the flag as well as raising KeyboardInterrupt, for the duration; only where
    SIGINT has Python's default handler and in the main thread (a program that embeds the
    command and handles SIGINT itself keeps its handler). The flag starts cleared."""
    global _seen
    _seen = False
    install = (threading.current_thread() is threading.main_thread()
               and signal.getsignal(signal.SIGINT) is signal.default_int_handler)
    if install:
        signal.signal(signal.SIGINT, _on_sigint)
    try:
        yield
    finally:
        if install and signal.getsignal(signal.SIGINT) is _on_sigint:
            signal.signal(signal.SIGINT, signal.default_int_handler)


def interrupted() -> bool:
    """Ctrl-C came while `watching` (whether or not its KeyboardInterrupt got through)."""
    return _seen


def check() -> None:
    """Raise KeyboardInterrupt if Ctrl-C came while `watching`: a commit point's last look."""
    if _seen:
        raise KeyboardInterrupt
