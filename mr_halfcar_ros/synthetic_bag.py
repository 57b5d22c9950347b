"""Synthetic recordings in exactly the topic contract's layout (msg_configs/topics.yaml), for the
bag-analysis tests and benchmarks: real ``sensor_msgs/msg/JointState`` (and DiagnosticArray)
messages serialized by rosbags, written as a rosbag2 bag (MCAP by default), with truth signals
whose transmissibilities have a closed form.

Each segment k runs from ``t0 + k * (dwell + gap)``; the plant-rate truth samples are stamped
``start + j / rate`` for ``j = 0 .. dwell * rate - 1``. The road at the front wheel is
``v_rf = A sin(w t)``, ``a_rf = A w cos(w t)`` (t from the segment start) and the body signals
are fixed multiples of it: ``v_s = g_vs v_rf``, ``w_s = g_ws v_rf``, ``a_s = g_as a_rf``,
``eps_s = g_es a_rf``, so that T_vs = |g_vs| etc. over any window (exactly, for powers-of-two
gains such as 0.5, since scaling by them is exact in floating point).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Mapping, Sequence

import numpy as np
import yaml

from .contract import load_contract
from .signals import GroundTruth

DEFAULT_GAINS = {"v_s": 0.5, "w_s": 0.25, "a_s": 0.75, "eps_s": 0.125}


@dataclass
class SyntheticSegment:
    frequency_hz: float
    antiphase: bool = False
    gains: Mapping[str, float] = field(default_factory=lambda: dict(DEFAULT_GAINS))


def truth_matrix(seg: SyntheticSegment, n: int, rate_hz: float, amplitude: float) -> np.ndarray:
    """(n, 24) truth values in GroundTruth order for one segment."""
    names = GroundTruth.names()
    t = np.arange(n) / rate_hz
    w = 2.0 * math.pi * seg.frequency_hz
    v_rf = amplitude * np.sin(w * t)
    a_rf = amplitude * w * np.cos(w * t)
    m = np.zeros((n, len(names)))
    col = {name: j for j, name in enumerate(names)}
    m[:, col["v_rf"]] = v_rf
    m[:, col["a_rf"]] = a_rf
    m[:, col["z_rf"]] = amplitude / w * (1.0 - np.cos(w * t))
    g = {**DEFAULT_GAINS, **seg.gains}
    m[:, col["v_s"]] = g["v_s"] * v_rf
    m[:, col["w_s"]] = g["w_s"] * v_rf
    m[:, col["a_s"]] = g["a_s"] * a_rf
    m[:, col["eps_s"]] = g["eps_s"] * a_rf
    m[:, col["z_s"]] = 1e-3 * np.sin(w * t + 0.3)
    m[:, col["i_f"]] = 0.5
    m[:, col["i_r"]] = 0.25
    m[:, col["F_f"]] = -100.0 * v_rf
    return m


def write_synthetic_run(path: str | Path, segments: Sequence[SyntheticSegment], *,
                        dwell: float = 2.0, eval_s: float = 1.0, rate_hz: float = 1000.0,
                        amplitude: float = 0.3, t0_ns: int = 1_000_000_000, gap_s: float = 0.0,
                        controller: Mapping | None = None, plant: Mapping | None = None,
                        controller_changes: Mapping[int, Mapping] | None = None,
                        run_params_topic: bool = True, current_cmd: bool = True,
                        current_cmd_fn: Callable[[int, int], Sequence[float]] | None = None,
                        omit: Sequence[str] = (),
                        diagnostics: Sequence[tuple[float, Sequence[tuple[str, int, str, Mapping]]]]
                        | None = None,
                        extra_topics: Sequence[str] = (), storage: str = "mcap",
                        compression: str | None = None,
                        drop: Callable[[int, int], bool] | None = None,
                        segment_override: Callable[[int, list[float]], list[float]] | None = None,
                        ) -> Path:
    """Write a synthetic run to the rosbag2 directory `path` (must not exist).

    Run parameters as the nodes publish them on the run_params topic (std_msgs/String, YAML in
    --params-file form, recorded with the latest sample stamp): `controller` (ControllerParams
    entries; default ``{"algorithm": "skyhook"}``), `plant` (plant node parameters; default from
    the segments, lockstep), `controller_changes` {segment index: entries} republished at that
    segment's start. Like the recorder, the latest set per node also goes into the metadata's
    custom_data ``mr_halfcar.run_params``; `run_params_topic=False` leaves only that.
    `omit`: contract keys left out entirely ("truth", "segment", "run_params": then no custom
    data either). `current_cmd_fn(k, j)`: the command sent at truth sample j of segment k
    (default: the applied currents of the truth).
    `diagnostics`: (time s from t0, [(status name, level, message, {key: value})]) entries.
    `extra_topics`: contract keys of Imu sensor topics to add at the plant rate (for realistic
    interleaving). `drop(k, j)`: leave out truth sample j of segment k. `segment_override(k, vec)`
    may change the segment message's vector. `compression`: None, "message" or "file" (zstd)."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.rosbag2.enums import CompressionFormat, CompressionMode
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_JAZZY)
    JointState = ts.types["sensor_msgs/msg/JointState"]
    Header = ts.types["std_msgs/msg/Header"]
    Time = ts.types["builtin_interfaces/msg/Time"]
    contract = load_contract()
    truth_t, seg_t, cmd_t, diag_t = (contract[k] for k in ("truth", "segment", "current_cmd",
                                                           "diagnostics"))
    names = list(GroundTruth.names())
    empty = np.array([], dtype=np.float64)

    def stamp(ns: int):
        return Time(sec=int(ns // 1_000_000_000), nanosec=int(ns % 1_000_000_000))

    def joint_state(ns: int, labels: list[str], values, frame: str = "") -> bytes:
        msg = JointState(header=Header(stamp=stamp(ns), frame_id=frame), name=labels,
                         position=np.asarray(values, dtype=np.float64), velocity=empty, effort=empty)
        return bytes(ts.serialize_cdr(msg, JOINT_STATE))

    writer = Writer(Path(path), version=9,
                    storage_plugin=StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3)
    if compression:
        writer.set_compression(CompressionMode[compression.upper()], CompressionFormat.ZSTD)
    ctrl = {"algorithm": "skyhook", **dict(controller or {})}
    plant_p = {"frequencies": [float(s.frequency_hz) for s in segments],
               "phase": "anti" if segments and segments[0].antiphase else "in", "dwell": dwell,
               "eval_window": eval_s, "amplitude": amplitude, "mode": "lockstep",
               "model_file": "", **dict(plant or {})}
    latest = {"/plant": {"ros__parameters": plant_p}, "/controller": {"ros__parameters": ctrl}}
    with writer:
        c_truth = (writer.add_connection(truth_t.name, truth_t.type, typestore=ts)
                   if "truth" not in omit else None)
        c_seg = (writer.add_connection(seg_t.name, seg_t.type, typestore=ts)
                 if "segment" not in omit else None)
        c_cmd = writer.add_connection(cmd_t.name, cmd_t.type, typestore=ts) if current_cmd else None
        c_diag = writer.add_connection(diag_t.name, diag_t.type, typestore=ts) if diagnostics else None
        String = ts.types["std_msgs/msg/String"]
        c_par = None
        if run_params_topic and "run_params" not in omit:
            par_t = contract["run_params"]
            c_par = writer.add_connection(par_t.name, par_t.type, typestore=ts)
            for node in ("/plant", "/controller"):
                writer.write(c_par, 0, bytes(ts.serialize_cdr(String(data=yaml.safe_dump(
                    {node: latest[node]})), par_t.type)))
        extra = [(writer.add_connection(contract[k].name, contract[k].type, typestore=ts),
                  contract[k]) for k in extra_topics]
        Imu = ts.types["sensor_msgs/msg/Imu"]
        Quat = ts.types["geometry_msgs/msg/Quaternion"]
        Vec = ts.types["geometry_msgs/msg/Vector3"]
        cov = np.zeros(9)
        dt_ns = round(1e9 / rate_hz)
        n = int(round(dwell * rate_hz))
        pending_diag = sorted(diagnostics or [], key=lambda d: d[0])
        di = 0
        for k, seg in enumerate(segments):
            start = t0_ns + round(k * (dwell + gap_s) * 1e9)
            vec = [float(k), float(seg.frequency_hz), 1.0 if seg.antiphase else 0.0,
                   float(amplitude), float(dwell), float(eval_s)]
            if segment_override is not None:
                vec = segment_override(k, vec)
            if c_seg is not None:
                writer.write(c_seg, start, joint_state(start, list(seg_t.names), vec))
            if controller_changes and k in controller_changes:
                ctrl = {**ctrl, **dict(controller_changes[k])}
                latest["/controller"] = {"ros__parameters": ctrl}
                if c_par is not None:
                    writer.write(c_par, start, bytes(ts.serialize_cdr(String(data=yaml.safe_dump(
                        {"/controller": latest["/controller"]})), "std_msgs/msg/String")))
            m = truth_matrix(seg, n, rate_hz, amplitude)
            for j in range(n):
                t_ns = start + j * dt_ns
                while di < len(pending_diag) and t0_ns + round(pending_diag[di][0] * 1e9) <= t_ns:
                    writer.write(c_diag, t_ns, _diag_bytes(ts, t_ns, pending_diag[di][1], stamp))
                    di += 1
                if c_truth is not None and (drop is None or not drop(k, j)):
                    writer.write(c_truth, t_ns, joint_state(t_ns, names, m[j]))
                for conn, topic in extra:
                    msg = Imu(header=Header(stamp=stamp(t_ns), frame_id=topic.frame_id),
                              orientation=Quat(x=0.0, y=0.0, z=0.0, w=1.0),
                              orientation_covariance=cov, angular_velocity=Vec(x=0.0, y=0.0, z=0.0),
                              angular_velocity_covariance=cov,
                              linear_acceleration=Vec(x=0.0, y=0.0, z=9.81 + m[j, 4]),
                              linear_acceleration_covariance=cov)
                    writer.write(conn, t_ns, bytes(ts.serialize_cdr(msg, topic.type)))
                if c_cmd is not None and j % 2 == 0:
                    cmd = current_cmd_fn(k, j) if current_cmd_fn else [m[j, 20], m[j, 21]]
                    writer.write(c_cmd, t_ns + 100_000, joint_state(t_ns, list(cmd_t.names), cmd))
        end = t0_ns + round(len(segments) * (dwell + gap_s) * 1e9)
        while di < len(pending_diag):
            writer.write(c_diag, end, _diag_bytes(ts, end, pending_diag[di][1], stamp))
            di += 1
        if "run_params" not in omit:
            writer.set_custom_data("mr_halfcar.run_params", yaml.safe_dump(latest, sort_keys=True))
    return Path(path)


JOINT_STATE = "sensor_msgs/msg/JointState"


def _diag_bytes(ts, t_ns: int, statuses, stamp) -> bytes:
    DiagnosticArray = ts.types["diagnostic_msgs/msg/DiagnosticArray"]
    DiagnosticStatus = ts.types["diagnostic_msgs/msg/DiagnosticStatus"]
    KeyValue = ts.types["diagnostic_msgs/msg/KeyValue"]
    Header = ts.types["std_msgs/msg/Header"]
    msg = DiagnosticArray(
        header=Header(stamp=stamp(t_ns), frame_id=""),
        status=[DiagnosticStatus(level=level, name=name, message=text,
                                 hardware_id="synthetic",
                                 values=[KeyValue(key=str(k), value=str(v)) for k, v in values.items()])
                for name, level, text, values in statuses])
    return bytes(ts.serialize_cdr(msg, "diagnostic_msgs/msg/DiagnosticArray"))
