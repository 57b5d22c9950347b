#!/usr/bin/env python3
"""Benchmark: mr-halfcar-montecarlo's Dask execution against the plain batch engine.

    scripts/benchmarks/montecarlo.py [--samples 16] [--dwell 4] [--repeat 3]

The same work three ways, --samples vehicles of msg_configs/uncertainty_example.yaml's
distributions, each a sweep of skyhook + the passive 0 A reference x 2 phases x 1..10 Hz
(10 frequencies) of --dwell s, numba single-threaded everywhere:
1. plain: run_batch per vehicle in one process without Dask (work.run_chunk over all samples,
   timed inside that process: a child of this one, since this one hosts the clusters' schedulers);
2. Dask, a LocalCluster of 1 worker process (1 thread): Dask's overhead = 2 / 1 - 1;
3. Dask, a LocalCluster of 2 worker processes: the speed-up 1 -> 2 workers = 2 / 3.
Each cluster's workers are warmed first (imports, numba cache load: a worker's first chunk
pays ~2-5 s otherwise, once per worker process); the cluster start is not timed. The three
run in turn --repeat times (so a change of the machine's load hits all three alike); the best
and the median are printed. The results must be identical (bit for bit) to the plain run. The CPU
time of all processes (client with its in-process scheduler, and workers) is printed too: on a
shared machine it shows Dask's cost when the wall clock cannot.
"""
import argparse
import multiprocessing
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor

import benchlib

benchlib.reexec_in_venv(__file__)

import yaml  # noqa: E402

from mr_halfcar_ros.offline.montecarlo import execute  # noqa: E402
from mr_halfcar_ros.offline.montecarlo.sampling import make_samples  # noqa: E402
from mr_halfcar_ros.offline.montecarlo.spec import parse_experiment  # noqa: E402
from mr_halfcar_ros.offline.montecarlo.work import make_plan, run_chunk  # noqa: E402
from mr_halfcar_ros.params import load_controller_params, load_model_params  # noqa: E402


def timed_run(samples, plan):
    """In the plain process: run_chunk over all samples, with its wall and CPU time."""
    t0, c0 = time.perf_counter(), time.process_time()
    out = run_chunk(samples, plan)
    return time.perf_counter() - t0, time.process_time() - c0, out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--samples", type=int, default=16)
    ap.add_argument("--dwell", type=float, default=4.0)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()

    mp = load_model_params()
    with open(os.path.join(benchlib.ROOT, "msg_configs", "uncertainty_example.yaml")) as fh:
        data = yaml.safe_load(fh)
    data.update(samples=args.samples, controllers=["skyhook"],
                excitation={"freqs": "1.0:10.0:1.0", "dwell": args.dwell,
                            "eval_window": args.dwell / 2})
    exp = parse_experiment(data, mp)
    samples = make_samples(exp, mp)
    cp = load_controller_params()
    plan = make_plan(exp.controllers, cp, exp.phases, exp.freqs, exp.dwell, exp.eval_window)
    warm = make_plan(exp.controllers, cp, exp.phases, exp.freqs[:1], 0.05, 0.05)
    work = len(samples) * plan.scenarios_per_sample * plan.dwell
    print(f"montecarlo benchmark: {benchlib.machine()}")
    print(f"  work: {len(samples)} vehicles x {plan.scenarios_per_sample} scenarios x "
          f"{plan.dwell:g} s = {work:g} scenario-s, repeat {args.repeat} (median)")

    spawn = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(1, mp_context=spawn) as plain_process, \
            execute.local_cluster(1) as one, execute.local_cluster(2) as two:
        plain_process.submit(run_chunk, samples[:1], warm).result()
        clients = {1: one, 2: two}
        for client in clients.values():
            client.run(run_chunk, samples[:1], warm)
        sizes = {w: execute.chunk_size(len(samples), w) for w in clients}
        times: dict[object, list[float]] = {"plain": [], 1: [], 2: []}
        cpu: dict[object, list[float]] = {"plain": [], 1: [], 2: []}
        reference = run_chunk(samples, plan)
        for _ in range(args.repeat):       # interleaved: a load change hits all three alike
            wall, cpu_s, _ = plain_process.submit(timed_run, samples, plan).result()
            times["plain"].append(wall)
            cpu["plain"].append(cpu_s)
            for w, client in clients.items():
                w0 = sum(client.run(time.process_time).values())
                t0, c0 = time.perf_counter(), time.process_time()
                got = execute.run_dask(client, samples, plan, sizes[w])
                times[w].append(time.perf_counter() - t0)
                cpu[w].append(time.process_time() - c0       # client + in-process scheduler
                              + sum(client.run(time.process_time).values()) - w0)
                if got != reference:
                    print("  RESULTS DIFFER from the plain run", file=sys.stderr)
                    return 1
    t = {k: (min(v), benchlib.median(v)) for k, v in times.items()}
    print("                                         best    median")
    print(f"  plain run_batch loop, 1 process     : {t['plain'][0]:6.2f} s {t['plain'][1]:6.2f} s")
    for w in (1, 2):
        print(f"  Dask LocalCluster, {w} worker(s), chunk {sizes[w]:2d}: {t[w][0]:6.2f} s "
              f"{t[w][1]:6.2f} s")
    print(f"  (workers warmed first; cluster start not included)  loadavg after: "
          f"{' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    for i, what in ((0, "best"), (1, "median")):
        overhead = 100 * (t[1][i] / t["plain"][i] - 1)
        print(f"  {what:6s}: Dask overhead 1 worker vs plain {overhead:+6.1f} %"
              f" (target <= 10 %), speed-up 1 -> 2 workers {t[1][i] / t[2][i]:5.2f} x"
              f" (target >= 1.7 x), plain -> 2 workers {t['plain'][i] / t[2][i]:5.2f} x")
    c = {k: benchlib.median(v) for k, v in cpu.items()}
    print(f"  CPU time (median; all processes: client, scheduler, workers): plain "
          f"{c['plain']:.2f} s, 1 worker {c[1]:.2f} s ({100 * (c[1] / c['plain'] - 1):+.1f} %), "
          f"2 workers {c[2]:.2f} s ({100 * (c[2] / c['plain'] - 1):+.1f} %)")
    print("  results: identical to the plain run, bit for bit, in every Dask run")
    return 0


if __name__ == "__main__":
    sys.exit(main())
