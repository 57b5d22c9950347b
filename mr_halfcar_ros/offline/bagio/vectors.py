"""A stamped-named-vector topic (``sensor_msgs/msg/JointState``, see msg_configs/topics.yaml) as
arrays, and the accumulator that builds them batch by batch, in bulk where it can."""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .cdr import JointStateLayout
from .deserialize import deserialize_joint_state
from .errors import BagError


@dataclass
class VectorSeries:
    """One stamped-named-vector topic: ``values[k, j]`` is ``position[j]`` of message k,
    labelled ``names[j]``."""
    topic: str
    names: tuple[str, ...]
    log_time: np.ndarray          # int64 ns, the bag's receive time
    stamp: np.ndarray             # int64 ns, header.stamp
    values: np.ndarray            # float64 (n, len(names))
    n_fallback: int = 0           # messages the fast path handed to rosbags' deserializer
    path: str = "fast"            # "fast" (bulk numpy) or "slow" (rosbags, message by message)

    def __len__(self) -> int:
        return int(self.stamp.shape[0])

    def column(self, name: str) -> np.ndarray:
        try:
            return self.values[:, self.names.index(name)]
        except ValueError:
            raise KeyError(f"{self.topic}: no field {name!r}; "
                           f"has {', '.join(self.names)}") from None


def order_columns(topic: str, got: tuple[str, ...], want: Sequence[str] | None
                  ) -> np.ndarray | None:
    """Column permutation taking `got` to `want` (None: keep)."""
    if want is None or tuple(want) == got:
        return None
    if sorted(got) != sorted(want):
        raise BagError(f"topic {topic}: JointState names {list(got)} do not match the contract's "
                       f"{list(want)}")
    return np.array([got.index(n) for n in want])


class VectorAccumulator:
    """Collects (log_time, stamp, values) of one topic from byte buffers, bulk where possible:
    the layout of the first message is the template; a message of another layout is decoded on
    its own by rosbags' deserializer (counted in ``n_fallback``). The template itself is checked
    once against rosbags' deserializer. The result is in log-time order, ties in arrival order."""

    def __init__(self, topic: str, names: Sequence[str] | None):
        self.topic = topic
        self.want = tuple(names) if names is not None else None
        self.layout: JointStateLayout | None = None
        self.layout_checked = False
        self.parts: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
        self.n_fallback = 0
        self.names: tuple[str, ...] | None = self.want

    def _single(self, raw: bytes) -> tuple[int, np.ndarray]:
        stamp, got, pos = deserialize_joint_state(raw)
        if len(pos) != len(got):
            raise BagError(f"topic {self.topic}: a message has {len(got)} names but "
                           f"{len(pos)} positions")
        perm = order_columns(self.topic, got, self.want)
        if self.names is None:
            self.names = got
        elif perm is None and got != self.names:
            perm = order_columns(self.topic, got, self.names)
        return stamp, pos if perm is None else pos[perm]

    def _template(self, first: bytes) -> JointStateLayout | None:
        layout = JointStateLayout.parse(first)
        if layout is None or len(layout.names) != layout.pos_count:
            return None
        order_columns(self.topic, layout.names, self.want)              # fail early
        stamp, vals = self._single(first)                                # the template, checked
        s2, v2, ok = layout.decode(np.frombuffer(first, np.uint8), np.array([0]))
        perm = order_columns(self.topic, layout.names, self.names)
        v2 = v2 if perm is None else v2[:, perm]
        if not (ok[0] and s2[0] == stamp and np.array_equal(v2[0], vals, equal_nan=True)):
            raise RuntimeError(f"bagio: bulk decoder disagrees with rosbags on {self.topic}")
        return layout

    def add(self, buf: np.ndarray, log_time: np.ndarray, data_off: np.ndarray, data_len: np.ndarray
            ) -> None:
        n = data_off.shape[0]
        if n == 0:
            return
        if self.layout is None and not self.layout_checked:
            self.layout_checked = True
            self.layout = self._template(bytes(buf[data_off[0]:data_off[0] + data_len[0]]))
        lay = self.layout
        if lay is not None and np.all(data_len == lay.length):      # the usual case: one layout
            s, v, ok = lay.decode(buf, data_off)
            if ok.all():
                perm = order_columns(self.topic, lay.names, self.names)
                self.parts.append((log_time, s, v if perm is None else v[:, perm]))
                return
        stamps = np.empty(n, dtype=np.int64)
        values = None
        good = np.zeros(n, dtype=bool)
        if lay is not None:
            same = np.flatnonzero(data_len == lay.length)
            if same.size:
                s, v, ok = lay.decode(buf, data_off[same])
                perm = order_columns(self.topic, lay.names, self.names)
                if perm is not None:
                    v = v[:, perm]
                idx = same[ok]
                stamps[idx] = s[ok]
                values = np.empty((n, v.shape[1]), dtype=np.float64)
                values[idx] = v[ok]
                good[idx] = True
        bad = np.flatnonzero(~good)
        for k in bad:
            st, vals = self._single(bytes(buf[data_off[k]:data_off[k] + data_len[k]]))
            if values is None:
                values = np.empty((n, len(vals)), dtype=np.float64)
            if vals.shape[0] != values.shape[1]:
                raise BagError(f"topic {self.topic}: messages carry different numbers of values")
            stamps[k], values[k] = st, vals
        self.n_fallback += int(bad.size)
        self.parts.append((log_time, stamps, values))

    def result(self) -> VectorSeries:
        if not self.parts:
            width = len(self.names) if self.names is not None else 0
            return VectorSeries(self.topic, self.names or (), np.empty(0, np.int64),
                                np.empty(0, np.int64), np.empty((0, width)), 0, "fast")
        log_time = np.concatenate([p[0] for p in self.parts])
        stamps = np.concatenate([p[1] for p in self.parts])
        values = np.concatenate([p[2] for p in self.parts])
        order = np.argsort(log_time, kind="stable")
        if np.any(order != np.arange(order.shape[0])):
            log_time, stamps, values = log_time[order], stamps[order], values[order]
        return VectorSeries(self.topic, tuple(self.names or ()), log_time, stamps, values,
                            self.n_fallback, "fast")
