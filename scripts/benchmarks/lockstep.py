#!/usr/bin/env python3
"""Benchmark: the lockstep graph against a bare-bones rclpy graph with the same message traffic.

    scripts/benchmarks/lockstep.py [--dwell 10] [--repeat 3]

Per round, each case a fresh subprocess on a private ROS_DOMAIN_ID (rounds interleave the cases,
so machine load hits them alike); the figure is simulated steps per wall second (1 step = 1 ms):
- graph+rec:   `mr-halfcar-run` (plant, controller, recorder -> MCAP bag; one process,
               EventsExecutor), one skyhook segment of --dwell s, sensor-based;
- graph:       the same without --bag (plant + controller);
- graph-2proc: `mr-halfcar-plant -p mode:=lockstep` and `mr-halfcar-controller -p
               use_sim_time:=true` as two processes (rate from the plant's "program done" line);
- bare*:       this script's --bare mode: the same nodes, topics, types, QoS, rates and
               executor with no model: the plant publishes /clock, the five sensor topics and
               the truth per step from pre-serialized templates (stamp patched; the truth and
               the lockstep sensor_sync only while they have a subscriber, as the plant node
               does: with the recorder both are published and recorded), waits for the
               command every 2nd step; the controller waits for all five sensor messages of a
               stamp and answers every 2nd; the recorder writes the same topics to an MCAP bag
               with rosbags' Writer (as the real recorder does).
Overhead = bare steps/s / graph steps/s (median of the per-round ratios).
"""

import argparse
import os
import re
import struct
import subprocess
import sys
import tempfile
import time

import benchlib

benchlib.reexec_in_venv(__file__)

DT_NS = 1_000_000
T0_NS = 1_000_000_000


# ---------------------------------------------------------------------------------- bare-bones
def _templates(con):
    """Serialized messages of each topic's type, shaped like the real ones (field counts)."""
    from rclpy.serialization import serialize_message
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import Imu, JointState

    from mr_halfcar_ros.contract import SENSOR_TOPICS

    out = {}
    for key in SENSOR_TOPICS + ('truth', 'current_cmd', 'sensor_sync'):
        t = con[key]
        if t.type.endswith('Imu'):
            m = Imu()
            m.header.frame_id = t.frame_id
            m.orientation_covariance[0] = -1.0
            m.linear_acceleration.z = 9.81
        else:
            m = JointState()
            m.header.frame_id = t.frame_id
            m.name = list(t.names)
            m.position = [0.1] * len(t.names)
        out[key] = serialize_message(m)
    out['clock'] = serialize_message(Clock())
    return out


def _stamped(template: bytes, stamp: int) -> bytes:
    buf = bytearray(template)
    struct.pack_into('<iI', buf, 4, *divmod(stamp, 1_000_000_000))
    return bytes(buf)


