#!/usr/bin/env python3
"""Benchmark: the real-time graph, plant and controller as two OS processes on the wall clock.

    scripts/benchmarks/realtime.py [--duration 60] [--repeat 3] [--algorithm mixed_fxlms]
                                   [--load N] [--cross]

Starts `mr-halfcar-plant --ros-args -p mode:=realtime` (one segment of --duration s) and
`mr-halfcar-controller` (sensor-based, trigger 'sample') on a private ROS_DOMAIN_ID with
ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST. An observer node in this (third) process subscribes to
the last sensor topic the plant publishes per period (damper_stroke), the commands and
/diagnostics, and records wall arrival times and header stamps. The first --warmup s are dropped.

Figures (per run; the summary line is the median over runs):
- plant rate: sensor messages per wall second at the observer (and the plant's own step_rate_hz);
- plant period p99: the plant's own timer periods (diagnostics period_p99_ms, 1 s windows: the
  median and the worst window) and, pessimistic, the observer's inter-arrival times;
- controller period p99 and share of periods > 3 ms: command inter-arrival times at the observer;
- sample-to-command latency p99: the plant's command_latency (sample published -> its command
  received, both on the plant's clock; diagnostics, 1 s windows: median and worst); the observer's
  (command arrival - arrival of the sample with the same stamp) as a cross-check;
- CPU % of one core per node: /proc utime+stime over the measured window; RSS at the end.
The observer itself costs CPU on the same 2 cores (~10-20 % of a core).

--cross adds, after each pair, two more runs: our plant with the bare-bones controller (C)
and the bare-bones plant with our controller (D). A node's CPU here depends on its partner
(BENCHMARKS.md, sixteenth round), so the pair ratio above is not each node's own cost alone:
C and D give each of our nodes against its bare-bones counterpart beside the same partner
(controller A/C and D/B, plant A/D and C/B).

--load N starts N CPU-bound processes (`while True: pass`, normal priority) beside each run,
graph and bare-bones alike, and stops them after it: the nodes' own rates (plant step_rate_hz,
controller command_rate_hz from /diagnostics) should then stay within 1 % of 1000 / 500 Hz.
The last column is graph / bare-bones: the median over the runs of each run's ratio to the
bare-bones pair measured right after it (as lockstep.py's overheads), so that the VM's speed,
which drifts from minute to minute, cancels within each pair; the runs' own ratios follow it.
"""

import argparse
import os
import signal
import subprocess
import sys
import tempfile
import time

import benchlib

benchlib.reexec_in_venv(__file__)


def start_load(n):
    """n busy-looping processes (the --load option)."""
    return [subprocess.Popen([sys.executable, '-c', 'while True: pass']) for _ in range(n)]


def stop_load(procs):
    for p in procs:
        p.kill()
        p.wait()


def run_once(args, domain, bare=False, plant=None, controller=None):
    """One run: our nodes, or with `bare` the bare-bones pair; `plant` / `controller`
    ('ours' or 'bare') choose each node on its own (the --cross pairings)."""
    kind = 'bare' if bare else 'ours'
    load = start_load(args.load)
    try:
        return _run_once(args, domain, plant or kind, controller or kind)
    finally:
        stop_load(load)


def start_controller(args, kind, kw, stop_file):
    """Our `mr-halfcar-controller`, or the bare-bones one of benchmarks/lockstep.py (same topics,
    types, QoS, rates; no model), which ends when `stop_file` appears."""
    if kind == 'ours':
        return subprocess.Popen(
            benchlib.console('mr-halfcar-controller', 'mr_halfcar_ros.nodes.controller_node')
            + ['--ros-args', '-p', f'algorithm:={args.algorithm}'],
            **kw,
        )
    return subprocess.Popen(
        _bare_cmd() + ['controller', '--realtime', '--dwell', _long(args), '--stop-file',
                           stop_file],
        **kw,
    )


