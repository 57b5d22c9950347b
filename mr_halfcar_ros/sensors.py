"""Sensor model: what the plant's accelerometers, gyro and stroke sensors read (SPEC.md)."""
from __future__ import annotations

import numpy as np

from .halfcar import Kinematics
from .params import ModelParams, SensorParams
from .signals import SensorReadings

_CHUNK = 1024          # samples of noise drawn at once per scenario


class SensorModel:
    """Truth -> readings for N scenarios. Noise is white, seeded per scenario (seed + index), and
    drawn in chunks, so scenario j reads the same noise in a batch of N as in a run of its own."""

    def __init__(self, params: ModelParams, n: int, scenario_ids: np.ndarray | None = None) -> None:
        self.g = params.vehicle.g
        self._L_f, self._L_r = params.vehicle.L_f, params.vehicle.L_r
        self.cfg: SensorParams = params.sensors
        self.n = n
        ids = np.arange(n) if scenario_ids is None else np.asarray(scenario_ids)
        self._std = np.array([self.cfg.accel_noise_std] * 2 + [self.cfg.gyro_noise_std]
                             + [self.cfg.accel_noise_std] * 2 + [self.cfg.stroke_noise_std] * 2)
        self._bias = np.array([self.cfg.accel_bias] * 2 + [self.cfg.gyro_bias]
                              + [self.cfg.accel_bias] * 2 + [self.cfg.stroke_bias] * 2)
        self._noisy = bool(np.any(self._std > 0))
        self._ids = ids
        self.reset()

    def reset(self) -> None:
        """Restart every scenario's noise stream (a new segment starts from the same seed)."""
        self._rngs = [np.random.default_rng([self.cfg.seed, int(j)]) for j in self._ids]
        self._pos = _CHUNK
        self._block = None

    def _noise(self) -> np.ndarray:
        if self._pos == _CHUNK:
            self._block = np.stack([r.standard_normal((_CHUNK, self._std.size)) for r in self._rngs],
                                   axis=1) * self._std
            self._pos = 0
        out = self._block[self._pos]
        self._pos += 1
        return out

    def read(self, kin: Kinematics, w_s: np.ndarray) -> SensorReadings:
        """Readings at one sample from the kinematics there; body points use eq. 2."""
        g = self.g
        a_sf = kin.a_s - self._L_f * kin.eps_s
        a_sr = kin.a_s + self._L_r * kin.eps_s
        m = np.stack([a_sf + g, a_sr + g, w_s, kin.a_uf + g, kin.a_ur + g, kin.z_mr_f, kin.z_mr_r],
                     axis=-1)
        if self._noisy:
            m = m + self._noise()
        if np.any(self._bias != 0):
            m = m + self._bias
        return SensorReadings.from_matrix(m)
