"""mr-halfcar-analyze on a bag recorded from the lockstep ROS graph (mr-halfcar-run --bag) gives
the batch engine's numbers for the same scenarios, within the graph's tolerance (rel 1e-9, see
test_graph_lockstep.py), with the fast decoder on the real rclpy-serialized bytes."""
import numpy as np
import pytest
from helpers import interrupt_once_it_says

from mr_halfcar_ros.contract import load_contract
from mr_halfcar_ros.nodes import graph as run_graph
from mr_halfcar_ros.offline import analyze
from mr_halfcar_ros.offline.bagio import Bag
from mr_halfcar_ros.offline.batch import Scenario, run_batch
from mr_halfcar_ros.offline.results import (
    REFERENCE_LABEL,
    TransmissibilityRow,
    compute_indices,
    controller_label,
    read_indices_csv,
    read_transmissibility_csv,
)
from mr_halfcar_ros.params import load_model_params
from mr_halfcar_ros.signals import GroundTruth

T_NAMES = ("T_vs", "T_ws", "T_as", "T_es")
DWELL, EVAL = 1.5, 0.75


@pytest.fixture(scope="module")
def graph_bag(tmp_path_factory):
    bag = tmp_path_factory.mktemp("graph") / "lockstep_bag"
    out = run_graph.run(run_graph.build_parser().parse_args(
        ["--quiet", "--controllers", "passive_0A,mixed_fxlms", "--phases", "in,anti",
         "--freqs", "2.0:4.8:2.8", "--dwell", str(DWELL), "--eval-window", str(EVAL),
         "--bag", str(bag)]))
    assert out["summary"]["command_timeouts"] == 0 and out["summary"]["dropped_samples"] == 0
    return bag, out


def test_analysis_of_a_lockstep_bag_equals_the_batch_engine(graph_bag, tmp_path, capsys):
    bag, out = graph_bag
    res = tmp_path / "res"
    assert analyze.main([str(bag), "--out", str(res), "--quiet"]) == 0
    stdout = capsys.readouterr().out
    assert "WARNING" not in stdout
    assert f"measured: the passive 0 A segments of {bag.resolve()}" in stdout

    cps = {c.name: c.cp for c in out["configs"]}
    segs = out["segments"]
    scenarios = [Scenario(cps[s["controller"]], s["phase"], s["frequency_hz"], seed=s["seed"])
                 for s in segs]
    batch = run_batch(scenarios, load_model_params(), dwell=DWELL, eval_window=EVAL)
    table = {(r.controller, r.phase, r.frequency_hz): r
             for r in read_transmissibility_csv(res / "transmissibility.csv")}
    assert len(table) == len(segs) == 8
    rows = []
    for j, s in enumerate(segs):
        cp = cps[s["controller"]]
        label = controller_label(cp.algorithm, cp.passive_current)
        got = table[(label, s["phase"], s["frequency_hz"])]
        for name in T_NAMES:
            assert got.T(name) == pytest.approx(float(batch.T[name][j]), rel=1e-9, abs=0)
            assert got.T(name) == pytest.approx(s[name], rel=1e-12)      # the plant's own sums
        rows.append(TransmissibilityRow(label, s["phase"], s["frequency_hz"],
                                        *(float(batch.T[n][j]) for n in T_NAMES)))
    want = {(r.controller, r.phase): r for r in compute_indices(rows, reference=REFERENCE_LABEL)}
    got = {(r.controller, r.phase): r for r in read_indices_csv(res / "indices.csv")}
    assert set(got) == set(want)
    for k, r in want.items():
        for n in ("J_vs", "J_ws", "J_as", "J_es"):
            assert got[k].J(n) == pytest.approx(r.J(n), rel=1e-9, abs=0)
    # the controllers really differ: the comparison is not trivially passing
    assert abs(got[("mixed_fxlms", "anti")].J_ws - 1.0) > 1e-3


def test_fast_and_slow_decoding_agree_on_rclpy_bytes(graph_bag):
    bag, _ = graph_bag
    c = load_contract()
    with Bag(bag) as b:
        for key, names in (("truth", GroundTruth.names()), ("current_cmd", None),
                           ("segment", None), ("damper_stroke", None)):
            fast = b.read_vectors(c[key].name, names)
            slow = b.read_vectors(c[key].name, names, slow=True)
            assert fast.n_fallback == 0 and len(fast) > 0, key
            assert np.array_equal(fast.values, slow.values), key
            assert np.array_equal(fast.stamp, slow.stamp), key
            assert np.array_equal(fast.log_time, slow.log_time), key


def test_ctrl_c_is_one_line_exit_130_and_nothing_written(graph_bag, tmp_path):
    """SIGINT while the bag is being read (the progress bar is up): exit 130, one line, no
    output directory and no temporary one left beside it."""
    import sys
    bag, _ = graph_bag
    out = tmp_path / "res"
    status, text = interrupt_once_it_says(
        [sys.executable, "-m", "mr_halfcar_ros.offline.analyze", str(bag), "--out", str(out),
         "--slow"], b"reading", timeout=60)
    assert status == 130, text
    assert text.rstrip().endswith("mr-halfcar-analyze: interrupted")
    assert list(tmp_path.iterdir()) == []


def test_recorder_bag_chunks_carry_crcs_and_a_flipped_bit_is_reported(graph_bag, tmp_path,
                                                                       capsys):
    """Every chunk of a recorder bag carries the CRC-32 of its records (MCAP "Chunk"
    uncompressed_crc); one flipped bit in a chunk's data is an error naming the topic being read
    and the chunk's log-time span, not a changed T (exit 2, nothing written)."""
    import shutil

    from mcap.data_stream import ReadDataStream
    from mcap.reader import make_reader
    from mcap.records import Chunk
    bag, _ = graph_bag
    bad = tmp_path / "flipped"
    shutil.copytree(bag, bad)
    mcap = next(bad.glob("*.mcap"))
    with mcap.open("rb") as fh:
        summary = make_reader(fh).get_summary()
        assert summary is not None and summary.chunk_indexes
        crcs = []
        for ci in summary.chunk_indexes:
            fh.seek(ci.chunk_start_offset + 9)
            crcs.append(Chunk.read(ReadDataStream(fh)).uncompressed_crc)
    assert all(c != 0 for c in crcs), crcs
    ci = summary.chunk_indexes[0]
    data_start = ci.chunk_start_offset + 9 + 8 + 8 + 8 + 4 + 4 + len(ci.compression) + 8
    pos = data_start + ci.uncompressed_size // 2
    raw = bytearray(mcap.read_bytes())
    raw[pos] ^= 0x10
    mcap.write_bytes(bytes(raw))
    out = tmp_path / "res"
    assert analyze.main([str(bad), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    truth = load_contract()["truth"].name
    span = f"{ci.message_start_time / 1e9:.3f} s to {ci.message_end_time / 1e9:.3f} s"
    assert "CRC mismatch" in err and truth in err and span in err, err
    assert not out.exists()
