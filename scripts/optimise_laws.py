"""Gains of the comparison laws (control/comparison.py) by the reproduction's optimiser: the same
batched pattern search (offline/reproduce/search.py) on the same objective as the quarter Skyhook,
J_avg = (J_vs + J_ws) / 2 (eq. 24-25, relative to passive 0 A), one batch per round for all laws.

    .venv/bin/python scripts/optimise_laws.py [--ideal-sensing] [--freqs 1:10:0.5] [--dwell 8]

Prints, per law, the optimum, its J_vs, J_ws, J_avg and how many evaluations it took; the table
in docs/controllers.md comes from here.
"""
from __future__ import annotations

import argparse
import sys
import time

from mr_halfcar_ros.offline.cli import parse_freqs
from mr_halfcar_ros.offline.reproduce.evaluate import Evaluator
from mr_halfcar_ros.offline.reproduce.search import PatternSearch
from mr_halfcar_ros.params import load_controller_params, load_model_params

G = (0.0, 8000.0)
AMPS = (0.0, 1.33)
# law -> (parameter names, initial points, first step, xtol, bounds)
SEARCHES = {
    "groundhook": (("g_f", "g_r"), [(g, g) for g in (0.0, 700.0, 1400.0, 2800.0, 5600.0)],
                   (400.0, 400.0), (100.0, 100.0), (G, G)),
    "hybrid": (("alpha", "g_sky", "g_ground"),
               [(a, 1800.0, g) for a in (0.25, 0.5, 0.75, 1.0) for g in (700.0, 2800.0)],
               (0.2, 400.0, 400.0), (0.05, 100.0, 100.0), ((0.0, 1.0), G, G)),
    "skyhook_onoff": (("i_on", "i_off"), [(i, 0.0) for i in (0.3, 0.6, 1.0, 1.33)],
                      (0.2, 0.1), (0.05, 0.05), (AMPS, AMPS)),
    "add": (("i_on", "i_off"), [(i, 0.0) for i in (0.3, 0.6, 1.0, 1.33)],
            (0.2, 0.1), (0.05, 0.05), (AMPS, AMPS)),
}


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--ideal-sensing", action="store_true")
    ap.add_argument("--freqs", default="1.0:10.0:0.5")
    ap.add_argument("--dwell", type=float, default=8.0)
    ap.add_argument("--eval-window", type=float, default=4.0)
    args = ap.parse_args()
    mp = load_model_params()
    base = load_controller_params(overrides={"ideal_sensing": args.ideal_sensing})
    ev = Evaluator(mp, parse_freqs(args.freqs), args.dwell, args.eval_window, False,
                   lambda m: print(m, file=sys.stderr, flush=True))
    ev.reference = base.replace(algorithm="passive", passive_current=0.0)

    def cfg(law: str, x) -> object:
        names = SEARCHES[law][0]
        return base.replace(algorithm=law, **{f"{law}.{n}": v for n, v in zip(names, x)})

    searches = {law: PatternSearch(init, step, xtol, bounds,
                                   resolution=tuple(0.01 if b[1] <= 1.33 else 1.0
                                                    for b in bounds))
                for law, (_, init, step, xtol, bounds) in SEARCHES.items()}
    t0 = time.perf_counter()
    rnd = 0
    while True:
        asks = {law: s.ask() for law, s in searches.items()}
        cfgs = [cfg(law, x) for law, pts in asks.items() for x in pts]
        if not cfgs:
            break
        rnd += 1
        ev.run([ev.reference, base.replace(algorithm="skyhook")] + cfgs, desc=f"round {rnd}")
        for law, pts in asks.items():
            if pts:
                searches[law].tell({x: ev.j_pair(cfg(law, x))["J_avg"] for x in pts})
    sky = ev.j_pair(base.replace(algorithm="skyhook"))
    print(f"# {'ideal sensing' if args.ideal_sensing else 'sensor-based estimator'}, freqs "
          f"{args.freqs}, dwell {args.dwell:g} s (eval {args.eval_window:g} s); {rnd} rounds, "
          f"{ev.n_scenarios} scenarios, {time.perf_counter() - t0:.0f} s")
    print("| law | optimum | J_vs | J_ws | J_avg | evaluations |")
    print("|---|---|---|---|---|---|")
    print(f"| skyhook (paper gains 1800/1400) | g_f = 1800, g_r = 1400 | {sky['J_vs']:.3f} | "
          f"{sky['J_ws']:.3f} | {sky['J_avg']:.3f} | - |")
    for law, s in searches.items():
        x, _ = s.best
        j = ev.j_pair(cfg(law, x))
        shown = ", ".join(f"{n} = {v:g}" for n, v in zip(SEARCHES[law][0], x))
        print(f"| {law} | {shown} | {j['J_vs']:.3f} | {j['J_ws']:.3f} | {j['J_avg']:.3f} | "
              f"{len(s.history)} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
