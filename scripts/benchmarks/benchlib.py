"""Helpers shared by the scripts/bench_*.py benchmarks (not part of the package).

- reexec_in_venv(): run under the project's venv (.venv, or $MR_HALFCAR_VENV) like scripts/test.
- machine(): the figures' context line (cores, CPU model, load average).
- ProcWatch: CPU time and RSS of a child process from /proc.
- stamp_ns(): header stamp of a serialized (raw=True) stamped message, without deserializing.
"""
import os
import re
import statistics
import struct
import subprocess
import sys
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
    """Environment for ROS child processes: private domain, localhost discovery, temp log dir."""
    env = dict(os.environ)
    env['ROS_DOMAIN_ID'] = str(domain_id)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env.setdefault('ROS_LOG_DIR', os.path.join('/tmp', f'mr_halfcar_bench_roslog_{os.getuid()}'))
    env['PYTHONPATH'] = os.pathsep.join([ROOT, env.get('PYTHONPATH', '')]).rstrip(os.pathsep)
    return env


def set_ros_env(domain_id: int) -> None:
    os.environ.update(ros_env(domain_id))


def private_domain() -> int:
    """A domain id unlikely to collide with the test suite's (pid based) or another bench run."""
    return 150 + os.getpid() % 60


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
