"""mr-halfcar-tune: the search space, the batched evaluation, real SQLite studies (create, carry
on after a killed process, refuse bad input without touching them) and the outputs."""
import hashlib
import sqlite3
import subprocess
import sys
import time
from contextlib import closing

import numpy as np
import optuna
import pytest
import yaml
from optuna.storages import RetryHeartbeatStaleTrialCallback
from optuna.trial import TrialState

from mr_halfcar_ros.nodes.run_plan import controller_values
from mr_halfcar_ros.offline.tune import main
from mr_halfcar_ros.offline.tune.evaluate import BatchEvaluator
from mr_halfcar_ros.offline.tune.space import tunable
from mr_halfcar_ros.offline.tune.spec import spec_from_mapping
from mr_halfcar_ros.params import ControllerParams, ParameterError, load_controller_params

SWEEP = {"freqs": "2.0:4.0:2.0", "dwell": 0.5, "eval_window": 0.25}     # 2 x 2 scenarios
SPEC = {"controller": {"algorithm": "skyhook", "ideal_sensing": True},
        "space": {"g_f": {"low": 0.0, "high": 6000.0}, "g_r": {"low": 0.0, "high": 6000.0}},
        "objective": {"J_avg": 1.0, "J_as_in": 0.25},
        "constraints": {"stroke_peak": 0.05, "clipped": 0.0},
        "sweep": SWEEP, "study": {"trials": 6, "batch": 3, "seed": 1}}


def _write(path, spec):
    path.write_text(yaml.safe_dump(spec))
    return path


def _study(out, name="spec"):
    return optuna.load_study(study_name=name, storage=f"sqlite:///{out / 'study.db'}")


def _complete(study):
    return study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))


def _digest(path):
    return hashlib.sha256(path.read_bytes()).hexdigest()


@pytest.fixture(scope="module")
def tuned(tmp_path_factory):
    """A finished 6-trial study (two batches of 3) in out/study.db."""
    d = tmp_path_factory.mktemp("tune")
    spec = _write(d / "spec.yaml", SPEC)
    rc = main([str(spec), "--out", str(d / "out"), "--quiet"])
    return rc, spec, d / "out"


def test_tunable_reads_the_ranges_of_controller_params():
    cp = load_controller_params()
    t = tunable(cp, "g_f")
    assert (t.type, t.lo, t.hi) == (float, 0.0, 1e5)
    assert tunable(cp, "fxlms_taps").type is int
    with pytest.raises(ParameterError, match="unknown parameter 'g_x'.*g_f"):
        tunable(cp, "g_x")
    with pytest.raises(ParameterError, match="cannot be tuned"):
        tunable(cp, "algorithm")


def test_law_parameters_are_tunable_by_their_dotted_names_from_the_laws_declarations():
    """A law's own parameters (built-in or plug-in: the registry finds both) are tuned by name,
    over the range the law declares; one batch then evaluates them like any field."""
    cp = load_controller_params()
    t = tunable(cp, "hybrid.alpha")
    assert (t.type, t.lo, t.hi) == (float, 0.0, 1.0)         # alpha in [0, 1]: the blend
    with pytest.raises(ParameterError, match="unknown parameter 'hybrid.beta'.*hybrid.alpha"):
        tunable(cp, "hybrid.beta")
    with pytest.raises(ParameterError, match="nowhere_xyz"):
        tunable(cp, "nowhere_xyz.gain")
    spec = spec_from_mapping({**SPEC, "controller": {"algorithm": "hybrid", "ideal_sensing": True},
                              "space": {"hybrid.alpha": {"low": 0.0, "high": 1.0}},
                              "constraints": {}})
    configs = [spec.base.replace(**{"hybrid.alpha": a}) for a in (0.0, 1.0)]
    assert [c.law_values("hybrid")["alpha"] for c in configs] == [0.0, 1.0]


def test_spec_rejects_ranges_and_metrics_it_cannot_use():
    def bad(**section):
        with pytest.raises(ParameterError) as exc:
            spec_from_mapping({**SPEC, **section})
        return str(exc.value)
    assert "outside what g_f allows" in bad(space={"g_f": {"low": -1.0, "high": 10.0}})
    assert "log range needs low > 0" in bad(space={"g_f": {"low": 0.0, "high": 9.0, "log": True}})
    assert "unknown metric(s) J_nope" in bad(objective={"J_nope": 1.0})
    assert "J_ws_anti" not in str(spec_from_mapping(
        {**SPEC, "objective": {"J_vs_in": 1.0}, "constraints": {},
         "sweep": {**SWEEP, "phases": ["in"]}}).objective)
    assert "both fixed" in bad(controller={"algorithm": "skyhook", "g_f": 5.0})


