"""The main job's co-simulation against the monolithic library run of the same physics.

The monolithic run is the library case ``reference_run`` (drive and load laws inside one ODE,
``Simulator.run``); the co-simulation is :func:`drivetrain_examples.acceleration_run.run_acceleration`
(Motor -> GearMesh -> Load FMUs, fmpy master).  Both write every model output at the same high
rate (``DT``, 20 kHz), so that the mesh-frequency quantities can be compared.

    from drivetrain_examples.accuracy import library_run, cosim_run, compare
    ref = library_run(1.0)
    cs = cosim_run(1e-3, 1.0)
    m = compare(cs, ref)            # the figures of benchmarks/cosim_accuracy.py

What is compared (``compare``):

* speed: the pinion speed smoothed over ``WINDOW`` (5 ms moving mean: the mesh-frequency ripple
  removed), its largest and RMS difference, and the final speeds (means over the last window);
* drive torque: the torque on the drive DOF (``tau_drive``), smoothed the same way, RMS difference
  relative to the RMS torque;
* F_mesh and DTE: the peak-to-peak of every 5 ms window (the vibration amplitude as the run-up
  passes through the speeds), its RMS difference relative to the RMS of the reference's, and the
  resonance peak: the largest window peak-to-peak in ``RESONANCE`` (the order-1 crossing of the
  635 Hz mode near 0.44 s), its amplitude (relative difference) and time (difference);
* stick events: the times of the stick onsets (increments of ``stick_events``);
* energy: W_friction (relative difference) and each run's own balance residual
  W_in - W_out - losses - stored energy, relative to W_in.
"""
from __future__ import annotations

import math
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent

DT = 5e-5  # output interval of both runs [s] (20 kHz)
WINDOW = 5e-3  # window of the peak-to-peak and of the speed smoothing [s]
STRIDE = 2.5e-4  # the resonance peak: 5 ms windows every 0.25 ms [s]
RESONANCE = (0.3, 0.6)  # where the run-up's largest resonance lies [s]
STICK_TOL = 1e-4  # stick onsets at the same time: within 0.1 ms [s]


def library_run(t_end: float = 1.0, dt: float = DT, overrides: dict | None = None) -> dict:
    """The monolithic run of ``reference_run``: {"data": {output: array}, "stats", "wall"}."""
    from gearmesh_fmu.parameters import resolve
    from gearmesh_fmu.simulation import Simulator
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        p = resolve("reference_run", overrides=dict(t_end=t_end, dt_output=dt, **(overrides or {})))
        sim = Simulator(p)
        sim.initialize()
        t0 = time.perf_counter()
        res = sim.run()
    return {"data": res.data, "stats": res.stats, "wall": time.perf_counter() - t0, "params": p}


def cosim_run(step: float, t_end: float = 1.0, dt: float = DT, fmu_dir=ROOT / "dist",
              overrides: dict | None = None, **kw) -> dict:
    """The main job's co-simulation at communication step ``step`` with GearMesh's high-rate log at
    ``dt``: {"data": {output: array} (the log, library names), "cosim": CoSimResult, "wall"}."""
    from drivetrain_examples.acceleration_run import read_detail, run_acceleration
    with tempfile.TemporaryDirectory() as tmp:
        detail = Path(tmp) / "detail.csv"
        over = {k: dict(v) for k, v in (overrides or {}).items()}
        over.setdefault("GearMesh", {}).update(detail_file=str(detail), detail_dt=dt, detail_contacts=False)
        t0 = time.perf_counter()
        res = run_acceleration(None, fmu_dir, stop_time=t_end, step_size=step, progress=False,
                               overrides=over, detail_dt=dt, **kw)
        wall = time.perf_counter() - t0
        data = read_detail(detail)
    return {"data": data, "cosim": res, "wall": wall, "stepping": res.step_wall_time}


def _windows(t, x, width, stride=None):
    """(window centres, peak-to-peak, RMS about the window mean) of x over windows of ``width``
    starting every ``stride`` (default: consecutive windows)."""
    dt = float(np.median(np.diff(t)))
    n = int(round(width / dt))
    k = n if stride is None else max(1, int(round(stride / dt)))
    starts = np.arange(0, len(x) - n + 1, k)
    idx = starts[:, None] + np.arange(n)[None, :]
    xs = x[idx]
    return t[idx].mean(axis=1), np.ptp(xs, axis=1), xs.std(axis=1)


