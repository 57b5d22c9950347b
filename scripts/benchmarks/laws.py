#!/usr/bin/env python3
"""Benchmark: a law in plain numpy against the built-in quarter Skyhook in the batch engine,
side by side (issue 11: at N = 910 no less than half the built-in's throughput).

    scripts/benchmarks/laws.py [--repeat 3] [--dwell 8] [--n 910]

Each law runs alone as one run_batch of N scenarios (the paper's 91 frequencies x 2 phases,
repeated with other noise seeds up to N), sensor-based, interleaved over --repeat rounds; the
best wall time of each is reported as scenario-s per wall-s and as a ratio to `skyhook`:
- skyhook: built-in (numpy forces, compiled inverse tanh kernel);
- scripts/benchmarks/numpy_law.py:NumpySkyhook: eq. 8 and its own numpy eq. 7, no kernels;
- skyhook_onoff: built-in comparison law, currents directly, plain numpy;
- the example package's deadband_skyhook (examples/, module:Class).
"""
import argparse
import os
import sys
import time

import benchlib

benchlib.reexec_in_venv(__file__)

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path[:0] = [HERE, os.path.join(benchlib.ROOT, "examples", "mr_halfcar_example_law")]

from mr_halfcar_ros.offline.batch import PHASES, Scenario, run_batch  # noqa: E402
from mr_halfcar_ros.params import load_controller_params, load_model_params  # noqa: E402

LAWS = ("skyhook", "numpy_law:NumpySkyhook", "skyhook_onoff",
        "mr_halfcar_example_law.law:DeadbandSkyhook")


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--dwell", type=float, default=8.0)
    ap.add_argument("--n", type=int, default=910)
    a = ap.parse_args()
    mp = load_model_params()
    cp = load_controller_params()
    freqs = [round(1.0 + 0.1 * j, 10) for j in range(91)]
    points = [(p, f) for p in PHASES for f in freqs]
    best = {law: float("inf") for law in LAWS}
    for law in LAWS:                       # imports, kernel cache loads: not timed
        run_batch([Scenario(cp.replace(algorithm=law), "in", 2.0)], mp, dwell=0.01,
                  eval_window=0.005)
    for _ in range(a.repeat):
        for law in LAWS:
            c = cp.replace(algorithm=law)
            sc = [Scenario(c, *points[j % len(points)], seed=j // len(points))
                  for j in range(a.n)]
            t0 = time.perf_counter()
            run_batch(sc, mp, dwell=a.dwell, eval_window=a.dwell / 2)
            best[law] = min(best[law], time.perf_counter() - t0)
    print(f"# bench_laws: N = {a.n}, {a.dwell:g} s each, best of {a.repeat}; "
          f"{benchlib.machine()}")
    ref = best["skyhook"]
    for law in LAWS:
        print(f"{law:45s} {best[law]:7.2f} s  {a.n * a.dwell / best[law]:8.1f} scenario-s/wall-s"
              f"  throughput {ref / best[law]:.2f} x skyhook")
    worst = min(ref / best[law] for law in LAWS[1:])
    print(f"lowest ratio {worst:.2f} (target >= 0.5): {'yes' if worst >= 0.5 else 'NO'}")
    return 0 if worst >= 0.5 else 1


if __name__ == "__main__":
    sys.exit(main())
