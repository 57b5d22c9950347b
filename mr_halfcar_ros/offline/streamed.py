"""The batch engine's sensor path for sensor streams (model/streams.py -> control/input_stage.py):
used when a stream option is on (or asked for); the ideal path of offline/batch.py is untouched.
The controller's clock is the plant's: a message delivered at plant sample k arrives at k dt,
before the controller's tick k, as in the lockstep graph."""
from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from mr_halfcar_ros.control.input_stage import InputStage
from mr_halfcar_ros.control.runtime import ControllerRuntime
from mr_halfcar_ros.model.streams import SensorStreams, StreamMessage
from mr_halfcar_ros.params import ModelParams
from mr_halfcar_ros.signals import GroundTruth


class StreamedInputs:
    """Every sensor-based group's InputStage fed by one SensorStreams over the whole batch."""

    def __init__(self, mp: ModelParams, seeds: Sequence[int],
                 groups: Sequence[tuple[slice, ControllerRuntime]]) -> None:
        self.streams = SensorStreams(mp, len(seeds), scenario_ids=np.asarray(seeds))
        self.dt_ns = int(round(mp.timing.dt * 1e9))
        self.groups = [(sl, rt, None if rt.cp.ideal_sensing else InputStage(rt, mp))
                       for sl, rt in groups]

    def step(self, k: int, readings: np.ndarray, truth: GroundTruth,
             currents: np.ndarray) -> None:
        """Plant sample k: deliver the streams' messages, tick every stage; new commands into
        `currents` (N, 2) in place."""
        msgs = self.streams.step(k, readings)
        now = k * self.dt_ns
        for sl, rt, stage in self.groups:
            if stage is None:
                out = rt.on_sample(k, None, truth.take(sl))
            else:
                for m in msgs:
                    stage.receive(StreamMessage(m.stream, m.stamps[sl], m.values[sl],
                                                m.delivered[sl]), now)
                out = stage.tick(k, now)
            if out is not None:
                currents[sl] = out

    @property
    def stages(self) -> list[InputStage]:
        return [s for _, _, s in self.groups if s is not None]
