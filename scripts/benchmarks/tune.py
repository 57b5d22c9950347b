#!/usr/bin/env python3
"""Benchmark: mr-halfcar-tune's Optuna samplers against the reproduction's own pattern search
(offline/reproduce/search.py) on the reproduction's two gain problems, in one run, and the
tuning throughput in trials per second.

    scripts/benchmarks/tune.py [--freqs 1.0:10.0:0.25] [--dwell 8] [--eval-window 4]
                               [--plan full|quick] [--batch 8] [--samplers tpe,cmaes]
                               [--throughput-trials 16] [--seed 0] [--seeds 3]
                               [--problems quarter,heave]

1. The pattern search exactly as the reproduction runs it (plans.searches: quarter Skyhook
   (g_f, g_r) on J_avg from the Fig. 7 lines, 2-D heave Skyhook s_vs on J_vs in phase from the
   Fig. 9 log grid), ideal sensing, each round one run_batch: its best J and its evaluations.
2. Optuna through mr-halfcar-tune's own loop (in-memory study, batches of --batch trials, one
   run_batch each) on the same problem with the same budget of evaluations: the best J reached,
   and how many evaluations it took to come within 0 / 0.1 / 1 % of the pattern search's best.
   CMA-ES only for the 2-D problem (Optuna's CMA-ES samples a single parameter at random).
   Each sampler runs with --seeds seeds (--seed, --seed + 1, ...): one line per seed, then the
   mean, standard deviation and range of its best J over the seeds and how many seeds matched
   the pattern search (the pattern search is deterministic: one run).
3. Throughput: --throughput-trials TPE trials of the quarter problem at batch sizes 1, 4, 16.
"""
import argparse
import math
import sys
import time

import benchlib

benchlib.reexec_in_venv(__file__)

import optuna  # noqa: E402

from mr_halfcar_ros.offline.cli import parse_freqs  # noqa: E402
from mr_halfcar_ros.offline.reproduce.evaluate import Evaluator  # noqa: E402
from mr_halfcar_ros.offline.reproduce.plans import full_plan, quick_plan, searches  # noqa: E402
from mr_halfcar_ros.offline.tune.evaluate import BatchEvaluator  # noqa: E402
from mr_halfcar_ros.offline.tune.loop import run_trials  # noqa: E402
from mr_halfcar_ros.offline.tune.spec import spec_from_mapping  # noqa: E402
from mr_halfcar_ros.offline.tune.study import make_sampler  # noqa: E402
from mr_halfcar_ros.params import load_controller_params, load_model_params  # noqa: E402

PROBLEMS = {   # name: (algorithm, space, objective, the pattern search's point -> params)
    "quarter": ("skyhook", {"g_f": {"low": 0.0, "high": 8000.0},
                            "g_r": {"low": 0.0, "high": 8000.0}}, "J_avg",
                lambda x: {"g_f": x[0], "g_r": x[1]}),
    "heave": ("skyhook2d_heave", {"s_vs": {"low": 0.005, "high": 20.0, "log": True}}, "J_vs_in",
              lambda x: {"s_vs": x[0]}),
}
PS_OBJECTIVE = {"quarter": "J_avg", "heave": "J_vs"}      # Evaluator.j_pair's names
TOLERANCES = (0.0, 0.001, 0.01)


def pattern_search(plan, mp, base, name):
    """The reproduction's search for problem `name`: (best J, best point, evaluations, rounds,
    wall s)."""
    quarter, heave, _ = searches(plan)
    search = quarter if name == "quarter" else heave
    algorithm, _, _, to_params = PROBLEMS[name]
    ev = Evaluator(mp, plan.freqs, plan.dwell, plan.eval_window, False, lambda _: None)
    ev.reference = base.replace(algorithm="passive", passive_current=0.0)
    rounds, t0 = 0, time.perf_counter()
    while pts := search.ask():
        cfgs = [base.replace(algorithm=algorithm, **to_params(x)) for x in pts]
        ev.run([ev.reference] + cfgs, desc=name)
        search.tell({x: ev.j_pair(c)[PS_OBJECTIVE[name]] for x, c in zip(pts, cfgs)})
        rounds += 1
    (x, j) = search.best
    return j, x, len(search.history), rounds, time.perf_counter() - t0


def tune_spec(args, name, sampler, trials, batch, seed=None):
    algorithm, space, objective, _ = PROBLEMS[name]
    return spec_from_mapping({
        "controller": {"algorithm": algorithm, "ideal_sensing": True}, "space": space,
        "objective": {objective: 1.0},
        "sweep": {"freqs": args.freqs, "dwell": args.dwell, "eval_window": args.eval_window},
        "study": {"sampler": sampler, "seed": args.seed if seed is None else seed,
                  "trials": trials, "batch": batch}})


def optuna_run(spec):
    """mr-halfcar-tune's loop on an in-memory study: (study, LoopStats)."""
    study = optuna.create_study(direction="minimize", sampler=make_sampler(spec, spec.seed))
    ref = spec.base.replace(algorithm="passive", passive_current=0.0, ideal_sensing=True)
    stats = run_trials(study, spec, BatchEvaluator(spec.mp, spec.sweep, ref), progress=False)
    return study, stats


