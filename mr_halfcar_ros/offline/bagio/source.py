"""What one MCAP file gives the :class:`~.bag.Bag`, whichever way it was read: the mcap
library's summary (:mod:`.mcap_index`, complete files) or this package's own record scan
(:mod:`.recover`, cut-off files)."""
from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple, Protocol

import numpy as np


@dataclass(frozen=True)
class ChannelInfo:
    id: int
    topic: str
    schema: str               # the schema's name, e.g. sensor_msgs/msg/JointState
    encoding: str             # message encoding, "cdr" for ROS 2


class Batch(NamedTuple):
    """Some messages of one topic, in file order: their data is
    ``buf[data_off[k]:data_off[k] + data_len[k]]``, logged at ``log_time[k]`` (ns)."""
    buf: np.ndarray           # uint8
    log_time: np.ndarray      # int64
    data_off: np.ndarray      # int64
    data_len: np.ndarray      # int64


class McapSource(Protocol):
    path: Path
    size: int                                     # bytes in the file
    channels: dict[int, ChannelInfo]

    def counts(self) -> dict[int, int]:
        """Messages per channel id."""
        ...

    def batches(self, cids: set[int]) -> Iterator[tuple[int, Batch | None]]:
        """Per chunk, in file order: (its compressed bytes, the messages on `cids` in it or
        None); chunks without such messages are not read."""
        ...

    def close(self) -> None: ...
