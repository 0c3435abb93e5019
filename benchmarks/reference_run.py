#!/usr/bin/env python
"""Reference-run benchmark (docs/reference_run.md): the reference acceleration run.

Prints (and writes to ``--json``):
* library alone: wall time per simulated second (real-time factor; best of --repeat runs, each
  round also timing the run with the friction law at every stage, mu_update "stage"), step size,
  steps, events;
* convergence: RMS mesh force and stick statistics at h and h/2 (same window);
* speed-up of the compiled kernel over the readable solve_ivp oracle (``reference.py``) on a
  short window of the same case with the sliding model (the oracle has no stick-slip);
* with ``--cosim``: the 3-FMU co-simulation (1e-3 s communication step) and the FMU overhead
  ratio co-simulation / library.

    python benchmarks/reference_run.py [--t-end 1.0] [--cosim] [--json out/bench.json]

Machines here are shared and noisy: compare ratios measured in one run.
"""
from __future__ import annotations

import argparse
import json
import platform
import sys
import time
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from gearmesh_fmu.parameters import resolve  # noqa: E402
from gearmesh_fmu.simulation import Simulator  # noqa: E402


def library_run(t_end, overrides=None, contacts=False, whole=False):
    """(result, wall time of Simulator.run(), step); with ``whole`` also the wall time of building
    and initialising the model plus the run (what a co-simulation's whole run is compared with)."""
    t_w = time.perf_counter()
    p = resolve("reference_run", overrides=dict(t_end=t_end, **(overrides or {})))
    sim = Simulator(p)
    sim.initialize()
    t0 = time.perf_counter()
    res = sim.run(contacts=contacts)
    t1 = time.perf_counter()
    return (res, t1 - t0, sim.h, t1 - t_w) if whole else (res, t1 - t0, sim.h)


