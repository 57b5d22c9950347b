"""Helpers shared by the scripts/bench_*.py benchmarks (not part of the package).

- reexec_in_venv(): run under the project's venv (.venv, or $MR_HALFCAR_VENV) like scripts/test.
- machine(): the figures' context line (cores, CPU model, load average).
- ProcWatch: CPU time and RSS of a child process from /proc.
- stamp_ns(): header stamp of a serialized (raw=True) stamped message, without deserializing.
- ros_in_process(): the rclpy context of an in-process benchmark (plant_step, controller_step,
  recorder_step).
- full_sweep(), two_thread_throughput(): the paper's 910-scenario sweep in process, and what two
  threads of its plant periods get from this machine now (the ceiling of a threads speed-up).
"""
import contextlib
import os
import re
import statistics
import struct
import subprocess
import sys
import tempfile
import threading
import time

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def reexec_in_venv(script: str) -> None:
    venv = os.environ.get('MR_HALFCAR_VENV') or os.path.join(ROOT, '.venv')
    vpy = os.path.join(venv, 'bin', 'python')
    if os.path.realpath(sys.prefix) != os.path.realpath(venv) and os.path.exists(vpy):
        os.execv(vpy, [vpy, os.path.abspath(script)] + sys.argv[1:])
    if ROOT not in sys.path:
        sys.path.insert(0, ROOT)


def cpu_model() -> str:
    try:
        with open('/proc/cpuinfo') as f:
            for line in f:
                if line.startswith('model name'):
                    return line.split(':', 1)[1].strip()
    except OSError:
        pass
    return 'unknown'


def machine() -> str:
    load = ' '.join(f'{x:.2f}' for x in os.getloadavg())
    threads = os.environ.get('NUMBA_NUM_THREADS', 'default')
    return f'nproc={os.cpu_count()}  cpu="{cpu_model()}"  loadavg={load}  numba_threads={threads}'


def median(xs):
    xs = [x for x in xs if x == x]
    return statistics.median(xs) if xs else float('nan')


def ros_env(domain_id: int) -> dict:
    """Environment for ROS child processes: private domain, localhost discovery, temp log dir,
    and the package's Fast DDS profile (nodes/process.py) unless one is chosen, so that the
    observers and bare-bones nodes here announce themselves as the package's nodes do."""
    from mr_halfcar_ros.nodes.process import discovery_profile_default

    env = dict(os.environ)
    env['ROS_DOMAIN_ID'] = str(domain_id)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    discovery_profile_default(env)
    env.setdefault('ROS_LOG_DIR', os.path.join('/tmp', f'mr_halfcar_bench_roslog_{os.getuid()}'))
    env['PYTHONPATH'] = os.pathsep.join([ROOT, env.get('PYTHONPATH', '')]).rstrip(os.pathsep)
    return env


def set_ros_env(domain_id: int) -> None:
    os.environ.update(ros_env(domain_id))


def private_domain() -> int:
    """A domain id unlikely to collide with the test suite's (pid based) or another bench run."""
    return 150 + os.getpid() % 60


@contextlib.contextmanager
def ros_in_process(name: str):
    """An in-process benchmark's rclpy context (plant_step, controller_step, recorder_step): a
    private ROS_DOMAIN_ID, ROS_LOG_DIR in a temporary directory unless set, warn-level logs;
    prints the machine and the package benchmarked; shut down on the way out."""
    set_ros_env(private_domain())
    os.environ.setdefault("ROS_LOG_DIR", tempfile.mkdtemp(prefix=f"{name}_log_"))
    import rclpy

    import mr_halfcar_ros
    ctx = rclpy.Context()
    rclpy.init(context=ctx, args=["--ros-args", "--log-level", "warn"])
    try:
        print(machine())
        print(f"package: {os.path.dirname(mr_halfcar_ros.__file__)}")
        yield ctx
    finally:
        rclpy.shutdown(context=ctx)


def console(name: str, module: str) -> list:
    exe = os.path.join(os.path.dirname(sys.executable), name)
    return [exe] if os.path.exists(exe) else [sys.executable, '-m', module]


_TICK = os.sysconf('SC_CLK_TCK')


