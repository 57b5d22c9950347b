#!/usr/bin/env python3
"""Benchmark: `mr-halfcar-controller` start-up, process start to the first command published.

    scripts/benchmarks/startup.py [--repeat 5] [--algorithm mixed_fxlms]

A real-time plant (`mr-halfcar-plant -p mode:=realtime`, one long segment) runs first; then,
--repeat times, `mr-halfcar-controller` is started and an observer node here records the wall
time from just before the controller's Popen to the arrival of the first command it publishes (the
command's delivery, well under 1 ms, is included). Between runs the controller is stopped with
SIGINT and the observer waits until its publisher is gone. Also printed: when the node was up
(the wall-clock stamp of its first log line, printed once parameters, gains and kernels are
ready; the rest until the first command is DDS discovery and the first sample), and the
controller's import time (time to `import mr_halfcar_ros.nodes.controller_node`).

    scripts/benchmarks/startup.py --sections help,sweep [--repeat 5] [--against TREE]

`help`: `--help` of every console command of setup.py (wall time and the child's CPU time,
user + sys, median over --repeat runs; target <= 1 s each). `sweep`: a one-scenario
`mr-halfcar-sweep --controllers passive_0A --freqs 2:2:1 --phases in --dwell 8` (target
<= 2.5 s). Each command runs as `python -c "from MODULE import main; sys.exit(main())"` with the
tree first on PYTHONPATH (what the console script does), in an empty temporary directory (a node
that ignores --help does not litter the tree) and with a timeout (a command that does not exit
within it, e.g. a node that starts instead of printing its help, is reported as such). With
`--against TREE` (another checkout, e.g. `git worktree add /tmp/main_tree main`) the same runs
are made for that tree too, interleaved run by run, and printed side by side with the ratio:
that is the before/after on a loaded machine. The CPU column is less sensitive to load than
the wall column. One untimed warm-up run per tree and command first (numba's cache, page cache).
"""

import argparse
import os
import re
import signal
import subprocess
import sys
import tempfile
import time

import benchlib

benchlib.reexec_in_venv(__file__)


SWEEP_ONE = ['--controllers', 'passive_0A', '--freqs', '2:2:1', '--phases', 'in',
             '--dwell', '8', '--quiet']


def console_scripts(tree: str) -> list:
    """(command, module, function) of the console_scripts of TREE's setup.py, without the
    short aliases (plant, controller, recorder) of the mr-halfcar-* names."""
    with open(os.path.join(tree, 'setup.py')) as f:
        text = f.read()
    out = re.findall(r"'(mr-halfcar-[\w-]+) = ([\w.]+):(\w+)'", text)
    return sorted(out)


def timed(cmd, cwd, env, timeout):
    """(wall s, child CPU s = user + sys, exit status or 'timeout') of one child process."""
    t0 = time.perf_counter()
    p = subprocess.Popen(cmd, cwd=cwd, env=env, stdout=subprocess.DEVNULL,
                         stderr=subprocess.DEVNULL, start_new_session=True)
    end = t0 + timeout
    while True:
        pid, status, ru = os.wait4(p.pid, os.WNOHANG)
        if pid:
            wall = time.perf_counter() - t0
            p.returncode = os.waitstatus_to_exitcode(status)
            return wall, ru.ru_utime + ru.ru_stime, p.returncode
        if time.perf_counter() > end:
            os.killpg(p.pid, signal.SIGINT)
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait()
            return float('nan'), float('nan'), 'timeout'
        time.sleep(0.005)


