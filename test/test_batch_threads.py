"""The batch engine on one numba thread and on two: the same numbers, bit for bit.

Large batches run the kernels in chunks of scenarios on numba's threads (accel/kernels.py; the
plain loop), share the plant's rows with a worker thread (the pipelined loop, offline/pipeline.py)
or run each chunk's whole closed loop on a thread (the compiled loop, offline/compiled_loop.py),
small ones and one thread run them in one loop; a scenario's arithmetic
must not depend on which path, chunk or thread runs it. Checked on whole runs (controller loop,
FxLMS adaptation and the streamed sums included), on the bump train and on a sampled track."""
import numba
import numpy as np
import pytest
from helpers import assert_same_batch

from mr_halfcar_ros.accel import kernels
from mr_halfcar_ros.model.roadspec import RoadSpec
from mr_halfcar_ros.offline.batch import LOOPS, Scenario, run_batch, sweep_scenarios
from mr_halfcar_ros.params import load_controller_params, load_model_params

MP = load_model_params()
CP = load_controller_params()
# two groups large enough to be split into chunks, one that is not, all reading the sensors
ALGS = ("mixed_fxlms", "skyhook", "passive")
FREQS = np.linspace(1.0, 10.0, 66)


def _on_threads(n_threads, scenarios, dwell, loop=None):
    if numba.config.NUMBA_NUM_THREADS < n_threads:
        pytest.skip(f"numba has {numba.config.NUMBA_NUM_THREADS} thread(s)")
    before = numba.get_num_threads()
    numba.set_num_threads(n_threads)
    try:
        assert kernels._n_chunks(len(scenarios)) == min(n_threads,
                                                        len(scenarios) // kernels.MIN_CHUNK)
        # (the bump train's transmissibilities of a road batch divide by a zero reference)
        with np.errstate(divide="ignore", invalid="ignore"):
            return run_batch(scenarios, MP, dwell=dwell, eval_window=dwell / 2,
                             record=("z_s", "i_r", "a_rf"), loop=loop)
    finally:
        numba.set_num_threads(before)


@pytest.mark.parametrize("loop", LOOPS)
def test_a_sweep_with_fxlms_gives_the_same_bits_on_one_and_two_threads(loop):
    sc = sweep_scenarios([CP.replace(algorithm=a) for a in ALGS[:2]], ["in", "anti"], FREQS)
    sc += sweep_scenarios([CP.replace(algorithm="passive")], ["in"], FREQS[:20])
    assert len(sc) >= 2 * kernels.MIN_CHUNK                 # the plant runs in chunks
    one, two = _on_threads(1, sc, 0.3, loop), _on_threads(2, sc, 0.3, loop)
    assert_same_batch(one, two)
    fx = [j for j, s in enumerate(sc) if s.controller.algorithm == "mixed_fxlms"]
    assert np.ptp(two.traces["i_r"][:, fx]) > 0.0          # FxLMS commanded something


@pytest.mark.parametrize("loop", LOOPS)
def test_a_road_batch_gives_the_same_bits_on_one_and_two_threads(loop):
    specs = [RoadSpec("iso8608", c, v, seed) for c in "BD" for v in (10.0, 25.0)
             for seed in range(22)]
    specs += [RoadSpec("pothole", speed=8.0, position=1.0)] * 2
    sc = [Scenario(CP.replace(algorithm=a), "in", 1.0, road=r) for a in ALGS for r in specs]
    assert len(sc) >= 2 * kernels.MIN_CHUNK
    one, two = _on_threads(1, sc, 0.4, loop), _on_threads(2, sc, 0.4, loop)
    assert_same_batch(one, two)
    assert np.ptp(two.traces["a_rf"]) > 0.0                 # the road moved the wheels
