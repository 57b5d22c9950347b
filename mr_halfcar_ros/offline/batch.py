"""Offline batch engine: many scenarios (frequencies x phases x controllers) simulated at once,
vectorised over a leading scenario axis, with the same plant and controller objects the nodes
use."""
from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from mr_halfcar_ros.accel.backend import kernels_for, make_plant, make_runtime
from mr_halfcar_ros.control.interface import RowLaw
from mr_halfcar_ros.control.runtime import ControllerRuntime
from mr_halfcar_ros.model.plant import PlantSimulator
from mr_halfcar_ros.model.road import BumpTrain
from mr_halfcar_ros.model.roadspec import RoadSpec, track_road
from mr_halfcar_ros.model.track import TrackRoad
from mr_halfcar_ros.offline.evaluation import PHASES, SIGNALS, transmissibilities_from_sums
from mr_halfcar_ros.offline.loop_state import LoopState
from mr_halfcar_ros.offline.streamed import StreamedInputs
from mr_halfcar_ros.params import ControllerParams, ModelParams
from mr_halfcar_ros.signals import GroundTruth

LOOPS = ("compiled", "pipelined", "plain")     # run_batch's sample loops


@dataclass(frozen=True)
class Scenario:
    """One sweep point: a controller configuration, a phase and a bump frequency. `seed` picks
    the sensor-noise stream (with the model's sensors.seed), so a scenario reads the same noise
    whatever batch it runs in, and every controller meets the same noise by default. `road`
    (model/roadspec.py): another road than the bump train (phase and frequency then unused)."""
    controller: ControllerParams
    phase: str
    frequency_hz: float
    seed: int = 0
    road: RoadSpec | None = None

    def __post_init__(self) -> None:
        if self.phase not in PHASES:
            raise ValueError(f"phase must be one of {PHASES}, not {self.phase!r}")


@dataclass
class BatchResult:
    """Transmissibilities (eq. 20-23) per scenario, in the caller's order, and traces."""
    scenarios: list[Scenario]
    T: dict[str, np.ndarray]              # transmissibility name -> (N,)
    clipped: np.ndarray                   # commands the plant had to clip, per scenario
    traces: dict[str, np.ndarray]         # recorded truth field -> (n_samples, N)
    dt: float


def sweep_scenarios(controllers: Sequence[ControllerParams], phases: Iterable[str],
                    freqs: Iterable[float]) -> list[Scenario]:
    """Every controller x phase x frequency, in that nesting order."""
    return [Scenario(c, p, float(f)) for c in controllers for p in phases for f in freqs]


def sample_counts(mp: ModelParams, dwell: float, eval_window: float) -> tuple[int, int]:
    """(samples per scenario, index of the first sample of the evaluation window)."""
    n_samples = int(round(dwell / mp.timing.dt))
    return n_samples, n_samples - int(round(eval_window / mp.timing.dt))


def prepare(scenarios: Sequence[Scenario], mp: ModelParams, duration: float = 0.0
            ) -> tuple[list[int], list[Scenario], PlantSimulator,
                       list[tuple[slice, ControllerRuntime]]]:
    """The batch's plant and controller runtimes. Scenarios are sorted into contiguous groups
    per controller configuration (each group's runtime works on views); roads other than the
    bump train are built for `duration` s (model/roadspec.track_road); returns (order, the
    sorted scenarios, the PlantSimulator, [(slice, ControllerRuntime)])."""
    order = sorted(range(len(scenarios)), key=lambda j: repr(scenarios[j].controller))
    ordered = [scenarios[j] for j in order]
    road: BumpTrain | TrackRoad
    if all(s.road is None or s.road.kind == "bumps" for s in ordered):
        road = BumpTrain([s.frequency_hz for s in ordered], [s.phase == "anti" for s in ordered],
                         mp.road.amplitude)
    elif any(s.road is None or s.road.kind == "bumps" for s in ordered):
        raise ValueError("a batch drives either the bump train or other roads, not both")
    else:
        road = track_road([s.road for s in ordered if s.road is not None], duration,
                          mp.vehicle.L_f + mp.vehicle.L_r)
    plant = make_plant(mp, road, scenario_ids=np.array([s.seed for s in ordered]))
    groups: list[tuple[slice, ControllerRuntime]] = []
    start = 0
    for j in range(1, len(ordered) + 1):
        if j == len(ordered) or ordered[j].controller != ordered[start].controller:
            runtime = make_runtime(ordered[start].controller, mp, j - start)
            groups.append((slice(start, j), runtime))
            start = j
    return order, ordered, plant, groups


