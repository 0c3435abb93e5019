#!/usr/bin/env python
"""Accuracy of the main job's co-simulation against the monolithic library run of the same physics.

For each communication step: the Motor -> GearMesh -> Load co-simulation (fmpy master, Gauss-Seidel,
GearMesh first, as ``gearmesh drivetrain`` runs it) with GearMesh's 20 kHz log, against the library
run of ``reference_run`` (drive and load laws inside one ODE) with its outputs at the same times
(``drivetrain_examples/accuracy.py`` defines the figures):

* smoothed pinion speed (5 ms moving mean): largest, RMS and final difference [rad/s];
* drive torque (smoothed), RMS difference relative to the RMS torque;
* F_mesh and DTE: RMS difference of the per-window RMS (5 ms windows), relative;
* the resonance passage: the largest 5 ms peak-to-peak of F_mesh and DTE (windows every 0.25 ms)
  between 0.3 and 0.6 s, amplitude (relative difference) and time (difference);
* stick onsets (count; same times within 0.1 ms);
* W_friction (relative difference) and GearMesh's own energy-balance residual;
* wall time of the co-simulation (stepping) and its real-time factor.

``--physics former`` runs the reference run as it was before issue 13 (no rotor inertia, the
continuous speed PI kp 50 / ki 2000 on the pinion speed), ``--physics current`` (default) the case
as it is.  ``--coupling`` prints the stability of a motor rotor kept in its own FMU and coupled to
the gear mesh through the communication step (the alternative design: spectral radius of the
exactly integrated two-mass system with the coupling torque held and the rotor motion extrapolated
over each step).

    python benchmarks/cosim_accuracy.py [--steps 1e-4 5e-4 1e-3 2e-3 1e-2] [--physics former]
        [--t-end 1] [--json out/cosim_accuracy.json] [--coupling]

Machines here are shared and noisy: wall times spread by +-20 %.
"""
from __future__ import annotations

import argparse
import json
import math
import platform
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from drivetrain_examples.accuracy import (TOLERANCES, compare, cosim_run, library_run,  # noqa: E402
                                          within_tolerances)

#: the reference run before issue 13, as overrides of today's case
FORMER = {"library": {"J_input": 0.0, "kp": 50.0, "ki": 2000.0, "drive_sample_time": 0.0},
          "GearMesh": {"J_input": 0.0},
          "Motor": {"kp": 50.0, "ki": 2000.0, "drive_sample_time": 0.0}}

STEPS = (1e-4, 2e-4, 5e-4, 1e-3, 2e-3, 5e-3, 1e-2)


def coupling_spectral_radius(J_r: float, J_p: float, k: float, c: float, h: float) -> float:
    """Spectral radius of the coupling mode over one communication step of a rotor J_r coupled by a
    shaft (k, c) to the drive side J_p when the two sit in different FMUs: the rotor FMU integrates
    exactly under the shaft torque of the step start (held), the other FMU integrates exactly with
    the rotor moving as extrapolated from the step start (phi + w (t - t_c), GearMeshCompliant's
    flange), Jacobi exchange.  Above 1 the coupled scheme is unstable; the exact system's mode has
    exp(-zeta omega h) (the rigid rotation, eigenvalue 1, is left out)."""
    import numpy as np
    from scipy.linalg import expm
    # drive side over the step: z = [theta, w, phi_f, w_f], phi_f' = w_f, w_f' = 0
    A = np.zeros((4, 4))
    A[0, 1] = 1.0
    A[1, :] = (-k / J_p, -c / J_p, k / J_p, c / J_p)
    A[2, 3] = 1.0
    E = expm(A * h)
    M = np.zeros((4, 4))  # x = [phi_r, w_r, theta, w] -> x(t + h)
    M[2] = E[0, [2, 3, 0, 1]]
    M[3] = E[1, [2, 3, 0, 1]]
    tau = np.array([-k, -c, k, c])  # shaft torque on the rotor at the step start
    M[0] = np.array([1.0, h, 0.0, 0.0]) + 0.5 * h * h / J_r * tau
    M[1] = np.array([0.0, 1.0, 0.0, 0.0]) + h / J_r * tau
    lam = np.linalg.eigvals(M)
    coupling = lam[np.argsort(np.abs(lam - 1.0))[2:]]  # without the rigid rotation (double 1)
    return float(max(abs(coupling)))


