"""rclpy-side helpers shared by the nodes, the one-process graph and bag analysis.

- QoS profiles and message classes from the topic contract (msg_configs/topics.yaml).
- Stamps: builtin_interfaces/Time <-> integer nanoseconds.
- Codecs: the ONE place that maps message fields to the signals of `mr_halfcar_ros.signals`.
  A `TopicCodec` encodes a stamped vector of floats into the topic's serialized CDR message and
  decodes it back, from raw bytes (a raw subscription or a bag's raw data) or from a message
  object (rclpy or rosbags). The mapping comes from the contract: for Imu topics the description of
  each field starts with the signal name ("acc_body_f: ..."), for JointState vectors `names` are
  the signal names. Encoding patches a pre-serialized template (no Python message objects on the
  hot path); decoding reads fixed offsets after checking that the message has the template's
  layout, and falls back to a full deserialization otherwise (e.g. another frame_id).
- Diagnostics: period/latency statistics and DiagnosticStatus construction.
"""
from __future__ import annotations

import importlib
import math
import struct
from collections.abc import Iterable, Sequence
from functools import cache
from operator import attrgetter
from typing import Any

import numpy as np
import yaml
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message, serialize_message

from mr_halfcar_ros.contract import SENSOR_TOPICS, Contract, QosSpec, Topic, load_contract
from mr_halfcar_ros.signals import GroundTruth, SensorReadings

# ----------------------------------------------------------------------------- QoS, types, stamps

_RELIABILITY = {"reliable": ReliabilityPolicy.RELIABLE, "best_effort": ReliabilityPolicy.BEST_EFFORT}
_HISTORY = {"keep_last": HistoryPolicy.KEEP_LAST, "keep_all": HistoryPolicy.KEEP_ALL}
_DURABILITY = {"volatile": DurabilityPolicy.VOLATILE, "transient_local": DurabilityPolicy.TRANSIENT_LOCAL}


def qos_profile(spec: QosSpec, *, reliability: str | None = None, min_depth: int = 0) -> QoSProfile:
    """rclpy QoSProfile of a contract QoS spec; `reliability` overrides it ('reliable' or
    'best_effort'), `min_depth` raises the history depth (depth never affects matching)."""
    rel = reliability or spec.reliability
    if rel not in _RELIABILITY:
        raise ValueError(f"reliability must be one of {', '.join(_RELIABILITY)}, not {rel!r}")
    return QoSProfile(reliability=_RELIABILITY[rel], history=_HISTORY[spec.history],
                      depth=max(int(spec.depth), int(min_depth)),
                      durability=_DURABILITY[spec.durability])


@cache
def msg_class(type_name: str) -> type:
    """'sensor_msgs/msg/Imu' -> the rclpy message class."""
    try:
        pkg, kind, name = type_name.split("/")
    except ValueError:
        raise ValueError(f"message type must look like pkg/msg/Name, not {type_name!r}") from None
    return getattr(importlib.import_module(f"{pkg}.{kind}"), name)


def ns_to_time(ns: int):
    from builtin_interfaces.msg import Time
    sec, nsec = divmod(int(ns), 1_000_000_000)
    return Time(sec=sec, nanosec=nsec)


def time_to_ns(t: Any) -> int:
    """builtin_interfaces/Time (rclpy or rosbags) -> ns."""
    return int(t.sec) * 1_000_000_000 + int(t.nanosec)


def stamp_ns(msg: Any) -> int:
    return time_to_ns(msg.header.stamp)


def has_leading_stamp(type_name: str) -> bool:
    """True if the serialized message starts with a builtin_interfaces/Time (a std_msgs/Header
    or rosgraph_msgs/Clock), so that `stamp_from_cdr` applies."""
    fields = msg_class(type_name).get_fields_and_field_types()
    first = next(iter(fields.values()), "")
    return first in ("std_msgs/Header", "builtin_interfaces/Time")


def stamp_from_cdr(data: bytes) -> int:
    """The leading stamp (header.stamp or Clock.clock) of a serialized message, ns."""
    if data[1] == 1:                                   # CDR little endian
        sec, nsec = struct.unpack_from("<iI", data, 4)
    else:
        sec, nsec = struct.unpack_from(">iI", data, 4)
    return sec * 1_000_000_000 + nsec


