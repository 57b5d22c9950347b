#!/usr/bin/env python3
"""Benchmark of mr_halfcar_ros.offline.bagio: fast (bulk numpy) vs slow (rosbags' deserializer)
decoding of the ground-truth topic, side by side on the same bag.

    scripts/benchmarks/bagio.py [--segments 10] [--dwell 5] [--bag DIR] [--keep DIR] [--repeat 3]
    scripts/benchmarks/bagio.py --synthetic [--segments 25] [--dwell 8] [--sensors]

Default: records a REAL run, `mr-halfcar-run` lockstep (skyhook, sensor-based, --segments
segments of --dwell s, in phase and antiphase) into an MCAP bag with all contract topics
(10 x 5 s = 50,000 ground-truth messages among ~400,000), on a private ROS_DOMAIN_ID.
--synthetic writes a synthetic recording in the contract's layout instead
(test/fixtures/synthetic_bag.py; 25 x 8 s = 200,000 truth messages, 100,000 commands and, with
--sensors, the sensor topics); --bag reads an existing bag. Both paths decode the ground-truth
topic (and the fast one again with MCAP files read by the recovery scan instead of the mcap
library, Bag(scan=True)); medians over --repeat passes each; the page cache is warm for both
(the bag was just written, or a first untimed pass reads it).
"""
import argparse
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import benchlib  # noqa: E402

benchlib.reexec_in_venv(__file__)
ROOT = benchlib.ROOT
sys.path.insert(0, os.path.join(ROOT, 'test'))     # the synthetic-bag fixture

import numpy as np  # noqa: E402
from fixtures.synthetic_bag import SyntheticSegment, write_synthetic_run  # noqa: E402

from mr_halfcar_ros.contract import SENSOR_TOPICS, load_contract  # noqa: E402
from mr_halfcar_ros.offline.bagio import Bag  # noqa: E402
from mr_halfcar_ros.signals import GroundTruth  # noqa: E402


def timed(fn, repeat):
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), out


def record_real_run(bag, segments, dwell):
    """`mr-halfcar-run --bag` (lockstep graph, all contract topics) on a private domain."""
    freqs = f'1.0:{1.0 + (max(segments // 2, 1) - 1) * 1.0:g}:1.0'
    env = dict(os.environ, ROS_DOMAIN_ID=str(150 + os.getpid() % 60 + 5),
               ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    env.setdefault('ROS_LOG_DIR', os.path.join(tempfile.gettempdir(), 'mr_halfcar_bench_roslog'))
    env['PYTHONPATH'] = os.pathsep.join([ROOT, env.get('PYTHONPATH', '')]).rstrip(os.pathsep)
    exe = os.path.join(os.path.dirname(sys.executable), 'mr-halfcar-run')
    run = [exe] if os.path.exists(exe) else [sys.executable, '-m', 'mr_halfcar_ros.nodes.graph']
    cmd = run + [
        '--controllers', 'skyhook', '--phases', 'in,anti' if segments > 1 else 'in',
        '--freqs', freqs, '--dwell', repr(float(dwell)), '--eval-window', repr(float(dwell) / 2),
        '--bag', str(bag)]
    p = subprocess.run(cmd, env=env, capture_output=True, text=True)
    m = re.search(r'mr-halfcar-run: .*steps/s.*', p.stderr)
    if p.returncode != 0:
        sys.exit(f'mr-halfcar-run failed:\n{p.stdout}{p.stderr}')
    return m.group(0) if m else ''


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--synthetic', action='store_true',
                    help='a synthetic bag instead of a real run')
    ap.add_argument('--segments', type=int, help='segments (real run 10, synthetic 25)')
    ap.add_argument('--dwell', type=float, help='seconds per segment (real run 5, synthetic 8)')
    ap.add_argument('--sensors', action='store_true', help='add the 5 sensor topics at 1 kHz')
    ap.add_argument('--bag', help='benchmark this bag instead of writing one')
    ap.add_argument('--keep', help='write the synthetic bag here (kept) instead of a temp dir')
    ap.add_argument('--repeat', type=int, default=3, help='passes per path (median)')
    args = ap.parse_args()
    if args.segments is None:
        args.segments = 25 if args.synthetic else 10
    if args.dwell is None:
        args.dwell = 8.0 if args.synthetic else 5.0
    load = " ".join(f"{x:.2f}" for x in os.getloadavg())
    print(f'# bench_bagio: nproc={os.cpu_count()}  loadavg={load}')

    topic = load_contract()['truth'].name
    names = GroundTruth.names()
    with tempfile.TemporaryDirectory() as tmp:
        if args.bag:
            bag = Path(args.bag)
        else:
            bag = Path(args.keep) if args.keep else Path(tmp) / 'bench_bag'
            freqs = np.linspace(1.0, 10.0, args.segments)
            t0 = time.perf_counter()
        if not args.bag and not args.synthetic:
            line = record_real_run(bag, args.segments, args.dwell)
            print(f'recorded a real run into {bag} in {time.perf_counter() - t0:.1f} s ({line})')
        elif not args.bag:
            segs = [SyntheticSegment(float(f), k % 2 == 1) for k, f in enumerate(freqs)]
            write_synthetic_run(bag, segs,
                                dwell=args.dwell, eval_s=args.dwell / 2,
                                extra_topics=SENSOR_TOPICS[:4] if args.sensors else ())
            print(f'wrote {bag} in {time.perf_counter() - t0:.1f} s')

        def fast():
            with Bag(bag) as b:
                return b.read_vectors(topic, names)

        def slow():
            with Bag(bag) as b:
                return b.read_vectors(topic, names, slow=True)

        def scan():
            with Bag(bag, scan=True) as b:
                return b.read_vectors(topic, names)

        fast()                                        # warm the page cache
        with Bag(bag) as b:
            total = sum(t.count for t in b.topics.values())
            size = b.size_bytes
            plain_mcap = b.layout.plain_mcap
        tf, vf = timed(fast, args.repeat)
        ts, vs = timed(slow, args.repeat)
        tc, vc = timed(scan, args.repeat) if plain_mcap else (float('nan'), vf)
        n = len(vf)
        same = all(np.array_equal(vf.values, v.values) and np.array_equal(vf.stamp, v.stamp)
                   and np.array_equal(vf.log_time, v.log_time) for v in (vs, vc))
        print(f'bag: {size / 1e6:.1f} MB, {total} messages, {n} on {topic}')
        print(f'fast: {tf:.3f} s  {n / tf:,.0f} msg/s  ({vf.n_fallback} per-message fallbacks)')
        print(f'slow: {ts:.3f} s  {n / ts:,.0f} msg/s')
        print(f'scan: {tc:.3f} s  {n / tc:,.0f} msg/s  (fast, MCAP read by the recovery scan '
              f'instead of the mcap library)')
        print(f'fast/slow speed ratio: {ts / tf:.1f}x; '
              f'identical arrays (fast, slow, scan): {same}')
        return 0 if same else 1


if __name__ == '__main__':
    sys.exit(main())