def rms(x):
    return float(np.sqrt(np.mean(np.square(x))))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--t-end", type=float, default=1.0, help="simulated time of the library run [s]")
    ap.add_argument("--conv-window", type=float, default=0.1,
                    help="window for the h vs h/2 check, ending at t-end [s]")
    ap.add_argument("--oracle-window", type=float, default=0.003, help="oracle comparison window [s]")
    ap.add_argument("--cosim", action="store_true", help="also time the 3-FMU co-simulation")
    ap.add_argument("--repeat", type=int, default=3, help="rounds (best of): library runs, and with --cosim "
                    "interleaved library/co-simulation rounds")
    ap.add_argument("--json", help="write the figures to this file")
    a = ap.parse_args(argv)
    warnings.simplefilter("ignore")
    fig = {"machine": f"{platform.node()} {platform.processor() or platform.machine()}, "
                      f"{__import__('os').cpu_count()} cores, Python {platform.python_version()}"}

    # warm-up (numba compile / cache load) outside the timing
    library_run(0.002)

    # best of --repeat rounds (the machine's speed drifts): the reference run as set, and the same run
    # with the friction law evaluated at every stage (mu_update "stage") for comparison
    best = None
    stage_walls = []
    for _ in range(max(a.repeat, 1)):
        run = library_run(a.t_end, whole=True)
        if best is None or run[1] < best[1]:
            best = run
        stage_walls.append(library_run(a.t_end, dict(mu_update="stage"))[1])
    res, wall, h, wall_whole = best
    wall_stage = min(stage_walls)
    fig["library"] = {"t_end": a.t_end, "wall_s": wall, "whole_s": wall_whole, "rtf": wall / a.t_end, "step_s": h,
                      "rounds": max(a.repeat, 1), "wall_s_mu_update_stage": wall_stage,
                      "steps": res.stats["steps"], "kinematic_events": res.stats["kinematic_events"],
                      "located_events": res.stats["state_events"], "stick_events": res.stats["stick_events"],
                      "final_w_pinion": float(res["w_pinion"][-1]),
                      "energy_residual_rel": float(abs(
                          res["W_in"][-1] - res["W_out"][-1]
                          - (res["E_kinetic"][-1] + res["E_elastic"][-1] - res["E_kinetic"][0] - res["E_elastic"][0])
                          - (res["W_friction"][-1] + res["W_damping"][-1] + res["W_switch"][-1]
                             + res["W_excitation"][-1])) / max(res["W_in"][-1], 1e-30))}
    print(f"library: {a.t_end:g} s simulated in {wall:.2f} s wall -> real-time factor {wall / a.t_end:.2f} "
          f"(target <= 0.3: {'met' if wall / a.t_end <= 0.3 else 'NOT met'}; whole run with building and "
          f"initialising the model {wall_whole:.2f} s) "
          f"(step {h:.3g} s, {int(res.stats['steps'])} steps, {int(res.stats['kinematic_events'])} "
          f"mesh-set changes, {int(res.stats['state_events'])} located events)")
    print(f"library with the friction law at every stage (mu_update 'stage'): real-time factor "
          f"{wall_stage / a.t_end:.2f} (the reference run takes {wall / wall_stage:.2f} of it)")

    # convergence: h vs h/2 over the last conv-window of a shorter run at the top of the ramp
    p0 = resolve("reference_run")
    spp = p0["steps_per_period"]
    t_c = min(a.t_end, 1.0)
    out = {}
    for label, s in (("h", spp), ("h/2", 2 * spp)):
        r, w, hh = library_run(t_c, dict(steps_per_period=s))
        sel = r["t"] >= t_c - a.conv_window
        out[label] = {"step": hh, "rms_F_mesh": rms(r["F_mesh"][sel]), "stick_events": r.stats["stick_events"],
                      "stick_time": r.stats["stick_time"], "wall": w}
    d_rms = abs(out["h"]["rms_F_mesh"] - out["h/2"]["rms_F_mesh"]) / out["h/2"]["rms_F_mesh"]
    fig["convergence"] = dict(out, rel_change_rms_F_mesh=d_rms, window=[t_c - a.conv_window, t_c])
    print(f"convergence: RMS F_mesh {out['h']['rms_F_mesh']:.6g} N (h = {out['h']['step']:.3g} s) vs "
          f"{out['h/2']['rms_F_mesh']:.6g} N (h/2): change {100 * d_rms:.4f} %; stick events "
          f"{int(out['h']['stick_events'])} vs {int(out['h/2']['stick_events'])}")

    # speed-up over the oracle (sliding model, same case, at speed)
    try:
        from gearmesh_fmu.reference import reference_run
        ov = dict(stick_slip=False, drive_mode="torque", T_drive=1000.0, w_pinion_start=200.0,
                  load_tau0=1000.0 * 69 / 29, t_end=a.oracle_window)
        p = resolve("reference_run", overrides=ov)
        sim = Simulator(p)
        sim.initialize(p["T_drive"])
        t0 = time.perf_counter()
        ref = reference_run(sim, a.oracle_window, 1e-4)
        w_or = time.perf_counter() - t0
        sim2 = Simulator(p)
        sim2.initialize(p["T_drive"])
        t0 = time.perf_counter()
        kr = sim2.run()
        w_k = time.perf_counter() - t0
        fig["oracle"] = {"window_s": a.oracle_window, "oracle_wall_s": w_or, "kernel_wall_s": w_k,
                         "speedup": w_or / w_k,
                         "F_mesh_rel_rms_diff": float(rms(np.asarray(ref["F_mesh"])[:len(kr['F_mesh'])]
                                                          - kr["F_mesh"][:len(ref['F_mesh'])])
                                                      / rms(kr["F_mesh"]))}
        print(f"oracle: {a.oracle_window * 1e3:g} ms in {w_or:.2f} s (solve_ivp) vs {w_k:.4f} s (kernel): "
              f"speed-up {w_or / w_k:.0f}x")
    except Exception as e:  # the oracle is optional for the benchmark
        print(f"oracle comparison skipped: {e}")

    if a.cosim:
        sys.path.insert(0, str(ROOT / "drivetrain_examples"))
        from acceleration_run import RECORD, run_acceleration
        run_acceleration(None, stop_time=0.01, progress=False)  # build/warm-up
        # interleaved rounds (library, then each co-simulation), best of each: the machine's speed
        # drifts by up to 1.6x within minutes, so a ratio is only meaningful between neighbours
        runs = {"library": [], "full recording": [], "speeds and torques only": []}
        for _ in range(a.repeat):
            _, w_run, _, w_whole = library_run(a.t_end, whole=True)
            runs["library"].append((w_whole, w_run))
            for label, rec in (("full recording", None), ("speeds and torques only",
                                                           ["GearMesh.w_pinion", "Motor.tau", "Load.tau"])):
                t0 = time.perf_counter()
                cres = run_acceleration(None, stop_time=a.t_end, progress=False, record=rec)
                runs[label].append((time.perf_counter() - t0, cres.step_wall_time))
        lib_whole = min(w for w, _ in runs["library"])
        lib_run = min(r for _, r in runs["library"])
        res_c = {"library_whole_s": lib_whole, "library_run_s": lib_run, "rounds": a.repeat}
        for label, rec in (("full recording", None), ("speeds and torques only", 3)):
            w_c = min(w for w, _ in runs[label])
            st = min(s_ for _, s_ in runs[label])
            # whole run (loading the FMUs / building the model, initialisation, stepping) against the
            # library's whole run; the stepping loop against Simulator.run()
            res_c[label] = {"wall_s": w_c, "rtf": w_c / a.t_end, "stepping_s": st,
                            "overhead_ratio": w_c / lib_whole, "stepping_overhead_ratio": st / lib_run,
                            "recorded": rec or len(RECORD)}
            ok = "met" if st / lib_run <= 1.05 else "NOT met"
            print(f"co-simulation ({label}, best of {a.repeat} interleaved rounds): real-time factor "
                  f"{w_c / a.t_end:.2f}; co-simulation / library: whole run {w_c / lib_whole:.3f} "
                  f"({w_c:.2f} s / {lib_whole:.2f} s), stepping loop {st / lib_run:.3f} ({st:.2f} s / "
                  f"{lib_run:.2f} s; target <= 1.05: {ok})")
        fig["cosim"] = {"t_end": a.t_end, "step": 1e-3, **res_c}
    if a.json:
        Path(a.json).parent.mkdir(parents=True, exist_ok=True)
        Path(a.json).write_text(json.dumps(fig, indent=2, default=float))
    return fig


if __name__ == "__main__":
    main()