def evals_to_reach(study, target):
    """Per tolerance: the first trial count whose best so far is within it of `target`."""
    out, best = {}, math.inf
    for n, t in enumerate(sorted(study.trials, key=lambda t: t.number), start=1):
        if t.value is not None:
            best = min(best, t.value)
        for tol in TOLERANCES:
            if tol not in out and best <= target * (1.0 + tol) + 1e-15:
                out[tol] = n
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--freqs', default='1.0:10.0:0.25')
    ap.add_argument('--dwell', type=float, default=8.0)
    ap.add_argument('--eval-window', type=float, default=4.0)
    ap.add_argument('--plan', choices=('full', 'quick'), default='full',
                    help="the reproduction's grids and steps (plans.full_plan / quick_plan)")
    ap.add_argument('--batch', type=int, default=8)
    ap.add_argument('--samplers', default='tpe,cmaes')
    ap.add_argument('--throughput-trials', type=int, default=16)
    ap.add_argument('--seed', type=int, default=0, help='first sampler seed')
    ap.add_argument('--seeds', type=int, default=3, help='sampler seeds per optimiser')
    ap.add_argument('--problems', default=','.join(PROBLEMS),
                    help=f"a subset of {', '.join(PROBLEMS)}")
    args = ap.parse_args()
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    freqs = parse_freqs(args.freqs)
    plan = (full_plan if args.plan == 'full' else quick_plan)(freqs, args.dwell, args.eval_window)
    mp = load_model_params()
    base = load_controller_params().replace(ideal_sensing=True)
    print(f'# bench_tune: {benchlib.machine()}', flush=True)
    print(f'# sweep: {len(freqs)} frequencies {args.freqs} x 2 phases x {args.dwell:g} s '
          f'(eval {args.eval_window:g} s), ideal sensing; plan {args.plan}; Optuna '
          f'{optuna.__version__}, batches of {args.batch}', flush=True)
    print(f"{'problem':8} {'optimiser':15} {'best J':>9} {'evals':>6} {'batches':>7} "
          f"{'wall s':>7}  evals to reach the pattern search's best (0 / 0.1 / 1 %)")
    samplers = [s for s in args.samplers.split(',') if s]
    problems = [p for p in args.problems.split(',') if p]
    if unknown := sorted(set(problems) - set(PROBLEMS)):
        ap.error(f"--problems: unknown {', '.join(unknown)}")
    for name in problems:
        j_ps, x_ps, n_ps, rounds, wall = pattern_search(plan, mp, base, name)
        point = ', '.join(f'{v:.4g}' for v in x_ps)
        print(f"{name:8} {'pattern search':15} {j_ps:9.5f} {n_ps:6d} {rounds:7d} {wall:7.1f}  "
              f"at ({point})", flush=True)
        for sampler in samplers:
            if sampler == 'cmaes' and len(PROBLEMS[name][1]) < 2:
                continue
            bests = []
            for seed in range(args.seed, args.seed + args.seeds):
                study, stats = optuna_run(tune_spec(args, name, sampler, n_ps, args.batch, seed))
                reach = evals_to_reach(study, j_ps)
                cells = ' / '.join(str(reach.get(t, '-')) for t in TOLERANCES)
                best = ', '.join(f'{v:.4g}' for v in study.best_params.values())
                label = f'optuna {sampler} s{seed}'
                print(f"{name:8} {label:15} {study.best_value:9.5f} {stats.trials:6d} "
                      f"{stats.batches:7d} {stats.wall:7.1f}  {cells}   at ({best})", flush=True)
                bests.append(study.best_value)
            mean = sum(bests) / len(bests)
            sd = math.sqrt(sum((b - mean) ** 2 for b in bests) / max(1, len(bests) - 1))
            matched = sum(b <= j_ps * (1 + 1e-12) for b in bests)
            print(f"{name:8} {'optuna ' + sampler:15} mean {mean:.5f} sd {sd:.5f} over "
                  f"{len(bests)} seeds, range {min(bests):.5f}-{max(bests):.5f}, "
                  f"{mean / j_ps - 1:+.3%} vs the pattern search; {matched}/{len(bests)} seeds "
                  f"reach it", flush=True)
    if args.throughput_trials > 0:
        print(f'\n# throughput: {args.throughput_trials} TPE trials of the quarter problem')
        print(f"{'batch':>5} {'trials/s':>9} {'scenarios/s':>12} {'engine share':>13}")
        for k in (1, 4, 16):
            spec = tune_spec(args, 'quarter', 'tpe', args.throughput_trials, k)
            _, stats = optuna_run(spec)
            print(f'{k:5d} {stats.trials_per_s:9.3f} {stats.scenarios / stats.wall:12.1f} '
                  f'{stats.evaluate / stats.wall:12.0%}', flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
