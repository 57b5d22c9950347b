#!/usr/bin/env python3
"""Benchmark (profile): where the batch step's time goes, in CPU time of the calling thread.

    scripts/benchmarks/batch_phases.py [--dwell 1.0] [--loop compiled] [--pairs N]
    scripts/benchmarks/batch_phases.py --scan [--scan-samples 2000] [--scan-repeat 3]

The full default sweep (5 controllers x 2 phases x 91 frequencies = 910 scenarios) through
run_batch for --dwell s, its parts wrapped in counters of time.thread_time_ns, on one numba
thread (numba.set_num_threads(1)): every part runs on the calling thread, so the counters split
all the work, and CPU time depends less on how loaded the machine is than wall time does (on
this project's VMs a busy neighbour still slows a thread's CPU time by up to 2x).
--loop serial (run_batch(loop="plain")): the plant's kernels, the sensor model,
apply_currents and each controller group's on_sample (its estimator and its law apart); the
plant's kernels are what runs in parallel chunks on more threads, everything else is the serial
part, which bounds the threads speed-up (Amdahl) printed at the end.
--loop pipelined (offline/pipeline.py, plug-in laws' loop): the controllers' on_sample, the
plant's periods (hold, step, sample, records: accel/rows.py), the rest; on two threads only the
controllers must stay on the calling thread, so the bound is total / max(total / 2, controllers).
--loop compiled (offline/compiled_loop.py, the built-in laws' loop, the default): all of it is
compiled and runs in parallel chunks, so the profile has one part; use --pairs.
Then the machine itself: two threads each running the same plant period of all rows at once
against one, the throughput factor two threads get on this machine at this load (1.0: none;
2.0: two free cores), the ceiling of any two-thread speed-up of this work.
--pairs N: then the uninstrumented run_batch on one and on two numba threads, alternating, N
pairs (the wall-time speed-up, with the machine's factor measured beside each pair).
--noise: the sensors noisy, as in a Monte Carlo study (compare --loop compiled with --loop
serial).
--scan (instead of the above): the pipelined loop alone (offline/pipeline.py, without
run_batch's set-up) on 1/10, 1/5, 1/3, 1/2 and all of the sweep's scenarios (each share has all
five controllers), on one and two threads, with the controllers and with their commands
replayed (no controllers: the plant and the hand-over alone); the fastest of --scan-repeat runs
of --scan-samples samples. A least-squares line of wall time per sample against the rows splits
it into what each row adds (the plant's rows) and what a sample costs whatever the rows (the
controllers' Python per group, the two hand-overs, the loop): a two-thread slope of half the
one-thread slope means the rows cost on two threads what they cost on one.
"""
import argparse
import collections
import os
import time

import benchlib

benchlib.reexec_in_venv(__file__)

