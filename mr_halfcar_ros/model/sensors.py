"""Sensor model: what the plant's accelerometers, gyro and stroke sensors read (docs/model.md,
"Sensors")."""
from __future__ import annotations

import numpy as np

from mr_halfcar_ros.params import ModelParams, SensorParams

NOISE_CHUNK = 1024     # samples of noise drawn at once per scenario


class SensorModel:
    """Truth -> readings for N scenarios. Noise is white, seeded per scenario (seed + index), and
    drawn in chunks, so scenario j reads the same noise in a batch of N as in a run of its own."""

    def __init__(self, params: ModelParams, n: int,
                 scenario_ids: np.ndarray | None = None) -> None:
        self.cfg: SensorParams = params.sensors
        self.n = n
        ids = np.arange(n) if scenario_ids is None else np.asarray(scenario_ids)
        self._std = np.array([self.cfg.accel_noise_std] * 2 + [self.cfg.gyro_noise_std]
                             + [self.cfg.accel_noise_std] * 2 + [self.cfg.stroke_noise_std] * 2)
        self._bias = np.array([self.cfg.accel_bias] * 2 + [self.cfg.gyro_bias]
                              + [self.cfg.accel_bias] * 2 + [self.cfg.stroke_bias] * 2)
        self._noisy = bool(np.any(self._std > 0))
        self._biased = bool(np.any(self._bias != 0))
        self._ids = ids
        self.reset()

    def reset(self) -> None:
        """Restart every scenario's noise stream (a new segment starts from the same seed)."""
        self._rngs = [np.random.default_rng([self.cfg.seed, int(j)]) for j in self._ids]
        self._pos = NOISE_CHUNK
        self._block: np.ndarray | None = None

    def _chunk(self) -> np.ndarray:
        """The noise chunk the next sample reads from, (NOISE_CHUNK, N, 7): a new one drawn
        once the last is used up."""
        if self._block is None or self._pos == NOISE_CHUNK:
            self._block = np.stack(
                [r.standard_normal((NOISE_CHUNK, self._std.size)) for r in self._rngs], axis=1
            ) * self._std
            self._pos = 0
        return self._block

    def _noise(self) -> np.ndarray:
        out = self._chunk()[self._pos]
        self._pos += 1
        return out

    @property
    def noisy(self) -> bool:
        return self._noisy

    @property
    def bias(self) -> np.ndarray | None:
        """The readings' bias (7,), None when there is none."""
        return self._bias if self._biased else None

    def noise_rows(self, n: int) -> np.ndarray:
        """The noise of the next n samples, (n, N, 7): the rows n calls of `read` would add,
        drawn from the same streams in the same chunks (the batch engine's compiled loop adds
        them itself). Rows within one chunk (NOISE_CHUNK samples) are a view of it, read-only
        and valid until the next call; others a copy."""
        block, pos = self._chunk(), self._pos
        if pos + n <= NOISE_CHUNK:
            self._pos = pos + n
            return block[pos:pos + n]
        out = np.empty((n, self.n, self._std.size))
        k = 0
        while k < n:
            block, pos = self._chunk(), self._pos
            take = min(n - k, NOISE_CHUNK - pos)
            out[k:k + take] = block[pos:pos + take]
            self._pos = pos + take
            k += take
        return out

    def read(self, clean: np.ndarray) -> np.ndarray:
        """Readings (N, 7), SensorReadings field order, from the noise-free values of
        HalfCarModel.sample: noise, then bias."""
        m = clean
        if self._noisy:
            m = m + self._noise()
        if self._biased:
            m = m + self._bias
        return m
