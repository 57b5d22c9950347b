"""Plain helpers shared by the tests (`from helpers import ...`; the fixtures are in conftest.py).

The ROS isolation itself (ROS_LOG_DIR in a temp dir, a ROS_DOMAIN_ID per pytest run and xdist
worker) is set in os.environ by conftest.py at import time; a subprocess started with `env()` /
`start_process()` inherits it, so node processes talk only to the test that started them."""
import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def console(name, module):
    """argv of a console script: the venv's installed executable if there is one, else
    `python -m module`."""
    exe = Path(sys.executable).parent / name
    return [str(exe)] if exe.exists() else [sys.executable, "-m", module]


def env():
    """The environment for a node subprocess: os.environ (with conftest's isolation) and the
    source tree first on PYTHONPATH."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    return env


# A process that a test SIGKILLs talks over UDP only (README "Failure behaviour" says the same to
# users). A kill is the one event in the suite that leaves a participant's Fast DDS shared-memory
# state (its port segments, their locks) behind for the processes that go on in that domain: a
# restarted controller came up listening on the dead segment of its predecessor's port while the
# plant wrote into the one that replaced it (it mapped /dev/shm/fastrtps_port<N> "(deleted)", the
# plant the live file of that name; a fresh reader on another port received everything).
UDP_ONLY = {"FASTDDS_BUILTIN_TRANSPORTS": "UDPv4"}


def start_process(argv, extra_env=None, **kw):
    """Popen(argv) with `env()` (and `extra_env` over it), stdout and stderr together in one
    text pipe (read it with communicate(), e.g. for an assertion message)."""
    return subprocess.Popen(argv, env=env() | (extra_env or {}), stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, **kw)


def spin_until(ex, cond, timeout=20.0, what="timed out", procs=()):
    """Spin the executor until cond() is true; fail after `timeout` s (wall) with `what` (a
    string, or a callable giving it then), or at once with its output if one of the processes
    `procs` has exited."""
    end = time.monotonic() + timeout
    while not cond():
        for p in procs:
            assert p.poll() is None, p.communicate()[0]
        assert time.monotonic() < end, what() if callable(what) else what
        ex.spin_once(timeout_sec=0.01)


class RecorderProgress:
    """What a recorder process reports on /diagnostics (once a second): the truth messages it
    wrote (`truth_received`) and the nodes whose run_params it holds (`run_params_of`), on
    its own node and executor, spun apart from the graph's: events to wait for, where a sleep
    would guess how long a busy machine's recorder needs. `graph(thing)` registers what the
    test's fixture destroys at the end."""

    def __init__(self, ros_context, graph):
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node
        self.truth = 0
        self.params_of: set[str] = set()
        self.matched: dict[str, dict[str, int]] = {}   # recorder node -> topic key -> writers
        self.values: dict[str, dict[str, str]] = {}    # recorder node -> its latest values
        self.node = graph(Node("progress_watch", context=ros_context))
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diag, 50)
        self.ex = graph(SingleThreadedExecutor(context=ros_context))
        self.ex.add_node(self.node)

    def _on_diag(self, msg):
        for st in msg.status:
            if st.name.endswith(": bag recorder"):
                self.values[st.name.rsplit(": bag recorder", 1)[0]] = {
                    kv.key: kv.value for kv in st.values}
                for kv in st.values:
                    if kv.key == "truth_received":
                        self.truth = max(self.truth, int(kv.value))
                    elif kv.key == "run_params_of":
                        self.params_of |= set(kv.value.split())
                    elif kv.key == "matched_publishers":
                        name = st.name.rsplit(": bag recorder", 1)[0]
                        self.matched[name] = {k: int(n) for k, n in
                                              (p.split(":") for p in kv.value.split())}

    def wait_for(self, n, timeout=60.0, procs=()):
        """Spin until the recorder reports at least `n` truth messages written; fail after
        `timeout` s (wall), or at once with its output if one of `procs` has exited."""
        spin_until(self.ex, lambda: self.truth >= n, timeout,
                   lambda: f"the recorder reports {self.truth} of {n} truth messages written",
                   procs)

    def wait_for_params_of(self, nodes, timeout=60.0, procs=()):
        """Spin until the recorder reports holding the run_params of every node in `nodes`."""
        spin_until(self.ex, lambda: set(nodes) <= self.params_of, timeout,
                   lambda: f"the recorder holds the run_params of {sorted(self.params_of)}, "
                           f"not of all of {sorted(nodes)}", procs)


    def wait_for_received(self, recorder, counts, timeout=60.0, procs=()):
        """Spin until recorder node `recorder` reports at least counts[key] messages of each
        topic key received (its `<key>_received` values on /diagnostics)."""
        def ok():
            got = self.values.get(recorder, {})
            return all(int(got.get(f"{k}_received", 0)) >= n for k, n in counts.items())
        spin_until(self.ex, ok, timeout, lambda: f"{recorder} reports "
                   f"{ {k: self.values.get(recorder, {}).get(f'{k}_received') for k in counts} }"
                   f" received, not {counts}", procs)

    def wait_for_matched(self, recorder, keys, timeout=60.0, procs=()):
        """Spin until recorder node `recorder` reports each of `keys` (topic key -> count)
        matched to at least that many writers, as its readers see them."""
        def ok():
            got = self.matched.get(recorder, {})
            return all(got.get(k, 0) >= n for k, n in keys.items())
        spin_until(self.ex, ok, timeout, lambda: f"{recorder} has matched "
                   f"{self.matched.get(recorder)}, not {keys}", procs)


