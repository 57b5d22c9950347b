"""How each sensor topic's messages reach the controller: section `stream_<topic>` of
msg_configs/model.yaml (model/streams.py applies it, docs/streams.md describes it)."""
from __future__ import annotations

from dataclasses import dataclass, fields

from mr_halfcar_ros.params.schema import ParameterError, opt

# the sensor topics of the contract, in msg_configs/topics.yaml order (contract.SENSOR_TOPICS)
STREAM_NAMES = ("imu_body_front", "imu_body_rear", "accel_axle_front", "accel_axle_rear",
                "damper_stroke")


_STREAM_WIDTH = {"imu_body_front": ("acc_body_f", "gyro_pitch"), "imu_body_rear": ("acc_body_r",),
                 "accel_axle_front": ("acc_axle_f",), "accel_axle_rear": ("acc_axle_r",),
                 "damper_stroke": ("stroke_f", "stroke_r")}


@dataclass(frozen=True)
class StreamParams:
    """How one sensor topic's messages reach the controller (model/streams.py, docs/streams.md):
    section `stream_<topic>` of model.yaml. Every value 0 is today's ideal stream: every plant
    sample, stamped with its plant time, delivered at once, values as the sensor model reads
    them. Value options (lsb, drift, range) act on each channel of the topic in its own unit
    (m/s^2, m); the gyro of imu_body_front has its own (gyro_*, rad/s)."""
    rate_hz: float = opt(0.0, 0.0, 1e6, doc="output rate, Hz (0 = the plant rate); a rate "
                         "that does not divide the plant rate takes the nearest plant sample, "
                         "stamped with that sample's time; at most the plant rate")
    jitter: float = opt(0.0, 0.0, 0.01, doc="stamp jitter, s (standard deviation of white "
                        "Gaussian noise on each header stamp)")
    clock_offset: float = opt(0.0, -10.0, 10.0, doc="constant offset of the sensor's clock, s "
                              "(added to every stamp)")
    delay: float = opt(0.0, 0.0, 1.0, doc="transport delay, s (rounded to whole plant periods)")
    dropout: float = opt(0.0, 0.0, 1.0, doc="probability that a message is lost, "
                         "independently, [0, 1)")
    burst_rate: float = opt(0.0, 0.0, 100.0, doc="expected starts of a dropout burst per "
                            "second, 1/s")
    burst_length: float = opt(0.0, 0.0, 60.0, doc="length of each dropout burst, s (every "
                              "message inside it lost)")
    lsb: float = opt(0.0, 0.0, 1e3, doc="quantisation step of the readings (0 = none), the "
                     "channel's unit")
    drift: float = opt(0.0, 0.0, 1e3, doc="bias random walk, the channel's unit per sqrt(s)")
    range: float = opt(0.0, 0.0, 1e6, doc="saturation at +-range (0 = none), the channel's "
                       "unit")
    gyro_lsb: float = opt(0.0, 0.0, 1e3, doc="imu_body_front: the gyro's quantisation, rad/s")
    gyro_drift: float = opt(0.0, 0.0, 1e3, doc="imu_body_front: the gyro's bias random walk, "
                            "rad/s per sqrt(s)")
    gyro_range: float = opt(0.0, 0.0, 1e6, doc="imu_body_front: the gyro's saturation, rad/s")
    fail_from: float = opt(0.0, 0.0, 1e6, doc="fault injection: the sensor fails at this "
                           "segment time, s (0 = never)")
    fail_until: float = opt(0.0, 0.0, 1e6, doc="... and returns at this segment time, s "
                            "(0 = never returns)")
    fail_channel: int = opt(0, 0, 2, doc="0: the whole topic falls silent; 1 or 2: only that "
                            "channel of the topic (in its field order) reads NaN, the topic "
                            "still comes (a broken wire)")

    @property
    def ideal(self) -> bool:
        """Every option off (the stream as the plant samples it)."""
        return all(getattr(self, f.name) == 0.0 for f in fields(self))


def check_stream(name: str, s: StreamParams, plant_rate_hz: float) -> None:
    """The checks across one stream's options and against the plant rate."""
    if s.rate_hz > plant_rate_hz:
        raise ParameterError(f"stream_{name}.rate_hz = {s.rate_hz!r}: must be <= the "
                             f"plant rate {plant_rate_hz:g} Hz")
    if name != "imu_body_front" and (s.gyro_lsb or s.gyro_drift or s.gyro_range):
        raise ParameterError(f"stream_{name}: gyro_* options belong to imu_body_front "
                             f"(the only topic with a gyro)")
    if s.dropout >= 1.0:
        raise ParameterError(f"stream_{name}.dropout = {s.dropout!r}: must be in [0, 1) "
                             f"(1 would lose every message)")
    if s.fail_channel > len(_STREAM_WIDTH[name]):
        raise ParameterError(f"stream_{name}.fail_channel = {s.fail_channel}: the topic "
                             f"has {len(_STREAM_WIDTH[name])} channel(s)")
    if s.fail_until and s.fail_until <= s.fail_from:
        raise ParameterError(f"stream_{name}: fail_until must be after fail_from "
                             f"(or 0: never returns)")
    if (s.burst_rate > 0.0) != (s.burst_length > 0.0):
        raise ParameterError(f"stream_{name}: burst_rate and burst_length go together "
                             f"(both > 0, or both 0)")