def bare_nodes(ctx, con, role, steps, bag, args_realtime=False):
    """The bare-bones plant / controller / recorder nodes; returns (nodes, done flag dict)."""
    from rclpy.node import Node
    from rclpy.parameter import Parameter

    from mr_halfcar_ros.contract import SENSOR_TOPICS
    from mr_halfcar_ros.nodes import endpoints
    from mr_halfcar_ros.nodes.readers import MatchedReaders

    tpl = _templates(con)
    qos = lambda key, rel=None: endpoints.qos_profile(
        con[key].qos, reliability=rel, min_depth=1000
    )
    # real time, as the nodes there: the contract's depths (no reserve for a lagging recorder)
    rt_qos = lambda key, rel=None: endpoints.qos_profile(con[key].qos, reliability=rel)
    cls = lambda key: endpoints.msg_class(con[key].type)
    state = {'done': False, 'k': 0, 't_start': None, 't_end': None}
    nodes = []
    if role == 'rtplant':  # real-time: a 1 kHz wall timer publishes, commands are counted
        from mr_halfcar_ros.nodes.qos import plant_sensor_reliability

        # the QoS the real-time plant node offers and asks for (nodes/plant_node.py): its
        # sensor writers reliable by default (sensor_qos 'auto', so that a reliable reader
        # such as a recorder matches), the contract's depths
        offered = plant_sensor_reliability('auto')
        plant = Node('plant', context=ctx)
        pub_clock = None
        pubs = [
            plant.create_publisher(cls(k), con[k].name, rt_qos(k, offered)) for k in SENSOR_TOPICS
        ]
        pub_truth = plant.create_publisher(cls('truth'), con['truth'].name, rt_qos('truth'))
        truth_readers = MatchedReaders(pub_truth.get_subscription_count)
        sensor_tpl = [tpl[k] for k in SENSOR_TOPICS]

        def tick():
            stamp = T0_NS + state['k'] * DT_NS
            for pub, tp in zip(pubs, sensor_tpl):
                pub.publish(_stamped(tp, stamp))
            if truth_readers.any():  # as the plant node: only when subscribed (nodes/readers.py)
                pub_truth.publish(_stamped(tpl['truth'], stamp))
            state['k'] += 1
            if state['k'] >= steps:
                state['t_end'] = time.perf_counter()
                state['done'] = True

        plant.create_subscription(
            cls('current_cmd'),
            con['current_cmd'].name,
            lambda d: None,
            rt_qos('current_cmd'),
            raw=True,
        )
        state['start'] = lambda: (
            state.__setitem__('t_start', time.perf_counter()),
            plant.create_timer(DT_NS * 1e-9, tick),
        )
        nodes.append(plant)
    if role in ('all', 'plant'):
        plant = Node('plant', context=ctx)
        pub_clock = plant.create_publisher(
            cls('clock'), con['clock'].name, endpoints.qos_profile(con['clock'].qos)
        )
        pubs = [
            plant.create_publisher(cls(k), con[k].name, qos(k, 'reliable')) for k in SENSOR_TOPICS
        ]
        pub_truth = plant.create_publisher(cls('truth'), con['truth'].name, qos('truth'))
        truth_readers = MatchedReaders(pub_truth.get_subscription_count)
        # the lockstep plant's sensor_sync after each sample's sensor messages, only while it has
        # a reader (the recorder records it), as the plant node publishes it
        pub_sync = plant.create_publisher(
            cls('sensor_sync'), con['sensor_sync'].name, qos('sensor_sync')
        )
        sync_readers = MatchedReaders(pub_sync.get_subscription_count)
        sensor_tpl = [tpl[k] for k in SENSOR_TOPICS]

        def run():
            while state['k'] < steps:
                stamp = T0_NS + state['k'] * DT_NS
                pub_clock.publish(_stamped(tpl['clock'], stamp))
                for pub, tp in zip(pubs, sensor_tpl):
                    pub.publish(_stamped(tp, stamp))
                if sync_readers.any():  # as the plant node
                    pub_sync.publish(_stamped(tpl['sensor_sync'], stamp))
                if truth_readers.any():  # as the plant node
                    pub_truth.publish(_stamped(tpl['truth'], stamp))
                if state['k'] % 2 == 0:
                    state['wait'] = stamp
                    return
                state['k'] += 1
            state['t_end'] = time.perf_counter()
            state['done'] = True

        def on_cmd(data):
            if benchlib.stamp_ns(data) == state.get('wait'):
                state['k'] += 1
                run()

        plant.create_subscription(
            cls('current_cmd'), con['current_cmd'].name, on_cmd, qos('current_cmd'), raw=True
        )
        state['start'] = lambda: (state.__setitem__('t_start', time.perf_counter()), run())
        nodes.append(plant)
    if role in ('all', 'controller'):
        ctrl = Node(
            'controller',
            context=ctx,
            parameter_overrides=[Parameter('use_sim_time', value=not args_realtime)],
        )
        ctrl_qos = rt_qos if args_realtime else qos    # as the controller node's depths
        pub_cmd = ctrl.create_publisher(
            cls('current_cmd'), con['current_cmd'].name, ctrl_qos('current_cmd')
        )
        pending = {}

        def on_sensor(data):
            stamp = benchlib.stamp_ns(data)
            n = pending.get(stamp, 0) + 1
            if n < 5:
                pending[stamp] = n
                return
            pending.pop(stamp, None)
            if (stamp - T0_NS) // DT_NS % 2 == 0:
                pub_cmd.publish(_stamped(tpl['current_cmd'], stamp))

        for k in SENSOR_TOPICS:
            ctrl.create_subscription(
                cls(k),
                con[k].name,
                on_sensor,
                ctrl_qos(k, None if args_realtime else 'reliable'),
                raw=True,
            )
        nodes.append(ctrl)
    if role == 'all' and bag:
        from rosbags.rosbag2 import StoragePlugin, Writer
        from rosbags.typesys import Stores, get_typestore

        ts = get_typestore(Stores.ROS2_JAZZY)
        writer = Writer(bag, version=9, storage_plugin=StoragePlugin.MCAP)
        writer.open()
        state['writer'] = writer
        rec = Node('recorder', context=ctx)
        for key, t in con.topics.items():
            if key == 'clock':
                continue
            conn = writer.add_connection(t.name, t.type, typestore=ts)
            rel = 'reliable' if key in SENSOR_TOPICS else None
            rec.create_subscription(
                cls(key),
                t.name,
                lambda d, conn=conn: writer.write(conn, benchlib.stamp_ns(d), d),
                qos(key, rel),
                raw=True,
            )
        nodes.append(rec)
    return nodes, state