def run_batch(scenarios: Sequence[Scenario], mp: ModelParams, dwell: float = 8.0,
              eval_window: float = 4.0, record: Sequence[str] = (), progress: bool = False,
              desc: str = "sweep", replay: np.ndarray | None = None,
              observe: Callable[[np.ndarray], None] | None = None,
              input_stage: bool | None = None, loop: str | None = None) -> BatchResult:
    """Simulate every scenario from rest for `dwell` s and evaluate eq. 20-23 over the last
    `eval_window` s. Scenarios sharing a controller configuration share one controller object.
    `replay` (n_samples, N, 2), e.g. the recorded i_f, i_r of an earlier run, drives the plant
    open loop with those currents instead of the controllers. `observe(truth)` is called at
    every sample with the (N, 24) truth in the caller's order (streamed metrics).
    `input_stage`: feed the controllers through the sensor streams and the input stage
    (offline/streamed.py); None: when the model's streams are not ideal.
    `loop`, the sample loop, each giving the same numbers bit for bit: "compiled"
    (offline/compiled_loop.py: estimator, laws and plant compiled per scenario, both cores for
    all of it; needs every group's law to have compiled rows, Controller.compiled_rows, and no
    `replay`), "pipelined" (offline/pipeline.py: the plant of one half of the batch beside the
    Python controllers of the other, on numba's threads up to two; at most 2**20 - 1
    scenarios and noise-free sensors), both only with the numba kernels, no `observe` and no
    input stage; "plain" (the loop below: the controllers in Python, the plant's kernels in
    chunks); None: the first of them that applies."""
    if not scenarios:
        raise ValueError("no scenarios")
    if not 0 < eval_window <= dwell:
        raise ValueError("need 0 < eval_window <= dwell")
    if loop not in (None, *LOOPS):
        raise ValueError(f"loop must be one of {', '.join(LOOPS)} or None, not {loop!r}")
    n_samples, k_eval = sample_counts(mp, dwell, eval_window)
    if k_eval >= n_samples:
        raise ValueError(f"dwell {dwell:g} s and eval_window {eval_window:g} s need at least one "
                         f"sample each (dt = {mp.timing.dt:g} s)")
    order, ordered, plant, groups = prepare(scenarios, mp, dwell)
    inverse = np.argsort(order)           # back to the caller's order
    sums = {name: np.zeros(len(ordered)) for name in SIGNALS}
    traces = {name: np.empty((n_samples, len(ordered))) for name in record}
    currents = np.zeros((len(ordered), 2))
    bar = _progress(n_samples, desc) if progress else None
    streamed = None
    if input_stage or (input_stage is None and not mp.ideal_streams):
        streamed = StreamedInputs(mp, [s.seed for s in ordered], groups)
    kn = kernels_for("auto")
    fits = kn is None or len(ordered) <= _pipeline_rows()
    compiled = (kn is not None and plant.model.backend == "numba" and streamed is None
                and observe is None)
    laws = _row_laws(groups) if compiled and replay is None else None
    pipelinable = compiled and fits and _noise_free(mp)
    if loop == "compiled" and laws is None:
        raise ValueError("the compiled loop needs the numba kernels, no observe, no input "
                         "stage, no replay and laws with compiled rows")
    if loop == "pipelined" and not pipelinable:
        raise ValueError("the pipelined loop needs the numba kernels, noise-free sensors, no "
                         "observe and no input stage" + (
                             "" if fits else f", and takes at most {_pipeline_rows()} scenarios"))
    tick = None if bar is None else (lambda k: bar.update(100) if (k + 1) % 100 == 0 else None)
    done: LoopState | None = None
    if laws is not None and loop in (None, "compiled"):
        from mr_halfcar_ros.offline.compiled_loop import CompiledLoop  # (loads the kernels)
        fused = CompiledLoop(plant, groups, laws, n_samples, k_eval, record, SIGNALS)
        fused.run(tick)
        done = fused
    elif pipelinable and loop in (None, "pipelined"):
        from mr_halfcar_ros.offline.pipeline import PipelinedLoop  # (loads the kernels)
        piped = PipelinedLoop(plant, groups, n_samples, k_eval, record, SIGNALS,
                              pipeline_threads(len(ordered)))
        piped.run(replay, order, tick)
        done = piped
    if done is not None:
        if bar is not None:
            bar.close()
        return _result(scenarios, inverse, mp,
                       {name: done.sums[:, i] for i, name in enumerate(SIGNALS)}, done.clipped,
                       {name: done.traces[i] for i, name in enumerate(record)})
    for k in range(n_samples):
        readings, truth_m = plant.sample_arrays()
        truth = GroundTruth.from_matrix(truth_m)
        if observe is not None:
            observe(truth_m[inverse])
        for name in record:
            traces[name][k] = getattr(truth, name)
        if k >= k_eval:
            for name in SIGNALS:
                sums[name] += np.square(getattr(truth, name))
        if streamed is not None and replay is None:
            streamed.step(k, readings, truth, currents)
        elif replay is None:
            for sl, runtime in groups:
                out = runtime.on_sample(k, readings[sl],
                                        truth.take(sl) if runtime.cp.ideal_sensing else None)
                if out is not None:
                    currents[sl] = out
        else:
            currents = replay[k][order]
        plant.apply_currents(currents)
        plant.advance()
        if bar is not None and (k + 1) % 100 == 0:
            bar.update(100)
    if bar is not None:
        bar.close()
    return _result(scenarios, inverse, mp, sums, plant.clipped, traces)


