"""What goes wrong reading a bag: one-line errors for the user; what a cut-off file holds."""
from __future__ import annotations

from dataclasses import dataclass


class BagError(Exception):
    """The input is not a readable bag, or lacks what is asked of it. One line, for the user."""


@dataclass(frozen=True)
class Recoverable:
    """What the complete chunks of a cut-off MCAP file hold (what ``recover=True`` reads)."""
    file: str
    size: int                 # bytes in the file
    complete_bytes: int       # bytes up to the end of the last complete record
    chunks: int               # complete chunks
    messages: int             # messages in them
    start_ns: int
    end_ns: int

    def what(self) -> str:
        """What the complete chunks hold, e.g. '3 complete chunk(s) with 5000 messages (...)'."""
        span = (self.end_ns - self.start_ns) / 1e9 if self.chunks else 0.0
        return (f"{self.chunks} complete chunk(s) with {self.messages} messages "
                f"({span:.3f} s of recording)")

    def describe(self) -> str:
        if not self.chunks:
            return "nothing is recoverable (no complete chunk)"
        return f"{self.what()} are recoverable"


class TruncatedBagError(BagError):
    """An MCAP file that was cut off. `recoverable` describes what `recover=True` would read."""

    def __init__(self, message: str, recoverable: Recoverable):
        super().__init__(message)
        self.recoverable = recoverable