def clock_cdr(ns: int) -> bytes:
    """Serialized rosgraph_msgs/Clock for `ns`."""
    sec, nsec = divmod(int(ns), 1_000_000_000)
    return _CLOCK_HEAD + struct.pack("<iI", sec, nsec)


_CLOCK_HEAD = b"\x00\x01\x00\x00"


# ----------------------------------------------------------------------------- the field mapping

def _imu_signals(topic: Topic) -> tuple[tuple[str, str], ...]:
    """(message field path, signal name) of an Imu topic, from the contract's field descriptions."""
    out = []
    for path, desc in topic.fields.items():
        if path == "other":
            continue
        signal = str(desc).split(":", 1)[0].strip()
        out.append((path, signal))
    return tuple(out)


def field_map(contract: Contract | None = None) -> dict[str, tuple[tuple[str, str], ...]]:
    """topic key -> ((field path, signal name), ...) for every sensor topic. Vector topics use
    'position[j]' paths with the contract's names."""
    contract = contract or load_contract()
    out = {}
    for key in SENSOR_TOPICS:
        t = contract[key]
        if t.names:
            out[key] = tuple((f"position[{j}]", n) for j, n in enumerate(t.names))
        else:
            out[key] = _imu_signals(t)
    signals = [s for pairs in out.values() for _, s in pairs]
    if sorted(signals) != sorted(SensorReadings.names()):
        raise ValueError(f"topics.yaml sensor fields {signals} do not cover SensorReadings "
                         f"{SensorReadings.names()} exactly once")
    return out


# ----------------------------------------------------------------------------- codecs

_SENTINEL0 = 1.234567890123e299


def _set_path(msg: Any, path: str, value: float) -> None:
    obj_path, attr = path.rsplit(".", 1)
    setattr(attrgetter(obj_path)(msg), attr, value)


