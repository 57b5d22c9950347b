"""mr-halfcar-montecarlo: the uncertainty file's checks, the draws, and the Dask runs (a real
2-worker LocalCluster): bit-for-bit the plain in-process result, also after a worker process is
killed in the middle of a chunk."""
import csv
import os
import signal
import socket
import threading

import numpy as np
import pytest
import yaml
from distributed.diagnostics.plugin import SchedulerPlugin

from mr_halfcar_ros.offline.montecarlo import execute
from mr_halfcar_ros.offline.montecarlo.cli import main
from mr_halfcar_ros.offline.montecarlo.sampling import draw, make_samples, unit_samples
from mr_halfcar_ros.offline.montecarlo.spec import parse_experiment
from mr_halfcar_ros.offline.montecarlo.work import make_plan
from mr_halfcar_ros.params import load_controller_params, load_model_params

SMALL = {
    "samples": 4, "seed": 7, "method": "sobol", "controllers": ["skyhook"],
    "phases": ["in", "anti"],
    "excitation": {"freqs": "1.5:2.5:1.0", "dwell": 1.0, "eval_window": 0.5},
    "parameters": {
        "vehicle.m_s": {"dist": "uniform", "low": 300.0, "high": 400.0},
        "vehicle.k_uf": {"dist": "normal", "mean": 169000.0, "std": 8000.0},
        "bouc_wen.c_poly": {"dist": "truncnorm", "mean": 1.0, "std": 0.05,
                            "low": 0.9, "high": 1.1},
        "sensors.accel_noise_std": {"dist": "uniform", "low": 0.0, "high": 0.05},
    },
}
MP = load_model_params()


def _write(tmp_path, data, name="u.yaml"):
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data))
    return str(path)


def _with(**changes):
    data = yaml.safe_load(yaml.safe_dump(SMALL))
    for key, value in changes.items():
        if key.startswith("p:"):
            data["parameters"][key[2:]] = value
        else:
            data[key] = value
    return data


@pytest.mark.parametrize("data, extra, message", [
    (_with(**{"p:vehicle.m_sprung": {"dist": "uniform", "low": 1.0, "high": 2.0}}), [],
     "unknown parameter 'vehicle.m_sprung'"),
    (_with(**{"p:tyre.k": {"dist": "uniform", "low": 1.0, "high": 2.0}}), [],
     "unknown parameter 'tyre.k'"),
    (_with(**{"p:vehicle.m_s": {"dist": "uniform", "low": -10.0, "high": 400.0}}), [],
     "outside the allowed range (> 0)"),
    (_with(**{"p:vehicle.k_sf": {"dist": "normal", "mean": 100.0, "std": 50.0}}), [],
     "outside the allowed range (>= 0)"),
    (_with(**{"p:vehicle.alpha_mr_f_deg": {"dist": "uniform", "low": 60.0, "high": 95.0}}), [],
     "outside the allowed range (<= 90)"),
    (_with(**{"p:vehicle.m_s": {"dist": "lognormal", "mean": 1.0, "std": 1.0}}), [],
     "unknown distribution 'lognormal'"),
    (_with(**{"p:bouc_wen.alpha_poly": {"dist": "normal", "mean": 1.0, "std": 0.5}}), [],
     "scale factor reaches"),
    (_with(**{"p:timing.substeps": {"dist": "uniform", "low": 1.0, "high": 8.0}}), [],
     "timing parameters cannot be uncertain"),
    (_with(samples=0), [], "samples = 0"),
    (_with(samples=-3), [], "samples = -3"),
    (SMALL, ["--samples", "0"], "--samples = 0"),
    (_with(method="random"), [], "method = 'random'"),
    (_with(excitation={"freqs": 3661}), [], "excitation.freqs = 3661"),
])
def test_bad_input_is_one_line_exit_2_nothing_written(tmp_path, capsys, data, extra, message):
    out = tmp_path / "out"
    rc = main([_write(tmp_path, data), "--out", str(out), "--scheduler", "none", "--quiet",
               *extra])
    err = capsys.readouterr().err
    assert rc == 2
    assert err.startswith("error: ") and err.count("\n") == 1, err
    assert message in err
    assert not out.exists()