def bare_main(args):
    import rclpy
    from rclpy.experimental import EventsExecutor

    from mr_halfcar_ros.contract import load_contract
    from mr_halfcar_ros.nodes import process

    con = load_contract()
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    steps = int(round(args.dwell * 1000))
    nodes, state = bare_nodes(ctx, con, args.bare, steps, args.bag, args.realtime)
    ex = EventsExecutor(context=ctx)
    for n in nodes:
        ex.add_node(n)

    def spin_while(keep_going):        # as the nodes' own processes spin (nodes/process.py)
        process.spin_while(ex, nodes[0], keep_going)

    if args.bare == 'controller':
        end = time.monotonic() + args.dwell * 10 + 30
        spin_while(lambda: time.monotonic() < end and not os.path.exists(args.stop_file))
    else:
        plant = nodes[0]
        # discovery: wait until the command's publisher and the sensor readers are matched
        end = time.monotonic() + 10
        from mr_halfcar_ros.contract import SENSOR_TOPICS

        while time.monotonic() < end and not (
            plant.count_publishers(con['current_cmd'].name) >= 1
            and plant.count_subscribers(con[SENSOR_TOPICS[-1]].name) >= 1
        ):
            ex.spin_once(timeout_sec=0.05)
        for _ in range(10):
            ex.spin_once(timeout_sec=0.02)
        state['start']()
        end = time.monotonic() + args.dwell * 10 + 30
        spin_while(lambda: not state['done'] and time.monotonic() < end)
        if 'writer' in state:
            state['writer'].close()
        wall = state['t_end'] - state['t_start'] if state['done'] else float('nan')
        print(f'bare: {state["k"]} steps in {wall:.3f} s wall = {state["k"] / wall:.0f} steps/s')
    for n in nodes:
        n.destroy_node()
    rclpy.shutdown(context=ctx)
    return 0


# ---------------------------------------------------------------------------------- cases
def _run(cmd, env, timeout):
    p = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=timeout)
    return p.returncode, p.stdout + p.stderr


