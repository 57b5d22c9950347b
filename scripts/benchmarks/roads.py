#!/usr/bin/env python3
"""Benchmark: the road sweep against today's bump-train sweep, side by side in one run.

    scripts/benchmarks/roads.py [--repeat 1] [--seeds 10] [--duration 20]

1. `mr-halfcar-sweep --out TMP --quiet` (the paper's bump train: 5 controllers x 2 phases x 91
   frequencies x 8 s) as a subprocess: run_batch's scenario-s per wall-s and the peak RSS.
2. `mr-halfcar-sweep --road iso8608 --road-class B,C,D --speed 10,15,20,25,30 --seeds 10
   --duration 20` (5 controllers x 3 classes x 5 speeds x 10 seeds = 750 scenarios x 20 s,
   streamed ISO 2631-1 / road-holding / working-space metrics, CSVs and plots) the same way.
The road sweep must keep at least 0.7x the bump train's rate, in under 1 GB. Runs alternate
(bumps, roads, bumps, ...) so that a change in the machine's load hits both alike.
"""
import argparse
import os
import tempfile

import benchlib

benchlib.reexec_in_venv(__file__)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--repeat', type=int, default=1)
    ap.add_argument('--seeds', type=int, default=10)
    ap.add_argument('--duration', type=float, default=20.0)
    ap.add_argument('--speeds', default='10,15,20,25,30')
    args = ap.parse_args()
    print(f'# bench_roads: {benchlib.machine()}', flush=True)
    roads = ['--road', 'iso8608', '--road-class', 'B,C,D', '--speed', args.speeds,
             '--seeds', str(args.seeds), '--duration', f'{args.duration:g}']
    res = {'bumps': [], 'roads': []}
    with tempfile.TemporaryDirectory(prefix='bench_roads_') as tmp:
        for i in range(args.repeat):
            for name, extra in (('bumps', []), ('roads', roads)):
                r = benchlib.run_sweep_cli(extra, os.path.join(tmp, f'{name}{i}'))
                res[name].append(r)
                print(f'{name} run {i + 1}: {r["n"]} scenarios, run_batch '
                      f'{r["batch_wall_s"]:.1f} s, {r["rate"]:.1f} scenario-s per wall-s, '
                      f'process {r["process_wall_s"]:.1f} s, peak RSS {r["peak_rss_mb"]:.0f} MB',
                      flush=True)
    med = {k: benchlib.median([r['rate'] for r in v]) for k, v in res.items()}
    rss = max(r['peak_rss_mb'] for r in res['roads'])
    ratio = med['roads'] / med['bumps']
    print(f'# median over {args.repeat} run(s) each; {benchlib.machine()}')
    print(f'  bump train, scenario-s per wall-s       {med["bumps"]:8.1f}')
    print(f'  ISO 8608 roads, scenario-s per wall-s   {med["roads"]:8.1f}')
    print(f'  ratio roads / bumps                     {ratio:8.2f}   target >= 0.70')
    print(f'  roads peak RSS [MB]                     {rss:8.0f}   target < 1000')


if __name__ == '__main__':
    main()
