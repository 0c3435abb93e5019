"""Seed 000: sliding vs stick-slip friction on the helical_stickslip pair, and stick statistics
against speed and load (``gearmesh study stickslip``).

Outputs in ``--out``:
  summary.json                 numbers, trend statements (computed from the data), settings
  compare_<model>.npz          (via points/) time series of the comparison runs
  sweep_speed.csv, sweep_load.csv  stick events per mesh cycle and mean stick duration
  sweep_speed_pair_crossing.csv    the speed sweep with stick_model pair_crossing
  sweep_speed_elastic.csv          the speed sweep with stick_model elastic (a bristle per contact)
  vs_contact.png               sliding speed at one contact, stick zones shaded (both models)
  pair_forces.png              single-tooth-pair mesh and friction force, both models
  mesh_force.png               total mesh force, both models
  sweep.png                    events per mesh cycle vs speed, mean stick duration vs load

Steady runs (see ``_steady``): constant load torque T r_b2/r_b1, pinion held at its speed by a
speed-PI drive (``--drive torque``: constant T instead), started at speed from the static
equilibrium; a warm-up of ``--warmup-cycles`` mesh cycles is discarded.
Events per mesh cycle = stick onsets in the window / (omega1 t z1 / 2 pi); mean stick duration =
whole duration of the sticks that end in the window / their number; stick time fraction = the
contact-time stuck inside the window / the contact-time in mesh (:func:`stick_statistics`).
"""
from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np

from . import runner
from ._steady import CASE, mesh_period, overrides_tag, rpm_to_rad, stats_diff, steady_simulator

NAME = "stickslip"
HELP = "helical pair: sliding vs stick-slip friction model; stick events vs speed and load"

DEFAULT_SPEEDS = [5, 12, 30, 75, 190, 480, 1200, 3000]
DEFAULT_LOADS = [250, 500, 1000, 2000, 4000]
QUICK_SPEEDS = [30, 300, 3000]
QUICK_LOADS = [500, 2000]


def add_arguments(parser):
    parser.add_argument("--case", default=CASE, help="parameter set (default helical_stickslip)")
    parser.add_argument("--rpm", type=float, default=30.0, help="pinion speed of the comparison runs and of the load sweep [rpm]")
    parser.add_argument("--torque", type=float, default=1000.0, help="drive torque of the comparison runs and "
                        "of the speed sweep [N.m]")
    parser.add_argument("--cycles", type=float, default=None, help="mesh cycles shown in the comparison (default 3, quick 3)")
    parser.add_argument("--speeds", type=float, nargs="+", default=None, help="speed sweep [rpm]")
    parser.add_argument("--loads", type=float, nargs="+", default=None, help="load sweep: drive torques [N.m]")
    parser.add_argument("--load-rpm", type=float, default=None, help="speed of the load sweep [rpm] (default --rpm)")
    parser.add_argument("--sweep-cycles", type=float, default=None,
                        help="measured mesh cycles per sweep point (default 20, quick 4)")
    parser.add_argument("--max-time", type=float, default=None,
                        help="cap on the measured simulated time per sweep point [s] (default 1.0, quick 0.15); "
                             "at least 2 mesh cycles are always measured")
    parser.add_argument("--warmup-cycles", type=float, default=2.0, help="discarded mesh cycles before measuring")
    parser.add_argument("--drive", choices=["pi", "torque"], default="pi",
                        help="steady-run drive: 'pi' holds the speed (default), 'torque' constant drive torque "
                             "(the speed then drifts down by the friction loss)")
    parser.add_argument("--set", action="append", metavar="NAME=VALUE", default=None,
                        help="parameter override for all runs (repeatable)")
    runner.add_common_arguments(parser, default_out="results/stickslip")


# ----------------------------------------------------------------------------- point functions

def compare_point(point: dict) -> dict:
    """One comparison run (sliding or stick-slip): time series incl. contact-level data."""
    ov = dict(point["overrides"])
    ov["stick_slip"] = point["model"] == "stickslip"
    sim = steady_simulator(point["case"], point["rpm"], point["torque"], ov, drive=point.get("drive", "pi"))
    Tm = mesh_period(sim, point["rpm"])
    t_w = point["warmup_cycles"] * Tm
    r0 = sim.run(t_w, dt_output=t_w)
    dt = sim.h  # sample at the integration step: stick phases last only a few steps
    t0 = time.perf_counter()
    r = sim.run(t_w + point["cycles"] * Tm, dt_output=dt, contacts=True)
    wall = time.perf_counter() - t0
    C = r.contacts
    idx = {n: i for i, n in enumerate(("F", "f_pinion", "v_s", "mu", "s", "stuck", "lambda", "pair"))}
    d = stats_diff(r0.stats, r.stats)
    g = sim.model.geo
    return {
        "model": point["model"], "rpm": point["rpm"], "torque": point["torque"],
        "mesh_period": Tm, "t_start": float(r["t"][0]), "step": sim.h, "wall_time": wall,
        **d,
        "z1": g.z1, "drive_torque_mean": float(r["tau_drive"].mean()), "n_slices": int(sim.p["n_slices"]), "g_alpha": g.g_alpha,
        "t": r["t"], "F_mesh": r["F_mesh"], "F_friction": r["F_friction"], "n_stuck": r["n_stuck"],
        "w_pinion": r["w_pinion"],
        "c_F": C[:, :, idx["F"]].astype(np.float32), "c_f": C[:, :, idx["f_pinion"]].astype(np.float32),
        "c_vs": C[:, :, idx["v_s"]].astype(np.float32), "c_s": C[:, :, idx["s"]].astype(np.float32),
        "c_stuck": C[:, :, idx["stuck"]].astype(np.int8), "c_pair": C[:, :, idx["pair"]].astype(np.int32),
        "ci": np.asarray(sim.model.ci, dtype=np.int32),
    }


