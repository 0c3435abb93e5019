#!/usr/bin/env python
"""The coupled dynamics - transient EHL iteration (gearmesh_fmu/tribo.py) on helical_hshl: iterations
to convergence, the relative changes d_mu and d_F per iteration, the time of the dynamics and of the
EHL pass per iteration, the energy residual, and the cost of the table law against no friction.
Prints markdown; the figures of docs/ehl.md ("Coupling with the dynamics") come from here.

    python benchmarks/tribo_coupling.py [--cycles 10] [--samples-per-cycle 50] [--speed W] [--workers N]

Wall times on a shared 2-core machine (the EHL pass is serial with --workers 1).
"""
from __future__ import annotations

import argparse
import time
import warnings

import numpy as np

from gearmesh_fmu.friction import LAW_EHL, LAW_NONE
from gearmesh_fmu.parameters import resolve
from gearmesh_fmu.tribo import CoupledDynamics, CouplingSettings, coupled_iteration


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cycles", type=float, default=10.0)
    ap.add_argument("--samples-per-cycle", type=int, default=50)
    ap.add_argument("--warmup-cycles", type=float, default=30.0)
    ap.add_argument("--speed", type=float, nargs="*", default=[200.0, 495.0])
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--initial", default="table", choices=("table", "zero"))
    a = ap.parse_args()
    warnings.simplefilter("ignore")
    for w in a.speed:
        p = resolve("helical_hshl", overrides=dict(w_pinion_start=w))
        s = CouplingSettings(cycles=a.cycles, warmup_cycles=a.warmup_cycles, samples_per_cycle=a.samples_per_cycle,
                             workers=a.workers, initial=a.initial)
        r = coupled_iteration(p, s)
        print(f"## helical_hshl at {w:g} rad/s: {a.cycles:g} mesh cycles, {a.samples_per_cycle} samples per cycle, "
              f"mu^(0) = {a.initial}\n")
        print("| iteration | mu used | d_mu | d_F | dynamics [s] | EHL [s] | EHL steps | energy residual |")
        print("|---|---|---|---|---|---|---|---|")
        for it in r.iterations:
            dF = "–" if not np.isfinite(it["d_F"]) else f"{it['d_F']:.2e}"
            print(f"| {it['iteration']} | {it['law']} | {it['d_mu']:.2e} | {dF} | {it['dynamics_time']:.2f} | "
                  f"{it['ehl_time']:.1f} | {it['ehl_steps']} | {it['energy_residual']:.1e} |")
        print(f"\nconverged: {r.converged} after {len(r.iterations)} iterations; warm-up {r.warmup_time:.1f} s, "
              f"total {r.wall_time:.1f} s\n")
        # the fast path: the same window with the table law against no friction
        dyn = CoupledDynamics(p, s)
        ts = {}
        for name, law in (("none", LAW_NONE), ("table", LAW_EHL)):
            best = []
            for _ in range(3):
                t0 = time.perf_counter()
                dyn.run(law)
                best.append(time.perf_counter() - t0)
            ts[name] = min(best)
        print(f"window dynamics (best of 3): no friction {ts['none']:.3f} s, table law {ts['table']:.3f} s "
              f"(x{ts['table'] / ts['none']:.2f})\n")


if __name__ == "__main__":
    main()
