#!/usr/bin/env python3
"""Benchmark: mr-halfcar-montecarlo's Dask execution against the plain batch engine.

    scripts/benchmarks/montecarlo.py [--samples 16] [--dwell 4] [--repeat 3]

The same work four ways, --samples vehicles of msg_configs/uncertainty_example.yaml's
distributions, each a sweep of skyhook + the passive 0 A reference x 2 phases x 1..10 Hz
(10 frequencies) of --dwell s, numba single-threaded everywhere:
1. plain: run_batch per vehicle in one process without Dask (work.run_chunk over all samples,
   timed inside that process: a child of this one, since this one hosts the clusters'
   schedulers and nannies), spawned with the workers' environment;
2. Dask, a LocalCluster of 1 worker process (1 thread) with Dask's own event-loop tick (20 ms)
   and system monitor (0.5 s), only the profiler off: the worker settings before issue 12's
   fix (--no-before leaves it out);
3. Dask, a LocalCluster of 1 worker with execute.WORKER_CONFIG (what the command runs):
   Dask's overhead = 3 / 1 - 1;
4. Dask, a LocalCluster of 2 worker processes: the speed-up 1 -> 2 workers = 3 / 4.
Each cluster's workers are warmed first (imports, numba cache load: a worker's first chunk
pays ~2-5 s otherwise, once per worker process); the cluster start is not timed. The four run
in turn --repeat times (so a change of the machine's load hits all alike); the best and the
median are printed. The results must be identical (bit for bit) to the plain run. CPU time is
printed per process kind: the chunks' processes (the plain process, the workers), and this one
(client, schedulers, nannies): on a shared machine it shows Dask's cost when the wall clock
cannot.
"""
import argparse
import multiprocessing
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from contextlib import ExitStack

import benchlib

benchlib.reexec_in_venv(__file__)

import yaml  # noqa: E402

from mr_halfcar_ros.offline.montecarlo import execute  # noqa: E402
from mr_halfcar_ros.offline.montecarlo.sampling import make_samples  # noqa: E402
from mr_halfcar_ros.offline.montecarlo.spec import parse_experiment  # noqa: E402
from mr_halfcar_ros.offline.montecarlo.work import make_plan, run_chunk  # noqa: E402
from mr_halfcar_ros.params import load_controller_params, load_model_params  # noqa: E402

# the workers' settings before issue 12's fix: Dask's intervals, only the profiler off
BEFORE = {"distributed.worker.profile.enabled": False}


def timed_run(samples, plan):
    """In the plain process: run_chunk over all samples, with its wall and CPU time."""
    t0, c0 = time.perf_counter(), time.process_time()
    out = run_chunk(samples, plan)
    return time.perf_counter() - t0, time.process_time() - c0, out


def worker_cpu(client):
    return sum(client.run(time.process_time).values())


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--samples", type=int, default=16)
    ap.add_argument("--dwell", type=float, default=4.0)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--no-before", action="store_true",
                    help="leave out the 1-worker cluster with Dask's default intervals")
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

    import dask
    import distributed  # noqa: F401  (loads its config: the nanny's pre-spawn environment)
    pre_spawn = {k: str(v) for k, v in
                 dask.config.get("distributed.nanny.pre-spawn-environ").items()}
    os.environ.update({**pre_spawn, **execute.WORKER_ENV})  # the plain child's = the workers'
    runs = {"before": (1, BEFORE), "after": (1, None), "two": (2, None)}
    if args.no_before:
        del runs["before"]
    spawn = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(1, mp_context=spawn) as plain_process, ExitStack() as stack:
        plain_process.submit(run_chunk, samples[:1], warm).result()
        clients = {k: stack.enter_context(execute.local_cluster(n, config))
                   for k, (n, config) in runs.items()}
        for client in clients.values():
            client.run(run_chunk, samples[:1], warm)
        sizes = {k: execute.chunk_size(len(samples), runs[k][0]) for k in clients}
        times: dict[str, list[float]] = {"plain": [], **{k: [] for k in clients}}
        cpu: dict[str, list[tuple[float, float]]] = {"plain": [], **{k: [] for k in clients}}
        reference = run_chunk(samples, plan)
        for _ in range(args.repeat):       # interleaved: a load change hits all alike
            wall, cpu_s, _ = plain_process.submit(timed_run, samples, plan).result()
            times["plain"].append(wall)
            cpu["plain"].append((cpu_s, 0.0))
            for k, client in clients.items():
                w0 = worker_cpu(client)
                t0, c0 = time.perf_counter(), time.process_time()
                got = execute.run_dask(client, samples, plan, sizes[k])
                times[k].append(time.perf_counter() - t0)
                cpu[k].append((worker_cpu(client) - w0, time.process_time() - c0))
                if got != reference:
                    print("  RESULTS DIFFER from the plain run", file=sys.stderr)
                    return 1
    t = {k: (min(v), benchlib.median(v)) for k, v in times.items()}
    names = {"plain": "plain run_batch loop, 1 process",
             "before": f"1 worker, Dask's intervals, chunk {sizes.get('before', 0):2d}",
             "after": f"1 worker, WORKER_CONFIG, chunk {sizes['after']:2d}",
             "two": f"2 workers, WORKER_CONFIG, chunk {sizes['two']:2d}"}
    print(f"  {'':44s}   best   median   CPU: chunks  this process (median)")
    for k in times:
        chunks = benchlib.median([c[0] for c in cpu[k]])
        host = benchlib.median([c[1] for c in cpu[k]])
        print(f"  {names[k]:44s} {t[k][0]:6.2f} s {t[k][1]:6.2f} s   {chunks:6.2f} s  "
              f"{host:6.2f} s")
    print(f"  (workers warmed first; cluster start not included)  loadavg after: "
          f"{' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    for i, what in ((0, "best"), (1, "median")):
        line = [f"  {what:6s}: Dask overhead 1 worker vs plain "
                f"{100 * (t['after'][i] / t['plain'][i] - 1):+6.1f} % (target <= 10 %)"]
        if "before" in t:
            line.append(f"(Dask's intervals {100 * (t['before'][i] / t['plain'][i] - 1):+.1f} %)")
        line.append(f"speed-up 1 -> 2 workers {t['after'][i] / t['two'][i]:5.2f} x "
                    f"(target >= 1.7 x), plain -> 2 workers {t['plain'][i] / t['two'][i]:5.2f} x")
        print(", ".join(line))
    print("  results: identical to the plain run, bit for bit, in every Dask run")
    return 0


if __name__ == "__main__":
    sys.exit(main())