PARALLEL = ('plant sample kernel', 'plant advance (step kernel, with the next sample when fused)')
# --loop: run_batch's loop
LOOPS = {'compiled': 'compiled', 'pipelined': 'pipelined', 'serial': 'plain'}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--dwell', type=float, default=1.0, help='simulated s per scenario')
    ap.add_argument('--loop', choices=tuple(LOOPS), default='compiled')
    ap.add_argument('--probe-calls', type=int, default=200,
                    help='plant periods per thread in the two-thread probe (0: no probe)')
    ap.add_argument('--pairs', type=int, default=0,
                    help='then wall time on one and two numba threads, alternating, this many '
                         'pairs (in-process numba.set_num_threads; uninstrumented)')
    ap.add_argument('--noise', action='store_true',
                    help='sensor noise on every channel (accelerometers 0.05 m/s^2, gyro 0.002 '
                         'rad/s, strokes 0.1 mm), as a Monte Carlo study draws it: the compiled '
                         'and the plain loop take it, the pipelined one does not')
    ap.add_argument('--scan', action='store_true',
                    help='only the scan of the pipelined loop over batch sizes (docstring)')
    ap.add_argument('--scan-samples', type=int, default=2000, help='samples per scan run')
    ap.add_argument('--scan-repeat', type=int, default=3, help='runs per scan point (fastest)')
    args = ap.parse_args()
    import numba

    from mr_halfcar_ros.accel import rows
    from mr_halfcar_ros.offline import batch

    mp, sc = benchlib.full_sweep()
    if args.noise:
        from mr_halfcar_ros.params import load_model_params
        mp = load_model_params(overrides={'sensors': {
            'accel_noise_std': 0.05, 'gyro_noise_std': 0.002, 'stroke_noise_std': 1e-4}})
    if args.scan:
        scan(batch, sc, mp, args)
        return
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
    serial = args.loop == 'serial'

    def instrumented(*a, **k):
        order, ordered, plant, groups = prepare(*a, **k)
        if serial:
            wrap(plant, 'advance', PARALLEL[1])
            wrap(plant.model, 'sample', 'plant sample kernel')
            wrap(plant.sensors, 'read', 'sensor model')
            wrap(plant, 'apply_currents', 'apply_currents')
        for _, rt in groups if args.loop != 'compiled' else ():
            wrap(rt, 'on_sample', 'controller on_sample (5 groups)')
            wrap(rt.estimator, 'update', '  estimator update (kernel + checks)')
            wrap(rt.controller, 'step', '  control law (FxLMS, inverse tanh kernels)')
        return order, ordered, plant, groups

    batch.prepare = instrumented
    numba.set_num_threads(1)                 # the profile: every part on the calling thread
    finish_job = rows.finish_job
    if args.loop == 'pipelined':  # (the loop looks the kernel up when made: it gets the wrapper)
        wrap(rows, 'finish_job', 'plant periods (hold, step, sample, records)')
    batch.run_batch(sc[::40], mp, dwell=0.01, eval_window=0.005, loop=LOOPS[args.loop])
    acc.clear()
    t0, c0 = time.perf_counter(), time.thread_time_ns()
    batch.run_batch(sc, mp, dwell=args.dwell, eval_window=args.dwell / 2, loop=LOOPS[args.loop])
    wall, cpu = time.perf_counter() - t0, (time.thread_time_ns() - c0) * 1e-9
    n = int(round(args.dwell / mp.timing.dt))
    print(f'# bench_batch_phases: {benchlib.machine()}')
    print(f'{args.loop} loop, {len(sc)} scenarios x {args.dwell:g} s ({n} samples): '
          f'main-thread CPU {cpu:.2f} s (x {8.0 / args.dwell:g} for the 8 s sweep: '
          f'{cpu * 8.0 / args.dwell:.2f} s), wall {wall:.2f} s')
    parts = dict(acc)
    parts['rest of run_batch (loop, records, hand-over)'] = (
        cpu * 1e9 - sum(v for k, v in acc.items() if not k.startswith('  ')))
    for k, v in parts.items():
        print(f'  {k:48s} {v * 1e-9:7.2f} s {v * 1e-3 / n:8.1f} us/sample '
              f'{100e-9 * v / cpu:6.1f} %')
    if serial:
        par = sum(parts.get(k, 0) for k in PARALLEL) * 1e-9
        for t in (2, 4):
            print(f'  bound on the threads speed-up at {t} threads (Amdahl)       '
                  f'{cpu / (cpu - par + par / t):.2f}x')
    elif args.loop == 'pipelined':
        ctrl = parts['controller on_sample (5 groups)'] * 1e-9
        print(f'  bound on the threads speed-up at 2 threads (controllers on the calling '
              f'thread) {cpu / max(cpu / 2, ctrl):.2f}x')
    if args.probe_calls:
        f = benchlib.two_thread_throughput(sc, mp, args.probe_calls)
        print(f'  this machine now: two threads running plant periods at once do x{f:.2f} '
              f'the work of one (load average {os.getloadavg()[0]:.2f})')
    if args.pairs:
        batch.prepare = prepare
        rows.finish_job = finish_job
        side_by_side(batch, rows, sc, mp, args)