def smooth(t, x, width=WINDOW):
    """Centred moving mean over ``width`` (the ends: the mean of what there is)."""
    n = max(1, int(round(width / float(np.median(np.diff(t))))))
    c = np.concatenate([[0.0], np.cumsum(x)])
    i = np.arange(len(x))
    lo = np.maximum(i - n // 2, 0)
    hi = np.minimum(i + n - n // 2, len(x))
    return (c[hi] - c[lo]) / (hi - lo)


def stick_onsets(d) -> np.ndarray:
    """Times at which the cumulative stick count rises (one entry per onset)."""
    ev = np.asarray(d["stick_events"])
    t = np.asarray(d["t"])
    jumps = np.flatnonzero(np.diff(ev) > 0)
    return np.repeat(t[jumps + 1], np.diff(ev)[jumps].astype(int))


def balance_residual(d) -> float:
    """(W_in - W_out - losses - stored-energy change) / W_in at the end of a run."""
    stored = d["E_kinetic"][-1] - d["E_kinetic"][0] + d["E_elastic"][-1] - d["E_elastic"][0]
    loss = d["W_friction"][-1] + d["W_damping"][-1] + d["W_switch"][-1] + d["W_excitation"][-1]
    return float((d["W_in"][-1] - d["W_out"][-1] - loss - stored) / d["W_in"][-1])


def compare(run: dict, ref: dict) -> dict:
    """The figures of a run against the reference (both with outputs at the same times)."""
    a, b = run["data"], ref["data"]
    n = min(len(a["t"]), len(b["t"]))
    t = b["t"][:n]
    if not np.allclose(a["t"][:n], t, rtol=0, atol=1e-9):
        raise ValueError("the two runs have their outputs at different times")
    out = {}
    ws_a, ws_b = smooth(t, a["w_pinion"][:n]), smooth(t, b["w_pinion"][:n])
    m = int(round(WINDOW / DT))
    inner = slice(m, n - m)  # full windows only
    dw = ws_a[inner] - ws_b[inner]
    out["speed_err_max"] = float(np.max(np.abs(dw)))
    out["speed_err_rms"] = float(np.sqrt(np.mean(dw ** 2)))
    out["speed_err_final"] = float(ws_a[inner][-1] - ws_b[inner][-1])
    ta, tb = smooth(t, a["tau_drive"][:n]), smooth(t, b["tau_drive"][:n])
    out["torque_err_rel_rms"] = float(np.sqrt(np.mean((ta - tb)[inner] ** 2) / np.mean(tb[inner] ** 2)))
    lo, hi = RESONANCE
    for sig in ("F_mesh", "dte"):
        # vibration amplitude over the run: the RMS of each 5 ms window about its mean
        _, _, ra = _windows(t, a[sig][:n], WINDOW)
        _, _, rb = _windows(t, b[sig][:n], WINDOW)
        out[f"{sig}_wrms_err_rel"] = float(np.sqrt(np.mean((ra - rb) ** 2) / np.mean(rb ** 2)))
        # the resonance: the largest 5 ms peak-to-peak, windows every STRIDE
        tc, pa, _ = _windows(t, a[sig][:n], WINDOW, STRIDE)
        _, pb, _ = _windows(t, b[sig][:n], WINDOW, STRIDE)
        sel = (tc >= lo) & (tc <= hi)
        ia, ib = np.argmax(np.where(sel, pa, -np.inf)), np.argmax(np.where(sel, pb, -np.inf))
        out[f"{sig}_peak"] = float(pa[ia])
        out[f"{sig}_peak_ref"] = float(pb[ib])
        out[f"{sig}_peak_err_rel"] = float(pa[ia] / pb[ib] - 1.0)
        out[f"{sig}_peak_time"] = float(tc[ia])
        out[f"{sig}_peak_time_ref"] = float(tc[ib])
        out[f"{sig}_peak_dt"] = float(tc[ia] - tc[ib])
    sa = stick_onsets({k: v[:n] for k, v in a.items()})
    sb = stick_onsets({k: v[:n] for k, v in b.items()})
    out["stick_onsets"] = sa.tolist()
    out["stick_onsets_ref"] = sb.tolist()
    out["stick_same"] = bool(sa.size == sb.size and np.all(np.abs(sa - sb) <= STICK_TOL))
    out["W_friction_err_rel"] = float(a["W_friction"][n - 1] / b["W_friction"][n - 1] - 1.0)
    out["balance_residual"] = balance_residual({k: v[:n] for k, v in a.items()})
    out["balance_residual_ref"] = balance_residual({k: v[:n] for k, v in b.items()})
    return out


#: the tolerances of the main job's co-simulation against the monolithic run (issue 13)
TOLERANCES = {"peak_err_rel": 0.05, "peak_dt": 2e-3, "W_friction_err_rel": 0.005, "speed_err_max": 0.05}


def within_tolerances(m: dict) -> dict[str, bool]:
    """Which of the targets a comparison meets: {target: met}."""
    tol = TOLERANCES
    ok = {}
    for sig in ("F_mesh", "dte"):
        ok[f"{sig} peak within 5 %"] = abs(m[f"{sig}_peak_err_rel"]) <= tol["peak_err_rel"]
        ok[f"{sig} peak within 2 ms"] = abs(m[f"{sig}_peak_dt"]) <= tol["peak_dt"]
    ok["same stick events"] = m["stick_same"]
    ok["W_friction within 0.5 %"] = abs(m["W_friction_err_rel"]) <= tol["W_friction_err_rel"]
    ok["smoothed speed error < 0.05 rad/s"] = m["speed_err_max"] < tol["speed_err_max"]
    return ok
