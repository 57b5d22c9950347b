#!/usr/bin/env python3
"""Benchmark (profile): where the batch step's time goes, in CPU time of the calling thread.

    NUMBA_NUM_THREADS=1 scripts/benchmarks/batch_phases.py [--dwell 1.0]

The full default sweep (5 controllers x 2 phases x 91 frequencies = 910 scenarios) through
run_batch for --dwell s, with the plant's kernels, the sensor model, apply_currents and each
controller group's on_sample (its estimator and its law apart) wrapped in counters of
time.thread_time_ns. On one numba thread every kernel runs on the calling thread, so the
counters split all the work, and CPU time does not depend on how loaded the machine is (wall
time does). The plant's kernels are what runs in parallel chunks on more threads; everything
else is the serial part, which bounds the threads speed-up (Amdahl) printed at the end.
"""
import argparse
import collections
import time

import benchlib

benchlib.reexec_in_venv(__file__)

PARALLEL = ('plant sample kernel', 'plant step kernel')


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--dwell', type=float, default=1.0, help='simulated s per scenario')
    args = ap.parse_args()
    import numpy as np

    from mr_halfcar_ros.offline import batch
    from mr_halfcar_ros.params import load_controller_params, load_model_params

    mp, base = load_model_params(), load_controller_params()
    sc = []
    for a in ('passive', 'skyhook', 'skyhook2d_heave', 'skyhook2d_pitch', 'mixed_fxlms'):
        sc += batch.sweep_scenarios([base.replace(algorithm=a)], ['in', 'anti'],
                                    np.arange(1.0, 10.05, 0.1))
    acc = collections.Counter()

    def wrap(obj, name, label):
        f = getattr(obj, name)

        def timed(*a, **k):
            t0 = time.thread_time_ns()
            try:
                return f(*a, **k)
            finally:
                acc[label] += time.thread_time_ns() - t0
        setattr(obj, name, timed)

    prepare = batch.prepare

    def instrumented(*a, **k):
        order, ordered, plant, groups = prepare(*a, **k)
        wrap(plant.model, 'step', 'plant step kernel')
        wrap(plant.model, 'sample', 'plant sample kernel')
        wrap(plant.sensors, 'read', 'sensor model')
        wrap(plant, 'apply_currents', 'apply_currents')
        for _, rt in groups:
            wrap(rt, 'on_sample', 'controller on_sample (5 groups)')
            wrap(rt.estimator, 'update', '  estimator update (kernel + checks)')
            wrap(rt.controller, 'step', '  control law (FxLMS, inverse tanh kernels)')
        return order, ordered, plant, groups

    batch.prepare = instrumented
    batch.run_batch(sc[::40], mp, dwell=0.01, eval_window=0.005)     # load every group's kernels
    acc.clear()
    t0, c0 = time.perf_counter(), time.thread_time_ns()
    batch.run_batch(sc, mp, dwell=args.dwell, eval_window=args.dwell / 2)
    wall, cpu = time.perf_counter() - t0, (time.thread_time_ns() - c0) * 1e-9
    n = int(round(args.dwell / mp.timing.dt))
    print(f'# bench_batch_phases: {benchlib.machine()}')
    print(f'{len(sc)} scenarios x {args.dwell:g} s ({n} samples): main-thread CPU {cpu:.2f} s '
          f'(x {8.0 / args.dwell:g} for the 8 s sweep: {cpu * 8.0 / args.dwell:.2f} s), '
          f'wall {wall:.2f} s')
    parts = dict(acc)
    parts['rest of run_batch (truth, sums, loop)'] = (
        cpu * 1e9 - sum(v for k, v in acc.items() if not k.startswith('  ')))
    for k, v in parts.items():
        print(f'  {k:44s} {v * 1e-9:7.2f} s {v * 1e-3 / n:8.1f} us/sample '
              f'{100e-9 * v / cpu:6.1f} %')
    par = sum(parts[k] for k in PARALLEL) * 1e-9
    for t in (2, 4):
        print(f'  bound on the threads speed-up at {t} threads (Amdahl)   '
              f'{cpu / (cpu - par + par / t):.2f}x')


if __name__ == '__main__':
    main()