def side_by_side(batch, rows, sc, mp, args):
    """run_batch's wall time on one and two numba threads, alternating; the median ratio."""
    import numba
    if numba.config.NUMBA_NUM_THREADS < 2:
        print('  (one and two threads: numba has one thread; run without NUMBA_NUM_THREADS=1)')
        return
    ratios = []
    for i in range(args.pairs):
        wall = {}
        for t in (1, 2):
            numba.set_num_threads(t)
            t0 = time.perf_counter()
            batch.run_batch(sc, mp, dwell=args.dwell, eval_window=args.dwell / 2,
                            loop=LOOPS[args.loop])
            wall[t] = time.perf_counter() - t0
        ratios.append(wall[1] / wall[2])
        f = benchlib.two_thread_throughput(sc, mp, 50) if args.probe_calls else float('nan')
        print(f'  pair {i + 1}: one thread {wall[1]:.2f} s, two {wall[2]:.2f} s: '
              f'x{ratios[-1]:.2f} (machine x{f:.2f}, load average {os.getloadavg()[0]:.2f})',
              flush=True)
    print(f'  {args.loop} loop, two threads over one: median x{benchlib.median(ratios):.2f} '
          f'over {len(ratios)} pairs')


def scan(batch, sc, mp, args):
    """The --scan mode (module docstring)."""
    import numpy as np

    from mr_halfcar_ros.offline.pipeline import PipelinedLoop

    n = args.scan_samples
    shares = (10, 5, 3, 2, 1)
    best = {}
    print(f'# bench_batch_phases --scan: {benchlib.machine()}')
    print(f'pipelined loop, {n} samples a run, the fastest of {args.scan_repeat} '
          f'(wall per sample)')
    for _ in range(args.scan_repeat):
        for every in shares:
            part = sc[::every]
            replay = np.full((n, len(part), 2), 0.5 * mp.bouc_wen.i_max)
            for mode, rep in (('controllers', None), ('replayed', replay)):
                for threads in (1, 2):
                    # each run its own plant and controllers (they keep state)
                    order, _, plant, groups = batch.prepare(part, mp, n * mp.timing.dt)
                    loop = PipelinedLoop(plant, groups, n, n // 2, (), ('v_s',), threads)
                    t0 = time.perf_counter()
                    loop.run(rep, order)
                    us = (time.perf_counter() - t0) / n * 1e6
                    key = (mode, threads, len(part))
                    best[key] = min(best.get(key, us), us)
    sizes = sorted({k[2] for k in best})
    for mode in ('replayed', 'controllers'):
        fit = {}
        for threads in (1, 2):
            y = [best[mode, threads, m] for m in sizes]
            slope, icpt = np.polyfit(sizes, y, 1)
            fit[threads] = slope, icpt
            print(f'  {mode:11s} {threads} thread{"s" if threads > 1 else " "}: '
                  + '  '.join(f'{m} rows {v:6.1f} us' for m, v in zip(sizes, y))
                  + f'  | {slope:.4f} us a row + {icpt:5.1f} us a sample')
        r = 2 * fit[2][0] / fit[1][0]
        print(f'  {mode}: a row on two threads costs x{r:.2f} its one-thread cost; '
              f'two threads over one at {sizes[-1]} rows: '
              f'x{best[mode, 1, sizes[-1]] / best[mode, 2, sizes[-1]]:.2f}')
    f = benchlib.two_thread_throughput(sc, mp, 200)
    print(f'  this machine now: two threads running plant periods at once do x{f:.2f} the work '
          f'of one (a row then costs x{2 / f:.2f}; load average {os.getloadavg()[0]:.2f})')


if __name__ == '__main__':
    main()
