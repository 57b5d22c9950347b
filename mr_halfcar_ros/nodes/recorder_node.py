"""Recorder node: the contract's topics into a rosbag2 bag with `rosbags` (MCAP by default, or
sqlite3), from raw serialized subscriptions: the CDR bytes are written as they arrive, never
deserialized and re-serialized. MCAP goes through nodes/bagwriter.py (the mcap library's
writer): every chunk carries the CRC of its records, which the analysis checks, and the topics'
Schema/Channel records precede the first chunk.

- Topics: every contract topic except /clock (`record_clock: true` adds it; the header stamps
  already carry the sample time) and the recorder's own progress report. /halfcar/run_params
  (latched std_msgs/String, both nodes' full parameter sets in --params-file YAML, republished
  on every change) is recorded like the others, and the latest set per node goes into the
  bag's metadata as custom data `mr_halfcar.run_params` when the bag is closed.
- Bag timestamps (`stamp`): 'header' (default): a message's header stamp (Clock: its time), i.e.
  the sample time, so a lockstep bag is on sim time and deterministic; headerless messages
  (run_params) get the latest header stamp written so far. 'receive': the recorder's clock at
  reception (rosbag2's convention).
- QoS: each subscription uses the contract's reliability/durability with a deep queue (1000);
  `sensor_qos: best_effort` (default) matches both a realtime (best-effort) and a lockstep
  (reliable) plant; 'reliable' makes the recording lossless against a lockstep plant as long
  as the recorder stays within the plant writers' 1000-sample history (a recorder process
  starved of CPU for longer loses the oldest, counted below; docs/ros_graph.md, QoS). A
  lockstep plant keeps it within that history: it paces itself on the recorder's report on
  /halfcar/recorder_progress (nodes/recorder_progress.py: the latest sample whose truth and
  sensor messages, as the sync counts them, are all taken; at the first, then every 100
  per-sample messages, and what is left unreported within 10 ms of the messages' pause;
  header.frame_id is this node's fully qualified name and a token, so that a plant paces on
  the slowest of several),
  `recorder_lead` samples at most ahead of it, and ends its program once the recorder has its
  last sample.
- Refuses to write into an existing path. Closes the bag (metadata.yaml, MCAP summary) on
  Ctrl-C / SIGTERM and at normal shutdown.
- Crash safety: each MCAP chunk (1 MiB) is handed to the OS as soon as it is complete (no
  user-space buffer; a 1 s flush timer serves other storage), so after a SIGKILL (or a power
  cut, minus what the OS had not written) every complete chunk is on disk; the bag then has no
  metadata.yaml and `mr-halfcar-analyze --recover` reads its complete chunks (the open chunk is
  lost).
- Loss (nodes/loss.py): per topic, received against expected (the publishers' counts on
  /diagnostics, the per-sample topics against each other), reported on /diagnostics every
  second (WARN while anything is lost), in the metadata (`mr_halfcar.recorder`: `loss`) and at
  close; mr-halfcar-analyze lists it. metadata.yaml names the ROS distribution (`jazzy`).
- Write errors (unwritable path, full disk): a clear error and exit status 3; nothing more is
  written, the MCAP file is cut after its last complete record, and the bag directory is
  renamed to `<bag>.incomplete` without metadata.yaml, so it never looks like a complete bag.
  The error says how many messages it holds (those of its complete chunks: what
  `mr-halfcar-analyze --recover` reads) and how many of those received were not written.
"""
from __future__ import annotations

import secrets
import sys
from datetime import datetime
from pathlib import Path

import yaml
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.serialization import deserialize_message

from mr_halfcar_ros.contract import SENSOR_TOPICS, QosSpec, load_contract
from mr_halfcar_ros.nodes import declarations, parameters, process
from mr_halfcar_ros.nodes.bagmeta import name_distribution
from mr_halfcar_ros.nodes.codec import has_leading_stamp, stamp_from_cdr
from mr_halfcar_ros.nodes.diagnostics import diagnostic_array
from mr_halfcar_ros.nodes.endpoints import msg_class, publisher, subscription
from mr_halfcar_ros.nodes.guard import InvalidInput
from mr_halfcar_ros.nodes.loss import LossAccount
from mr_halfcar_ros.nodes.recorder_progress import FLUSH_S, ProgressReport, encode_report

NODE_NAME = "recorder"


class RecorderError(RuntimeError):
    """The bag cannot be written (e.g. its path exists already)."""


class RecorderWriteError(RecorderError):
    """Writing the bag failed mid-run (e.g. the disk is full); the bag was set aside."""


