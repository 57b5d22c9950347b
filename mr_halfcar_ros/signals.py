"""The named signals that pass between plant, controller and analysis, one array per field with a
leading scenario axis. The field names are the ones the topic contract (msg_configs/topics.yaml)
uses for the JointState `name` entries."""
from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any, ClassVar, Self

import numpy as np


class _Record:
    """A dataclass of equally shaped arrays: slicing, stacking and conversion to a matrix."""
    # set by @dataclass on each subclass (and _names by names()), declared for the type checker
    __dataclass_fields__: ClassVar[dict[str, Any]]
    _names: ClassVar[tuple[str, ...]]

    @classmethod
    def names(cls) -> tuple[str, ...]:
        try:
            return cls.__dict__["_names"]
        except KeyError:
            cls._names = tuple(f.name for f in fields(cls))
            return cls._names

    def take(self, index: slice | np.ndarray) -> Self:
        return type(self)(*[v[index] for v in self.__dict__.values()])   # fields, in order

    def as_matrix(self) -> np.ndarray:
        """(N, n_fields) array in field order."""
        return np.stack([np.asarray(getattr(self, n), dtype=float) for n in self.names()], axis=-1)

    @classmethod
    def from_matrix(cls, m: np.ndarray) -> Self:
        m = np.asarray(m, dtype=float)
        if m.shape[-1] != len(cls.names()):
            raise ValueError(f"{cls.__name__}: expected {len(cls.names())} values, "
                             f"got {m.shape[-1]}")
        return cls(*(m[..., j] for j in range(m.shape[-1])))


@dataclass
class SensorReadings(_Record):
    """What the vehicle's sensors report (docs/model.md, "Sensors"): accelerometers give specific
    force along body z (gravity included, +g at rest), the gyro the pitch rate, stroke sensors
    the piston stroke."""
    acc_body_f: np.ndarray      # m/s^2, body above the front axle
    acc_body_r: np.ndarray      # m/s^2, body above the rear axle
    gyro_pitch: np.ndarray      # rad/s, omega_s (REP-103 angular_velocity.y)
    acc_axle_f: np.ndarray      # m/s^2, front wheel carrier
    acc_axle_r: np.ndarray      # m/s^2, rear wheel carrier
    stroke_f: np.ndarray        # m, z_mr front
    stroke_r: np.ndarray        # m, z_mr rear


@dataclass
class GroundTruth(_Record):
    """Simulator truth at one sample, for analysis and for the `ideal_sensing` controller."""
    z_s: np.ndarray
    phi_s: np.ndarray
    v_s: np.ndarray
    w_s: np.ndarray
    a_s: np.ndarray
    eps_s: np.ndarray
    v_sf: np.ndarray
    v_sr: np.ndarray
    v_uf: np.ndarray
    v_ur: np.ndarray
    z_mr_f: np.ndarray
    z_mr_r: np.ndarray
    v_mr_f: np.ndarray
    v_mr_r: np.ndarray
    z_rf: np.ndarray
    v_rf: np.ndarray
    a_rf: np.ndarray
    z_rr: np.ndarray
    v_rr: np.ndarray
    a_rr: np.ndarray
    i_f: np.ndarray             # A, current held over the plant period that ended at this sample
    i_r: np.ndarray
    F_f: np.ndarray             # N, lagged axial damper force F* (eq. 3 + lag)
    F_r: np.ndarray


@dataclass
class Estimates(_Record):
    """What a controller works from: velocities and damper kinematics (estimated or true)."""
    v_s: np.ndarray
    w_s: np.ndarray
    v_sf: np.ndarray
    v_sr: np.ndarray
    v_uf: np.ndarray
    v_ur: np.ndarray
    z_mr_f: np.ndarray
    z_mr_r: np.ndarray
    v_mr_f: np.ndarray
    v_mr_r: np.ndarray

    @classmethod
    def from_truth(cls, t: GroundTruth) -> Estimates:
        return cls(*(getattr(t, n) for n in cls.names()))
