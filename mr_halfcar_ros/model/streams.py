"""Sensor streams as a vehicle delivers them (docs/streams.md): which of the plant's readings each
sensor topic sends, when, with which stamp and how altered. One source for the plant node and
the batch engine: both call `SensorStreams.step` once per plant sample with the sensor model's
readings (model/sensors.py) and hand on the messages it returns.

Per topic (params.StreamParams, model.yaml sections `stream_<topic>`), every option off by
default; with all off `step` returns, at every plant sample k, one message per topic holding
exactly the readings of sample k, stamped k dt (the ideal stream, bit for bit):
- output rate f (Hz): message n is the plant sample nearest its nominal instant n / f,
  k_n = floor(n f_p / f + 1/2) (f_p the plant rate), stamped with that sample's time k_n dt, so
  a rate that does not divide the plant rate (400 Hz: samples 0, 3, 5, 8, 10, ...) says in its
  stamps when each value was taken;
- stamp jitter sigma_j (s): stamp + N(0, sigma_j^2), white; clock offset (s): stamp + offset;
- transport delay (s): delivered round(delay / dt) plant samples after it was taken;
- dropouts: each message lost with probability p (independent), and bursts: a burst starts at a
  message with probability burst_rate / f and loses every message for burst_length s;
- fault injection: from fail_from to fail_until (segment time, s) the topic falls silent, or
  one of its channels reads NaN while the topic still comes (fail_channel);
- values, in this order: bias random walk b_n = b_{n-1} + drift sqrt(1/f) N(0, 1) (drift in the
  channel's unit per sqrt(s), IEEE Std 952 "rate random walk" form) added, saturation at
  +-range, quantisation to the nearest multiple of lsb (mid-tread).
Random draws are seeded per scenario and topic, [sensors.seed, scenario id, 17, topic index],
independent of the sensor model's noise stream, drawn in chunks, so scenario j sees the same
stream in any batch; `reset` restarts them (each segment from the same seed).
"""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from mr_halfcar_ros.params import STREAM_NAMES, ModelParams, StreamParams

# SensorReadings field indices carried by each topic (msg_configs/topics.yaml; the codec's map)
STREAM_CHANNELS: dict[str, tuple[int, ...]] = {
    "imu_body_front": (0, 2), "imu_body_rear": (1,), "accel_axle_front": (3,),
    "accel_axle_rear": (4,), "damper_stroke": (5, 6)}
GYRO = 2                      # the gyro's SensorReadings index (its own gyro_* options)
_CHUNK = 256                  # messages of random draws per scenario at once
_STREAM_SALT = 17             # keeps the streams' generators apart from the noise's


@dataclass
class StreamMessage:
    """One topic's message per scenario, delivered at this plant sample: `stamps` (N,) int64 ns
    (segment time, plant clock plus the sensor's offset and jitter), `values` (N, c) in the
    topic's channel order (STREAM_CHANNELS), `delivered` (N,) bool (False: lost)."""
    stream: int
    stamps: np.ndarray
    values: np.ndarray
    delivered: np.ndarray


