"""The pipelined sample loop (offline/pipeline.py: one part's plant beside the other part's
controllers, plant rows in chunks shared by a worker thread) against the plain serial loop of
run_batch on one numba thread: whole runs, the same bits, on one and on two threads. Also: a
run whose controllers fail stops the worker thread (no thread left spinning)."""
import threading
import time

import numba
import numpy as np
import pytest
from helpers import assert_same_batch

from mr_halfcar_ros.accel import kernels, rows
from mr_halfcar_ros.model.roadspec import RoadSpec
from mr_halfcar_ros.offline import batch, pipeline
from mr_halfcar_ros.offline.batch import (
    Scenario,
    pipeline_threads,
    prepare,
    run_batch,
    sweep_scenarios,
)
from mr_halfcar_ros.params import load_controller_params, load_model_params

MP = load_model_params()
CP = load_controller_params()
FREQS = np.linspace(1.0, 10.0, 46)
THREE = ("passive", "skyhook", "skyhook2d_pitch")       # 276 scenarios: two threads
RECORD = ("z_s", "i_f", "i_r", "a_rf", "v_s")


def _run(n_threads, scenarios, dwell, **kw):
    if numba.config.NUMBA_NUM_THREADS < n_threads:
        pytest.skip(f"numba has {numba.config.NUMBA_NUM_THREADS} thread(s)")
    before = numba.get_num_threads()
    numba.set_num_threads(n_threads)
    try:
        assert pipeline_threads(len(scenarios)) == n_threads     # the worker runs on two
        with np.errstate(divide="ignore", invalid="ignore"):   # a road batch's bump-train T
            return run_batch(scenarios, MP, dwell=dwell, eval_window=dwell / 2, record=RECORD,
                             **kw)
    finally:
        numba.set_num_threads(before)


def _serial_and_pipelined(sc, dwell, **kw):
    serial = _run(1, sc, dwell, loop="plain", **kw)
    return serial, [_run(t, sc, dwell, loop="pipelined", **kw) for t in (1, 2)]


def test_a_sweep_with_fxlms_and_ideal_sensing_gives_the_serial_loops_bits():
    algs = ("mixed_fxlms", "skyhook", "passive")
    sc = sweep_scenarios([CP.replace(algorithm=a) for a in algs], ["in", "anti"], FREQS)
    sc += sweep_scenarios([CP.replace(algorithm="skyhook2d_heave", ideal_sensing=True)],
                          ["anti"], FREQS)
    _, _, _, groups = prepare(sc, MP)
    assert len(groups) == 4 and 0 < pipeline.split_point(groups) < len(sc)   # two segments
    serial, runs = _serial_and_pipelined(sc, 0.25)
    for r in runs:
        assert_same_batch(serial, r)
    fx = [j for j, s in enumerate(sc) if s.controller.algorithm == "mixed_fxlms"]
    assert np.ptp(serial.traces["i_r"][:, fx]) > 0.0          # FxLMS commanded something
    assert np.all(np.isfinite(serial.T["T_vs"]))


def test_one_group_on_an_iso8608_road_gives_the_serial_loops_bits():
    # one controller group: one segment, the plant's rows shared by both threads
    specs = [RoadSpec("iso8608", c, v, seed) for c in "BD" for v in (10.0, 25.0)
             for seed in range(70)]
    sc = [Scenario(CP.replace(algorithm="mixed_fxlms"), "in", 1.0, road=r) for r in specs]
    assert len(sc) >= 2 * kernels.MIN_CHUNK
    serial, runs = _serial_and_pipelined(sc, 0.3)
    for r in runs:
        assert_same_batch(serial, r)
    assert np.ptp(serial.traces["a_rf"]) > 0.0                # the road moved the wheels


def test_a_replay_with_unusable_commands_gives_the_serial_loops_bits_and_counts():
    sc = sweep_scenarios([CP.replace(algorithm=a) for a in THREE], ["in", "anti"], FREQS)
    dwell, n = 0.2, int(round(0.2 / MP.timing.dt))
    rng = np.random.default_rng(7)
    replay = rng.uniform(-0.5, MP.bouc_wen.i_max + 0.5, size=(n, len(sc), 2))
    replay[rng.random(replay.shape) < 0.05] = np.nan           # NaN keeps the held current
    replay[rng.random(replay.shape) < 0.02] = np.inf
    serial, runs = _serial_and_pipelined(sc, dwell, replay=replay)
    for r in runs:
        assert_same_batch(serial, r)
    i_max = MP.bouc_wen.i_max
    bad = (~np.isfinite(replay) | (replay < 0.0) | (replay > i_max)).sum(axis=(0, 2))
    assert np.array_equal(serial.clipped, bad)                # every unusable entry counted
    held = serial.traces["i_f"][1:]                           # what the plant held
    assert np.all((held >= 0.0) & (held <= i_max))


def test_a_failing_controller_stops_the_worker_thread():
    sc = sweep_scenarios([CP.replace(algorithm=a) for a in THREE], ["in", "anti"], FREQS)
    threads = threading.active_count()
    bad_replay = np.zeros((3, len(sc), 2))                    # shorter than the run
    with pytest.raises(IndexError):
        _run(2, sc, 0.05, loop="pipelined", replay=bad_replay)
    assert threading.active_count() == threads


