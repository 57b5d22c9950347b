"""The plant's excitation program: its segments (one bump frequency and phase each, from rest)
and the start-up rule on the plant's backend. Plain data, no rclpy."""
from __future__ import annotations

from dataclasses import dataclass

from mr_halfcar_ros.model.roadspec import RoadSpec


@dataclass(frozen=True)
class Segment:
    index: int
    frequency_hz: float
    antiphase: bool
    amplitude: float
    dwell: float
    eval_window: float
    road: RoadSpec | None = None       # None: the bump train of frequency_hz, antiphase

    @property
    def phase(self) -> str:
        return "anti" if self.antiphase else "in"


def make_program(freqs, phase: str, dwell: float, eval_window: float, amplitude: float,
                 first_index: int = 0, road: RoadSpec | None = None) -> list[Segment]:
    """One segment per frequency; with `road`, each drives that road instead."""
    if phase not in ("in", "anti"):
        raise ValueError(f"phase must be 'in' or 'anti', not {phase!r}")
    return [Segment(first_index + j, float(f), phase == "anti", float(amplitude), float(dwell),
                    float(eval_window), road) for j, f in enumerate(freqs)]


def realtime_backend_refusal(mode: str, requested: str, resolved: str) -> str | None:
    """Why the plant must not start: real time on the numpy backend that was not asked for by
    name (`backend: auto` fell back because numba is missing; ~several times too slow for
    1 kHz). None if it may."""
    if mode == "realtime" and resolved == "numpy" and requested != "numpy":
        return (f"backend = {requested!r} resolved to numpy (numba is not available), too slow "
                f"for a 1 kHz real-time plant; install numba, or set backend:=numpy to run it "
                f"anyway")
    return None