def _rosbags_qos(spec: QosSpec, reliability: str | None = None):
    from rosbags.interfaces import (
        Qos,
        QosDurability,
        QosHistory,
        QosLiveliness,
        QosReliability,
        QosTime,
    )
    zero = QosTime(0, 0)
    rel = reliability or spec.reliability
    return Qos(QosHistory.KEEP_LAST if spec.history == "keep_last" else QosHistory.KEEP_ALL,
               int(spec.depth),
               QosReliability.RELIABLE if rel == "reliable" else QosReliability.BEST_EFFORT,
               QosDurability.TRANSIENT_LOCAL if spec.durability == "transient_local"
               else QosDurability.VOLATILE,
               zero, zero, QosLiveliness.AUTOMATIC, zero, False)


def default_bag_path() -> str:
    return datetime.now().strftime("halfcar_%Y%m%d_%H%M%S")


class RecorderNode(Node):
    def __init__(self, *, context=None, parameter_overrides=None, cli_args=None,
                 node_name: str = NODE_NAME) -> None:
        super().__init__(node_name, context=context, parameter_overrides=parameter_overrides,
                         cli_args=cli_args)
        contract = load_contract()
        try:
            # the names of the package's other nodes are accepted (a shared `/**` section of a
            # --params-file), and `<law>.<name>` (a `module:Class` law's own, controller-side);
            # anything else is a typo: refused at start, one line, exit 2
            dotted = [n for n in self._parameter_overrides if "." in n]
            parameters.declare(self, declarations.RECORDER_TABLE, known_elsewhere=(
                *declarations.known_to_others("recorder"), *dotted))
        except ValueError as exc:          # e.g. storage = 'zip': the recorder's own error
            raise RecorderError(str(exc)) from None
        g = lambda n: self.get_parameter(n).value
        storage, stamp, sensor_qos = g("storage"), g("stamp"), g("sensor_qos")
        keys = [k for k in g("topics") if k]
        if not keys:
            keys = [k for k, t in contract.topics.items() if t.publisher != "recorder"
                    and (k != "clock" or g("record_clock"))]
        elif g("record_clock") and "clock" not in keys:
            keys.append("clock")
        unknown = [k for k in keys if k not in contract.topics]
        if unknown:
            raise RecorderError(f"unknown topic key(s) {unknown}; known: "
                                f"{', '.join(contract.topics)}")
        self.path = Path(g("bag") or default_bag_path())
        if self.path.exists():
            raise RecorderError(f"bag {self.path} exists already; refusing to overwrite it "
                                f"(choose another path or remove it)")
        from rosbags.rosbag2 import StoragePlugin
        from rosbags.typesys import Stores, get_typestore

        from mr_halfcar_ros.nodes.bagwriter import BagWriter
        self.typestore = get_typestore(Stores.ROS2_JAZZY)
        plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
        self.writer = BagWriter(self.path, version=9, storage_plugin=plugin)
        self.failed: str | None = None
        try:
            self.writer.open()
        except OSError as exc:
            created = self.path.exists()
            if created:
                self._set_aside()
            aside = f" (set aside as {self.incomplete_path})" if created else ""
            raise RecorderError(f"cannot create bag {self.path}: {exc.strerror or exc}"
                                f"{aside}") from None
        # the timers on the wall's steady clock: with use_sim_time (the lockstep launch) a
        # timer on the node's clock follows /clock, which stops with the program, so the
        # last report never came and the plant waited its recorder_timeout at the end
        self.wall = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(1.0, self._flush, clock=self.wall)
        self.header_stamps = stamp == "header"
        self.last_stamp = 0
        self.counts: dict[str, int] = {}
        self.run_params: dict[str, dict] = {}
        self.custom: dict[str, str] = {}
        self.closed = False
        self.duplicates = 0
        self.keys = keys
        self.loss = LossAccount(self.counts, self.get_namespace())
        self.pub_diag = publisher(self, "diagnostics")
        self.create_timer(1.0, self.publish_diagnostics, clock=self.wall)
        # a message without a readable stamp (short, not CDR) is dropped and counted per topic
        self.invalid_input = InvalidInput(self.get_logger().warning)
        self.subs: dict = {}                 # key -> its subscription
        self.progress = ProgressReport(keys, self._report_progress,
                                       lambda: sum(self.counts.values()))
        for key in keys:
            t = contract[key]
            rel = "reliable" if (key in SENSOR_TOPICS and sensor_qos == "reliable") else None
            conn = self.writer.add_connection(t.name, t.type, typestore=self.typestore,
                                              offered_qos_profiles=[_rosbags_qos(t.qos)])
            self.counts[key] = 0
            latched = t.qos.durability == "transient_local"
            self.subs[key] = subscription(
                self, key, self._callback(key, conn, has_leading_stamp(t.type), latched),
                reliability=rel, min_depth=1000)
        # after the subscriptions: a plant that sees the report sees readers there too; the
        # last messages of a program (fewer than a report's worth) are reported within 2 FLUSH_S
        self.pub_progress = None
        # its name in the reports: the node's, and a token of its own (two recorders may
        # share a node name; a plant paces on each)
        self.report_name = f"{self.get_fully_qualified_name()}#{secrets.token_hex(4)}"
        if self.progress.keys:
            self.pub_progress = publisher(self, "recorder_progress")
            self.create_timer(FLUSH_S, self.progress.tick, clock=self.wall)
        self.get_logger().info(f"recording {len(keys)} topics to {self.path} ({storage})")

    def _callback(self, key: str, conn, leading_stamp: bool, latched: bool):
        """The raw-message callback of topic `key`: the message written to `conn` on its
        stamp. It guards itself as `InvalidInput.wrap` would (a message it raises on is dropped
        and counted), without a wrapper's call per message."""
        write = self.writer.message_writer(conn)
        counts = self.counts
        header = self.header_stamps
        is_params = key == "run_params"
        is_diag = key == "diagnostics"
        progress = self.progress.taken if key in self.progress.keys else None
        seen: set[bytes] = set()

        def cb(data: bytes) -> None:
            if self.closed:
                return
            try:
                if latched:
                    # a transient-local sample can arrive twice (historical + live delivery
                    # when a match completes while it is being published, seen here under
                    # load): keep one
                    if data in seen:
                        self.duplicates += 1
                        return
                    seen.add(data)
                if header:
                    if leading_stamp:
                        t = stamp_from_cdr(data)
                        if t > self.last_stamp:
                            self.last_stamp = t
                    else:
                        t = self.last_stamp
                else:
                    t = self.get_clock().now().nanoseconds
                try:
                    write(t, data)
                except OSError as exc:
                    self._write_failed(exc)
                    return
                counts[key] += 1
                if progress is not None:
                    progress(key, t if header else stamp_from_cdr(data), data)
                elif is_params:
                    self._remember_params(data)
                elif is_diag:
                    self._count_reported(data)
            except Exception as exc:             # anything a foreign publisher can provoke
                self.invalid_input.count(key, exc)
        return cb

    def _report_progress(self, stamp: int, written: int) -> None:
        self.pub_progress.publish(encode_report(stamp, written, self.report_name))

    def _count_reported(self, data: bytes) -> None:
        try:
            self.loss.on_diagnostics(deserialize_message(
                data, msg_class("diagnostic_msgs/msg/DiagnosticArray")))
        except Exception:                      # a foreign publisher's junk: not a count
            pass

    def publish_diagnostics(self) -> None:
        if self.closed:
            return
        level, msg, values = self.loss.status()
        # stamped on the bag's time line (the latest sample stamp written, like run_params):
        # recorded, it must not move the header-stamp clock to the wall's
        stamp = self.last_stamp if self.header_stamps else self.get_clock().now().nanoseconds
        self.pub_diag.publish(diagnostic_array(
            stamp, f"{self.get_name()}: bag recorder",
            "mr_halfcar_recorder", level, msg,
            {"node": self.get_fully_qualified_name(), "bag": str(self.path), **values,
             "run_params_of": " ".join(sorted(self.run_params)),   # nodes whose it holds
             # the writers each reader has matched, as the reader sees it (a writer can see
             # a reader before the reader sees it, and gives a volatile reader nothing it
             # published before that)
             "matched_publishers": " ".join(f"{k}:{s.get_publisher_count()}"
                                            for k, s in self.subs.items()),
             **self.invalid_input.values()}))

    def _remember_params(self, data: bytes) -> None:
        try:
            text = deserialize_message(data, msg_class("std_msgs/msg/String")).data
            doc = yaml.safe_load(text)
            if isinstance(doc, dict):
                self.run_params.update(doc)
        except Exception as exc:               # a foreign publisher's junk must not stop recording
            self.get_logger().warning(f"unreadable run_params message: {exc}")

    def set_custom_data(self, key: str, value: str) -> None:
        """Extra metadata stored in the bag at close (e.g. the one-process graph's run plan)."""
        self.custom[key] = value

    @property
    def incomplete_path(self) -> Path:
        return self.path.with_name(self.path.name + ".incomplete")

    def _flush(self) -> None:
        """Hand what the storage has buffered to the OS (completed MCAP chunks survive a kill)."""
        bio = getattr(getattr(self.writer, "storage", None), "bio", None)
        if bio is not None and not self.closed:
            try:
                bio.flush()
            except OSError as exc:
                self._write_failed(exc)

    def _write_failed(self, exc: OSError) -> None:
        if self.failed is None:
            self.failed = f"writing bag {self.path} failed: {exc.strerror or exc}"
            self.get_logger().error(self.failed + "; recording stopped")
        self.closed = True

    def _keep_what_is_complete(self) -> str:
        """After a write error: write nothing more (the disk is full, or the file is bad), cut
        the MCAP file after its last complete record and say what it holds, as
        ``mr-halfcar-analyze --recover`` will read it."""
        received = sum(self.counts.values())
        storage = getattr(self.writer, "storage", None)
        cut = getattr(storage, "cut_to_complete", None)
        try:
            self.writer.abort()
        except Exception:                                     # noqa: BLE001
            pass
        if cut is None:                                       # sqlite3: what is there stays
            return (f"{received} messages were received; what was written is in "
                    f"{self.incomplete_path} (no metadata.yaml)")
        from mr_halfcar_ros.offline.bagio import BagError
        from mr_halfcar_ros.offline.bagio.recover import ScannedMcap
        try:
            cut()
        except (BagError, OSError):     # too short to be cut, or cannot be: read as it is
            pass
        try:
            sc = ScannedMcap(storage.path)
            try:
                kept = sc.recoverable().messages
            finally:
                sc.close()
        except (BagError, OSError):     # not even a header was written
            kept = 0
        lost = received - kept
        return (f"the {kept} messages of its complete chunks are in {self.incomplete_path} (no "
                f"metadata.yaml: read it with mr-halfcar-analyze --recover); the last {lost} "
                f"of the {received} received were not written")

    def _set_aside(self) -> None:
        """No metadata.yaml (it would mark the bag complete); rename the directory."""
        try:
            (self.path / "metadata.yaml").unlink(missing_ok=True)
            self.path.rename(self.incomplete_path)
        except OSError as exc:
            self.get_logger().error(f"cannot set {self.path} aside: {exc}")

    def close(self) -> None:
        """Write the bag's metadata and close it (idempotent). After a write error the bag is
        set aside as <bag>.incomplete and RecorderWriteError says so."""
        if self.failed is not None:
            if not getattr(self, "_aside", False):
                self._aside = True
                self.failed += "; " + self._keep_what_is_complete()
                self._set_aside()
            raise RecorderWriteError(self.failed)
        if self.closed:
            return
        self.closed = True
        w = self.writer
        w.set_custom_data("mr_halfcar.run_params", yaml.safe_dump(self.run_params, sort_keys=True))
        w.set_custom_data("mr_halfcar.recorder", yaml.safe_dump(
            {"stamp": "header" if self.header_stamps else "receive", "counts": dict(self.counts),
             "latched_duplicates_dropped": self.duplicates, "loss": self.loss.report()},
            sort_keys=True))
        for k, v in self.custom.items():
            w.set_custom_data(k, v)
        try:
            w.close()
        except OSError as exc:
            self.closed = False
            self._write_failed(exc)
            self.close()
        name_distribution(self.path)
        level, msg, _ = self.loss.status(settled=True)
        text = f"bag closed: {self.path} ({sum(self.counts.values())} messages)"
        if level:
            self.get_logger().warning(f"{text}; {msg}")
        else:
            self.get_logger().info(f"{text}, nothing lost")

    def destroy_node(self):
        try:
            self.close()
        finally:
            super().destroy_node()


def main(argv=None) -> int:
    """Exit status: 0 bag closed, 2 cannot start (bad parameters, the bag exists or cannot be
    created), 3 writing failed mid-run (the bag was set aside as <bag>.incomplete)."""
    def close(node: RecorderNode) -> int:
        try:
            node.destroy_node()
        except RecorderWriteError as exc:
            print(f"mr-halfcar-recorder: {exc}", file=sys.stderr)
            return 3
        return 0
    return process.run_node("mr-halfcar-recorder", argv, RecorderNode,
                           finished=lambda n: n.failed is not None, user_errors=(RecorderError,),
                           destroy=close)


if __name__ == "__main__":
    sys.exit(main())
