"""Time-varying friction in the hypoid pair (seed 002): ``gearmesh study hypoid``.

For every series (``seed``: the case's lubricant, nu0 10 cP and composite roughness 0.07 um;
in the full study also ``rough``: 0.4 um, a sensitivity), pinion speed and drive torque, three
steady runs of the ``hypoid`` case from the same static start: friction ``mixed`` (the time-varying
mu_mix of the mixed-EHL law, cell by cell), ``constant`` mu = 0.1 (the hypoid study's constant) and
``constant`` mu = the mean of mu_mix at that point (the hypoid study's "constant, average" coefficient;
its average was 0.1, ours need not be).  A run holds its speed with a
speed-PI drive on the input inertia against the balanced load T z2/z1 on the output inertia
(kp = J wc, ki = J wc^2/4, J the train's inertia referred to the pinion, wc = 2 pi max(10 Hz,
min(f_mesh/5, 50 Hz))); ``--warmup-cycles`` mesh cycles, at least ``--warmup-time`` (the start
transients of the input/output shaft modes, damped at 2 %, last ~0.05 s), are discarded, ``--cycles``
measured.

Per point (docs/study_hypoid.md):
* mu_mix over a mesh cycle: the load-weighted mean mu of the mesh sum|f| / sum|F| (kernel output
  ``mu_mean``) per sample, folded onto the mesh phase (50 bins), its mean, its peak-to-peak
  variation over the cycle relative to the mean, film parameter lambda and regime;
* the dynamic response with mu_mix against each constant mu: DTE (``dte`` = lambda_p theta_p -
  lambda_g theta_g, and the mean-point approach ``delta = h . q`` of the hypoid study, translations
  and tilts included) and the three mesh-force components on the gear F_mesh_x, _y, _z.  For each
  signal x (constant mu) and x' (mu_mix): the change of the mean, the change of the vibration's RMS
  (about the mean) and the RMS of the difference of the vibrations, all relative to the RMS
  vibration with constant mu, in %.

Outputs in ``--out``: summary.json (``findings``: each statement of the hypoid study per series and
comparison, {"seed", "finding", "model", "value", "reproduced", "why"}),
points.csv, mu_cycle.csv, points/*.json|npz, mu_cycle.png, mu_trends.png, dynamics.png.
"""
from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np

from . import runner
from ._steady import overrides_tag, rpm_to_rad
from ..friction import regime

NAME = "hypoid"
HELP = "hypoid pair: mu_mix over a mesh cycle vs speed and load, dynamic response with mu_mix vs constant mu 0.1"
CASE = "hypoid"

SPEEDS = [1000.0, 3000.0, 5000.0]
TORQUES = [50.0, 500.0, 2000.0]
QUICK_SPEEDS = [1000.0, 5000.0]
QUICK_TORQUES = [50.0, 2000.0]
SERIES = {"seed": {}, "rough": {"roughness": 0.4e-6}}
MU_CONST = 0.1
N_BINS = 50
SIGNALS = ("delta", "dte", "F_mesh_x", "F_mesh_y", "F_mesh_z")
SOURCE = "Effect of Time-Varying Friction on Hypoid Bevel Gear Dynamics"


def add_arguments(parser) -> None:
    parser.add_argument("--speeds", type=float, nargs="+", default=None, help="pinion speeds [rpm] (1000 3000 5000)")
    parser.add_argument("--torques", type=float, nargs="+", default=None, help="drive torques [N.m] (50 500 2000)")
    parser.add_argument("--cycles", type=float, default=None, help="measured mesh cycles (default 12, quick 6)")
    parser.add_argument("--warmup-cycles", type=float, default=None, help="discarded mesh cycles (default 12, quick 6)")
    parser.add_argument("--warmup-time", type=float, default=None,
                        help="discarded time at least [s] (default 0.3, quick 0.12): the shaft modes settle")
    parser.add_argument("--samples-per-cycle", type=int, default=None, help="output samples per mesh cycle (100, quick 60)")
    parser.add_argument("--series", nargs="+", choices=list(SERIES), default=None,
                        help="lubricant series: seed (0.07 um), rough (0.4 um) (default both, quick seed)")
    parser.add_argument("--set", action="append", metavar="NAME=VALUE", default=None,
                        help="parameter override for all runs (repeatable)")
    runner.add_common_arguments(parser, default_out="results/hypoid")