def _period_loop():
    sc = sweep_scenarios([CP.replace(algorithm=a) for a in THREE], ["in", "anti"], FREQS)
    _, _, plant, groups = prepare(sc, MP)
    loop = pipeline.PipelinedLoop(plant, groups, 4, 0, (), ("v_s",), 1)
    loop.x[:] = 1e-3
    loop.commands[:] = 0.5 * MP.bouc_wen.i_max
    return loop


def test_the_claim_word_packs_the_tag_and_both_ends_below_the_sign_bit():
    ctl = np.zeros(rows.CTL_SIZE, dtype=np.int64)
    rows.start_job(ctl, 5, 10, 200, 0, 0, rows.CHUNK)
    word = ctl[rows.CTL_NEXT]
    assert word >= 0 and word == rows.claim_word(5, 10, 200)
    assert (word >> (2 * rows.ROW_BITS), (word >> rows.ROW_BITS) & rows.MAX_ROWS,
            word & rows.MAX_ROWS) == (5, 10, 200)
    top = rows.claim_word((1 << rows.TAG_BITS) - 1, rows.MAX_ROWS, rows.MAX_ROWS)
    assert top > 0                                           # the sign bit is never set
    assert rows.claim_word(1 << rows.TAG_BITS, 0, 3) == rows.claim_word(0, 0, 3)   # the wrap


def test_a_thread_that_slept_through_a_tag_wrap_does_its_rows_with_that_jobs_fields():
    """A worker that read job J's fields, slept through 2**TAG_BITS jobs and claims a chunk of
    job J' (the same tag) as the caller is still writing J' (its claim word stored, the rest
    not yet): it waits for J' and does the rows with J' fields, counted after J' reset the
    count, as the caller's own run of J' does them. The sleeper runs in a thread of its own, so
    a broken wait fails the test instead of hanging the suite."""
    job = (1 << rows.TAG_BITS) + 7
    ref = _period_loop()
    rows.start_job(ref.ctl, job, 0, ref.n, 0, 1, rows.CHUNK)
    assert rows.take_chunks(ref.ctl, job, True, *ref._args()) == ref.n
    loop = _period_loop()
    ctl = loop.ctl
    rows.start_job(ctl, job - 1, 0, loop.n, 2, 3, rows.CHUNK)     # the job before, k 2, slot 3
    rows.publish(ctl, rows.CTL_DONE, loop.n)                      # ... and done
    rows.publish(ctl, rows.CTL_NEXT, rows.claim_word(job, 0, loop.n))   # J': its word only
    word = int(ctl[rows.CTL_NEXT])
    out = []
    sleeper = threading.Thread(daemon=True, target=lambda: out.append(
        rows.take_chunks(ctl, job - (1 << rows.TAG_BITS), False, *loop._args())))
    sleeper.start()
    give_up = time.monotonic() + 60.0
    while int(ctl[rows.CTL_NEXT]) == word and time.monotonic() < give_up:
        time.sleep(0)
    assert int(ctl[rows.CTL_NEXT]) != word, "the sleeper claimed nothing"
    # the rest of start_job(J'), in its order, once the sleeper has claimed its first chunk
    for field, value in ((rows.CTL_DONE, 0), (rows.CTL_A, 0), (rows.CTL_B, loop.n),
                         (rows.CTL_K, 0), (rows.CTL_SLOT, 1), (rows.CTL_CHUNK, rows.CHUNK),
                         (rows.CTL_SEQ, job)):
        rows.publish(ctl, field, value)
    sleeper.join(timeout=120.0)
    assert not sleeper.is_alive(), "the sleeper did not finish job J'"
    assert out == [loop.n] and ctl[rows.CTL_DONE] == loop.n
    for name in ("x", "sums", "clipped"):
        assert np.array_equal(getattr(loop, name), getattr(ref, name)), name
    assert np.array_equal(loop.ring_truth[1], ref.ring_truth[1])
    assert np.array_equal(loop.ring_clean[1], ref.ring_clean[1])


def test_a_thread_one_job_late_claims_nothing():
    loop = _period_loop()
    rows.start_job(loop.ctl, 9, 0, loop.n, 0, 1, rows.CHUNK)
    assert rows.take_chunks(loop.ctl, 8, True, *loop._args()) == 0
    assert loop.ctl[rows.CTL_DONE] == 0


def test_more_scenarios_than_the_claim_word_holds_take_the_plain_loop(monkeypatch):
    assert batch._pipeline_rows() == rows.MAX_ROWS == 2 ** rows.ROW_BITS - 1
    sc = sweep_scenarios([CP.replace(algorithm="skyhook")], ["in"], FREQS[:12])
    # a replay: the compiled loop does not apply, None picks the pipelined loop where it fits
    kw = dict(dwell=0.05, eval_window=0.025, record=RECORD,
              replay=np.full((50, len(sc), 2), 0.3))
    pipelined = run_batch(sc, MP, **kw)
    monkeypatch.setattr(batch, "_pipeline_rows", lambda: 11)     # a claim word of 11 rows
    with pytest.raises(ValueError, match="at most 11 scenarios"):
        run_batch(sc, MP, loop="pipelined", **kw)
    assert_same_batch(run_batch(sc, MP, **kw), pipelined)    # None: the plain loop, same bits