def test_unreachable_scheduler_is_one_line_exit_2_nothing_written(tmp_path, capsys):
    with socket.socket() as s:          # a port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    out = tmp_path / "out"
    rc = main([_write(tmp_path, SMALL), "--out", str(out), "--quiet",
               "--scheduler", f"tcp://127.0.0.1:{port}", "--timeout", "1"])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and "cannot reach the Dask scheduler" in err, err
    assert not out.exists()


def test_parquet_is_written_when_pyarrow_is_there_else_refused(tmp_path, capsys):
    out = tmp_path / "out"
    args = [_write(tmp_path, _with(samples=1)), "--out", str(out), "--scheduler", "none",
            "--quiet", "--no-plots", "--format", "parquet"]
    try:
        import pyarrow.parquet as pq
    except ImportError:
        assert main(args) == 2
        assert "needs pyarrow" in capsys.readouterr().err and not out.exists()
        return
    assert main(args) == 0
    table = pq.read_table(out / "samples.parquet").to_pydict()
    assert table["controller"] == ["skyhook", "skyhook"] and table["phase"] == ["in", "anti"]


def test_draws_are_seeded_inside_their_support_and_stratified():
    exp = parse_experiment(SMALL, MP)
    a, b = draw(exp), draw(exp)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, draw(parse_experiment(_with(seed=8), MP)))
    assert np.array_equal(draw(exp, 8)[:4], a)          # Sobol: N samples prefix N' > N
    for j, d in enumerate(exp.parameters):
        lo, hi = d.support
        assert np.all((lo <= a[:, j]) & (a[:, j] <= hi))
    u = unit_samples("lhs", 3, 10, seed=1)              # one point per 1/N stratum
    assert all(sorted(np.floor(u[:, j] * 10).astype(int)) == list(range(10)) for j in range(3))
    s = make_samples(exp, MP)[1]
    assert s.mp.vehicle.m_s == a[1, 0] and s.mp.vehicle.k_uf == a[1, 1]
    assert s.mp.bouc_wen.c_poly == tuple(c * a[1, 2] for c in MP.bouc_wen.c_poly)
    assert s.mp.bouc_wen.alpha_poly == MP.bouc_wen.alpha_poly


