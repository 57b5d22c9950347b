"""The model's parameters (msg_configs/model.yaml): the half car (eq. 1-2), the Bouc-Wen damper
(eq. 3-5), the controller's tanh model (eq. 6), timing, road, sensors and the five sensor streams
(params/streams.py), one frozen dataclass per section."""
from __future__ import annotations

import math
from dataclasses import dataclass, field

from mr_halfcar_ros.params.schema import POS, ParameterError, spec
from mr_halfcar_ros.params.streams import STREAM_NAMES, StreamParams, check_stream


@dataclass(frozen=True)
class VehicleParams:
    """Half-car model, eq. 1-2."""
    L_f: float = spec(**POS, doc="CG to front axle, m")
    L_r: float = spec(**POS, doc="CG to rear axle, m")
    m_s: float = spec(**POS, doc="sprung mass, kg")
    I_sL: float = spec(**POS, doc="pitch inertia, kg m^2")
    k_sf: float = spec(0.0, doc="front suspension stiffness, N/m")
    k_sr: float = spec(0.0, doc="rear suspension stiffness, N/m")
    c_sf: float = spec(0.0, doc="front suspension damping, N s/m")
    c_sr: float = spec(0.0, doc="rear suspension damping, N s/m")
    m_uf: float = spec(**POS, doc="front unsprung mass, kg")
    m_ur: float = spec(**POS, doc="rear unsprung mass, kg")
    k_uf: float = spec(**POS, doc="front tyre stiffness, N/m")
    k_ur: float = spec(**POS, doc="rear tyre stiffness, N/m")
    c_uf: float = spec(0.0, doc="front tyre damping, N s/m")
    c_ur: float = spec(0.0, doc="rear tyre damping, N s/m")
    alpha_mr_f_deg: float = spec(0.0, 90.0, lo_open=True, doc="front damper inclination, deg")
    alpha_mr_r_deg: float = spec(0.0, 90.0, lo_open=True, doc="rear damper inclination, deg")
    g: float = spec(0.0, doc="gravity for the accelerometers, m/s^2")

    @property
    def sin_f(self) -> float:
        return math.sin(math.radians(self.alpha_mr_f_deg))

    @property
    def sin_r(self) -> float:
        return math.sin(math.radians(self.alpha_mr_r_deg))


@dataclass(frozen=True)
class BoucWenParams:
    """Bouc-Wen MR damper, eq. 3-5, with the response lag t_mr."""
    i_max: float = spec(**POS, doc="largest current, A")
    t_mr: float = spec(**POS, doc="force lag time constant, s")
    n: float = spec(1.0, doc="Bouc-Wen exponent")
    k_bw: float = spec(0.0, doc="stiffness, N/m")
    x_bw: float = spec(doc="stiffness offset, m")
    alpha_poly: tuple[float, ...] = spec(doc="alpha_bw(i) cubic coefficients, j = 0..3")
    c_poly: tuple[float, ...] = spec(doc="c_bw(i) cubic coefficients, j = 0..3")
    gamma: float = spec(0.0)
    beta: float = spec(0.0)
    A: float = spec(**POS)

    def __post_init__(self) -> None:
        if self.beta + self.gamma <= 0.0:
            raise ParameterError("bouc_wen: beta + gamma must be > 0 for a bounded hysteresis")


@dataclass(frozen=True)
class TanhParams:
    """Controller-side tanh damper model, eq. 6."""
    alpha0: float = spec()
    alpha1: float = spec(**POS)
    beta: float = spec(**POS)
    gamma: float = spec(0.0)
    c: float = spec(0.0)
    k: float = spec(0.0)


@dataclass(frozen=True)
class TimingParams:
    """Plant rate, control rate (zero-order hold between commands) and RK4 substeps."""
    plant_rate_hz: float = spec(**POS)
    control_rate_hz: float = spec(**POS)
    substeps: int = spec(1, 1000)

    def __post_init__(self) -> None:
        ratio = self.plant_rate_hz / self.control_rate_hz
        if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
            raise ParameterError("timing: plant_rate_hz must be a whole multiple of "
                                 "control_rate_hz")

    @property
    def dt(self) -> float:
        return 1.0 / self.plant_rate_hz

    @property
    def control_every(self) -> int:
        """Plant periods per control period."""
        return round(self.plant_rate_hz / self.control_rate_hz)


@dataclass(frozen=True)
class RoadParams:
    """The (1 - cos) bump train of Section 4."""
    amplitude: float = spec(**POS, doc="velocity amplitude A of the bumps, m/s")


@dataclass(frozen=True)
class SensorParams:
    """Seeded white noise and constant bias added by the plant's sensors."""
    seed: int = spec(0)
    accel_noise_std: float = spec(0.0, doc="m/s^2")
    accel_bias: float = spec(doc="m/s^2")
    gyro_noise_std: float = spec(0.0, doc="rad/s")
    gyro_bias: float = spec(doc="rad/s")
    stroke_noise_std: float = spec(0.0, doc="m")
    stroke_bias: float = spec(doc="m")


@dataclass(frozen=True)
class ModelParams:
    """Everything the plant and the controller's model know: msg_configs/model.yaml."""
    vehicle: VehicleParams
    bouc_wen: BoucWenParams
    tanh: TanhParams
    timing: TimingParams
    road: RoadParams
    sensors: SensorParams
    stream_imu_body_front: StreamParams = field(default_factory=StreamParams)
    stream_imu_body_rear: StreamParams = field(default_factory=StreamParams)
    stream_accel_axle_front: StreamParams = field(default_factory=StreamParams)
    stream_accel_axle_rear: StreamParams = field(default_factory=StreamParams)
    stream_damper_stroke: StreamParams = field(default_factory=StreamParams)

    def __post_init__(self) -> None:
        for name, s in zip(STREAM_NAMES, self.streams):
            check_stream(name, s, self.timing.plant_rate_hz)

    @property
    def streams(self) -> tuple[StreamParams, ...]:
        """The five sensor streams, STREAM_NAMES order."""
        return tuple(getattr(self, f"stream_{n}") for n in STREAM_NAMES)

    @property
    def ideal_streams(self) -> bool:
        return all(s.ideal for s in self.streams)


SECTIONS = {"vehicle": VehicleParams, "bouc_wen": BoucWenParams, "tanh": TanhParams,
            "timing": TimingParams, "road": RoadParams, "sensors": SensorParams,
            **{f"stream_{n}": StreamParams for n in STREAM_NAMES}}