def spin_for(ex, seconds):
    """Spin the executor for `seconds` (wall)."""
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        ex.spin_once(timeout_sec=0.01)


def plant_readings(n: int, freq: float = 2.0, current: float = 0.4) -> list:
    """n consecutive sensor rows (SensorReadings field order) of a one-scenario plant driven by
    in-phase bumps at `freq` Hz with both dampers held at `current` A: healthy input for
    controller tests."""
    import numpy as np

    from mr_halfcar_ros.model.plant import PlantSimulator
    from mr_halfcar_ros.model.road import BumpTrain
    from mr_halfcar_ros.params import load_model_params
    mp = load_model_params()
    plant = PlantSimulator(mp, BumpTrain([freq], [False], mp.road.amplitude))
    rows = []
    for _ in range(n):
        readings, _truth = plant.sample_arrays()
        rows.append(readings[0].copy())
        plant.apply_currents(np.full((1, 2), current))
        plant.advance()
    return rows


def default_sigint() -> None:
    """A `preexec_fn` for a child that a test interrupts with SIGINT: SIGINT back to its default
    disposition. pytest-xdist's workers ignore SIGINT, children inherit that, and Python then
    installs no KeyboardInterrupt handler at all; a user's shell starts commands with the
    default."""
    import signal
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def shell_status(returncode: int) -> int:
    """A child's exit status as a shell reports it: 128 + N for a death by signal N. Ctrl-C's
    status is 130 either way: a command that caught the KeyboardInterrupt and returned 130, or
    one that CPython itself ended by SIGINT at exit after catching it (CPython keeps a global
    "unhandled KeyboardInterrupt" flag that an interrupt passing through a C extension's
    PyRun_* call sets and nothing clears; seen once, a fresh-clone suite under load)."""
    return 128 - returncode if returncode < 0 else returncode


def interrupt_once_it_says(argv, marker: bytes, timeout: float = 120.0):
    """Start `argv` (SIGINT at its default, `default_sigint`), read its stderr until it says
    `marker` (the command is under way: an event, not a wait), send SIGINT; -> (exit status as
    a shell reports it, all it wrote to stderr)."""
    import signal
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            preexec_fn=default_sigint)
    seen = b""
    try:
        while marker not in seen:
            chunk = os.read(proc.stderr.fileno(), 256)
            assert chunk, (b"exited before saying " + marker + b": " + seen).decode()
            seen += chunk
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=timeout)
    finally:
        if proc.poll() is None:
            proc.kill()
    return shell_status(proc.returncode), (seen + err).decode()


def assert_same_batch(a, b):
    """Two BatchResults bit for bit: every transmissibility (NaN where both are), trace and
    clipped count."""
    import numpy as np
    assert a.T.keys() == b.T.keys() and a.traces.keys() == b.traces.keys()
    for name in a.T:
        assert np.array_equal(a.T[name], b.T[name], equal_nan=True), name
    for name in a.traces:
        assert np.array_equal(a.traces[name], b.traces[name]), name
    assert np.array_equal(a.clipped, b.clipped)