class ProcWatch:
    """CPU seconds (utime+stime) and RSS (bytes) of one process, read from /proc/<pid>."""

    def __init__(self, pid: int) -> None:
        self.pid = pid

    def cpu_s(self) -> float:
        with open(f'/proc/{self.pid}/stat') as f:
            fields = f.read().rsplit(')', 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / _TICK

    def rss(self) -> int:
        with open(f'/proc/{self.pid}/status') as f:
            for line in f:
                if line.startswith('VmRSS:'):
                    return int(line.split()[1]) * 1024
        return 0


def stamp_ns(data: bytes) -> int:
    """header.stamp of CDR bytes (4-byte encapsulation header, then int32 sec, uint32 nanosec)."""
    sec, nsec = struct.unpack_from('<iI', data, 4)
    return sec * 1_000_000_000 + nsec


def percentile(values, q):
    import numpy as np
    v = np.asarray(values, dtype=float)
    return float(np.percentile(v, q)) if v.size else float('nan')


def run_sweep_cli(extra, out, **env_overrides):
    """`mr-halfcar-sweep --out OUT --quiet EXTRA...` in a child process: its process wall time,
    its own run_batch wall time and rate (parsed from its output), scenarios and peak RSS."""
    cmd = console('mr-halfcar-sweep', 'mr_halfcar_ros.offline.sweep')
    cmd += ['--out', out, '--quiet', *extra]
    env = dict(os.environ, **env_overrides)
    env['PYTHONPATH'] = os.pathsep.join([ROOT, env.get('PYTHONPATH', '')]).rstrip(os.pathsep)
    t0 = time.perf_counter()
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env)
    text = p.stdout.read()
    _, status, ru = os.wait4(p.pid, 0)
    wall = time.perf_counter() - t0
    if status != 0:
        sys.exit(f'mr-halfcar-sweep {" ".join(extra)} failed:\n{text}')
    m = re.search(r'wall time ([\d.]+) s for (\d+) scenarios x ([\d.]+) s = ([\d.]+) scenario-s: '
                  r'([\d.]+) scenario-s per wall-s', text)
    if not m:
        sys.exit(f'cannot parse the sweep output:\n{text}')
    return dict(process_wall_s=wall, batch_wall_s=float(m.group(1)), n=int(m.group(2)),
                rate=float(m.group(5)), peak_rss_mb=ru.ru_maxrss * 1024 / 1e6)


def full_sweep():
    """(model params, scenarios) of the default sweep: 5 controllers x 2 phases x 91 frequencies,
    as mr-halfcar-sweep builds it."""
    import numpy as np

    from mr_halfcar_ros.offline import batch
    from mr_halfcar_ros.params import load_controller_params, load_model_params

    mp, base = load_model_params(), load_controller_params()
    sc = []
    for a in ('passive', 'skyhook', 'skyhook2d_heave', 'skyhook2d_pitch', 'mixed_fxlms'):
        sc += batch.sweep_scenarios([base.replace(algorithm=a)], ['in', 'anti'],
                                    np.arange(1.0, 10.05, 0.1))
    return mp, sc


def two_thread_throughput(sc, mp, calls):
    """Work per wall second of two threads each running `calls` plant periods of all rows of
    scenarios `sc` at once, over one thread alone (the fastest of 3 runs each, alternating):
    2.0 = two free cores, 1.0 = the second core is busy with something else."""
    import numpy as np

    from mr_halfcar_ros.accel import rows
    from mr_halfcar_ros.offline import batch
    from mr_halfcar_ros.offline.pipeline import PipelinedLoop
    _, _, plant, groups = batch.prepare(sc, mp)
    loops = [PipelinedLoop(plant, groups, calls + 1, 0, (), ('v_s',), 1) for _ in range(2)]
    for lp in loops:
        lp.x[:] = 1e-3
        lp.commands[:] = 0.5 * mp.bouc_wen.i_max

    def periods(lp):
        ctl = np.zeros(rows.CTL_SIZE, dtype=np.int64)
        for k in range(calls):
            rows.start_job(ctl, k + 1, 0, lp.n, k, (k + 1) % len(lp.ring_truth), rows.CHUNK)
            rows.take_chunks(ctl, k + 1, False, *lp._args())

    one, two = [], []
    for _ in range(3):
        t0 = time.perf_counter()
        periods(loops[0])
        one.append(time.perf_counter() - t0)
        th = [threading.Thread(target=periods, args=(lp,)) for lp in loops]
        t0 = time.perf_counter()
        for t in th:
            t.start()
        for t in th:
            t.join()
        two.append(time.perf_counter() - t0)
    return 2 * min(one) / min(two)
