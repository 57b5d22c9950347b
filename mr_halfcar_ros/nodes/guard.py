"""Hostile input at a node's subscriptions (issue 16, item 1): a callback that meets bytes it
cannot use drops the message and counts it per topic; nothing a publisher sends can raise out
of a callback (which would end the node's spin loop, and for a latched topic every restarted
node too). Plain Python, no rclpy: the nodes wrap their subscription callbacks with `wrap`
(the hot ones, the controller's sensors and the recorder's topics, do the same inside
themselves, without a wrapper's call per message) and report `values()` on /diagnostics."""
from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any


class InvalidMessage(ValueError):
    """A message that decoded but carries values no publisher of the contract sends."""


def finite(values: Sequence[float], what: str) -> None:
    """InvalidMessage unless every value is a finite float."""
    for v in values:
        if not math.isfinite(v):
            raise InvalidMessage(f"{what}: non-finite value {v!r}")


class InvalidInput:
    """Per-topic counts of dropped messages; the first of each topic (and then every tenfold
    count) is logged with its reason through `log` (a callable taking one line)."""

    def __init__(self, log: Callable[[str], Any]) -> None:
        self.log = log
        self.counts: dict[str, int] = {}

    @property
    def total(self) -> int:
        return sum(self.counts.values())

    def count(self, key: str, exc: BaseException) -> None:
        n = self.counts.get(key, 0) + 1
        self.counts[key] = n
        if n == 1 or math.log10(n).is_integer():
            self.log(f"dropped an invalid message on '{key}' ({n} so far): "
                     f"{type(exc).__name__}: {exc}")

    def wrap(self, key: str, callback: Callable[[Any], Any]) -> Callable[[Any], None]:
        """`callback` that drops and counts any message it raises on (Exception, not
        KeyboardInterrupt/SystemExit: a stop request still stops the node)."""
        def guarded(data: Any) -> None:
            try:
                callback(data)
            except Exception as exc:             # anything a foreign publisher can provoke
                self.count(key, exc)
        return guarded

    def values(self) -> dict[str, int]:
        """Diagnostics values: `invalid_<topic key>` for every topic that had one."""
        return {f"invalid_{k}": n for k, n in sorted(self.counts.items())}
