#!/usr/bin/env python
"""Real-time factor of the 14-DOF hypoid pair (docs/hypoid.md), library alone.

Runs the ``hypoid`` case (built-in mean-point geometry, mixed friction, 3000 rpm, 500 N.m) and the
same case with the example tooth-contact table (tests/data/hypoid_tca_example.csv: tabulated
geometry interpolated every evaluation, per-pair error), and, back to back for a ratio that
survives a noisy shared machine, the 8-DOF helical ``helical_stickslip`` case (sliding friction) over
the same simulated time.  Prints wall time per simulated second (the real-time factor), steps, step
size and contacts; ``--json`` writes them.

    python benchmarks/hypoid_rtf.py [--t-end 0.2] [--json out.json]
"""
from __future__ import annotations

import argparse
import json
import platform
import sys
import time
import warnings
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from gearmesh_fmu.parameters import resolve  # noqa: E402
from gearmesh_fmu.simulation import Simulator  # noqa: E402

TCA = ROOT / "tests" / "data" / "hypoid_tca_example.csv"


def measure(case, t_end, **ov):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        p = resolve(case, overrides=ov)
        sim = Simulator(p)
        sim.initialize(p["T_drive"], 0.0)
        sim.run(min(1e-3, t_end), 1e-3)  # compile / warm caches outside the timing
        t0 = time.perf_counter()
        sim.run(sim.t + t_end, 1e-4)
        wall = time.perf_counter() - t0
    return {"case": case, "overrides": {k: str(v) for k, v in ov.items()}, "n_dof": sim.model.n_dof,
            "contacts": sim.model.n_contacts, "step": sim.h, "steps": sim.stats()["steps"], "t_end": t_end,
            "wall": wall, "rtf": wall / t_end}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--t-end", type=float, default=0.2, help="simulated time per run [s]")
    ap.add_argument("--json", default=None, help="write the figures to this JSON file")
    a = ap.parse_args(argv)
    rows = [measure("hypoid", a.t_end),
            measure("hypoid", a.t_end, tca_file=str(TCA)),
            measure("helical_stickslip", a.t_end, stick_slip=False)]
    base = rows[-1]["rtf"]
    for r in rows:
        r["rtf_vs_helical_8dof"] = r["rtf"] / base
        tag = r["case"] + (" + tca_file" if "tca_file" in r["overrides"] else "")
        print(f"{tag:28s} {r['n_dof']:2d} DOF {r['contacts']:3d} contacts  step {r['step']:.3g} s  "
              f"wall {r['wall']:.3f} s for {r['t_end']:g} s  RTF {r['rtf']:.3g}  ({r['rtf_vs_helical_8dof']:.2f} x helical)")
    if a.json:
        Path(a.json).write_text(json.dumps({"machine": platform.platform(), "python": sys.version.split()[0],
                                            "runs": rows}, indent=2))
    return rows


if __name__ == "__main__":
    main()