def _cdr_data_spans(msg: Any) -> list[tuple[int, int]]:
    """(offset, size) of every data byte run of `msg` serialized as XCDR1 (after the 4-byte
    encapsulation header; alignment relative to its end). The rest of the buffer is padding,
    which rclpy's serializer leaves uninitialised."""
    spans: list[tuple[int, int]] = []
    pos = 4

    def align(n: int) -> None:
        nonlocal pos
        pos = 4 + ((pos - 4 + n - 1) // n) * n

    def prim(n: int, count: int = 1) -> None:
        nonlocal pos
        align(n)
        spans.append((pos, n * count))
        pos += n * count

    def string(value: str) -> None:
        nonlocal pos
        prim(4)
        n = len(value.encode()) + 1
        spans.append((pos, n))
        pos += n

    sizes = {"double": 8, "int64": 8, "uint64": 8, "float": 4, "int32": 4, "uint32": 4,
             "int16": 2, "uint16": 2, "int8": 1, "uint8": 1, "octet": 1, "boolean": 1, "char": 1}

    def walk(obj: Any) -> None:
        for name, typ in obj.get_fields_and_field_types().items():
            value = getattr(obj, name)
            if typ in sizes:
                prim(sizes[typ])
            elif typ == "string":
                string(value)
            elif typ.startswith("sequence<") and typ.endswith(">"):
                inner = typ[9:-1]
                prim(4)
                if inner in sizes:
                    if len(value):
                        prim(sizes[inner], len(value))
                elif inner == "string":
                    for v in value:
                        string(v)
                else:
                    for v in value:
                        walk(v)
            elif "[" in typ and typ.endswith("]") and typ.split("[")[0] in sizes:
                prim(sizes[typ.split("[")[0]], int(typ.split("[")[1][:-1]))
            else:
                walk(value)

    walk(msg)
    return spans


def _zero_padding(msg: Any, data: bytes) -> bytes:
    """`data` (= serialize_message(msg)) with its padding bytes set to zero, so that encoded
    messages are deterministic byte for byte (and templates compare equal across processes), and
    cut at the end of the data: serialize_message() may append slack that a normal publish does
    not send (and that rosbags' deserializer rejects)."""
    spans = _cdr_data_spans(msg)
    end = max(o + n for o, n in spans) if spans else 4
    if end > len(data):
        raise RuntimeError(f"CDR layout walk ended at {end}, message has {len(data)} bytes")
    data = data[:end]
    mask = bytearray(len(data))
    mask[:4] = b"\xff" * 4
    for o, n in spans:
        mask[o:o + n] = b"\xff" * n
    return bytes(b & m for b, m in zip(data, mask))


class TopicCodec:
    """Stamped float vector <-> serialized message of one contract topic (Imu or JointState).

    `paths` are the message fields carried, in order; `names` the signal names. For a
    JointState vector the paths are position[0..n-1] and the message's `name` is `names`."""

    def __init__(self, topic: Topic, signals: Sequence[tuple[str, str]] | None = None) -> None:
        self.topic = topic
        self.cls = msg_class(topic.type)
        self.vector = topic.type == "sensor_msgs/msg/JointState"
        if self.vector:
            if not topic.names:
                raise ValueError(f"{topic.key}: a JointState topic needs `names` in the contract")
            self.names = tuple(topic.names)
            self.paths = tuple(f"position[{j}]" for j in range(len(self.names)))
        else:
            pairs = tuple(signals) if signals is not None else _imu_signals(topic)
            self.paths = tuple(p for p, _ in pairs)
            self.names = tuple(s for _, s in pairs)
        self.n = len(self.names)
        self._getters = [attrgetter(p) for p in self.paths] if not self.vector else None
        tmpl = self._template_msg()
        sentinels = [_SENTINEL0 * (1.0 + 1e-3 * j) for j in range(self.n)]
        self._fill(tmpl, sentinels)
        probe = serialize_message(tmpl)
        offsets = []
        for s in sentinels:
            packed = struct.pack("<d", s)
            off = probe.find(packed)
            if off < 0 or probe.find(packed, off + 1) >= 0:
                raise RuntimeError(f"{topic.key}: cannot locate the field offsets in the CDR template")
            offsets.append(off)
        self._fill(tmpl, [0.0] * self.n)
        self.template = _zero_padding(tmpl, serialize_message(tmpl))
        if probe[:1] != b"\x00" or probe[1] != 1:
            raise RuntimeError("expected little-endian CDR from this rmw")
        self.offsets = tuple(offsets)
        self.contiguous = all(b - a == 8 for a, b in zip(offsets, offsets[1:]))
        self._fmt = struct.Struct("<" + "d" * self.n)
        # bytes [12, check_end) fix the layout: frame_id (and for JointState names + sizes)
        frame_len = struct.unpack_from("<I", self.template, 12)[0]
        self.check_end = offsets[0] if self.vector else 16 + frame_len
        self._check = self.template[12:self.check_end]
        self.size = len(self.template)

    def _template_msg(self) -> Any:
        msg = self.cls()
        msg.header.frame_id = self.topic.frame_id
        if self.vector:
            msg.name = list(self.names)
        else:
            msg.orientation_covariance[0] = -1.0             # no orientation (REP-145)
            if not any(p.startswith("angular_velocity") for p in self.paths):
                msg.angular_velocity_covariance[0] = -1.0     # accelerometer only
        return msg

    def _fill(self, msg: Any, values: Sequence[float]) -> None:
        if self.vector:
            msg.position = [float(v) for v in values]
        else:
            for p, v in zip(self.paths, values):
                _set_path(msg, p, float(v))

    # -- encoding
    def encode(self, stamp: int, values: Sequence[float] | np.ndarray) -> bytes:
        """Serialized message with header.stamp = `stamp` (ns) carrying `values`."""
        buf = bytearray(self.template)
        sec, nsec = divmod(stamp, 1_000_000_000)
        struct.pack_into("<iI", buf, 4, sec, nsec)
        if self.contiguous:
            if isinstance(values, np.ndarray):
                values = values.tolist()
            self._fmt.pack_into(buf, self.offsets[0], *values)
        else:
            for o, v in zip(self.offsets, values):
                struct.pack_into("<d", buf, o, v)
        return bytes(buf)

    def to_msg(self, stamp: int, values: Sequence[float]) -> Any:
        """The same as a message object (convenience, not on the hot path)."""
        return deserialize_message(self.encode(stamp, values), self.cls)

    # -- decoding
    def fast(self, data: bytes) -> bool:
        """True if `data` has the template's layout, so fixed offsets apply."""
        return (len(data) == self.size and data[1] == 1
                and data[12:self.check_end] == self._check)

    def decode(self, data: bytes) -> tuple[int, tuple[float, ...]]:
        """(stamp ns, values) of a serialized message."""
        if self.fast(data):
            sec, nsec = struct.unpack_from("<iI", data, 4)
            if self.contiguous:
                return sec * 1_000_000_000 + nsec, self._fmt.unpack_from(data, self.offsets[0])
            return sec * 1_000_000_000 + nsec, tuple(struct.unpack_from("<d", data, o)[0]
                                                     for o in self.offsets)
        return self.decode_msg(deserialize_message(bytes(data), self.cls))

    def decode_msg(self, msg: Any) -> tuple[int, tuple[float, ...]]:
        """(stamp ns, values) of a message object (rclpy or rosbags). JointState entries are
        matched by name; a missing name is an error."""
        stamp = stamp_ns(msg)
        if self.vector:
            names = list(msg.name)
            pos = list(msg.position)
            if names == list(self.names) and len(pos) == self.n:
                return stamp, tuple(float(v) for v in pos)
            index = {n: j for j, n in enumerate(names)}
            missing = [n for n in self.names if n not in index]
            if missing or len(pos) != len(names):
                raise ValueError(f"{self.topic.name}: message lacks {missing or 'positions'}; "
                                 f"expected names {list(self.names)}")
            return stamp, tuple(float(pos[index[n]]) for n in self.names)
        return stamp, tuple(float(g(msg)) for g in self._getters)


class SensorCodec:
    """The five sensor topics <-> one SensorReadings row (field order of SensorReadings)."""

    def __init__(self, contract: Contract | None = None) -> None:
        contract = contract or load_contract()
        fmap = field_map(contract)
        self.keys = tuple(SENSOR_TOPICS)
        self.codecs = {k: TopicCodec(contract[k], fmap[k]) for k in self.keys}
        order = SensorReadings.names()
        self.index = {k: tuple(order.index(s) for _, s in fmap[k]) for k in self.keys}

    def encode(self, stamp: int, row: Sequence[float]) -> dict[str, bytes]:
        """SensorReadings row -> serialized message per topic key."""
        return {k: self.codecs[k].encode(stamp, [row[i] for i in self.index[k]]) for k in self.keys}

    def decode_into(self, key: str, data: bytes, row: np.ndarray) -> int:
        """Decode topic `key`'s message into `row` (a SensorReadings row); returns the stamp."""
        stamp, values = self.codecs[key].decode(data)
        for i, v in zip(self.index[key], values):
            row[i] = v
        return stamp


@cache
def codec(key: str) -> TopicCodec:
    """The codec of a JointState vector topic of the contract (truth, current_cmd, ...), or of a
    sensor topic."""
    contract = load_contract()
    if key in SENSOR_TOPICS:
        return TopicCodec(contract[key], field_map(contract)[key])
    return TopicCodec(contract[key])


def check_contract(contract: Contract | None = None) -> None:
    """The contract's vectors match the signal dataclasses (raises ValueError)."""
    contract = contract or load_contract()
    if tuple(contract["truth"].names) != GroundTruth.names():
        raise ValueError("topics.yaml truth names differ from signals.GroundTruth field order")
    field_map(contract)


def readings_from_row(row: np.ndarray) -> SensorReadings:
    return SensorReadings.from_matrix(np.asarray(row, dtype=float)[None, :])


def truth_from_row(row: Sequence[float]) -> GroundTruth:
    return GroundTruth.from_matrix(np.asarray(row, dtype=float)[None, :])


# ----------------------------------------------------------------------------- diagnostics

class Stats:
    """Samples of one quantity (e.g. a period or a latency, ns) over a diagnostics window."""

    def __init__(self, capacity: int = 8192) -> None:
        self.buf = np.empty(capacity)
        self.n = 0

    def add(self, value: float) -> None:
        if self.n < self.buf.size:
            self.buf[self.n] = value
            self.n += 1
        else:                                   # keep a uniform-ish sample once full
            self.buf[self.n % self.buf.size] = value
            self.n += 1

    def values(self) -> np.ndarray:
        return self.buf[:min(self.n, self.buf.size)]

    def pct(self, q: float) -> float:
        v = self.values()
        return float(np.percentile(v, q)) if v.size else math.nan

    def reset(self) -> None:
        self.n = 0


class PeriodStats:
    """Event times (ns) -> achieved rate and period jitter (|period - nominal|) over a window."""

    def __init__(self, nominal_s: float) -> None:
        self.nominal_ns = nominal_s * 1e9
        self.periods = Stats()
        self.last: int | None = None
        self.count = 0
        self.window_start: int | None = None

    def tick(self, t_ns: int) -> None:
        if self.last is not None:
            self.periods.add(t_ns - self.last)
        if self.window_start is None:
            self.window_start = t_ns
        self.last = t_ns
        self.count += 1

    def summary(self, now_ns: int) -> dict[str, float]:
        p = self.periods.values()
        span = (now_ns - self.window_start) if self.window_start is not None else 0
        rate = self.count / (span * 1e-9) if span > 0 else 0.0
        jitter = np.abs(p - self.nominal_ns) if p.size else p
        out = {"rate_hz": rate,
               "period_p50_ms": float(np.percentile(p, 50)) * 1e-6 if p.size else math.nan,
               "period_p99_ms": float(np.percentile(p, 99)) * 1e-6 if p.size else math.nan,
               "period_max_ms": float(p.max()) * 1e-6 if p.size else math.nan,
               "jitter_p99_ms": float(np.percentile(jitter, 99)) * 1e-6 if p.size else math.nan}
        self.periods.reset()
        self.count = 0
        self.window_start = now_ns
        return out


def latency_summary(stats: Stats, prefix: str) -> dict[str, float]:
    v = stats.values()
    out = {f"{prefix}_p50_ms": float(np.percentile(v, 50)) * 1e-6 if v.size else math.nan,
           f"{prefix}_p99_ms": float(np.percentile(v, 99)) * 1e-6 if v.size else math.nan,
           f"{prefix}_max_ms": float(v.max()) * 1e-6 if v.size else math.nan}
    stats.reset()
    return out


def diagnostic_array(stamp_ns_: int, name: str, hardware_id: str, level: int, message: str,
                     values: dict[str, Any]):
    """A DiagnosticArray with one DiagnosticStatus (level 0 OK, 1 WARN, 2 ERROR)."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    arr = DiagnosticArray()
    arr.header.stamp = ns_to_time(stamp_ns_)
    st = DiagnosticStatus(level=bytes([level]), name=name, message=message, hardware_id=hardware_id)
    st.values = [KeyValue(key=k, value=_fmt_value(v)) for k, v in values.items()]
    arr.status = [st]
    return arr


def _fmt_value(v: Any) -> str:
    if isinstance(v, float):
        return "nan" if math.isnan(v) else f"{v:.6g}"
    return str(v)


# ----------------------------------------------------------------------------- process control

class StopFlag:
    """Set by SIGINT / SIGTERM (see install_stop_handlers)."""

    def __init__(self) -> None:
        self.signum: int | None = None
        self.previous: dict = {}

    def __bool__(self) -> bool:
        return self.signum is not None

    def restore(self) -> None:
        """Put the previous signal handlers back."""
        import signal
        for s, h in self.previous.items():
            signal.signal(s, h)
        self.previous = {}


def install_stop_handlers() -> StopFlag:
    """SIGINT and SIGTERM only set a flag that the spin loop checks. Use with
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO): rclpy's own handler chains to
    Python's KeyboardInterrupt, which can be raised inside a callback that the EventsExecutor
    runs from C++ and then aborts the process (measured here) instead of closing a bag cleanly.
    A second signal interrupts for good."""
    import signal

    flag = StopFlag()

    def handler(signum, frame):
        if flag.signum is not None:
            signal.signal(signum, signal.SIG_DFL)
            raise KeyboardInterrupt
        flag.signum = signum

    for s in (signal.SIGINT, signal.SIGTERM):
        flag.previous[s] = signal.signal(s, handler)
    return flag


def isolation_defaults(env=None, *, private_domain: bool = False) -> dict[str, str]:
    """Keep discovery on this machine unless the user chose otherwise: ROS_AUTOMATIC_DISCOVERY_RANGE
    defaults to LOCALHOST (Jazzy's own default is SUBNET) and, with `private_domain` (a
    one-process graph that nothing else needs to find), ROS_DOMAIN_ID to one of 82..101 from the
    PID. Values already set are kept. Returns what is in effect. LOCALHOST alone does not isolate
    two graphs on one machine (ROS_PLATFORM.md): that is what the domain id is for."""
    import os
    env = os.environ if env is None else env
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    if private_domain:
        env.setdefault("ROS_DOMAIN_ID", str(101 - os.getpid() % 20))
    return {k: env.get(k, "") for k in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE")}


def release_default_context(ctx) -> None:
    """End of a node main(): shut the default context down and drop it, so that another main()
    in the same process (tests, embedding) starts from a fresh one."""
    import rclpy.utilities
    if ctx.ok():
        ctx.shutdown()
    if rclpy.utilities.get_default_context() is ctx:
        rclpy.utilities.get_default_context(shutting_down=True)


def init_process(args) -> StopFlag:
    """rclpy.init for a node process (discovery on this machine unless the user set
    ROS_AUTOMATIC_DISCOVERY_RANGE), with flag-based SIGINT/SIGTERM handling."""
    isolation_defaults()
    import rclpy
    from rclpy.signals import SignalHandlerOptions
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    return install_stop_handlers()


def run_node(prog: str, argv, make_node, finished=lambda node: False, linger: float = 0.0,
             user_errors: tuple = (), destroy=None) -> int:
    """The body of a node executable's main(): init (flag-based SIGINT/SIGTERM), build the node,
    spin an EventsExecutor until a signal or `finished(node)`, spin `linger` s more (so the last
    messages reach late subscribers), destroy the node and release the context. Exit status 0;
    2 with one `prog: ...` line on stderr for a start-up error, a bad parameter or one of
    `user_errors`; `destroy(node)` (default node.destroy_node) may return a status of its own."""
    import gc
    import sys
    import time

    import rclpy
    import rclpy.exceptions
    import rclpy.executors
    args = sys.argv if argv is None else argv
    try:
        stop = init_process(args)
    except Exception as exc:         # RCLError: e.g. a --params-file that is not valid YAML
        print(f"{prog}: cannot start: {exc}", file=sys.stderr)
        return 2
    ctx = rclpy.get_default_context()
    node = None
    rc = 0
    try:
        node = make_node()
        # everything built so far (modules, compiled kernels, the node) lives until exit: keep it
        # out of the cyclic collector's scans, whose full passes over it took whole plant periods
        gc.freeze()
        from rclpy.experimental import EventsExecutor
        ex = EventsExecutor(context=ctx)
        ex.add_node(node)
        while ctx.ok() and not stop and not finished(node):
            ex.spin_once(timeout_sec=0.1)
        end = time.monotonic() + linger
        while ctx.ok() and time.monotonic() < end and not stop:
            ex.spin_once(timeout_sec=0.05)
    except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
        pass
    except (ValueError, rclpy.exceptions.ParameterException, *user_errors) as exc:
        print(f"{prog}: {exc}", file=sys.stderr)
        rc = 2
    finally:
        if node is not None:
            rc = (destroy(node) if destroy else node.destroy_node()) or rc
        release_default_context(ctx)
        stop.restore()
    return rc


# ----------------------------------------------------------------------------- parameters

# parameters of the package's nodes (a '/**' section of a --params-file reaches every node)
PLANT_PARAMETERS = ("frequencies", "phase", "dwell", "eval_window", "amplitude", "mode",
                    "command_timeout", "fallback", "failsafe_current", "wait_for_controller",
                    "sensor_qos", "max_catchup", "model_file")
RECORDER_PARAMETERS = ("bag", "storage", "stamp", "sensor_qos", "record_clock", "topics")


def unknown_overrides(node, known_elsewhere: Iterable[str] = ()) -> list[str]:
    """Parameters given to `node` (--params-file, -p, parameter_overrides) that it does not
    declare and no other node of the package knows: a typo, refused at start."""
    declared = set(node._parameters) | set(known_elsewhere)
    return sorted(n for n in node._parameter_overrides
                  if n not in declared and not n.startswith("qos_overrides."))


def refuse_unknown_overrides(node, known_elsewhere: Iterable[str] = ()) -> None:
    """ValueError naming the unknown parameters and the allowed ones."""
    bad = unknown_overrides(node, known_elsewhere)
    if bad:
        raise ValueError(f"unknown parameter(s) {', '.join(bad)} for node {node.get_name()}; "
                         f"allowed: {', '.join(sorted(node._parameters))}")


def parameters_yaml(node) -> str:
    """All of `node`'s parameters in --params-file form: {fqn: {ros__parameters: {...}}}."""
    values = {}
    for name, p in sorted(node.get_parameters_by_prefix("").items()):
        v = p.value
        if isinstance(v, (list, tuple)) or type(v).__name__ == "array":
            v = list(v)
        values[name] = v
    return yaml.safe_dump({node.get_fully_qualified_name(): {"ros__parameters": values}},
                          sort_keys=True)


def string_msg(text: str):
    from std_msgs.msg import String
    return String(data=text)


def float_list(values: Iterable[float]) -> list[float]:
    return [float(v) for v in values]
