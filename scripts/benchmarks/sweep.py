#!/usr/bin/env python3
"""Benchmark: the paper's full batch sweep, and the paper's way (scipy solve_ivp RK45) side by
side.

    scripts/benchmarks/sweep.py [--repeat 3] [--ivp-scenarios 6] [--rtol 1e-6]

1. `mr-halfcar-sweep --out TMP --quiet` (910 scenarios = 5 controllers x 2 phases x 91
   frequencies, 8 s each, 4 RK4 substeps per 1 ms) as a subprocess, --repeat times: the sweep's
   own run_batch wall time and scenario-s per wall-s (printed by the CLI), the process wall time
   (start-up, numba cache load, CSV and plots included) and its peak RSS (wait4 ru_maxrss).
2. In this process, the paper's way: scipy.integrate.solve_ivp(method='RK45', rtol, atol=1e-9
   per state scaled) one scenario at a time, PASSIVE 0 A open loop (a closed loop with a 2 ms
   sampled controller does not fit a variable-step integrator without restarting it every
   sample; passive is also where T is not chaotic, README "Numerical notes"), on
   --ivp-scenarios frequencies spread over 1-10 Hz in both phases; the same scenarios through
   run_batch; the largest relative T difference; the speed ratio per scenario against the
   full sweep's run_batch time per scenario measured above.
Each full sweep is followed by the same sweep on one numba thread (NUMBA_NUM_THREADS=1), so that
the threads speed-up (median over the pairs) is measured side by side under the same load (and,
apart, without run_batch's fixed part: a 0.02 s sweep's run_batch, the kernels' load and set-up,
serial on any thread count); after each pair, this machine's own two-thread factor at that
moment (two threads running the sweep's plant periods at once against one,
benchlib.two_thread_throughput; --probe-calls 0: none): the ceiling of any speed-up of this
work, which on a shared VM moves from minute to minute.
"""
import argparse
import os
import subprocess
import sys
import tempfile
import time

import benchlib

benchlib.reexec_in_venv(__file__)