def test_one_batch_gives_each_configuration_what_it_gets_alone():
    spec = spec_from_mapping(SPEC)
    ref = spec.base.replace(algorithm="passive", passive_current=0.0)
    a, b = spec.base.replace(g_f=500.0, g_r=300.0), spec.base.replace(g_f=4000.0, g_r=2500.0)
    together = BatchEvaluator(spec.mp, spec.sweep, ref, strokes=True)
    both = together.evaluate([a, b, a])
    alone = BatchEvaluator(spec.mp, spec.sweep, ref, strokes=True).evaluate([b])
    assert together.n_scenarios == 3 * 4          # a, b and the reference, in one run
    assert both[0] == both[2]
    for name, value in alone[0].items():
        assert both[1][name] == pytest.approx(value, rel=1e-9, abs=1e-12), name
    assert both[0]["J_avg"] != pytest.approx(both[1]["J_avg"], rel=1e-6)
    assert 0.0 < both[1]["stroke_peak"] < 0.1


def test_tune_writes_a_study_and_the_node_params_file(tuned):
    rc, _, out = tuned
    assert rc == 0
    assert {p.name for p in out.iterdir()} == {"study.db", "best_params.yaml", "history.png",
                                               "importances.png", "summary.md"}
    study = _study(out)
    trials = _complete(study)
    assert len(trials) == 6 == len(study.trials)
    for t in trials:
        assert 0.0 <= t.params["g_f"] <= 6000.0 and 0.0 <= t.params["g_r"] <= 6000.0
        assert t.value == pytest.approx(t.user_attrs["J_avg"] + 0.25 * t.user_attrs["J_as_in"])
        assert set(t.constraints) == {"stroke_peak", "clipped"}
    values = controller_values(out / "best_params.yaml")       # what the node reads
    best = study.best_trial
    assert values == {"algorithm": "skyhook", "ideal_sensing": True, **best.params}
    cp = load_controller_params(overrides=values)
    assert isinstance(cp, ControllerParams) and cp.g_f == best.params["g_f"]
    summary = (out / "summary.md").read_text()
    assert f"Trial #{best.number}" in summary and "trials/s" in summary
    assert (out / "history.png").read_bytes()[:4] == b"\x89PNG"


def test_a_bigger_target_carries_the_study_on(tuned, tmp_path):
    _, spec, out = tuned
    copy = tmp_path / "out"
    copy.mkdir()
    (copy / "study.db").write_bytes((out / "study.db").read_bytes())
    assert main([str(spec), "--out", str(copy), "--trials", "8", "--batch", "2",
                 "--quiet"]) == 0
    numbers = sorted(t.number for t in _complete(_study(copy)))
    assert numbers == list(range(8))


def _bad_runs(spec_path, tmp_path):
    broken = dict(SPEC)
    yield "unknown", [str(_write(tmp_path / "u.yaml", {**broken, "space": {"g_x": {
        "low": 0.0, "high": 1.0}}}))], "unknown parameter 'g_x'"
    yield "range", [str(_write(tmp_path / "r.yaml", {**broken, "space": {"g_f": {
        "low": 0.0, "high": 2e5}}}))], "outside what g_f allows"
    yield "zero", [str(spec_path), "--trials", "0"], "trials = 0"
    yield "negative", [str(_write(tmp_path / "n.yaml", {**broken, "study": {"trials": -3}}))], \
        "trials = -3"
    yield "objective", [str(_write(tmp_path / "o.yaml", {**broken, "objective": {
        "J_vs_in": 1.0}}))], "made with another"
    yield "cmaes1d", [str(_write(tmp_path / "c.yaml", {**broken, "space": {"g_f": {
        "low": 0.0, "high": 10.0}}})), "--sampler", "cmaes"], "cmaes needs at least 2"


@pytest.mark.parametrize("storage, message", [
    ("sqlite:////nonexistent/dir/study.db", "cannot open the database"),
    ("postgresql://tuner:pw@127.0.0.1:9/halfcar", "--storage postgresql://"),
    ("nosuchdb://x", "--storage nosuchdb://x")])