def _stuck_now(sim) -> dict:
    """{contact: onset time} of the contacts stuck in the simulator's current state."""
    from .. import kernel as K
    c = np.nonzero(sim.mi[:, K.MI_STUCK] != 0)[0]
    return {int(i): float(sim.mf[i, K.MF_T0]) for i in c}


def stuck_time_in_window(t_a: float, t_b: float, d_stick_time: float, stuck_at_a: dict, stuck_at_b: dict) -> float:
    """Contact-time spent stuck inside the window [t_a, t_b], from what the kernel records.

    The kernel adds a stick's whole duration to its stick-time total when the stick ends, so the
    total's increase over the window, d_stick_time, counts (i) the part before t_a of sticks
    running at t_a that end inside the window and (ii) nothing of sticks still running at t_b.
    With the sticks running at t_a and at t_b ({contact: onset time}; a contact stuck at both
    with the same onset is one stick that spans the window):

        stuck = d_stick_time - sum_{ended in window, onset < t_a} (t_a - onset)
                             + sum_{running at t_b} (t_b - max(onset, t_a))
    """
    stuck = float(d_stick_time)
    for c, t0 in stuck_at_a.items():
        if stuck_at_b.get(c) != t0:  # ended inside the window: its pre-window part is not ours
            stuck -= t_a - t0
    for c, t0 in stuck_at_b.items():
        stuck += t_b - max(t0, t_a)
    return stuck


def stick_statistics(intervals, t_a: float, t_b: float, contact_time: float) -> dict:
    """Stick statistics of the window [t_a, t_b] from stick intervals (the definition the study's
    numbers follow; :func:`sweep_point` gets the same numbers from the kernel's counters).

    intervals: (contact, onset, end) with end = inf for a stick still running. Per window:
      stick_events   onsets with t_a < onset <= t_b
      stick_ends     ends with t_a < end <= t_b
      mean_stick_duration  mean whole duration (end - onset) of the sticks that end in the window
      stuck_time     contact-time stuck inside the window (each stick clipped to [t_a, t_b])
      stick_time_fraction  stuck_time / contact_time, contact_time = the window's integral of
                     the number of contacts in mesh: the fraction of the contacts' time in mesh
                     spent stuck (at most 1, however many contacts stick at once)
    """
    ev = ends = 0
    durs = []
    stuck = 0.0
    for c, t0, t1 in intervals:
        if t_a < t0 <= t_b:
            ev += 1
        if t_a < t1 <= t_b:
            ends += 1
            durs.append(t1 - t0)
        stuck += max(0.0, min(t1, t_b) - max(t0, t_a))
    return {"stick_events": ev, "stick_ends": ends,
            "mean_stick_duration": float(np.mean(durs)) if durs else float("nan"),
            "stuck_time": stuck, "stick_time_fraction": stuck / contact_time if contact_time > 0 else float("nan")}


def sweep_point(point: dict) -> dict:
    """Stick statistics of one steady run over the measured window (see :func:`stick_statistics`)."""
    ov = dict(point["overrides"])
    ov["stick_slip"] = True
    sim = steady_simulator(point["case"], point["rpm"], point["torque"], ov, drive=point.get("drive", "pi"))
    Tm = mesh_period(sim, point["rpm"])
    t_w = point["warmup_cycles"] * Tm
    t_meas = min(point["cycles"] * Tm, max(point["max_time"], 2.0 * Tm))
    t0 = time.perf_counter()
    r0 = sim.run(t_w, dt_output=t_w)
    t_a, at_a = sim.t, _stuck_now(sim)
    w = rpm_to_rad(point["rpm"])
    z1 = sim.model.geo.z1
    cycles = w * t_meas * z1 / (2 * math.pi)
    # samples for the contacts-in-mesh integral: at least 64 per mesh cycle
    n_out = int(min(max(200, math.ceil(64 * cycles)), 20000))
    r = sim.run(t_w + t_meas, dt_output=t_meas / n_out)
    t_b, at_b = sim.t, _stuck_now(sim)
    d = stats_diff(r0.stats, r.stats)
    stuck = stuck_time_in_window(t_a, t_b, d["stick_time"], at_a, at_b)
    contact_time = float(np.trapezoid(r["n_contacts"], r["t"])) if hasattr(np, "trapezoid") else \
        float(np.trapz(r["n_contacts"], r["t"]))
    mean_dur = d["stick_time"] / d["stick_ends"] if d["stick_ends"] > 0 else float("nan")
    F = r["F_mesh"]
    from .. import kernel as K
    halves = int(sim.model.ip[K.IP_NHALF])
    n_sl = int(sim.p["n_slices"])
    return {
        "rpm": point["rpm"], "speed_rad_s": w, "torque": point["torque"], "z1": z1,
        "stick_model": sim.p["stick_model"],
        # one tooth pair per half enters per mesh cycle, each with n_slices slices
        "events_per_pair_passage": d["stick_events"] / (cycles * halves),
        "events_per_slice_passage": d["stick_events"] / (cycles * halves * n_sl),
        "t_measured": t_meas, "mesh_period": Tm, "mesh_cycles": cycles,
        "stick_events": d["stick_events"], "stick_ends": d["stick_ends"], "stick_time": d["stick_time"],
        "events_per_cycle": d["stick_events"] / cycles,
        "mean_stick_duration": mean_dur,
        "mean_stick_duration_cycles": mean_dur / Tm if math.isfinite(mean_dur) else float("nan"),
        "stuck_time_in_window": stuck, "contact_time": contact_time,
        "mean_contacts_in_mesh": contact_time / (t_b - t_a),
        "stick_time_fraction": stuck / contact_time if contact_time > 0 else float("nan"),
        "sticks_running_at_start": len(at_a), "sticks_running_at_end": len(at_b),
        "F_mesh_mean": float(F.mean()), "F_mesh_rms_dev": float(F.std()),
        "mu_mean": float(r["mu_mean"].mean()), "w_pinion_mean": float(r["w_pinion"].mean()),
        "drive_torque_mean": float(r["tau_drive"].mean()),
        "steps": d["steps"], "step": sim.h, "wall_time": time.perf_counter() - t0,
    }