def command_runs(trees, repeat, sections, timeout):
    """--help of every command and the one-scenario sweep, per tree, interleaved."""
    jobs = []
    for name, mod, fn in console_scripts(trees[0]):
        if 'help' in sections:
            jobs.append((f'{name} --help', mod, fn, ['--help'], 1.0, timeout))
        if name == 'mr-halfcar-sweep' and 'sweep' in sections:     # its warm-up may compile
            jobs.append(('mr-halfcar-sweep (one scenario)', mod, fn, SWEEP_ONE, 2.5,
                         max(10 * timeout, 300.0)))
    res = {}
    with tempfile.TemporaryDirectory(prefix='bench_startup_') as tmp:
        for j, (label, mod, fn, extra, _, limit) in enumerate(jobs):
            for it in range(repeat + 1):                    # run 0: warm-up, not counted
                for ti, tree in enumerate(trees):
                    runs = res.setdefault((label, ti), [])
                    if any(r[2] == 'timeout' for r in runs):
                        continue                            # no point repeating a hang
                    env = dict(os.environ)
                    env['PYTHONPATH'] = os.pathsep.join([tree, env.get('PYTHONPATH', '')])
                    env['ROS_LOG_DIR'] = os.path.join(tmp, 'roslog')
                    cwd = os.path.join(tmp, f'cwd{j}_{it}_{ti}')
                    os.makedirs(cwd)
                    args = list(extra)
                    if extra is SWEEP_ONE:
                        args += ['--out', os.path.join(cwd, 'out')]
                    cmd = [sys.executable, '-c',
                           f'import sys; sys.argv[0] = {label.split()[0]!r}; '
                           f'from {mod} import {fn}; sys.exit({fn}())'] + args
                    r = timed(cmd, cwd, env, limit)
                    if it or r[2] == 'timeout':
                        runs.append(r)
        return [(label, target, [res[(label, ti)] for ti in range(len(trees))])
                for label, _, _, _, target, _ in jobs]