class _Stream:
    def __init__(self, index: int, name: str, cfg: StreamParams, mp: ModelParams,
                 ids: np.ndarray) -> None:
        self.index, self.name, self.cfg = index, name, cfg
        self.channels = STREAM_CHANNELS[name]
        self.f_p = mp.timing.plant_rate_hz
        self.dt = mp.timing.dt
        self.dt_ns = int(round(self.dt * 1e9))
        self.rate = cfg.rate_hz if cfg.rate_hz > 0.0 else self.f_p
        self.every_sample = self.rate == self.f_p
        self.delay_k = int(round(cfg.delay / self.dt))
        self.offset_ns = int(round(cfg.clock_offset * 1e9))
        lsb = [cfg.gyro_lsb if c == GYRO else cfg.lsb for c in self.channels]
        drift = [cfg.gyro_drift if c == GYRO else cfg.drift for c in self.channels]
        rng = [cfg.gyro_range if c == GYRO else cfg.range for c in self.channels]
        self.lsb, self.drift, self.range = (np.array(x, dtype=float) for x in (lsb, drift, rng))
        self.random = bool(cfg.jitter or cfg.dropout or cfg.burst_rate or np.any(self.drift))
        self.cfg_fail = cfg.fail_from > 0.0
        self.burst_k = int(round(cfg.burst_length / self.dt))
        self.p_burst = cfg.burst_rate / self.rate
        self.ids = ids
        self.seed = mp.sensors.seed
        self.reset()

    def reset(self) -> None:
        n = self.ids.size
        self.next_n = 0
        self.queue: deque[tuple[int, StreamMessage]] = deque()
        self.bias = np.zeros((n, len(self.channels)))
        self.burst_until = np.full(n, -1, dtype=np.int64)
        self.rngs = [np.random.default_rng([self.seed, int(j), _STREAM_SALT, self.index])
                     for j in self.ids]
        self.pos = _CHUNK
        self.normal = self.uniform = np.zeros((n, 0, 0))

    def _draws(self) -> tuple[np.ndarray, np.ndarray]:
        """(N, 1 + c) standard normals (jitter, drift) and (N, 2) uniforms (dropout, burst)."""
        if self.pos == _CHUNK:
            c = len(self.channels)
            self.normal = np.stack([r.standard_normal((_CHUNK, 1 + c)) for r in self.rngs])
            self.uniform = np.stack([r.random((_CHUNK, 2)) for r in self.rngs])
            self.pos = 0
        i = self.pos
        self.pos += 1
        return self.normal[:, i], self.uniform[:, i]

    def due(self, k: int) -> bool:
        """Whether sample k is the nearest plant sample of this topic's next nominal instant."""
        if self.every_sample:
            return True
        k_n = math.floor(self.next_n * self.f_p / self.rate + 0.5)
        if k_n != k:
            return False
        self.next_n += 1
        return True

    def take(self, k: int, readings: np.ndarray) -> StreamMessage:
        cfg, n = self.cfg, readings.shape[0]
        values = readings[:, self.channels]
        stamps = np.full(n, k * self.dt_ns + self.offset_ns, dtype=np.int64)
        delivered = np.ones(n, dtype=bool)
        if self.random:
            z, u = self._draws()
            if cfg.jitter:
                stamps = stamps + np.round(cfg.jitter * 1e9 * z[:, 0]).astype(np.int64)
            if np.any(self.drift):
                self.bias = self.bias + self.drift * math.sqrt(1.0 / self.rate) * z[:, 1:]
            if cfg.dropout:
                delivered &= u[:, 0] >= cfg.dropout
            if cfg.burst_rate:
                start = (u[:, 1] < self.p_burst) & (self.burst_until < k)
                self.burst_until = np.where(start, k + self.burst_k - 1, self.burst_until)
                delivered &= self.burst_until < k
        if np.any(self.drift):
            values = values + self.bias
        if np.any(self.range):
            r = np.where(self.range > 0.0, self.range, np.inf)
            values = np.clip(values, -r, r)
        if np.any(self.lsb):
            q = np.where(self.lsb > 0.0, self.lsb, 1.0)
            values = np.where(self.lsb > 0.0, np.round(values / q) * q, values)
        if cfg.fail_from and k * self.dt >= cfg.fail_from and (
                not cfg.fail_until or k * self.dt < cfg.fail_until):
            if cfg.fail_channel == 0:
                delivered = np.zeros(n, dtype=bool)
            else:
                values = values.copy()
                values[:, cfg.fail_channel - 1] = np.nan
        return StreamMessage(self.index, stamps, values, delivered)


class SensorStreams:
    """The five sensor topics (params.STREAM_NAMES order) for N scenarios, one plant sample at a
    time (module doc). `scenario_ids` as for the sensor model (model/sensors.py)."""

    def __init__(self, params: ModelParams, n: int,
                 scenario_ids: np.ndarray | None = None) -> None:
        ids = np.arange(n) if scenario_ids is None else np.asarray(scenario_ids)
        self.n = n
        self.ideal = params.ideal_streams
        self.streams = [_Stream(i, name, cfg, params, ids)
                        for i, (name, cfg) in enumerate(zip(STREAM_NAMES, params.streams))]

    def reset(self) -> None:
        """A new segment: every topic from its first message and its seed."""
        for s in self.streams:
            s.reset()

    def step(self, k: int, readings: np.ndarray) -> list[StreamMessage]:
        """Plant sample k (segment-local) with readings (N, 7), SensorReadings order: the
        messages delivered now, oldest first per topic, topics in STREAM_NAMES order."""
        out = []
        for s in self.streams:
            if s.due(k):
                msg = s.take(k, readings)
                if s.delay_k == 0:
                    out.append(msg)
                else:
                    s.queue.append((k + s.delay_k, msg))
            while s.queue and s.queue[0][0] <= k:
                out.append(s.queue.popleft()[1])
        return out
