"""What every command of the package shares: one-line usage errors with exit status 2, Ctrl-C
as one line with exit status 130, and the parsers of common option values."""
from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Callable
from typing import NoReturn

from mr_halfcar_ros.offline import interrupts

MAX_POINTS = 100_000


class CommandError(Exception):
    """A command cannot go on (bad input, an unwritable output): one `error: ...` line, exit 2."""
    status = 2


class ResultError(CommandError):
    """The work was done but its results cannot be trusted (a NaN or an inf in a result): one
    `error: ...` line naming the scenarios, nothing written, exit 3."""
    status = 3


class UsageError(CommandError):
    """Bad command-line input: reported as one `error: ...` line, exit code 2."""


class CliParser(argparse.ArgumentParser):
    """argparse that raises UsageError instead of exiting (one-line errors, exit 2)."""
    def error(self, message: str) -> NoReturn:
        raise UsageError(message)


def parse_freqs(text: str) -> list[float]:
    """`START:STOP:STEP` -> the inclusive grid, each point rounded to 9 decimals so that
    1.0:10.0:0.1 gives exactly 91 points 1.0, 1.1, ..., 10.0 (floating-point safe)."""
    parts = text.split(":")
    if len(parts) != 3:
        raise UsageError(f"--freqs {text!r}: expected START:STOP:STEP, e.g. 1.0:10.0:0.1")
    try:
        start, stop, step = (float(p) for p in parts)
    except ValueError:
        raise UsageError(f"--freqs {text!r}: START, STOP and STEP must be numbers") from None
    if not all(math.isfinite(v) for v in (start, stop, step)):
        raise UsageError(f"--freqs {text!r}: values must be finite")
    if start <= 0.0:
        raise UsageError(f"--freqs {text!r}: START must be > 0 Hz")
    if step <= 0.0:
        raise UsageError(f"--freqs {text!r}: STEP must be > 0")
    if stop < start:
        raise UsageError(f"--freqs {text!r}: STOP must be >= START")
    n = math.floor((stop - start) / step + 1e-6) + 1
    if n > MAX_POINTS:
        raise UsageError(f"--freqs {text!r}: {n} points is too many (at most {MAX_POINTS})")
    return [round(start + k * step, 9) for k in range(n)]


def positive_float(text: str) -> float:
    """argparse type: a finite number > 0."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not (math.isfinite(v) and v > 0.0):
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, not {text!r}")
    return v


def run_command(prog: str, body: Callable[[], int],
                errors: tuple[type[BaseException], ...] = ()) -> int:
    """Run a command's body: its return value is the exit status; `--help` exits 0; a
    CommandError or one of `errors` prints one `error: ...` line and gives 2 (a ResultError
    3); Ctrl-C prints
    `prog: interrupted` and gives 130, also one that Python swallowed (offline/interrupts.py:
    the results are not moved into place then either). Anything else is a bug and keeps its
    traceback."""
    reported: tuple[type[BaseException], ...] = (CommandError, *errors)
    try:
        with interrupts.watching():           # a Ctrl-C that Python swallowed still counts
            status = body()
            interrupts.check()
        return status
    except SystemExit as exc:                 # argparse's --help (its errors raise UsageError)
        return int(exc.code or 0) if not isinstance(exc.code, str) else 2
    except reported as exc:
        print(f"error: {exc}", file=sys.stderr)
        return exc.status if isinstance(exc, CommandError) else 2
    except KeyboardInterrupt:
        print(f"{prog}: interrupted", file=sys.stderr)
        return 130
