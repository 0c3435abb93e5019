#!/usr/bin/env python
"""Real-time factor of the library for every topology (wall time per simulated second).

    python benchmarks/topologies.py [--t-end 0.05] [--repeat 3] [--json out.json]

Runs a short constant-torque run of each topology from the static start (after one warm-up run
that compiles the kernel) and prints the best of ``--repeat`` wall times per simulated second,
the integrator step, the number of DOFs and of contacts.  Machines here are shared and noisy:
compare ratios measured in one run.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
import warnings
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from gearmesh_fmu.parameters import resolve  # noqa: E402
from gearmesh_fmu.simulation import Simulator  # noqa: E402

TOPOLOGIES = [
    ("helical 8 DOF (reference-run pair, xu, stick-slip, sine TE)", "helical_stickslip",
     dict(te_model="sine", te_amplitude=5e-6)),
    ("helical 12 DOF (tilting bodies)", "helical_stickslip", dict(te_model="sine", te_amplitude=5e-6, body_dofs=6)),
    ("helical 8 DOF + motor rotor and load inertia on shafts", "helical_stickslip",
     dict(te_model="sine", te_amplitude=5e-6, J_input=0.05, k_input_shaft=2e5, J_output=0.5, k_output_shaft=1e6)),
    ("helical 8 DOF, friction from the numerical EHL table (friction_model ehl)", "helical_stickslip",
     dict(te_model="sine", te_amplitude=5e-6, friction_model="ehl")),
    ("herringbone 8 DOF (marine pair)", "herringbone_marine", {}),
    ("herringbone 24 DOF (marine pair, intermediate shafts)", "herringbone_marine_24dof", {}),
]


def run_one(case, ov, t_end):
    p = resolve(case, overrides=dict(ov, t_end=t_end))
    sim = Simulator(p)
    sim.initialize(p["T_drive"] if p["drive_mode"] == "torque" else 0.0, 0.0)
    t0 = time.perf_counter()
    sim.run()
    return time.perf_counter() - t0, sim


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--t-end", type=float, default=0.05, help="simulated time per run [s]")
    ap.add_argument("--repeat", type=int, default=3, help="runs per topology (the best counts)")
    ap.add_argument("--json", help="write the figures to this file")
    a = ap.parse_args(argv)
    warnings.simplefilter("ignore")
    rows = []
    for label, case, ov in TOPOLOGIES:
        run_one(case, ov, 2e-3)  # compile / warm the cache
        best = min(run_one(case, ov, a.t_end)[0] for _ in range(a.repeat))
        _, sim = run_one(case, ov, 1e-4)
        m = sim.model
        row = {"topology": label, "case": case, "overrides": ov, "n_dof": m.n_dof, "contacts": m.n_contacts,
               "step_s": sim.h, "real_time_factor": best / a.t_end}
        rows.append(row)
        print(f"{label:58s} {m.n_dof:3d} DOF {m.n_contacts:4d} contacts  step {sim.h:.3g} s  "
              f"RTF {row['real_time_factor']:.3g}")
    if a.json:
        Path(a.json).write_text(json.dumps(rows, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