def coupling_table(steps=(1e-4, 2e-4, 5e-4, 1e-3)) -> list[dict]:
    """The reference run's rotor and coupling split across two FMUs: growth per second of the
    coupling mode, ln(rho) / h, against its true decay rate zeta omega."""
    import warnings
    from gearmesh_fmu.model import build_model
    from gearmesh_fmu.parameters import resolve
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        p = resolve("reference_run")
        m = build_model(p)
    r = m.r("dte_r1") / m.r("dte_r2")
    J_r = p["J_input"]
    J_p = m.J_pinion + m.J_gear * r * r  # the pinion with the gear referred to it
    i, j = m.dof("theta_input"), m.dof("theta_pinion")
    c0 = -float(m.structure.C()[i, j])  # the model's coupling damping (shaft_damping_ratio)
    m_red = J_r * J_p / (J_r + J_p)
    rows = []
    for k in (5e4, p["k_input_shaft"], 1e6):
        c = c0 * math.sqrt(k / p["k_input_shaft"])  # the same damping ratio
        w = math.sqrt(k / m_red)
        row = {"k": k, "f_hz": w / (2 * math.pi), "true_decay_per_s": c / (2 * m_red), "c": c}
        for h in steps:
            row[f"growth_per_s@{h:g}"] = math.log(coupling_spectral_radius(J_r, J_p, k, c, h)) / h
        rows.append(row)
    return rows


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=float, nargs="+", default=list(STEPS), help="communication steps [s]")
    ap.add_argument("--t-end", type=float, default=1.0, help="simulated time [s]")
    ap.add_argument("--physics", choices=["current", "former"], default="current")
    ap.add_argument("--fmu-dir", default=str(ROOT / "dist"))
    ap.add_argument("--coupling", action="store_true", help="also the split-rotor stability table")
    ap.add_argument("--json", help="write the figures to this file")
    a = ap.parse_args(argv)
    from drivetrain_examples.acceleration_run import fmu_paths
    fmu_paths(a.fmu_dir)  # builds the FMUs if missing
    over = FORMER if a.physics == "former" else {}
    lib_over = over.get("library")
    cs_over = {k: v for k, v in over.items() if k != "library"}
    library_run(0.002, overrides=lib_over)  # warm-up: kernel compiled/loaded
    ref = library_run(a.t_end, overrides=lib_over)
    fig = {"machine": f"{platform.node()}, Python {platform.python_version()}", "physics": a.physics,
           "t_end": a.t_end, "library_wall_s": ref["wall"], "tolerances": TOLERANCES, "rows": []}
    print(f"library run ({a.physics} physics): {a.t_end:g} s in {ref['wall']:.2f} s wall; "
          f"stick onsets at {[round(x * 1e3, 2) for x in _onsets(ref)]} ms")
    cosim_run(1e-3, 0.01, fmu_dir=a.fmu_dir, overrides=cs_over)  # warm-up
    hdr = ("| step [s] | speed err max / RMS / final [rad/s] | torque err | F_mesh / DTE window RMS err "
           "| F_mesh peak: err, dt | DTE peak: err, dt | stick onsets (ref) | W_friction err | balance "
           "residual | stepping [s] (RTF) | targets met |")
    rows_md = [hdr, "|" + "|".join(["---"] * (hdr.count("|") - 1)) + "|"]
    for h in a.steps:
        cs = cosim_run(h, a.t_end, fmu_dir=a.fmu_dir, overrides=cs_over)
        m = compare(cs, ref)
        ok = within_tolerances(m)
        m.update(step=h, wall_s=cs["wall"], stepping_s=cs["stepping"],
                 rtf_stepping=cs["stepping"] / max(a.t_end - h, 1e-300), targets=ok)
        fig["rows"].append(m)
        rows_md.append(
            f"| {h:g} | {m['speed_err_max']:.3g} / {m['speed_err_rms']:.3g} / {m['speed_err_final']:+.3g} "
            f"| {100 * m['torque_err_rel_rms']:.2g} % "
            f"| {100 * m['F_mesh_wrms_err_rel']:.2g} % / {100 * m['dte_wrms_err_rel']:.2g} % "
            f"| {100 * m['F_mesh_peak_err_rel']:+.1f} %, {1e3 * m['F_mesh_peak_dt']:+.2f} ms "
            f"| {100 * m['dte_peak_err_rel']:+.1f} %, {1e3 * m['dte_peak_dt']:+.2f} ms "
            f"| {len(m['stick_onsets'])} ({len(m['stick_onsets_ref'])}){'' if m['stick_same'] else ' differ'} "
            f"| {100 * m['W_friction_err_rel']:+.2f} % | {m['balance_residual']:.1e} "
            f"| {m['stepping_s']:.2f} ({m['rtf_stepping']:.2f}) | {sum(ok.values())}/{len(ok)} |")
        print(rows_md[-1], flush=True)
    print("\n".join(rows_md))
    fig["markdown"] = "\n".join(rows_md)
    fig["reference"] = {"F_mesh_peak": fig["rows"][0]["F_mesh_peak_ref"],
                        "F_mesh_peak_time": fig["rows"][0]["F_mesh_peak_time_ref"],
                        "dte_peak": fig["rows"][0]["dte_peak_ref"],
                        "dte_peak_time": fig["rows"][0]["dte_peak_time_ref"],
                        "stick_onsets": fig["rows"][0]["stick_onsets_ref"]} if fig["rows"] else None
    if a.coupling:
        fig["coupling"] = coupling_table()
        print("\nrotor in its own FMU, coupled through the step (growth rate of the coupling mode, 1/s; "
              "negative = decays):")
        for r in fig["coupling"]:
            cols = ", ".join(f"h = {k.split('@')[1]} s: {v:+.0f}" for k, v in r.items() if k.startswith("growth"))
            print(f"  k = {r['k']:.3g} N.m/rad ({r['f_hz']:.0f} Hz, true decay -{r['true_decay_per_s']:.1f}/s): {cols}")
    if a.json:
        Path(a.json).parent.mkdir(parents=True, exist_ok=True)
        Path(a.json).write_text(json.dumps(fig, indent=2, default=float))
    return fig


def _onsets(run):
    from drivetrain_examples.accuracy import stick_onsets
    return stick_onsets(run["data"]).tolist()


if __name__ == "__main__":
    main()