def test_an_unreachable_database_is_one_line_and_writes_nothing(tuned, tmp_path, capsys,
                                                               storage, message):
    _, spec, _ = tuned
    out = tmp_path / "never"
    assert main([str(spec), "--out", str(out), "--storage", storage, "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: ") and message in err[0]
    assert not out.exists()


def test_bad_input_is_one_line_and_leaves_the_study_untouched(tuned, tmp_path, capsys):
    _, spec, out = tuned
    before = _digest(out / "study.db"), sorted(p.name for p in out.iterdir())
    for name, args, message in _bad_runs(spec, tmp_path):
        # the file's stem names the study: point the bad files at the existing one
        argv = [*args, "--out", str(out), "--study-name", "spec", "--quiet"]
        assert main(argv) == 2, name
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("error: ") and message in err[0], (name, err)
        assert (_digest(out / "study.db"), sorted(p.name for p in out.iterdir())) == before, name
        if name != "objective":    # bad on its own, not only against this study
            fresh = tmp_path / f"fresh_{name}"
            assert main([*args, "--out", str(fresh), "--quiet"]) == 2, name
            capsys.readouterr()
            assert not fresh.exists(), name


def test_cmaes_runs_a_generation_per_batch(tmp_path):
    spec = _write(tmp_path / "cma.yaml", {**SPEC, "study": {"sampler": "cmaes", "trials": 4,
                                                            "batch": 2}})
    assert main([str(spec), "--out", str(tmp_path / "out"), "--quiet"]) == 0
    study = _study(tmp_path / "out", "cma")
    assert len(_complete(study)) == 4
    assert any(k.startswith("cma:") for t in study.trials for k in t.system_attrs)


def _held(out):
    """(complete, running with a heartbeat) trial numbers in out/study.db, or None before it
    has them: read through a read-only sqlite3 connection, which cannot race the child creating
    the tables (Optuna's storage would create them too)."""
    if not (out / "study.db").exists():
        return None
    try:
        with closing(sqlite3.connect(f"file:{out / 'study.db'}?mode=ro", uri=True)) as db:
            rows = db.execute("SELECT number, state, EXISTS (SELECT 1 FROM trial_heartbeats h "
                              "WHERE h.trial_id = t.trial_id) FROM trials t").fetchall()
    except sqlite3.OperationalError:        # no table yet, or locked by a writer
        return None
    return ([n for n, state, _ in rows if state == "COMPLETE"],
            [n for n, state, beat in rows if state == "RUNNING" and beat])


@pytest.mark.filterwarnings("ignore::optuna.exceptions.ExperimentalWarning")
def test_a_killed_study_fails_its_stale_trials_and_carries_on_when_rerun(tmp_path):
    """Kill -9 a real tuning process while its study holds complete trials and a RUNNING batch
    (polling the SQLite study, never timing the child). The same command then carries on: the
    batch the killed process left RUNNING goes stale (no heartbeat for `grace` s), is failed
    and its parameters are retried, and the study ends with the requested complete trials. A
    trial of that batch may not have beaten yet when the kill comes (seen once with a CPU-bound
    process beside the suite): it is one of the killed ones too; one killed before its first
    parameter was suggested has none to repeat, and its retry draws its own."""
    spec = _write(tmp_path / "spec.yaml", {**SPEC, "constraints": {},
                                           "study": {"trials": 16, "batch": 2, "seed": 3,
                                                     "heartbeat": 1, "grace": 2}})
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "mr_halfcar_ros.offline.tune", str(spec), "--out", str(out),
           "--quiet"]
    with open(tmp_path / "child.log", "wb") as log:
        child = subprocess.Popen(cmd, stderr=log, stdout=subprocess.DEVNULL)
    try:
        while (held := _held(out)) is None or not (held[0] and held[1]):
            assert child.poll() is None, (tmp_path / "child.log").read_text()
            time.sleep(0.02)
    finally:
        child.kill()
        child.wait()
    complete, running = _held(out)
    assert running and 1 <= len(complete) < 16
    # every trial the kill left RUNNING, with a heartbeat or (asked in the same batch, killed
    # before its first beat) without one: the rerun beats each once, so all of them go stale
    killed = {t.number: t.params for t in _study(out).trials if t.state == TrialState.RUNNING}
    assert set(running) <= set(killed)
    assert main([str(spec), "--out", str(out), "--quiet"]) == 0
    study = _study(out)
    complete = _complete(study)
    assert len(complete) == 16
    assert not study.get_trials(states=(TrialState.RUNNING,))
    assert len({(t.params["g_f"], t.params["g_r"]) for t in complete}) == 16
    assert np.isfinite([t.value for t in complete]).all()
    for number, params in killed.items():
        assert study.trials[number].state == TrialState.FAIL, number
        retries = [t for t in study.trials
                   if RetryHeartbeatStaleTrialCallback.retried_trial_number(t) == number]
        if params:
            assert [(t.state, t.params) for t in retries] == [(TrialState.COMPLETE, params)]
        else:       # killed between ask and its first suggestion (seen in a full suite run):
            # nothing to repeat, so its retry draws its own point and completes it
            assert [(t.state, sorted(t.params)) for t in retries] == [
                (TrialState.COMPLETE, ["g_f", "g_r"])]
    assert len(study.trials) == 16 + len(killed)      # the stale ones are the only extra


def test_a_short_grace_is_refused(tmp_path, capsys):
    spec = _write(tmp_path / "g.yaml", {**SPEC, "study": {"heartbeat": 5, "grace": 5}})
    assert main([str(spec), "--out", str(tmp_path / "out"), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "study.grace = 5: must be longer" in err[0]
    assert not (tmp_path / "out").exists()


def test_the_shipped_tuning_file_is_valid():
    """The embedded default (what `mr-halfcar-tune --out DIR` runs from a fresh clone) passes
    the same checks as any file: the quarter-Skyhook gains on J_avg under the stroke limit."""
    from mr_halfcar_ros.config import config_path
    from mr_halfcar_ros.offline.tune.cli import DEFAULT_SPEC
    from mr_halfcar_ros.offline.tune.spec import load_spec
    spec = load_spec(config_path(DEFAULT_SPEC))
    assert [d.name for d in spec.space] == ["g_f", "g_r"] and spec.base.algorithm == "skyhook"
    assert spec.objective == {"J_avg": 1.0} and spec.constraints == {"stroke_peak": 0.05}
    assert spec.sampler == "tpe" and spec.grace > spec.heartbeat