# ----------------------------------------------------------------------------- analysis helpers

SWEEP_COLUMNS = ["rpm", "speed_rad_s", "torque", "z1", "t_measured", "mesh_period", "mesh_cycles",
                 "stick_events", "stick_ends", "stick_time", "events_per_cycle", "events_per_pair_passage",
                 "events_per_slice_passage", "mean_stick_duration",
                 "mean_stick_duration_cycles", "stuck_time_in_window", "contact_time", "mean_contacts_in_mesh",
                 "stick_time_fraction", "sticks_running_at_start", "sticks_running_at_end",
                 "F_mesh_mean", "F_mesh_rms_dev",
                 "mu_mean", "w_pinion_mean", "drive_torque_mean", "steps", "step", "wall_time"]


def trend(x, y, what: str, xname: str, grow_word: str = "grow", seed_claim: bool = True) -> dict:
    """Least-squares slope of y against log10(x) over the finite points, and a plain statement."""
    x = np.asarray(x, float)
    y = np.asarray(y, float)
    ok = np.isfinite(x) & np.isfinite(y) & (x > 0)
    out = {"quantity": what, "against": xname, "n_points": int(ok.sum())}
    if ok.sum() < 2:
        out.update(slope_per_decade=None, sign=0, first=None, last=None, ratio_last_first=None,
                   reproduced=False,
                   statement=f"{what} vs {xname}: undetermined (fewer than 2 points with data; "
                             f"{int(ok.sum())} finite)")
        return out
    order = np.argsort(x[ok], kind="stable")
    xs, ys = np.log10(x[ok][order]), y[ok][order]
    if np.ptp(ys) == 0.0:
        slope = 0.0
    else:
        slope = float(np.polyfit(xs, ys, 1)[0])
    sign = int(np.sign(slope))
    first, last = float(ys[0]), float(ys[-1])
    ratio = last / first if first != 0 else None
    inc = int(np.sum(np.diff(ys) > 0)); dec = int(np.sum(np.diff(ys) < 0))
    if sign > 0:
        verdict = f"{what} {grow_word} with {xname}"
    elif sign < 0:
        verdict = f"{what} DECREASE with {xname}" + (" (opposite to the source study)" if seed_claim else "")
    else:
        verdict = f"{what} do not change with {xname}"
    rt = f", last/first = {ratio:.3g}" if ratio is not None else ""
    stmt = (f"{verdict}: least-squares slope {slope:.4g} per decade of {xname} over {int(ok.sum())} points "
            f"(from {first:.4g} at the lowest to {last:.4g} at the highest{rt}; {inc} rises, {dec} falls "
            f"between neighbouring points)")
    out.update(slope_per_decade=slope, sign=sign, first=first, last=last, ratio_last_first=ratio,
               rises=inc, falls=dec, reproduced=sign > 0, statement=stmt)
    return out


def _pair_choice(d: dict) -> int:
    """A pair number whose whole pass lies inside the window (most stuck samples first)."""
    F, pair, stuck = d["c_F"], d["c_pair"], d["c_stuck"]
    active = F > 0
    cands = np.unique(pair[active])
    best, best_score = None, None
    n = F.shape[0]
    for p in cands:
        rows = np.where(((pair == p) & active).any(axis=1))[0]
        if rows.size == 0:
            continue
        inside = rows[0] > 0 and rows[-1] < n - 1
        score = (inside, int(((pair == p) & (stuck != 0)).sum()), rows.size)
        if best_score is None or score > best_score:
            best, best_score = int(p), score
    return best if best is not None else 0