def case(name, args, tmp, round_):
    env = benchlib.ros_env(benchlib.private_domain() + round_ % 3)
    me = [sys.executable, os.path.abspath(__file__)]
    dwell = repr(float(args.dwell))
    timeout = args.dwell * 20 + 60
    bag = os.path.join(tmp, f'{name}_{round_}')
    if name.startswith('graph') and name != 'graph-2proc':
        cmd = benchlib.console('mr-halfcar-run', 'mr_halfcar_ros.nodes.graph') + [
            '--controllers',
            'skyhook',
            '--phases',
            'in',
            '--freqs',
            '2.0:2.0:1',
            '--dwell',
            dwell,
            '--eval-window',
            '1',
        ]
        if name == 'graph+rec':
            cmd += ['--bag', bag]
        rc, out = _run(cmd, env, timeout)
        m = re.search(r'(\d+) steps in ([\d.]+) s wall = (\d+) steps/s', out)
    elif name in ('bare', 'bare+rec'):
        cmd = (
            me
            + ['--bare', 'all', '--dwell', dwell]
            + (['--bag', bag] if name == 'bare+rec' else [])
        )
        rc, out = _run(cmd, env, timeout)
        m = re.search(r'(\d+) steps in ([\d.]+) s wall = (\d+) steps/s', out)
    else:
        two = name == 'graph-2proc'
        stop = os.path.join(tmp, f'stop_{name}_{round_}')
        if two:
            ctrl_cmd = benchlib.console(
                'mr-halfcar-controller', 'mr_halfcar_ros.nodes.controller_node'
            ) + ['--ros-args', '-p', 'algorithm:=skyhook', '-p', 'use_sim_time:=true']
            plant_cmd = benchlib.console('mr-halfcar-plant', 'mr_halfcar_ros.nodes.plant_node') + [
                '--ros-args',
                '-p',
                'mode:=lockstep',
                '-p',
                'frequencies:=[2.0]',
                '-p',
                f'dwell:={dwell}',
                '-p',
                'eval_window:=1.0',
            ]
        else:
            ctrl_cmd = me + ['--bare', 'controller', '--dwell', dwell, '--stop-file', stop]
            plant_cmd = me + ['--bare', 'plant', '--dwell', dwell]
        ctrl = subprocess.Popen(
            ctrl_cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
        )
        try:
            rc, out = _run(plant_cmd, env, timeout)
        finally:
            open(stop, 'w').close()
            if two:
                ctrl.send_signal(2)
            try:
                ctrl.wait(timeout=20)
            except subprocess.TimeoutExpired:
                ctrl.kill()
        m = re.search(r'(\d+) steps in ([\d.]+) s wall \((\d+) steps/s\)', out) or re.search(
            r'(\d+) steps in ([\d.]+) s wall = (\d+) steps/s', out
        )
    if rc != 0 or not m:
        print(f'{name}: failed (rc {rc}):\n{out[-1500:]}', file=sys.stderr)
        return float('nan')
    return float(m.group(3))  # the printed rate (the printed wall time is rounded)


CASES = ('graph+rec', 'bare+rec', 'graph', 'bare', 'graph-2proc', 'bare-2proc')
PAIRS = (
    ('graph+rec', 'bare+rec', 'one process, with recorder'),
    ('graph', 'bare', 'one process, plant + controller'),
    ('graph-2proc', 'bare-2proc', 'two processes, plant | controller'),
)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--dwell', type=float, default=10.0, help='simulated seconds per case (10)')
    ap.add_argument('--repeat', type=int, default=3, help='rounds (median)')
    ap.add_argument(
        '--bare', choices=('all', 'plant', 'controller', 'rtplant'), help=argparse.SUPPRESS
    )
    ap.add_argument('--bag', help=argparse.SUPPRESS)
    ap.add_argument('--stop-file', help=argparse.SUPPRESS)
    ap.add_argument('--realtime', action='store_true', help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.bare:
        return bare_main(args)
    print(
        f'# bench_lockstep: {args.repeat} rounds x {args.dwell:g} s simulated per case; '
        f'{benchlib.machine()}',
        flush=True,
    )
    rates = {c: [] for c in CASES}
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(args.repeat):
            for c in CASES:
                rates[c].append(case(c, args, tmp, r))
            print(
                f'round {r + 1}: ' + '  '.join(f'{c} {rates[c][-1]:.0f}' for c in CASES),
                flush=True,
            )
    print(
        f'# median over {args.repeat} rounds, steps/s (1 step = 1 ms simulated); '
        f'{benchlib.machine()}'
    )
    for real, bare, label in PAIRS:
        ratios = [b / g for g, b in zip(rates[real], rates[bare])]
        print(
            f'{label:34s} graph {benchlib.median(rates[real]):6.0f} steps/s '
            f'({benchlib.median(rates[real]) / 1000:.2f}x real time)   '
            f'bare {benchlib.median(rates[bare]):6.0f}'
            f'   overhead {benchlib.median(ratios):.2f}x'
        )
    print('targets: >= 2x real time (graph+rec); overhead <= 1.5x')
    return 0


if __name__ == '__main__':
    sys.exit(main())