def _result(scenarios: Sequence[Scenario], inverse: np.ndarray, mp: ModelParams,
            sums: dict[str, np.ndarray], clipped: np.ndarray,
            traces: dict[str, np.ndarray]) -> BatchResult:
    """The BatchResult of either loop, its per-scenario records (sorted order) put back in the
    caller's order."""
    T = {name: val[inverse] for name, val in transmissibilities_from_sums(sums).items()}
    return BatchResult(list(scenarios), T, clipped[inverse],
                       {name: tr[:, inverse] for name, tr in traces.items()}, mp.timing.dt)


def _row_laws(groups: Sequence[tuple[slice, ControllerRuntime]]) -> list[RowLaw] | None:
    """Each group's law as compiled rows (Controller.compiled_rows), or None if one has none."""
    laws = [runtime.controller.compiled_rows() for _, runtime in groups]
    return None if any(law is None for law in laws) else laws   # type: ignore[return-value]


def _noise_free(mp: ModelParams) -> bool:
    """The sensor model reads the clean values as they are (model/sensors.py)."""
    c = mp.sensors
    return (c.accel_noise_std == 0 and c.gyro_noise_std == 0 and c.stroke_noise_std == 0
            and c.accel_bias == 0 and c.gyro_bias == 0 and c.stroke_bias == 0)


def _pipeline_rows() -> int:
    """The most scenarios the pipelined loop takes (accel/rows.py's claim word)."""
    from mr_halfcar_ros.accel.rows import MAX_ROWS
    return MAX_ROWS


def pipeline_threads(n: int) -> int:
    """Threads of the pipelined loop for n scenarios: two where the plant would run in chunks
    on two of numba's threads (accel/kernels.py, NUMBA_NUM_THREADS), else one."""
    kn = kernels_for("auto")
    return 2 if kn is not None and kn._n_chunks(n) >= 2 else 1


def _progress(total: int, desc: str) -> Any:
    from tqdm import tqdm
    return tqdm(total=total, desc=desc, unit="ms", unit_scale=False, leave=False)