def start_plant(args, kind, kw):
    """Our real-time `mr-halfcar-plant` (one segment, longer than the window: slipped periods do
    not use up samples), or the bare-bones one."""
    if kind == 'ours':
        return subprocess.Popen(
            benchlib.console('mr-halfcar-plant', 'mr_halfcar_ros.nodes.plant_node')
            + ['--ros-args', '-p', 'mode:=realtime', '-p', 'frequencies:=[2.0]',
               '-p', f'dwell:={_long(args)}', '-p', 'eval_window:=1.0'],
            **kw,
        )
    return subprocess.Popen(_bare_cmd() + ['rtplant', '--realtime', '--dwell', _long(args)],
                            **kw)


def _bare_cmd():
    here = os.path.dirname(os.path.abspath(__file__))
    return [sys.executable, os.path.join(here, 'lockstep.py'), '--bare']


def _long(args):
    return repr(float(args.duration) * 2 + 120)


def _run_once(args, domain, plant_kind, ctrl_kind):
    import rclpy
    from rclpy.experimental import EventsExecutor
    from rclpy.node import Node

    from mr_halfcar_ros.contract import load_contract
    from mr_halfcar_ros.nodes import endpoints

    env = benchlib.ros_env(domain)
    benchlib.set_ros_env(domain)
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    con = load_contract()
    node = Node('bench_observer', context=ctx)
    samples, cmds = [], []  # (wall ns, stamp ns)
    diag = {'plant': [], 'controller': []}
    mono = time.monotonic_ns
    stamp = benchlib.stamp_ns

    t = con['damper_stroke']
    node.create_subscription(
        endpoints.msg_class(t.type),
        t.name,
        lambda d: samples.append((mono(), stamp(d))),
        endpoints.qos_profile(t.qos, min_depth=1000),
        raw=True,
    )
    t = con['current_cmd']
    node.create_subscription(
        endpoints.msg_class(t.type),
        t.name,
        lambda d: cmds.append((mono(), stamp(d))),
        endpoints.qos_profile(t.qos, min_depth=1000),
        raw=True,
    )

    def on_diag(msg):
        for st in msg.status:
            key = st.name.split(':')[0]
            if key in diag:
                diag[key].append((mono(), {kv.key: kv.value for kv in st.values}))

    t = con['diagnostics']
    node.create_subscription(
        endpoints.msg_class(t.type), t.name, on_diag, endpoints.qos_profile(t.qos)
    )
    ex = EventsExecutor(context=ctx)
    ex.add_node(node)

    kw = dict(env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    stop_file = os.path.join(tempfile.gettempdir(), f'mr_halfcar_bench_rt_stop_{os.getpid()}')
    if os.path.exists(stop_file):
        os.remove(stop_file)
    ctrl = start_controller(args, ctrl_kind, kw, stop_file)
    plant = start_plant(args, plant_kind, kw)
    watch = {'plant': benchlib.ProcWatch(plant.pid), 'controller': benchlib.ProcWatch(ctrl.pid)}
    cpu0 = rss0 = cpu1 = rss1 = None
    t_start = None
    last_rss = 0.0
    try:
        deadline = time.monotonic() + args.duration + 60
        while plant.poll() is None and time.monotonic() < deadline:
            if t_start is not None and time.monotonic() - t_start >= args.duration:
                if cpu0 is not None:  # the window's final CPU and RSS sample
                    cpu1 = {k: (w.cpu_s(), time.monotonic()) for k, w in watch.items()}
                    rss1 = {k: w.rss() for k, w in watch.items()}
                break
            ex.spin_once(timeout_sec=0.05)
            if t_start is None and samples:
                t_start = time.monotonic()
            if t_start is not None and cpu0 is None and time.monotonic() - t_start >= args.warmup:
                cpu0 = {k: (w.cpu_s(), time.monotonic()) for k, w in watch.items()}
                rss0 = {k: w.rss() for k, w in watch.items()}
            if cpu0 is not None and time.monotonic() - last_rss >= 10.0:
                last_rss = time.monotonic()
                try:
                    cpu1 = {k: (w.cpu_s(), time.monotonic()) for k, w in watch.items()}
                    rss1 = {k: w.rss() for k, w in watch.items()}
                except OSError:
                    pass
    finally:
        plant_out = ''
        if ctrl_kind == 'bare':
            open(stop_file, 'w').close()
        for p in (plant, ctrl):
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
        for p in (plant, ctrl):
            try:
                out = p.communicate(timeout=20)[0]
            except subprocess.TimeoutExpired:
                p.kill()
                out = p.communicate()[0]
            if p is plant:
                plant_out = out
        ex.shutdown()
        node.destroy_node()
        rclpy.shutdown(context=ctx)
    if plant.returncode not in (0, -signal.SIGINT) and plant_kind == 'ours':
        print(plant_out[-2000:], file=sys.stderr)
    return analyse(args, samples, cmds, diag, cpu0, cpu1, rss0, rss1)


def analyse(args, samples, cmds, diag, cpu0, cpu1, rss0, rss1):
    import numpy as np

    pct = benchlib.percentile
    s = np.array(samples, dtype=np.int64)
    c = np.array(cmds, dtype=np.int64)
    t_first = s[0, 0]
    w0 = t_first + int(args.warmup * 1e9)
    s = s[s[:, 0] >= w0]
    c = c[c[:, 0] >= w0]
    out = {}
    span = (s[-1, 0] - s[0, 0]) * 1e-9
    out['plant_rate_hz'] = (len(s) - 1) / span
    # stamps are on the plant's grid (segment start + k*dt) unless it slipped: count slips
    sp = np.diff(s[:, 0]) * 1e-6
    out['plant_period_obs_p99_ms'] = pct(sp, 99)
    cp = np.diff(c[:, 0]) * 1e-6
    out['ctrl_period_p99_ms'] = pct(cp, 99)
    out['ctrl_periods_gt3ms_pct'] = 100.0 * float(np.mean(cp > 3.0)) if cp.size else float('nan')
    # observer latency: command arrival minus arrival of the sample with the same stamp
    arr = dict(zip(s[:, 1].tolist(), s[:, 0].tolist()))
    lat = [(w - arr[st]) * 1e-6 for w, st in c.tolist() if st in arr]
    out['latency_obs_p99_ms'] = pct(lat, 99)
    pd = [v for t, v in diag['plant'] if t >= w0]
    cd = [v for t, v in diag['controller'] if t >= w0]
    num = lambda rows, k: [float(r[k]) for r in rows if k in r and r[k] not in ('nan', '')]
    running = [r for r in pd if r.get('state') == 'run']
    p99 = num(running, 'period_p99_ms')
    out['plant_period_diag_p99_ms_median'] = benchlib.median(p99)
    out['plant_period_diag_p99_ms_worst'] = max(p99) if p99 else float('nan')
    out['plant_rate_diag_hz'] = benchlib.median(num(running, 'step_rate_hz'))
    out['plant_rate_diag_hz_worst'] = min(num(running, 'step_rate_hz'), default=float('nan'))
    steady = [r for r in cd if float(r.get('command_rate_hz', 0) or 0) > 0]
    out['ctrl_rate_diag_hz'] = benchlib.median(num(steady, 'command_rate_hz'))
    out['ctrl_rate_diag_hz_worst'] = min(num(steady, 'command_rate_hz'), default=float('nan'))
    final = running[-1] if running else {}
    lat = num(running, 'command_latency_p99_ms')
    out['latency_plant_p99_ms'] = benchlib.median(lat)
    out['latency_plant_p99_ms_worst'] = max(lat) if lat else float('nan')
    out['missed_periods'] = int(float(final.get('missed_periods', 'nan'))) if final else -1
    out['late_commands'] = final.get('late_commands', '?')
    out['ctrl_latency_diag_p99_ms_median'] = benchlib.median(
        num(cd, 'stamp_to_command_latency_p99_ms')
    )
    for k in ('plant', 'controller'):
        if cpu0 and cpu1:
            out[f'cpu_{k}_pct'] = 100.0 * (cpu1[k][0] - cpu0[k][0]) / (cpu1[k][1] - cpu0[k][1])
            out[f'rss_{k}_mb'] = rss1[k] / 1e6
            out[f'rss_growth_{k}_mb'] = (rss1[k] - rss0[k]) / 1e6
    return out


KEYS = [
    ('plant_rate_hz', 'plant rate at observer [Hz]', 'target 999-1001'),
    ('plant_rate_diag_hz', 'plant rate, own diagnostics, median 1 s [Hz]', 'target 990-1010'),
    ('plant_rate_diag_hz_worst', 'plant rate, own diagnostics, worst 1 s [Hz]', ''),
    ('ctrl_rate_diag_hz', 'controller command rate, own, median 1 s [Hz]', 'target 495-505'),
    ('ctrl_rate_diag_hz_worst', 'controller command rate, own, worst 1 s [Hz]', ''),
    ('missed_periods', 'plant slipped periods (whole run)', ''),
    (
        'plant_period_diag_p99_ms_median',
        'plant period p99, own, median of 1 s windows [ms]',
        'target <= 1.5',
    ),
    ('plant_period_diag_p99_ms_worst', 'plant period p99, own, worst 1 s window [ms]', ''),
    ('plant_period_obs_p99_ms', 'plant period p99 at observer [ms]', ''),
    ('ctrl_period_p99_ms', 'controller period p99 at observer [ms]', 'target <= 2.5'),
    ('ctrl_periods_gt3ms_pct', 'controller periods > 3 ms [%]', 'target <= 0.1'),
    (
        'latency_plant_p99_ms',
        'sample-to-command latency p99, plant, median 1 s window [ms]',
        'target <= 1',
    ),
    ('latency_plant_p99_ms_worst', 'sample-to-command latency p99, plant, worst window [ms]', ''),
    ('latency_obs_p99_ms', 'sample-to-command latency p99 at observer [ms]', ''),
    (
        'ctrl_latency_diag_p99_ms_median',
        'stamp-to-command p99, controller, median window [ms]',
        '',
    ),
    ('cpu_plant_pct', 'CPU plant [% of a core]', 'target <= 50'),
    ('cpu_controller_pct', 'CPU controller [% of a core]', 'target <= 50'),
    ('rss_plant_mb', 'RSS plant [MB]', ''),
    ('rss_controller_mb', 'RSS controller [MB]', ''),
    ('rss_growth_plant_mb', 'RSS growth plant after warm-up [MB]', ''),
    ('rss_growth_controller_mb', 'RSS growth controller after warm-up [MB]', ''),
]


# the figures whose graph / bare-bones ratio is a target of issue 15 (or reads like one)
RATIOS = {'plant_rate_hz', 'plant_period_obs_p99_ms', 'ctrl_period_p99_ms', 'latency_obs_p99_ms',
          'cpu_plant_pct', 'cpu_controller_pct', 'rss_plant_mb', 'rss_controller_mb'}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--duration', type=float, default=60.0, help='wall seconds per run (60)')
    ap.add_argument('--repeat', type=int, default=3)
    ap.add_argument('--warmup', type=float, default=2.0, help='seconds dropped at the start (2)')
    ap.add_argument(
        '--algorithm',
        default='mixed_fxlms',
        help='controller algorithm (default mixed_fxlms, the costliest per sample)',
    )
    ap.add_argument(
        '--no-bare',
        action='store_true',
        help='skip the bare-bones pair measured after each run (same traffic, no model)',
    )
    ap.add_argument(
        '--load',
        type=int,
        default=0,
        metavar='N',
        help='CPU-bound processes started beside each run (default 0)',
    )
    ap.add_argument(
        '--cross',
        action='store_true',
        help='after each pair, our plant with the bare-bones controller and the bare-bones '
        'plant with ours: each node against its bare-bones counterpart beside the same partner',
    )
    args = ap.parse_args()
    if args.cross and args.no_bare:
        ap.error('--cross needs the bare-bones pair (no --no-bare)')
    print(
        f'# bench_realtime: {args.repeat} x {args.duration:g} s, algorithm {args.algorithm}, '
        f'{args.load} CPU-bound process(es) beside it; {benchlib.machine()}',
        flush=True,
    )
    runs, bares, crossed = [], [], []
    for i in range(args.repeat):
        r = run_once(args, benchlib.private_domain())
        runs.append(r)
        if not args.no_bare:
            b = run_once(args, benchlib.private_domain() + 1, bare=True)
            bares.append(b)
        if args.cross:
            c = run_once(args, benchlib.private_domain() + 2, plant='ours', controller='bare')
            d = run_once(args, benchlib.private_domain() + 3, plant='bare', controller='ours')
            crossed.append((c, d))
        if not args.no_bare:
            print(
                f'bare {i + 1}: '
                + '  '.join(
                    f'{k}={b[k]:.4g}'
                    for k, _, _ in KEYS
                    if isinstance(b.get(k), float) and b[k] == b[k]
                ),
                flush=True,
            )
        print(
            f'run {i + 1}: '
            + '  '.join(
                f'{k}={r[k]:.4g}' if isinstance(r[k], float) else f'{k}={r[k]}'
                for k, _, _ in KEYS
                if k in r
            ),
            flush=True,
        )
        if args.cross:
            print(f'cross {i + 1}: ' + cross_line(r, b, *crossed[-1]), flush=True)
    print(f'# median over {len(runs)} runs; {benchlib.machine()}')
    print(f'{"":58s} {"graph":>10s}   {"bare-bones" if bares else "":>10s}   {"ratio":>6s}')
    for k, label, target in KEYS:
        vals = [float(r[k]) for r in runs if k in r]
        bv = benchlib.median([float(b[k]) for b in bares if k in b]) if bares else float('nan')
        if vals:
            gv = benchlib.median(vals)
            pairs = [float(r[k]) / float(b[k]) for r, b in zip(runs, bares)
                     if k in r and k in b and float(b[k]) > 0] if k in RATIOS else []
            ratio = f'{benchlib.median(pairs):6.2f}' if pairs else ''
            each = f'  (runs {", ".join(f"{x:.2f}" for x in pairs)})' if len(pairs) > 1 else ''
            print(f'{label:58s} {gv:10.4g}   {bv:10.4g}   {ratio:>6s}   {target}{each}')
    if crossed:
        print_cross(runs, bares, crossed)
    return 0


CROSS = (  # (label, node, (numerator, denominator) among A ours+ours, B bare+bare, C, D)
    ('controller beside our plant: ours / bare-bones (A/C)', 'controller', ('A', 'C')),
    ('controller beside the bare-bones plant (D/B)', 'controller', ('D', 'B')),
    ('plant beside our controller: ours / bare-bones (A/D)', 'plant', ('A', 'D')),
    ('plant beside the bare-bones controller (C/B)', 'plant', ('C', 'B')),
)


def _cross_ratios(r, b, c, d):
    runs = {'A': r, 'B': b, 'C': c, 'D': d}
    out = []
    for _, node, (num, den) in CROSS:
        x, y = runs[num].get(f'cpu_{node}_pct'), runs[den].get(f'cpu_{node}_pct')
        out.append(x / y if x and y else float('nan'))
    return out


def cross_line(r, b, c, d):
    """One round of --cross: CPU % of a core (plant / controller) of the four pairings, A our
    pair, B the bare-bones pair, C our plant with the bare-bones controller, D the bare-bones
    plant with our controller, and the same-partner ratios."""
    cpu = lambda x: f"{x.get('cpu_plant_pct', float('nan')):.2f} / " \
                    f"{x.get('cpu_controller_pct', float('nan')):.2f}"
    ratios = ', '.join(f'{v:.2f}' for v in _cross_ratios(r, b, c, d))
    return (f'A {cpu(r)}  B {cpu(b)}  C {cpu(c)}  D {cpu(d)} %;  A/C, D/B (controller), '
            f'A/D, C/B (plant): {ratios}')


def print_cross(runs, bares, crossed):
    print('# --cross: CPU of each node against its bare-bones counterpart beside the same '
          'partner (median of the rounds; the rounds follow)')
    per = [_cross_ratios(r, b, c, d) for r, b, (c, d) in zip(runs, bares, crossed)]
    for j, (label, _, _) in enumerate(CROSS):
        vals = [p[j] for p in per]
        each = ', '.join(f'{v:.2f}' for v in vals)
        print(f'{label:58s} {benchlib.median(vals):6.2f}   (rounds {each})')


if __name__ == '__main__':
    sys.exit(main())