def steady_simulator(rpm: float, torque: float, overrides: dict):
    """Simulator at the static start of a steady run (module docstring)."""
    import warnings
    from ..parameters import resolve
    from ..simulation import Simulator
    w = rpm_to_rad(rpm)
    ov = dict(overrides)
    ov.update(w_pinion_start=w, T_drive=float(torque), drive_mode="torque", stick_slip=False)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        p = resolve(CASE, overrides=ov)
        sim = Simulator(p)
        m = sim.model
        ov["load_tau0"] = float(torque) * m.geo.z2 / m.geo.z1
        J = float(m.structure.mass @ m.ratio ** 2)  # the rigid train referred to the pinion
        f_mesh = abs(w) * m.geo.z1 / (2 * math.pi)
        wc = 2 * math.pi * min(max(f_mesh / 5.0, 10.0), 50.0)
        ov.update(drive_mode="speed_pi", w_start=w, w_end=w, t_ramp_start=0.0, t_ramp_end=0.0, kp=J * wc,
                  ki=J * wc * wc / 4.0, tau_max=1e7, w_base=0.0)
        p = resolve(CASE, overrides=ov)
        sim = Simulator(p)
        sim.initialize(0.0)
    return sim


def _mean_point_vector(model) -> np.ndarray:
    """h of the middle cell at the first table row: the mean-point approach delta = h . q."""
    from .. import kernel as K
    N = int(model.params["n_slices"])
    g = int(model.ci[N // 2, K.CI_GROUP])
    off = int(model.ginfo[g, K.GI_OFF])
    return model.gtab[off, K.GV_H0].copy()


RUNS = ("mixed", "c01", "cavg")  # mu_mix(t); constant 0.1; constant = the mean of mu_mix at the point


def hypoid_point(point: dict) -> dict:
    """The three runs of one operating point (module docstring)."""
    t0 = time.perf_counter()
    rpm, T = point["rpm"], point["torque"]
    Tm = 2 * math.pi / (rpm_to_rad(rpm) * 10.0)
    out = {"series": point["series"], "rpm": rpm, "torque": T, "mesh_period": Tm}
    n = int(round(point["samples_per_cycle"] * point["cycles"]))
    for run in RUNS:
        if run == "mixed":
            ov = dict(point["overrides"], friction_model="mixed")
        else:
            mu = MU_CONST if run == "c01" else float(out["mu"].mean())
            out[f"{run}_mu"] = mu
            ov = dict(point["overrides"], friction_model="constant", mu_const=mu)
        sim = steady_simulator(rpm, T, ov)
        z1 = sim.model.geo.z1
        t_w = max(point["warmup_cycles"] * Tm, point["warmup_time"])
        sim.run(t_w, dt_output=t_w)
        t_meas = point["cycles"] * Tm
        r = sim.run(t_w + t_meas, dt_output=t_meas / n)
        h = _mean_point_vector(sim.model)
        q = np.column_stack([r[f"q_{d}"] for d in sim.model.dof_names])
        sig = {"delta": q @ h, "dte": r["dte"], "F_mesh_x": r["F_mesh_x"], "F_mesh_y": r["F_mesh_y"],
               "F_mesh_z": r["F_mesh_z"]}
        for k, v in sig.items():
            out[f"{run}_{k}"] = np.asarray(v)
        out[f"{run}_w_pinion"] = r["w_pinion"]
        out[f"{run}_tau_drive"] = r["tau_drive"]
        if run == "mixed":
            out["t"] = r["t"]
            out["phase"] = np.mod(r["phi_pinion"] * z1 / (2 * math.pi), 1.0)
            out["mu"] = r["mu_mean"]
            out["lambda"] = r["lambda_mean"]
            out["F_mesh"] = r["F_mesh"]
            out["P_loss"] = r["P_loss"]
    out.update(_point_scalars(out))
    out["wall_time"] = time.perf_counter() - t0
    return out


def fold(phase, x, bins=N_BINS) -> np.ndarray:
    """Mean of x in equal mesh-phase bins over [0, 1) (NaN for an empty bin)."""
    i = np.minimum((np.asarray(phase) * bins).astype(int), bins - 1)
    s = np.bincount(i, weights=x, minlength=bins)
    c = np.bincount(i, minlength=bins)
    with np.errstate(invalid="ignore"):
        return s / c


def compare(x_const, x_mix) -> dict:
    """Mean change, vibration-RMS change and vibration-difference RMS, in % of the constant-mu
    vibration RMS (module docstring)."""
    a, b = np.asarray(x_const, float), np.asarray(x_mix, float)
    da, db = a - a.mean(), b - b.mean()
    ra = float(np.sqrt(np.mean(da ** 2)))
    rb = float(np.sqrt(np.mean(db ** 2)))
    if ra == 0.0:
        return {"mean_change_pct": None, "rms_change_pct": None, "diff_rms_pct": None, "rms_const": 0.0}
    return {"mean_const": float(a.mean()), "mean_mixed": float(b.mean()), "rms_const": ra, "rms_mixed": rb,
            "mean_change_pct": 100.0 * (b.mean() - a.mean()) / ra, "rms_change_pct": 100.0 * (rb - ra) / ra,
            "diff_rms_pct": 100.0 * float(np.sqrt(np.mean((db - da) ** 2))) / ra}


def _point_scalars(d: dict) -> dict:
    mu, F, lam = d["mu"], d["F_mesh"], d["lambda"]
    curve = fold(d["phase"], mu)
    ok = np.isfinite(curve)
    mu_mean = float(mu.mean())
    lam_mean = float(np.sum(lam * F) / np.sum(F)) if np.sum(F) > 0 else 0.0
    res = {"mu_mean": mu_mean, "mu_cycle_min": float(curve[ok].min()), "mu_cycle_max": float(curve[ok].max()),
           "mu_cycle_p2p_pct": 100.0 * float(curve[ok].max() - curve[ok].min()) / mu_mean if mu_mean else None,
           "mu_samples_p2p_pct": 100.0 * float(mu.max() - mu.min()) / mu_mean if mu_mean else None,
           "lambda_mean": lam_mean, "regime": regime(lam_mean),
           "w_pinion_mean": float(d["mixed_w_pinion"].mean()), "tau_drive_mean": float(d["mixed_tau_drive"].mean())}
    res["cavg_mu"] = d["cavg_mu"]
    for run in ("c01", "cavg"):
        for s in SIGNALS:
            c = compare(d[f"{run}_{s}"], d[f"mixed_{s}"])
            for k, v in c.items():
                res[f"{run}_{s}_{k}"] = v
    return res


def _key(p) -> str:
    return (f"{p['series']}_rpm{p['rpm']:g}_T{p['torque']:g}_w{p['warmup_cycles']:g}_{p['warmup_time']:g}s_c{p['cycles']:g}_"
            f"n{p['samples_per_cycle']}_{overrides_tag(p['overrides'])}")


SCALARS = ["series", "rpm", "torque", "mu_mean", "mu_cycle_min", "mu_cycle_max", "mu_cycle_p2p_pct",
           "mu_samples_p2p_pct", "lambda_mean", "regime", "w_pinion_mean", "tau_drive_mean", "cavg_mu"] + [
    f"{run}_{s}_{k}" for run in ("c01", "cavg") for s in SIGNALS
    for k in ("mean_change_pct", "rms_change_pct", "diff_rms_pct", "rms_const")]


def _rel(a, b):
    return (b - a) / a if a else None


P2P_MAX_PCT = 20.0  # "varies little over a mesh cycle": phase-folded peak-to-peak below 20 % of the mean
FALL_MIN = -0.10  # "falls notably with speed": at least 10 % at every torque
RISE_MAX = 0.30  # "very slight increase with load": 0-30 % at every speed
RMS_MAX_PCT = 5.0  # "barely changed": the vibration RMS of every signal within 5 %


def _model(series: str, overrides: dict, comparison: str | None = None) -> dict:
    """The option set of a finding: the case, the series' lubricant, friction ``mixed`` and, for a
    comparison, the constant-mu run it is compared with."""
    import warnings
    from ..parameters import resolve
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        p = resolve(CASE, overrides=dict(SERIES[series], **overrides) or None)
    m = {"case": CASE, "series": series, **SERIES[series], "friction_model": "mixed",
         "viscosity": p["viscosity"], "roughness": p["roughness"], "drive": "speed_pi"}
    if overrides:
        m["overrides"] = dict(overrides)
    if comparison == "c01":
        m["compared_with"] = {"friction_model": "constant", "mu_const": MU_CONST}
    elif comparison == "cavg":
        m["compared_with"] = {"friction_model": "constant", "mu_const": "the mean of mu_mix at each point"}
    return m


def findings(rows: list[dict], series: list[str], speeds, torques, overrides: dict | None = None
             ) -> tuple[list[dict], dict]:
    """The hypoid study's statements, tested on the numbers of each series:
    {"seed", "finding", "model", "value", "reproduced", "why"} (and the trends per series)."""
    out, trends = [], {}
    overrides = overrides or {}
    sp, tq = sorted(speeds), sorted(torques)
    for s in series:
        R = {(r["rpm"], r["torque"]): r for r in rows if r["series"] == s}
        p2p = [R[k]["mu_cycle_p2p_pct"] for k in R]
        d_speed = {f"{T:g}": _rel(R[(sp[0], T)]["mu_mean"], R[(sp[-1], T)]["mu_mean"]) for T in tq}
        d_load = {f"{w:g}": _rel(R[(w, tq[0])]["mu_mean"], R[(w, tq[-1])]["mu_mean"]) for w in sp}
        lam = [R[k]["lambda_mean"] for k in R]
        mus = [R[k]["mu_mean"] for k in R]
        regimes = sorted({R[k]["regime"] for k in R})
        dyn, diff, mean_sh = {}, {}, {}
        for run in ("c01", "cavg"):
            dyn[run] = {sig: max(abs(R[k][f"{run}_{sig}_rms_change_pct"] or 0.0) for k in R) for sig in SIGNALS}
            diff[run] = {sig: max(R[k][f"{run}_{sig}_diff_rms_pct"] or 0.0 for k in R) for sig in SIGNALS}
            mean_sh[run] = {sig: max(abs(R[k][f"{run}_{sig}_mean_change_pct"] or 0.0) for k in R) for sig in SIGNALS}
        trends[s] = {"mu_rel_change_lowest_to_highest_speed_at_torque": d_speed,
                     "mu_rel_change_lowest_to_highest_torque_at_speed": d_load,
                     "mu_cycle_p2p_pct_max": max(p2p), "lambda_range": [min(lam), max(lam)],
                     "mu_range": [min(mus), max(mus)], "regimes": regimes,
                     "max_abs_rms_change_pct": dyn, "max_diff_rms_pct": diff, "max_abs_mean_change_pct": mean_sh}
        tag = f"[{s}]"
        model = _model(s, overrides)
        ok = max(p2p) < P2P_MAX_PCT
        out.append({
            "seed": "002", "finding": "mu_mix varies little over a mesh cycle", "model": model,
            "value": {"mu_cycle_p2p_pct_largest": max(p2p), "mu_cycle_p2p_pct_smallest": min(p2p), "n_points": len(p2p),
                      "mu_mean_range": [min(mus), max(mus)], "lambda_range": [min(lam), max(lam)], "regimes": regimes,
                      "criterion": f"peak-to-peak of the phase-folded mu_mix < {P2P_MAX_PCT:g} % of its mean at every "
                                   "point"},
            "reproduced": bool(ok),
            "why": ("the study's reason: the hypoid sliding runs mostly along the tooth and does not reverse over "
                    "the engagement; here every pair also contacts at the mean point (built-in geometry), so only "
                    "the load sharing between the pairs changes over a cycle" if ok else
                    "the load sharing between the pairs changes mu_mix over the cycle by more than the criterion")
                   + f". {tag} peak-to-peak {min(p2p):.1f}-{max(p2p):.1f} % of the mean at the {len(p2p)} operating "
                     f"points; mean mu_mix {min(mus):.4f}-{max(mus):.4f}, lambda {min(lam):.2f}-{max(lam):.2f} "
                     f"({', '.join(regimes)})"})
        vs = [v for v in d_speed.values() if v is not None]
        ok = bool(vs) and all(v <= FALL_MIN for v in vs)
        out.append({
            "seed": "002", "finding": "mean mu falls notably with speed", "model": model,
            "value": {"speeds": [sp[0], sp[-1]], "rel_change_at_torque": d_speed,
                      "rel_change_largest": max(vs) if vs else None, "rel_change_smallest": min(vs) if vs else None,
                      "criterion": f"a fall of at least {-100 * FALL_MIN:g} % at every torque"},
            "reproduced": bool(ok),
            "why": ("the study's mechanism: lambda grows with the entrainment speed and shifts the load to the "
                    "low-shear film" if ok else "the film parameter does not move enough load to the film over "
                    "this speed range")
                   + f". {tag} {sp[0]:g} -> {sp[-1]:g} rpm: "
                   + ", ".join(f"{T} N.m {v * 100:+.0f} %" for T, v in d_speed.items() if v is not None)})
        vl = [v for v in d_load.values() if v is not None]
        slight = bool(vl) and all(0.0 < v <= RISE_MAX for v in vl)
        rises = bool(vl) and all(v > 0.0 for v in vl)
        out.append({
            "seed": "002", "finding": "mean mu rises very slightly with load", "model": model,
            "value": {"torques": [tq[0], tq[-1]], "rel_change_at_speed": d_load,
                      "rel_change_largest": max(vl) if vl else None, "rel_change_smallest": min(vl) if vl else None,
                      "criterion": f"a rise of 0-{100 * RISE_MAX:g} % at every speed"},
            "reproduced": bool(slight),
            "why": ("a small rise at every speed" if slight else
                    "the direction is reproduced, not the size: the Xu fit behind mu_EHL grows with the Hertzian "
                    "pressure (~Ph^1.03) and lambda falls with load" if rises else
                    "mean mu does not rise at every speed (it peaks at an intermediate load)")
                   + f". {tag} {tq[0]:g} -> {tq[-1]:g} N.m: "
                   + ", ".join(f"{w} rpm {v * 100:+.0f} %" for w, v in d_load.items() if v is not None)})
        for run, what in (("cavg", "its own mean (a constant, average coefficient, as the hypoid study compares)"),
                          ("c01", f"mu = {MU_CONST}")):
            worst = max(dyn[run].values())
            ok = worst < RMS_MAX_PCT
            ratio = (MU_CONST / max(mus), MU_CONST / min(mus)) if min(mus) > 0 else None
            out.append({
                "seed": "002", "finding": "the dynamic response is barely changed by time-varying vs constant mu",
                "model": _model(s, overrides, run),
                "value": {"worst_abs_rms_change_pct": worst, "max_abs_rms_change_pct": dyn[run],
                          "max_diff_rms_pct": diff[run], "max_abs_mean_change_pct": mean_sh[run],
                          "criterion": f"the vibration RMS of every signal ({', '.join(SIGNALS)}) within "
                                       f"{RMS_MAX_PCT:g} % at every point"},
                "reproduced": bool(ok),
                "why": ("the time variation of mu_mix is small and the friction force small against the mesh force: "
                        "what the dynamics see is the mean" if ok and run == "cavg" else
                        "the time variation of mu is marginal, but the level is not" if ok else
                        f"mu = {MU_CONST} is {ratio[0]:.1f}-{ratio[1]:.1f} times the actual mean mu_mix: the friction "
                        "force's "
                        "own projection on the fixed frame changes the force components (the friction level, not "
                        "its time variation)" if run == "c01" and ratio else
                        "the time variation of mu_mix changes the vibration")
                       + f". {tag} mu_mix against {what}: vibration RMS changes by at most "
                       + ", ".join(f"{k} {v:.1f} %" for k, v in dyn[run].items())
                       + "; waveform differences (RMS of the difference of the vibrations) up to "
                       + ", ".join(f"{k} {v:.1f} %" for k, v in diff[run].items())
                       + "; mean shifts up to "
                       + ", ".join(f"{k} {v:.0f} %" for k, v in mean_sh[run].items()) + " of the vibration RMS"})
    return out, trends


def statement(fnd: list[dict]) -> str:
    """One line: every finding, its series (and comparison run) and whether it is reproduced."""
    def comp(f):
        c = f["model"].get("compared_with")
        return "" if c is None else (", c01" if c["mu_const"] == MU_CONST else ", cavg")
    return "; ".join(f"{f['finding']} [{f['model']['series']}{comp(f)}]: "
                     f"{'reproduced' if f['reproduced'] else 'not reproduced'}" for f in fnd)


def run(args) -> dict:
    from ..cli import _overrides
    out = runner.out_dir(args, NAME)
    q = args.quick
    s = {"speeds": args.speeds or (QUICK_SPEEDS if q else SPEEDS),
         "torques": args.torques or (QUICK_TORQUES if q else TORQUES),
         "cycles": args.cycles or (6.0 if q else 12.0),
         "warmup_cycles": args.warmup_cycles if args.warmup_cycles is not None else (6.0 if q else 12.0),
         "warmup_time": args.warmup_time if args.warmup_time is not None else (0.12 if q else 0.3),
         "samples_per_cycle": args.samples_per_cycle or (60 if q else 100),
         "series": args.series or (["seed"] if q else list(SERIES)),
         "overrides": _overrides(args.set), "mu_const": MU_CONST, "quick": bool(q)}
    t_start = time.perf_counter()
    pts = [dict(series=se, rpm=float(w), torque=float(T), cycles=s["cycles"], warmup_cycles=s["warmup_cycles"],
                warmup_time=s["warmup_time"], samples_per_cycle=s["samples_per_cycle"], overrides=dict(SERIES[se], **s["overrides"]))
           for se in s["series"] for w in s["speeds"] for T in s["torques"]]
    log: dict = {}
    res = runner.map_points(hypoid_point, pts, args, key=_key, out=out, desc="hypoid", log=log)
    rows = [{k: r.get(k) for k in SCALARS} for r in res]
    runner.write_csv(out / "points.csv", rows, SCALARS)
    cyc = {"phase": (np.arange(N_BINS) + 0.5) / N_BINS}
    for r in res:
        cyc[f"{r['series']}_rpm{r['rpm']:g}_T{r['torque']:g}"] = fold(r["phase"], r["mu"])
    runner.write_csv(out / "mu_cycle.csv", cyc)
    fnd, tr = findings(rows, s["series"], s["speeds"], s["torques"], s["overrides"])
    summary = {
        "study": NAME, "source_studies": [SOURCE], "case": CASE, "settings": s,
        "points": [dict(row, key=_key(pt)) for row, pt in zip(rows, pts)],
        "csv": ["points.csv", "mu_cycle.csv"], "trends": tr, "findings": fnd,
        "statement": statement(fnd),
        "run": {"computed": log.get("computed", []), "cached": log.get("cached", []), "failed": log.get("failed", {})},
        "wall_time": time.perf_counter() - t_start,
    }
    runner.write_summary(out, summary)
    summary["figures"] = [str(f) for f in plot(out)]
    runner.write_summary(out, summary)
    return summary


# ----------------------------------------------------------------------------- plots
def plot(result_dir) -> list[Path]:
    import matplotlib.cm as cm
    out = Path(result_dir)
    S = runner.read_summary(out)
    st = S["settings"]
    speeds, torques, series = sorted(st["speeds"]), sorted(st["torques"]), st["series"]
    P = {(p["series"], p["rpm"], p["torque"]): p for p in S["points"]}
    figs = []

    def load(se, w, T):
        return runner.load_point(out, P[(se, float(w), float(T))]["key"])

    # mu_mix over a mesh cycle
    fig, axes = runner.figure(len(series), len(speeds), figsize=(4.2 * len(speeds), 3.3 * len(series)), squeeze=False)
    ph = (np.arange(N_BINS) + 0.5) / N_BINS
    for i, se in enumerate(series):
        for j, w in enumerate(speeds):
            ax = axes[i, j]
            for k, T in enumerate(torques):
                d = load(se, w, T)
                if d is None:
                    continue
                ax.plot(ph, fold(d["phase"], d["mu"]), color=cm.plasma(k / max(1, len(torques) - 1)), label=f"{T:g} N.m")
            ax.set_title(f"{se}: {w:g} rpm", fontsize=9)
            ax.set_xlabel("mesh phase (one tooth pitch of the pinion)")
            ax.set_ylabel("mu_mix (load-weighted)")
            ax.legend(fontsize=7)
    figs.append(runner.save_figure(fig, out / "mu_cycle.png"))

    # mean mu vs speed and vs load
    fig, axes = runner.figure(1, 2, figsize=(10, 3.8))
    for se, mk in zip(series, ("o-", "s--")):
        for k, T in enumerate(torques):
            axes[0].plot(speeds, [P[(se, float(w), float(T))]["mu_mean"] for w in speeds], mk,
                         color=cm.plasma(k / max(1, len(torques) - 1)), label=f"{se} {T:g} N.m", ms=4)
        for k, w in enumerate(speeds):
            axes[1].semilogx(torques, [P[(se, float(w), float(T))]["mu_mean"] for T in torques], mk,
                             color=cm.viridis(k / max(1, len(speeds) - 1)), label=f"{se} {w:g} rpm", ms=4)
    axes[0].set_xlabel("pinion speed [rpm]")
    axes[1].set_xlabel("drive torque [N.m]")
    for ax in axes:
        ax.set_ylabel("mean mu_mix")
        ax.set_yscale("log")
        ax.legend(fontsize=6, ncol=2)
    figs.append(runner.save_figure(fig, out / "mu_trends.png"))

    # dynamic response: mu_mix vs constant at the middle operating point of the first series
    w0, T0 = speeds[len(speeds) // 2], torques[len(torques) // 2]
    d = load(series[0], w0, T0)
    if d is not None:
        fig, axes = runner.figure(len(SIGNALS), 1, figsize=(9, 1.9 * len(SIGNALS)), sharex=True)
        t = (d["t"] - d["t"][0]) * 1e3
        units = {"delta": ("um", 1e6), "dte": ("um", 1e6)}
        for ax, sig in zip(axes, SIGNALS):
            u, f = units.get(sig, ("kN", 1e-3))
            ax.plot(t, d[f"c01_{sig}"] * f, lw=0.9, label=f"constant mu = {MU_CONST}")
            ax.plot(t, d[f"cavg_{sig}"] * f, lw=0.9, label=f"constant mu = {float(d['cavg_mu']):.4f} (mean mu_mix)")
            ax.plot(t, d[f"mixed_{sig}"] * f, lw=0.9, ls="--", label="mu_mix(t)")
            ax.set_ylabel(f"{sig} [{u}]", fontsize=8)
        axes[0].legend(fontsize=7)
        axes[0].set_title(f"{series[0]}: {w0:g} rpm, {T0:g} N.m", fontsize=9)
        axes[-1].set_xlabel("time in the measured window [ms]")
        figs.append(runner.save_figure(fig, out / "dynamics.png"))
    return figs