def test_dask_run_is_bit_identical_to_the_plain_run(tmp_path):
    path = _write(tmp_path, SMALL)
    plain, dask = tmp_path / "plain", tmp_path / "dask"
    assert main([path, "--out", str(plain), "--scheduler", "none", "--chunk", "3",
                 "--quiet", "--no-plots"]) == 0
    assert main([path, "--out", str(dask), "--workers", "2", "--chunk", "1", "--quiet"]) == 0
    for name in ("samples.csv", "percentiles.csv", "sensitivity.csv"):
        assert (plain / name).read_bytes() == (dask / name).read_bytes(), name
    assert (dask / "ecdf.png").stat().st_size > 0 and (dask / "sensitivity.png").exists()
    with (plain / "samples.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert [int(r["sample"]) for r in rows] == [0, 0, 1, 1, 2, 2, 3, 3]
    assert len({r["J_vs"] for r in rows}) == 8          # every vehicle and phase differs
    j_vs = np.array([float(r["J_vs"]) for r in rows if r["phase"] == "in"])
    with (plain / "percentiles.csv").open() as fh:
        p = next(r for r in csv.DictReader(fh) if r["phase"] == "in" and r["index"] == "J_vs")
    assert float(p["p50"]) == float(np.median(j_vs)) and int(p["n"]) == 4


def _worker_settings():
    import dask
    import numba
    return (numba.config.NUMBA_NUM_THREADS, dask.config.get("distributed.worker.profile.enabled"),
            dask.config.get("distributed.admin.tick.interval"))


class _Watch(SchedulerPlugin):
    """Sees, in the scheduler, each chunk task sent to a worker and each worker removed."""
    def __init__(self, scheduler):
        self.scheduler = scheduler
        self.processing = []                # (key, worker address)
        self.removed = []
        self.first = threading.Event()

    def transition(self, key, start, finish, *args, **kwargs):
        if finish == "processing" and str(key).startswith(execute.KEY_PREFIX):
            self.processing.append((key, self.scheduler.tasks[key].processing_on.address))
            self.first.set()

    def remove_worker(self, scheduler, worker, **kwargs):
        self.removed.append(worker)


def test_a_killed_worker_is_rerun_and_the_result_is_identical(tmp_path):
    exp = parse_experiment(SMALL, MP)
    samples = make_samples(exp, MP)
    plan = make_plan(exp.controllers, load_controller_params(), exp.phases, exp.freqs,
                     exp.dwell, exp.eval_window)
    expected = execute.run_plain(samples, plan, size=2)
    got, failed = [], []
    with execute.local_cluster(2) as client:
        # each worker: numba single-threaded, no stack profiler, a 1 s event-loop tick (the
        # LocalCluster's settings, handed over by the nanny)
        assert set(client.run(_worker_settings).values()) == {(1, False, "1s")}
        pids = client.run(os.getpid)
        watch = _Watch(client.cluster.scheduler)
        client.cluster.scheduler.add_plugin(watch, name="montecarlo-test-watch")

        def run():
            try:
                got.extend(execute.run_dask(client, samples, plan, size=1))
            except BaseException as exc:    # noqa: BLE001 - reported by the assert below
                failed.append(exc)

        runner = threading.Thread(target=run)
        runner.start()
        assert watch.first.wait(120), "no chunk was ever sent to a worker"
        key, victim = watch.processing[0]
        os.kill(pids[victim], signal.SIGKILL)   # the worker process, mid-chunk
        runner.join(300)
        assert not runner.is_alive() and not failed, failed
        # the same cluster as a running one (--scheduler ADDR), against the plain command
        path = _write(tmp_path, SMALL)
        assert main([path, "--out", str(tmp_path / "remote"), "--quiet", "--no-plots",
                     "--scheduler", client.scheduler.address]) == 0
    assert main([path, "--out", str(tmp_path / "plain"), "--quiet", "--no-plots",
                 "--scheduler", "none"]) == 0
    assert ((tmp_path / "remote" / "samples.csv").read_bytes()
            == (tmp_path / "plain" / "samples.csv").read_bytes())
    assert victim in watch.removed
    assert [k for k, _ in watch.processing].count(key) >= 2     # the lost chunk ran again
    assert got == expected


def test_the_shipped_uncertainty_file_is_valid_and_its_draws_stay_in_their_supports():
    """The embedded example (what a fresh clone runs) passes the same checks as any file, and
    its 64 Sobol vehicles each hold the drawn values, inside the declared truncations."""
    from mr_halfcar_ros.config import config_path
    data = yaml.safe_load(config_path("uncertainty_example.yaml").read_text())
    exp = parse_experiment(data, MP)
    samples = make_samples(exp, MP)
    assert len(samples) == exp.samples == 64 and [s.index for s in samples] == list(range(64))
    m_s = np.array([s.mp.vehicle.m_s for s in samples])
    assert 290.0 <= m_s.min() < m_s.max() <= 420.0          # truncnorm, low 290, high 420
    t_mr = np.array([s.mp.bouc_wen.t_mr for s in samples])
    assert 0.008 <= t_mr.min() < t_mr.max() <= 0.020
    assert len({float(v) for v in m_s}) == 64                # every vehicle differs