def _contact_choice(d: dict) -> int:
    st = d["c_stuck"].sum(axis=0)
    if st.max() > 0:
        return int(np.argmax(st))
    ci = d["ci"]
    N = int(ci[:, 2].max()) + 1
    c = np.where((ci[:, 0] == 0) & (ci[:, 1] == 0) & (ci[:, 2] == N // 2))[0]
    return int(c[0]) if c.size else 0


def pair_series(d: dict, pair: int):
    m = (d["c_pair"] == pair) & (d["c_F"] > 0)
    F1 = np.where(m, d["c_F"], 0.0).sum(axis=1)
    f1 = np.where(m, d["c_f"], 0.0).sum(axis=1)
    return F1.astype(float), f1.astype(float), m.any(axis=1)


def compare_metrics(d: dict, pair: int, contact: int) -> dict:
    F1, f1, inm = pair_series(d, pair)
    stuck_c = d["c_stuck"][:, contact] != 0
    out = {
        "stick_events": d["stick_events"], "stick_ends": d["stick_ends"], "stick_time": d["stick_time"],
        "F_mesh_mean": float(np.mean(d["F_mesh"])), "F_mesh_std": float(np.std(d["F_mesh"])),
        "F_mesh_peak_to_peak": float(np.ptp(d["F_mesh"])),
        "F_friction_peak_to_peak": float(np.ptp(d["F_friction"])),
        "pair_F_max": float(F1.max()) if inm.any() else 0.0,
        "pair_f_min": float(f1[inm].min()) if inm.any() else 0.0,
        "pair_f_max": float(f1[inm].max()) if inm.any() else 0.0,
        "contact_stuck_samples": int(stuck_c.sum()),
        "max_n_stuck": int(np.max(d["n_stuck"])),
        "step": d["step"], "samples": int(len(d["t"])),
    }
    if inm.any():
        dF = np.diff(F1[inm])
        out["pair_F_rms_increment"] = float(np.sqrt(np.mean(dF ** 2))) if dF.size else 0.0
    return out


# ----------------------------------------------------------------------------- run

def _settings(args) -> dict:
    q = args.quick
    from ..cli import _overrides  # the CLI's NAME=VALUE parser
    return {
        "case": args.case, "rpm": args.rpm, "torque": args.torque,
        "cycles": args.cycles or 3.0,
        "speeds": args.speeds or (QUICK_SPEEDS if q else DEFAULT_SPEEDS),
        "loads": args.loads or (QUICK_LOADS if q else DEFAULT_LOADS),
        "load_rpm": args.load_rpm or args.rpm,
        "sweep_cycles": args.sweep_cycles or (4.0 if q else 20.0),
        "max_time": args.max_time or (0.15 if q else 1.0),
        "warmup_cycles": args.warmup_cycles,
        "overrides": _overrides(args.set),
        "drive": args.drive,
        "quick": bool(q),
    }


def _cmp_key(p):
    return f"compare_{p['model']}_rpm{p['rpm']:g}_T{p['torque']:g}_c{p['cycles']:g}_w{p['warmup_cycles']:g}_{overrides_tag(p['overrides'])}_{p['drive']}_{p['case']}"


SWEEP_POINT_VERSION = "v2"  # stick time fraction in the window: stored points of v1 are recomputed


def _sweep_key(p):
    return (f"sweep_rpm{p['rpm']:g}_T{p['torque']:g}_c{p['cycles']:g}_m{p['max_time']:g}_w{p['warmup_cycles']:g}_"
            f"{overrides_tag(p['overrides'])}_{p['drive']}_{p['case']}_{SWEEP_POINT_VERSION}")


def run(args) -> dict:
    out = runner.out_dir(args, NAME)
    s = _settings(args)
    t_start = time.perf_counter()
    base = dict(case=s["case"], overrides=s["overrides"], warmup_cycles=s["warmup_cycles"], drive=s["drive"])
    cmp_pts = [dict(base, model=m, rpm=s["rpm"], torque=s["torque"], cycles=s["cycles"])
               for m in ("sliding", "stickslip")]
    sw = dict(base, cycles=s["sweep_cycles"], max_time=s["max_time"])
    speed_pts = [dict(sw, rpm=float(v), torque=s["torque"], sweep="speed") for v in s["speeds"]]
    # the same speeds with the source study's formulation (stick_model pair_crossing)
    pc_pts = [dict(p, overrides=dict(p["overrides"], stick_model="pair_crossing")) for p in speed_pts]
    # and with a tangential compliance at each contact (stick_model elastic: micro-stick at any speed)
    el_pts = [dict(p, overrides=dict(p["overrides"], stick_model="elastic")) for p in speed_pts]
    load_pts = [dict(sw, rpm=s["load_rpm"], torque=float(T), sweep="load") for T in s["loads"]]
    # the load sweep may share a point with the speed sweep: run each distinct point once
    pts, keys = [], []
    for p in cmp_pts:
        pts.append(("compare", p)); keys.append(_cmp_key(p))
    for p in speed_pts + load_pts + pc_pts + el_pts:
        k = _sweep_key(p)
        if k not in keys:
            pts.append(("sweep", p)); keys.append(k)
    log: dict = {}
    res = runner.map_points(_dispatch, pts, args, key=lambda kp: (_cmp_key(kp[1]) if kp[0] == "compare"
                                                                   else _sweep_key(kp[1])),
                            out=out, desc="stickslip", log=log)
    by_key = dict(zip(keys, res))

    speed_rows = [by_key[_sweep_key(p)] for p in speed_pts]
    load_rows = [by_key[_sweep_key(p)] for p in load_pts]
    pc_rows = [by_key[_sweep_key(p)] for p in pc_pts]
    runner.write_csv(out / "sweep_speed_pair_crossing.csv", [{c: r[c] for c in SWEEP_COLUMNS} for r in pc_rows],
                     SWEEP_COLUMNS)
    el_rows = [by_key[_sweep_key(p)] for p in el_pts]
    runner.write_csv(out / "sweep_speed_elastic.csv", [{c: r[c] for c in SWEEP_COLUMNS} for r in el_rows],
                     SWEEP_COLUMNS)
    runner.write_csv(out / "sweep_speed.csv", [{c: r[c] for c in SWEEP_COLUMNS} for r in speed_rows], SWEEP_COLUMNS)
    runner.write_csv(out / "sweep_load.csv", [{c: r[c] for c in SWEEP_COLUMNS} for r in load_rows], SWEEP_COLUMNS)

    cmp = {m: by_key[_cmp_key(p)] for m, p in zip(("sliding", "stickslip"), cmp_pts)}
    pair = _pair_choice(cmp["stickslip"])
    contact = _contact_choice(cmp["stickslip"])
    ci = cmp["stickslip"]["ci"][contact].tolist()

    t_speed = trend([r["rpm"] for r in speed_rows], [r["events_per_cycle"] for r in speed_rows],
                    "stick events per mesh cycle", "speed")
    t_load = trend([r["torque"] for r in load_rows], [r["mean_stick_duration"] for r in load_rows],
                   "mean stick durations", "load")
    t_load_ev = trend([r["torque"] for r in load_rows], [r["events_per_cycle"] for r in load_rows],
                      "stick events per mesh cycle", "load", seed_claim=False)
    t_speed_dur = trend([r["rpm"] for r in speed_rows], [r["mean_stick_duration"] for r in speed_rows],
                        "mean stick durations", "speed", seed_claim=False)
    t_speed_pc = trend([r["rpm"] for r in pc_rows], [r["events_per_cycle"] for r in pc_rows],
                       "stick events per mesh cycle (pair_crossing)", "speed")
    t_speed_el = trend([r["rpm"] for r in el_rows], [r["events_per_cycle"] for r in el_rows],
                       "stick events per mesh cycle (elastic)", "speed")
    base_model = resolve_case_model(s)
    barrier = barrier_rpm(s["case"], s["torque"], s["overrides"])
    both = t_speed["reproduced"] and t_load["reproduced"]
    verdict = ("This model reproduces both of the source study's trends." if both else
               "This model does NOT reproduce " + (
                   "either of the source study's trends." if not (t_speed["reproduced"] or t_load["reproduced"]) else
                   ("the source study's speed trend (events per cycle growing with speed)."
                    if not t_speed["reproduced"] else
                    "the source study's load trend (stick durations growing with load).")))

    summary = {
        "study": NAME,
        "source_study": "Stick-slip dynamics of a helical gear pair with time-varying friction",
        "case": s["case"],
        "settings": s,
        "comparison": {
            "rpm": s["rpm"], "torque": s["torque"], "cycles": s["cycles"],
            "contact_shown": contact, "contact_half_slot_slice": ci, "pair_shown": pair,
            "sliding": compare_metrics(cmp["sliding"], pair, contact),
            "stickslip": compare_metrics(cmp["stickslip"], pair, contact),
            "point_keys": {"sliding": _cmp_key(cmp_pts[0]), "stickslip": _cmp_key(cmp_pts[1])},
        },
        "sweep_speed": {"torque": s["torque"], "csv": "sweep_speed.csv",
                        "rows": [{c: r[c] for c in SWEEP_COLUMNS} for r in speed_rows]},
        "sweep_load": {"rpm": s["load_rpm"], "csv": "sweep_load.csv",
                       "rows": [{c: r[c] for c in SWEEP_COLUMNS} for r in load_rows]},
        "trends": {
            "events_per_cycle_vs_speed": t_speed,
            "mean_duration_vs_load": t_load,
            "events_per_cycle_vs_load": t_load_ev,
            "mean_duration_vs_speed": t_speed_dur,
        },
        # {stick_model: {rpm: value}} of each statistic
        **{stat: {m: {f"{r['rpm']:g}": r[stat] for r in rows}
                  for m, rows in ((base_model, speed_rows), ("pair_crossing", pc_rows), ("elastic", el_rows))}
           for stat in ("events_per_cycle", "events_per_pair_passage", "events_per_slice_passage",
                        "stick_time_fraction")},
        "sweep_speed_pair_crossing": {"torque": s["torque"], "csv": "sweep_speed_pair_crossing.csv"},
        "sweep_speed_elastic": {"torque": s["torque"], "csv": "sweep_speed_elastic.csv"},
        "constraint_barrier_rpm": barrier,
        "findings": [
            {"seed": "000", "finding": "stick events per mesh cycle increase with speed",
             "model": {"stick_model": base_model}, "value": t_speed["slope_per_decade"],
             "reproduced": bool(t_speed["reproduced"]),
             "why": (f"a stuck slice must cancel the rolling term r_b1 w1 (w1 + w2) with at most mu_s F_c: above "
                     f"about {barrier:.3g} rpm at {s['torque']:g} N.m nothing sticks" if base_model == "constraint"
                     else "")},
            {"seed": "000", "finding": "stick events per mesh cycle increase with speed",
             "model": {"stick_model": "pair_crossing"}, "value": t_speed_pc["slope_per_decade"],
             "reproduced": bool(t_speed_pc["reproduced"]),
             "why": "every zero crossing of a pair's sliding speed counts (|sum f| <= mu_s |sum F| always holds with "
                    "the xu coefficient): one per pair passage once the pitch-point crossing is clean, more at low "
                    "speed where the ringing of the mesh after slice entries and exits (a velocity that does not "
                    "scale with the speed) crosses the small sliding speed several times"},
            {"seed": "000", "finding": "stick events per mesh cycle increase with speed",
             "model": {"stick_model": "elastic"}, "value": t_speed_el["slope_per_decade"],
             "reproduced": bool(t_speed_el["reproduced"]),
             "why": "a bristle holds every reversing slice for a while at any speed (micro-stick: one event per "
                    "slice passage once the pitch-point crossing is clean, lasting the bristle's travel "
                    "2 mu_s F_c / k_t at the rolling acceleration r_b1 w1 (w1 + w2)); at low speed the bristle "
                    "and mesh vibrations re-stick a slice many times per passage -- more events at low speed, "
                    "not at high"},
            {"seed": "000", "finding": "mean stick durations increase with load",
             "model": {"stick_model": base_model}, "value": t_load["slope_per_decade"],
             "reproduced": bool(t_load["reproduced"]), "why": "" if t_load["reproduced"] else
             "see the load sweep"},
        ],
        "seed_trends_reproduced": {"events_grow_with_speed": t_speed["reproduced"],
                                   "durations_grow_with_load": t_load["reproduced"]},
        "verdict": verdict + " " + t_speed["statement"] + ". " + t_load["statement"] + ".",
        "points": {"computed": log.get("computed", []), "cached": log.get("cached", []),
                   "failed": log.get("failed", {})},
        "wall_time": time.perf_counter() - t_start,
    }
    runner.write_summary(out, summary)
    summary["figures"] = [str(p) for p in plot(out)]
    runner.write_summary(out, summary)
    return summary


def resolve_case_model(s: dict) -> str:
    from ..parameters import resolve
    return resolve(s["case"], overrides=s["overrides"])["stick_model"]


def barrier_rpm(case: str, torque: float, overrides: dict | None = None) -> float:
    """Speed above which the constraint model cannot stick a slice at the pitch point (docs):
    holding v_s = 0 needs the tangential force m_t r_b1 w1 (w1 + w2), m_t = 1/A the tangential
    effective mass of the contact (A = 1/m1 + rho1^2/J1 + 1/m2 + rho2^2/J2 at the pitch point),
    and it must stay below mu_s F_c, F_c = T / (r_b1 cos beta_b) shared by the N eps_alpha slices
    in mesh.  Rigid bodies, 4-DOF layout, no extra shaft inertias."""
    from ..model import build_model
    from ..parameters import resolve
    p = resolve(case, overrides=dict(overrides or {}, T_drive=torque))
    m = build_model(p)
    g = m.geo
    rho1 = g.T1T2 * g.r_b1 / (g.r_b1 + g.r_b2)
    rho2 = g.T1T2 - rho1
    mp = [b for b in m.structure.bodies if b.side == "pinion"][0]
    mg = [b for b in m.structure.bodies if b.side == "gear"][0]
    A = 1.0 / mp.mass + rho1 ** 2 / m.J_pinion + 1.0 / mg.mass + rho2 ** 2 / m.J_gear
    Fc = torque / (g.r_b1 * math.cos(g.beta_b)) / (p["n_slices"] * g.g_alpha / g.p_bt)
    w1 = math.sqrt(p["mu_static"] * Fc * A / (g.r_b1 * (1.0 + g.r_b1 / g.r_b2)))
    return w1 * 60.0 / (2.0 * math.pi)


def _dispatch(kp):
    kind, p = kp
    return compare_point(p) if kind == "compare" else sweep_point(p)


# ----------------------------------------------------------------------------- plots

def _shade(ax, t, mask, color="tab:orange", alpha=0.3, label="stick"):
    if not mask.any():
        return
    m = np.concatenate([[False], mask, [False]]).astype(int)
    starts = np.where(np.diff(m) == 1)[0]
    ends = np.where(np.diff(m) == -1)[0] - 1
    dt = np.median(np.diff(t)) if len(t) > 1 else 0.0
    for i, (a, b) in enumerate(zip(starts, ends)):
        ax.axvspan(t[a] - dt / 2, t[b] + dt / 2, color=color, alpha=alpha, lw=0, label=label if i == 0 else None)


def _legend_above(ax, **kw):
    """Legend in a row above the axes (never over the data)."""
    h, lab = ax.get_legend_handles_labels()
    if h:
        ax.legend(h, lab, loc="lower left", bbox_to_anchor=(0.0, 1.0), ncol=len(h), fontsize=8, frameon=False,
                  borderaxespad=0.2, **kw)


def _on_common_time(da: dict, db: dict, ya: np.ndarray, yb: np.ndarray):
    """yb on da's time axis (the two comparison runs share the step, so normally identical)."""
    if len(da["t"]) == len(db["t"]) and np.allclose(da["t"], db["t"], rtol=0, atol=1e-12):
        return yb
    return np.interp(da["t"], db["t"], yb)


def sweep_panels(speed_rows: list, load_rows: list) -> dict:
    """What sweep.png draws, per column ('speed', 'load') and row ('events', 'duration_ms',
    'fraction_pct'): x, y and the x of the points where y is undefined (no stick ended in the
    window: no duration), which are marked on the axis instead of being dropped. Every panel of a
    column has the same x (all the swept points)."""
    out = {}
    for col, rows, xkey in (("speed", speed_rows, "rpm"), ("load", load_rows, "torque")):
        x = np.array([r[xkey] for r in rows], float)
        ev = np.array([r["events_per_cycle"] for r in rows], float)
        dur = np.array([r["mean_stick_duration"] for r in rows], float) * 1e3
        fr = np.array([r.get("stick_time_fraction", float("nan")) for r in rows], float) * 100.0
        out[col] = {}
        for name, y in (("events", ev), ("duration_ms", dur), ("fraction_pct", fr)):
            ok = np.isfinite(y) & ((y > 0) if name == "duration_ms" else True)
            out[col][name] = {"x": x, "y": y, "defined": ok, "undefined_x": x[~ok]}
    return out


def _log_ticks(ax, values):
    """Log x axis with major ticks at the swept values, labelled as plain numbers."""
    from matplotlib.ticker import FixedLocator, FuncFormatter, NullFormatter
    ax.set_xscale("log")
    v = sorted(set(float(x) for x in values if x > 0))
    ax.xaxis.set_major_locator(FixedLocator(v))
    ax.xaxis.set_major_formatter(FuncFormatter(lambda x, _: f"{x:g}"))
    ax.xaxis.set_minor_formatter(NullFormatter())
    if len(v) > 1:
        ax.set_xlim(v[0] / 1.25, v[-1] * 1.25)
    for lab in ax.get_xticklabels():
        lab.set_fontsize(8)


def plot(result_dir) -> list[Path]:
    out = Path(result_dir)
    S = runner.read_summary(out)
    c = S["comparison"]
    d = {m: runner.load_point(out, c["point_keys"][m]) for m in ("sliding", "stickslip")}
    figs = []
    contact, pair = c["contact_shown"], c["pair_shown"]
    colors = {"sliding": "tab:blue", "stickslip": "tab:red"}
    labels = {"sliding": "sliding model", "stickslip": "stick-slip model"}
    # the sliding curve wide and light underneath, the stick-slip curve thin on top: both visible
    style = {"sliding": dict(lw=2.6, alpha=0.45), "stickslip": dict(lw=0.8)}

    if all(v is not None for v in d.values()):
        Tm = d["stickslip"]["mesh_period"]
        ds, dk = d["sliding"], d["stickslip"]
        tt = (ds["t"] - ds["t"][0]) / Tm
        stuck_c = _on_common_time(ds, dk, None, dk["c_stuck"][:, contact].astype(float)) > 0.5
        # 1. sliding speed at one contact, both models, and their difference; stick zones shaded
        fig, axes = runner.figure(2, 1, figsize=(9, 6.5), sharex=True)
        act = ds["c_F"][:, contact] > 0
        v = {m: np.where(act, _on_common_time(ds, d[m], None, d[m]["c_vs"][:, contact].astype(float)), np.nan)
             for m in ("sliding", "stickslip")}
        for m in ("sliding", "stickslip"):
            axes[0].plot(tt, v[m], color=colors[m], label=labels[m], **style[m])
        _shade(axes[0], tt, stuck_c, label="stick (stick-slip model)")
        axes[0].axhline(0, color="k", lw=0.5)
        axes[0].set_ylabel("v_s [m/s]")
        _legend_above(axes[0])
        axes[1].plot(tt, (v["stickslip"] - v["sliding"]) * 1e3, color="k", lw=0.7)
        _shade(axes[1], tt, stuck_c)
        axes[1].axhline(0, color="k", lw=0.5)
        axes[1].set_ylabel("stick-slip \u2212 sliding [mm/s]")
        axes[1].set_xlabel("time / mesh period")
        fig.suptitle(f"sliding speed at contact {contact} (half, slot, slice = {tuple(c['contact_half_slot_slice'])}), "
                     f"{c['rpm']:g} rpm, {c['torque']:g} N.m (blank: contact out of mesh)", fontsize=9)
        figs.append(runner.save_figure(fig, out / "vs_contact.png"))

        # 1b. zoom on the stick phases of that contact (they last a few integration steps)
        st = dk["c_stuck"][:, contact] != 0
        if st.any():
            i0 = int(np.argmax(st))
            i1 = len(st) - 1 - int(np.argmax(st[::-1]))
            i1 = min(i1, i0 + 400)
            a, b = max(0, i0 - 40), min(len(st), i1 + 41)
            fig, ax = runner.figure(figsize=(9, 4.0))
            for m, mk in (("sliding", "o"), ("stickslip", ".")):
                dm = d[m]
                tz = (dm["t"][a:b] - dk["t"][i0]) * 1e6
                ax.plot(tz, dm["c_vs"][a:b, contact] * 1e3, "-", marker=mk, color=colors[m],
                        ms=5 if m == "sliding" else 3, mfc="none" if m == "sliding" else None,
                        label=labels[m], **({"lw": 2.0, "alpha": 0.5} if m == "sliding" else {"lw": 0.8}))
            _shade(ax, (dk["t"][a:b] - dk["t"][i0]) * 1e6, st[a:b])
            ax.axhline(0, color="k", lw=0.5)
            ax.set_xlabel("time from the first stick onset at this contact [\u00b5s]")
            ax.set_ylabel("v_s [mm/s]")
            _legend_above(ax)
            ax.set_title(f"zoom: contact {contact}, samples at the integration step "
                         f"({dk['step'] * 1e6:.3g} \u00b5s)", fontsize=9, loc="right")
            figs.append(runner.save_figure(fig, out / "vs_contact_zoom.png"))

        # 2. single-tooth-pair mesh and friction force
        fig, axes = runner.figure(2, 1, figsize=(9, 6.5), sharex=True)
        for m in ("sliding", "stickslip"):
            dm = d[m]
            tm = (dm["t"] - dm["t"][0]) / Tm
            F1, f1, inm = pair_series(dm, pair)
            axes[0].plot(tm, np.where(inm, F1, np.nan), color=colors[m], label=labels[m], **style[m])
            axes[1].plot(tm, np.where(inm, f1, np.nan), color=colors[m], label=labels[m], **style[m])
            if m == "stickslip":
                pm = ((dm["c_pair"] == pair) & (dm["c_stuck"] != 0) & (dm["c_F"] > 0)).any(axis=1)
                for ax in axes:
                    _shade(ax, tm, pm, label="a contact of this pair stuck")
        axes[0].set_ylabel("pair mesh force F [N]")
        axes[1].set_ylabel("pair friction force on pinion f [N]")
        _legend_above(axes[0])
        axes[1].set_title(f"single tooth pair #{pair}: sum over its slices", fontsize=9, loc="right")
        axes[1].axhline(0, color="k", lw=0.5)
        axes[1].set_xlabel("time / mesh period")
        figs.append(runner.save_figure(fig, out / "pair_forces.png"))

        # 3. total mesh force, both models, and their difference
        fig, axes = runner.figure(2, 1, figsize=(9, 5.5), sharex=True, gridspec_kw={"height_ratios": [2, 1]})
        Fm = {m: _on_common_time(ds, d[m], None, d[m]["F_mesh"]) for m in ("sliding", "stickslip")}
        for m in ("sliding", "stickslip"):
            axes[0].plot(tt, Fm[m], color=colors[m], label=labels[m], **style[m])
        axes[0].set_ylabel("total mesh force F_n [N]")
        _legend_above(axes[0])
        axes[1].plot(tt, Fm["stickslip"] - Fm["sliding"], color="k", lw=0.7)
        axes[1].axhline(0, color="k", lw=0.5)
        axes[1].set_ylabel("stick-slip \u2212 sliding [N]")
        axes[1].set_xlabel("time / mesh period")
        figs.append(runner.save_figure(fig, out / "mesh_force.png"))

    # 4. sweeps: all swept points on every panel of a column; undefined durations marked
    sp = runner.read_csv(out / "sweep_speed.csv")
    ld = runner.read_csv(out / "sweep_load.csv")
    P = sweep_panels(sp, ld)
    fig, axes = runner.figure(3, 2, figsize=(10.5, 9), sharex="col")
    ylab = {"events": "stick events per mesh cycle", "duration_ms": "mean stick duration [ms]",
            "fraction_pct": "contact-time stuck [%]"}
    for j, (col, mk, color, xl, title) in enumerate((
            ("speed", "o-", "tab:blue", "pinion speed [rpm]", f"speed sweep at {S['sweep_speed']['torque']:g} N.m"),
            ("load", "s-", "tab:green", "drive torque [N.m]", f"load sweep at {S['sweep_load']['rpm']:g} rpm"))):
        for i, name in enumerate(("events", "duration_ms", "fraction_pct")):
            ax = axes[i, j]
            e = P[col][name]
            ok = e["defined"]
            ax.plot(e["x"][ok], e["y"][ok], mk, color=color, ms=5)
            if name == "duration_ms":
                from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter
                ax.set_yscale("log")
                ax.yaxis.set_major_locator(LogLocator(subs=(1.0, 2.0, 5.0)))
                ax.yaxis.set_major_formatter(FuncFormatter(lambda y, _: f"{y:g}"))
                ax.yaxis.set_minor_formatter(NullFormatter())
                if (~ok).any():
                    for xv in e["undefined_x"]:
                        ax.plot([xv], [0.0], "x", color="0.4", ms=7, clip_on=False,
                                transform=ax.get_xaxis_transform())
                    ax.set_title("\u00d7 on the axis: no stick, duration undefined", loc="right", fontsize=7,
                                 color="0.3")
            ax.set_ylabel(ylab[name])
            _log_ticks(ax, e["x"])
        axes[0, j].set_title(title, fontsize=9)
        axes[-1, j].set_xlabel(xl)
    # the source study's formulation beside ours: every zero crossing of a pair's sliding speed
    if (out / "sweep_speed_pair_crossing.csv").exists():
        pc = runner.read_csv(out / "sweep_speed_pair_crossing.csv")
        ax = axes[0, 0]
        ax.plot(P["speed"]["events"]["x"], P["speed"]["events"]["y"], "o-", color="tab:blue", ms=5,
                label="constraint (this model)")
        ax.plot([r["rpm"] for r in pc], [r["events_per_cycle"] for r in pc], "^--", color="tab:red", ms=5,
                label="pair_crossing (the source study's formulation)")
        if (out / "sweep_speed_elastic.csv").exists():
            el = runner.read_csv(out / "sweep_speed_elastic.csv")
            ax.plot([r["rpm"] for r in el], [r["events_per_cycle"] for r in el], "s-.", color="tab:green", ms=5,
                    label="elastic (a bristle per contact)")
        if S.get("constraint_barrier_rpm"):
            ax.axvline(S["constraint_barrier_rpm"], color="0.5", lw=0.8, ls=":",
                       label=f"constraint barrier {S['constraint_barrier_rpm']:.3g} rpm")
        ax.legend(fontsize=7)
    figs.append(runner.save_figure(fig, out / "sweep.png"))
    return figs
