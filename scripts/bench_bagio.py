#!/usr/bin/env python3
"""Benchmark of mr_halfcar_ros.bagio: fast (bulk numpy) vs slow (rosbags' deserializer) decoding
of the ground-truth topic, side by side on the same bag.

    scripts/bench_bagio.py [--segments 25] [--dwell 8] [--sensors] [--bag DIR] [--keep DIR]

Writes a synthetic recording in the topic contract's layout (mr_halfcar_ros.synthetic_bag;
default 25 segments x 8 s at 1 kHz = 200,000 truth messages, plus 100,000 current commands and,
with --sensors, the five 1 kHz sensor topics interleaved), or reads --bag. The page cache is warm
for both paths (the bag was just written, or a first untimed pass reads it).
"""
import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
VENV = os.environ.get('MR_HALFCAR_VENV') or os.path.join(ROOT, '.venv')
VPY = os.path.join(VENV, 'bin', 'python')
if os.path.realpath(sys.prefix) != os.path.realpath(VENV) and os.path.exists(VPY):
    os.execv(VPY, [VPY, os.path.abspath(__file__)] + sys.argv[1:])
sys.path.insert(0, ROOT)

import numpy as np  # noqa: E402

from mr_halfcar_ros.bagio import Bag  # noqa: E402
from mr_halfcar_ros.contract import SENSOR_TOPICS, load_contract  # noqa: E402
from mr_halfcar_ros.signals import GroundTruth  # noqa: E402
from mr_halfcar_ros.synthetic_bag import SyntheticSegment, write_synthetic_run  # noqa: E402


def timed(fn, repeat):
    best = float('inf')
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--segments', type=int, default=25)
    ap.add_argument('--dwell', type=float, default=8.0)
    ap.add_argument('--sensors', action='store_true', help='add the 5 sensor topics at 1 kHz')
    ap.add_argument('--bag', help='benchmark this bag instead of writing one')
    ap.add_argument('--keep', help='write the synthetic bag here (kept) instead of a temp dir')
    ap.add_argument('--repeat', type=int, default=3, help='fast-path repetitions (best of)')
    args = ap.parse_args()

    topic = load_contract()['truth'].name
    names = GroundTruth.names()
    with tempfile.TemporaryDirectory() as tmp:
        if args.bag:
            bag = Path(args.bag)
        else:
            bag = Path(args.keep) if args.keep else Path(tmp) / 'bench_bag'
            freqs = np.linspace(1.0, 10.0, args.segments)
            t0 = time.perf_counter()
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

        fast()                                        # warm the page cache
        with Bag(bag) as b:
            total = sum(t.count for t in b.topics.values())
            size = b.size_bytes
        tf, vf = timed(fast, args.repeat)
        ts, vs = timed(slow, 1)
        n = len(vf)
        same = (np.array_equal(vf.values, vs.values) and np.array_equal(vf.stamp, vs.stamp)
                and np.array_equal(vf.log_time, vs.log_time))
        print(f'bag: {size / 1e6:.1f} MB, {total} messages, {n} on {topic}')
        print(f'fast: {tf:.3f} s  {n / tf:,.0f} msg/s  ({vf.n_fallback} per-message fallbacks)')
        print(f'slow: {ts:.3f} s  {n / ts:,.0f} msg/s')
        print(f'fast/slow speed ratio: {ts / tf:.1f}x; identical arrays: {same}')
        return 0 if same else 1


if __name__ == '__main__':
    sys.exit(main())