def ivp_passive(mp, f_hz, antiphase, dwell, eval_window, rtol, compiled=True):
    """One passive 0 A scenario with solve_ivp RK45; T from the truth sampled at the 1 kHz grid."""
    import numpy as np
    from scipy.integrate import solve_ivp

    from mr_halfcar_ros.accel import kernels
    from mr_halfcar_ros.model.damper import bouc_wen_coefficients
    from mr_halfcar_ros.model.halfcar import (
        N_READINGS,
        N_STATE,
        N_TRUTH,
        half_car_rhs,
        plant_constants,
        sample_signals,
    )
    from mr_halfcar_ros.model.road import road_accelerations, road_inputs
    from mr_halfcar_ros.offline.evaluation import SIGNALS, transmissibilities_from_sums
    from mr_halfcar_ros.signals import GroundTruth

    P = plant_constants(mp)
    alpha, c = bouc_wen_coefficients(np.zeros((1, 2)), mp.bouc_wen)
    a_f, c_f, a_r, c_r = float(alpha[0, 0]), float(c[0, 0]), float(alpha[0, 1]), float(c[0, 1])
    omega, anti, amp = 2 * np.pi * f_hz, float(antiphase), mp.road.amplitude
    # the model's own equations (halfcar.half_car_rhs) on scalar states: compiled by numba, or
    # the plain Python function as the paper's MATLAB-style ode45 would evaluate them
    rhs_c = kernels.half_car_rhs if compiled else half_car_rhs
    road_c = kernels.road_inputs if compiled else road_inputs

    def rhs(t, s):
        out = np.empty(N_STATE)
        z_rf, v_rf, z_rr, v_rr = road_c(t, omega, anti, amp)
        rhs_c(s, z_rf, v_rf, z_rr, v_rr, a_f, c_f, a_r, c_r, P, out)
        return out

    dt = mp.timing.dt
    n = int(round(dwell / dt))
    k_eval = n - int(round(eval_window / dt))
    t_eval = np.arange(k_eval, n) * dt
    sol = solve_ivp(rhs, (0.0, t_eval[-1]), np.zeros(N_STATE), method='RK45', t_eval=t_eval,
                    rtol=rtol, atol=1e-9)
    if not sol.success:
        raise RuntimeError(sol.message)
    m = t_eval.size
    truth, clean = np.empty((N_TRUTH, m)), np.empty((N_READINGS, m))
    sample_signals(sol.y, *road_inputs(t_eval, omega, anti, amp),
                   *road_accelerations(t_eval, omega, anti, amp), 0.0, 0.0, P, mp.vehicle.g,
                   np.empty((N_STATE, m)), truth, clean)
    names = GroundTruth.names()
    sums = {s: np.array([np.sum(np.square(truth[names.index(s)]))]) for s in SIGNALS}
    return {k: float(v[0]) for k, v in transmissibilities_from_sums(sums).items()}, sol.nfev


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--repeat', type=int, default=3, help='full sweeps (median)')
    ap.add_argument('--ivp-scenarios', type=int, default=6,
                    help='passive scenarios with solve_ivp')
    ap.add_argument('--rtol', type=float, default=1e-6)
    ap.add_argument('--probe-calls', type=int, default=50,
                    help="plant periods per thread in the machine's two-thread probe (0: none)")
    args = ap.parse_args()
    print(f'# bench_sweep: {benchlib.machine()}', flush=True)
    probe = None
    if args.probe_calls:
        probe_mp, probe_sc = benchlib.full_sweep()
        probe = lambda: benchlib.two_thread_throughput(probe_sc, probe_mp, args.probe_calls)
        probe()                                     # numba cache load, not reported

    runs, singles, machine_x = [], [], []
    with tempfile.TemporaryDirectory() as tmp:
        # untimed: compiles the kernels once if this checkout's numba cache is cold (364
        # scenarios: the chunked parallel plant kernels too)
        subprocess.run(benchlib.console('mr-halfcar-sweep', 'mr_halfcar_ros.offline.sweep') + [
            '--out', os.path.join(tmp, 'warm'), '--quiet', '--controllers', 'passive,mixed_fxlms',
            '--phases', 'in,anti', '--dwell', '0.01', '--eval-window', '0.005'],
            capture_output=True, env=dict(os.environ, PYTHONPATH=benchlib.ROOT))
        for i in range(args.repeat):
            r = benchlib.run_sweep_cli([], os.path.join(tmp, f'run{i}'))
            runs.append(r)
            print(f'sweep run {i + 1}: run_batch {r["batch_wall_s"]:.2f} s '
                  f'({r["rate"]:.0f} scenario-s per wall-s), '
                  f'process {r["process_wall_s"]:.2f} s, peak RSS {r["peak_rss_mb"]:.0f} MB',
                  flush=True)
            # side by side, alternating: the kernels on one thread (NUMBA_NUM_THREADS=1)
            singles.append(benchlib.run_sweep_cli([], os.path.join(tmp, f'single{i}'),
                                                  NUMBA_NUM_THREADS='1'))
            machine_x.append(probe() if probe else float('nan'))
            print(f'sweep run {i + 1}, one numba thread: run_batch '
                  f'{singles[-1]["batch_wall_s"]:.2f} s: pair x'
                  f'{singles[-1]["batch_wall_s"] / r["batch_wall_s"]:.2f}, machine '
                  f'x{machine_x[-1]:.2f} (load average '
                  f'{" ".join(f"{x:.2f}" for x in os.getloadavg())})', flush=True)
        # run_batch's own fixed part (the kernels' import and load, numba's thread pool, the
        # controllers' set-up, the plant's first sample): the same sweep of 0.02 s, each thread
        # count in a fresh process; serial on both, it bounds the pairs' ratio (Amdahl)
        tiny = ['--dwell', '0.02', '--eval-window', '0.01']
        fixed = {t: benchlib.median([benchlib.run_sweep_cli(tiny, os.path.join(
            tmp, f'fixed{t}{i}'), NUMBA_NUM_THREADS=str(t))['batch_wall_s'] for i in range(3)])
            for t in (2, 1)}
    single = {'batch_wall_s': benchlib.median([r['batch_wall_s'] for r in singles])}
    med = lambda k: benchlib.median([r[k] for r in runs])
    n = runs[0]['n']
    per_scn_batch = med('batch_wall_s') / n

    import numpy as np

    from mr_halfcar_ros.offline.batch import Scenario, run_batch
    from mr_halfcar_ros.params import load_model_params

    mp = load_model_params()
    k = args.ivp_scenarios
    freqs = [round(f, 1) for f in np.linspace(1.0, 10.0, (k + 1) // 2)]
    scen = [(f, ph) for f in freqs for ph in ('in', 'anti')][:k]
    ivp_passive(mp, 5.0, False, 0.1, 0.05, args.rtol)          # numba cache load, not timed
    ivp_T, ivp_wall, py_wall = [], [], []
    for f, ph in scen:
        t0 = time.perf_counter()
        T, ne = ivp_passive(mp, f, ph == 'anti', 8.0, 4.0, args.rtol)
        ivp_wall.append(time.perf_counter() - t0)
        ivp_T.append(T)
        t0 = time.perf_counter()
        T_py, _ = ivp_passive(mp, f, ph == 'anti', 8.0, 4.0, args.rtol, compiled=False)
        py_wall.append(time.perf_counter() - t0)
        ivp_T.append(T_py)
        print(f'solve_ivp RK45 {f:4.1f} Hz {ph:4s}: {ne} rhs evaluations; compiled rhs '
              f'{ivp_wall[-1]:6.2f} s, Python rhs {py_wall[-1]:6.2f} s', flush=True)
    scenarios = [Scenario(_passive_params(), ph, f) for f, ph in scen for _ in (0, 1)]
    res = run_batch(scenarios, mp, dwell=8.0, eval_window=4.0)
    worst = 0.0
    for j, T in enumerate(ivp_T):
        for name, v in T.items():
            worst = max(worst, abs(res.T[name][j] - v) / abs(v))
    per_scn_ivp, per_scn_py = benchlib.median(ivp_wall), benchlib.median(py_wall)

    print(f'# median over {len(runs)} sweeps; {benchlib.machine()}')
    print(f'full sweep: {n} scenarios x 8 s')
    print(f'  run_batch wall [s]                      {med("batch_wall_s"):8.2f}   '
          'target <= 10 (stretch 3)')
    print(f'  scenario-s per wall-s                   {med("rate"):8.0f}')
    print(f'  process wall, start to exit [s]         {med("process_wall_s"):8.2f}')
    peak_rss = max(r["peak_rss_mb"] for r in runs)
    print(f'  peak RSS [MB]                           {peak_rss:8.0f}   target <= 1500')
    # each pair ran back to back under the same load: its own ratio is the side-by-side figure
    pair_x = [s['batch_wall_s'] / r['batch_wall_s'] for r, s in zip(runs, singles)]
    print(f'  run_batch, one numba thread [s]         {single["batch_wall_s"]:8.2f}   '
          f'(threads speed-up {benchlib.median(pair_x):.2f}x, median of the pairs '
          f'{", ".join(f"{x:.2f}" for x in pair_x)})')
    rest_x = [(s['batch_wall_s'] - fixed[1]) / (r['batch_wall_s'] - fixed[2])
              for r, s in zip(runs, singles)]
    print(f'  run_batch of a 0.02 s sweep [s]         {fixed[2]:8.2f}   (one thread '
          f'{fixed[1]:.2f}: its fixed part; the pairs without it x{benchlib.median(rest_x):.2f}, '
          f'{", ".join(f"{x:.2f}" for x in rest_x)})')
    if probe:
        print(f"  this machine's two-thread factor beside each pair  "
              f'{", ".join(f"x{x:.2f}" for x in machine_x)}')
    print(f"paper's way: solve_ivp RK45 rtol {args.rtol:g}, passive 0 A, "
          f"one scenario at a time ({k})")
    print(f'  batch wall per scenario [ms]            {per_scn_batch * 1e3:8.1f}   '
          f'(full sweep run_batch / {n})')
    print(f'  solve_ivp, Python rhs: per scenario [s] {per_scn_py:8.2f}   '
          f'speed ratio {per_scn_py / per_scn_batch:.0f}x')
    print(f'  solve_ivp, numba rhs: per scenario [s]  {per_scn_ivp:8.2f}   '
          f'speed ratio {per_scn_ivp / per_scn_batch:.0f}x')
    print(f'  largest relative T difference           {worst:8.2e}   (T_vs, T_ws, T_as, T_es)')
    return 0


def _passive_params():
    from mr_halfcar_ros.params import load_controller_params
    return load_controller_params(overrides={'algorithm': 'passive', 'passive_current': 0.0})


if __name__ == '__main__':
    sys.exit(main())