def print_commands(rows, trees, repeat):
    print(f'# median over {repeat} runs; {benchlib.machine()}')
    head = f'{"command":40s} {"wall s":>7s} {"cpu s":>6s}'
    if len(trees) > 1:
        head += f'   {"against":>7s} {"cpu s":>6s}   {"wall x":>6s} {"cpu x":>6s}'
        print(f'# first columns: {trees[0]}; against: {trees[1]}')
    print(head + '   target')
    for label, target, per_tree in rows:
        cells = []
        for runs in per_tree:
            if any(r[2] == 'timeout' for r in runs):
                cells.append(None)
                continue
            bad = [r[2] for r in runs if r[2] != 0]
            wall = benchlib.median([r[0] for r in runs])
            cpu = benchlib.median([r[1] for r in runs])
            cells.append((wall, cpu, bad))
        line = f'{label:40s}'
        for i, c in enumerate(cells):
            line += '  ' if i else ''
            line += ' did not exit (timeout)' if c is None else f' {c[0]:7.3f} {c[1]:6.3f}'
            if c is not None and c[2]:
                line += f' (exit {c[2][0]})'
        if len(cells) > 1 and None not in cells:
            line += f'   {cells[0][0] / cells[1][0]:6.2f} {cells[0][1] / cells[1][1]:6.2f}'
        print(line + f'   <= {target:g}', flush=True)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--repeat', type=int, default=5)
    ap.add_argument('--algorithm', default='mixed_fxlms')
    ap.add_argument('--sections', default='help,sweep,controller',
                    help='comma list from help, sweep, controller (default: all three)')
    ap.add_argument('--against', metavar='TREE',
                    help='another checkout to time the help and sweep runs of side by side')
    ap.add_argument('--timeout', type=float, default=15.0,
                    help='seconds before a command that does not exit is stopped (default 15)')
    args = ap.parse_args()
    sections = {s.strip() for s in args.sections.split(',') if s.strip()}
    unknown = sections - {'help', 'sweep', 'controller'}
    if unknown:
        sys.exit(f'--sections: unknown {", ".join(sorted(unknown))}')
    trees = [benchlib.ROOT] + ([os.path.abspath(args.against)] if args.against else [])
    if sections & {'help', 'sweep'}:
        print(f'# bench_startup: commands, {args.repeat} runs each; {benchlib.machine()}',
              flush=True)
        print_commands(command_runs(trees, args.repeat, sections, args.timeout), trees,
                       args.repeat)
    if 'controller' not in sections:
        return 0
    import rclpy
    from rclpy.experimental import EventsExecutor
    from rclpy.node import Node

    from mr_halfcar_ros.contract import load_contract
    from mr_halfcar_ros.nodes import endpoints

    domain = benchlib.private_domain() + 3
    env = benchlib.ros_env(domain)
    benchlib.set_ros_env(domain)
    print(
        f'# bench_startup: {args.repeat} controller starts ({args.algorithm}); '
        f'{benchlib.machine()}',
        flush=True,
    )
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    con = load_contract()
    node = Node('bench_startup_observer', context=ctx)
    first = []
    t = con['current_cmd']
    node.create_subscription(
        endpoints.msg_class(t.type),
        t.name,
        lambda d: first.append(time.perf_counter()) if not first else None,
        endpoints.qos_profile(t.qos),
        raw=True,
    )
    seen = []
    t = con['damper_stroke']
    node.create_subscription(
        endpoints.msg_class(t.type),
        t.name,
        lambda d: seen.append(1) if not seen else None,
        endpoints.qos_profile(t.qos),
        raw=True,
    )
    ex = EventsExecutor(context=ctx)
    ex.add_node(node)
    plant = subprocess.Popen(
        benchlib.console('mr-halfcar-plant', 'mr_halfcar_ros.nodes.plant_node')
        + [
            '--ros-args',
            '-p',
            'mode:=realtime',
            '-p',
            'frequencies:=[2.0]',
            '-p',
            'dwell:=3600.0',
            '-p',
            'eval_window:=1.0',
            '-p',
            'wait_for_controller:=0.0',
        ],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    times, up = [], []
    try:
        end = time.monotonic() + 60
        while not seen and time.monotonic() < end:
            ex.spin_once(timeout_sec=0.05)
        if not seen:
            sys.exit('the plant did not start publishing')
        for i in range(args.repeat):
            first.clear()
            t0, wall0 = time.perf_counter(), time.time()
            ctrl = subprocess.Popen(
                benchlib.console('mr-halfcar-controller', 'mr_halfcar_ros.nodes.controller_node')
                + ['--ros-args', '-p', f'algorithm:={args.algorithm}'],
                env=dict(env, RCUTILS_CONSOLE_OUTPUT_FORMAT='[{time}] [{name}]: {message}'),
                stdout=subprocess.PIPE,
                stderr=subprocess.STDOUT,
                text=True,
            )
            end = time.monotonic() + 60
            while not first and time.monotonic() < end and ctrl.poll() is None:
                ex.spin_once(timeout_sec=0.01)
            dt = first[0] - t0 if first else float('nan')
            times.append(dt)
            ctrl.send_signal(2)
            try:
                log = ctrl.communicate(timeout=20)[0]
            except subprocess.TimeoutExpired:
                ctrl.kill()
                log = ctrl.communicate()[0]
            m = re.search(r'^\[(\d+\.\d+)\] \[controller\]', log, re.M)
            up.append(float(m.group(1)) - wall0 if m else float('nan'))
            print(
                f'start {i + 1}: node up after {up[-1]:.3f} s, first command after {dt:.3f} s',
                flush=True,
            )
            end = time.monotonic() + 10
            while node.count_publishers(con['current_cmd'].name) and time.monotonic() < end:
                ex.spin_once(timeout_sec=0.05)
            end = time.monotonic() + 0.5  # drain commands still in flight
            while time.monotonic() < end:
                ex.spin_once(timeout_sec=0.05)
    finally:
        plant.send_signal(2)
        try:
            plant.wait(timeout=20)
        except subprocess.TimeoutExpired:
            plant.kill()
        ex.shutdown()
        node.destroy_node()
        rclpy.shutdown(context=ctx)
    imp = []
    for _ in range(3):
        out = subprocess.run(
            [
                sys.executable,
                '-c',
                'import time; t = time.perf_counter(); '
                'import mr_halfcar_ros.nodes.controller_node; '
                'print(time.perf_counter() - t)',
            ],
            env=env,
            capture_output=True,
            text=True,
        )
        imp.append(float(out.stdout.strip() or 'nan'))
    print(f'# median over {len(times)} starts; {benchlib.machine()}')
    print(
        f'controller start -> first command [s]   {benchlib.median(times):6.3f}   '
        f'(max {max(times):.3f})'
        f'   target <= 2'
    )
    print(
        f'  of which node up (first log line) [s]  {benchlib.median(up):6.3f}   '
        f'(max {max(up):.3f})'
    )
    print(f'  of which importing controller_node [s] {benchlib.median(imp):6.3f}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
