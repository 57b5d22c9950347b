#!/usr/bin/env python3
"""Benchmark: mr-halfcar-montecarlo's Dask execution against the plain batch engine.

    scripts/benchmarks/montecarlo.py [--samples 16] [--dwell 4] [--repeat 3]

The same work three ways, --samples vehicles of msg_configs/uncertainty_example.yaml's
distributions, each a sweep of skyhook + the passive 0 A reference x 2 phases x 1..10 Hz
(10 frequencies) of --dwell s, numba single-threaded everywhere:
1. plain: run_batch per vehicle in this process (work.run_chunk over all samples);
2. Dask, a LocalCluster of 1 worker process (1 thread): Dask's overhead = 2 / 1 - 1;
3. Dask, a LocalCluster of 2 worker processes: the speed-up 1 -> 2 workers = 2 / 3.
Each cluster's workers are warmed first (imports, numba cache load: a worker's first chunk
pays ~2-5 s otherwise, once per worker process); the cluster start is printed apart. The
three results must be identical (bit for bit). The median over --repeat runs is printed.
"""
import argparse
import os
import sys
import time

import benchlib

benchlib.reexec_in_venv(__file__)

import yaml  # noqa: E402

from mr_halfcar_ros.offline.montecarlo import execute  # noqa: E402
from mr_halfcar_ros.offline.montecarlo.sampling import make_samples  # noqa: E402
from mr_halfcar_ros.offline.montecarlo.spec import parse_experiment  # noqa: E402
from mr_halfcar_ros.offline.montecarlo.work import make_plan, run_chunk  # noqa: E402
from mr_halfcar_ros.params import load_controller_params, load_model_params  # noqa: E402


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

    run_chunk(samples[:1], warm)
    plain = []
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        reference = run_chunk(samples, plan)
        plain.append(time.perf_counter() - t0)
    t_plain = benchlib.median(plain)
    print(f"  plain run_batch loop, 1 process     : {t_plain:7.2f} s")

    times = {}
    for workers in (1, 2):
        t0 = time.perf_counter()
        with execute.local_cluster(workers) as client:
            start = time.perf_counter() - t0
            client.run(run_chunk, samples[:1], warm)
            size = execute.chunk_size(len(samples), workers)
            runs = []
            for _ in range(args.repeat):
                t0 = time.perf_counter()
                got = execute.run_dask(client, samples, plan, size)
                runs.append(time.perf_counter() - t0)
                if got != reference:
                    print("  RESULTS DIFFER from the plain run", file=sys.stderr)
                    return 1
        times[workers] = benchlib.median(runs)
        print(f"  Dask LocalCluster, {workers} worker(s), chunk {size:2d}: {times[workers]:7.2f} s"
              f"   (cluster start {start:.1f} s, not included)")
    print(f"  Dask overhead, 1 worker vs plain    : {100 * (times[1] / t_plain - 1):+6.1f} %"
          f"   (target <= 10 %)")
    print(f"  speed-up 1 -> 2 workers             : {times[1] / times[2]:6.2f} x"
          f"   (target >= 1.7 x)")
    print(f"  speed-up plain -> 2 workers         : {t_plain / times[2]:6.2f} x")
    print("  results: identical to the plain run, bit for bit, in every Dask run")
    return 0


if __name__ == "__main__":
    sys.exit(main())
