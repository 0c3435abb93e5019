"""Tribo-dynamics of the high-speed heavy-load helical pair (seed 001): ``gearmesh study tribo-dynamics``.

The coupled iteration of ``tribo.py`` (dynamics with mu^(k)(t) -> contact load histories ->
transient EHL along the path of contact -> mu^(k+1)(t), until mu and F_mesh change by less than
``--tol``) on ``helical_hshl``:

* at the case's operating point (200 rad/s) and at the mesh-mode resonance (the speed where the
  mesh frequency meets the highest natural frequency of the linearised structure), each with its
  static-load reference (the same EHL along the contact loads of the static equilibrium at the
  same angles and kinematics): mu, film and mesh force under dynamic vs static load
  (``tribo.findings``);
* a short speed sweep around the resonance: the DTE and mesh-force amplitudes without friction
  (the uncoupled dynamics), with the table law (the fast path) and with the converged coupling;
  peak speed and height of each.

Outputs in ``--out``: summary.json (iterations, residuals and times per iteration, the findings of
every point, the sweep and its peaks, what is reproduced of the source study: ``findings``, one
{"seed", "finding", "model", "value", "reproduced", "why"} per finding and point or friction mode), sweep.csv, tribo_<point>.npz
(time histories), mu_film_<point>.png, sweep.png.  Every point is stored in ``points/`` as it
finishes (a rerun after Ctrl-C resumes).
"""
from __future__ import annotations

import math
import time
import warnings
from pathlib import Path

import numpy as np

from . import runner

NAME = "tribo-dynamics"
HELP = "coupled dynamics - transient EHL iteration on helical_hshl: mu and film under dynamic vs static load, " \
       "resonance with and without the coupling"
CASE = "helical_hshl"
SWEEP_FACTORS = (0.9, 0.94, 0.97, 1.0, 1.03, 1.06, 1.1)
QUICK_SWEEP_FACTORS = (0.95, 1.0, 1.05)


def add_arguments(parser) -> None:
    runner.add_common_arguments(parser, default_out="results/tribo-dynamics")
    parser.add_argument("--cycles", type=float, default=None,
                        help="mesh cycles of the iterated window at the two points (default 10; --quick 2)")
    parser.add_argument("--samples-per-cycle", type=int, default=None,
                        help="EHL time steps per mesh cycle (default 50; --quick 20)")
    parser.add_argument("--warmup-cycles", type=float, default=30.0,
                        help="mesh cycles integrated with the table law before the window (default 30)")
    parser.add_argument("--sweep-cycles", type=float, default=None,
                        help="mesh cycles of the window at each sweep speed (default 4; --quick 3)")
    parser.add_argument("--speeds", type=lambda s: [float(x) for x in s.split(",")], default=None,
                        help="comma-separated sweep speeds [rad/s] (default: 0.9 .. 1.1 x the resonance speed, "
                             "7 speeds; --quick 3)")
    parser.add_argument("--no-coupled-sweep", action="store_true",
                        help="sweep only without friction and with the table law (no coupled iteration per speed)")
    parser.add_argument("--tol", type=float, default=1e-3, help="convergence tolerance (default 1e-3)")
    parser.add_argument("--set", action="append", metavar="NAME=VALUE", default=[],
                        help="override a parameter of the case (repeatable)")


def _params(overrides):
    from ..parameters import resolve
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return resolve(CASE, overrides=overrides or None)


def resonance_speed(p) -> float:
    """Pinion speed [rad/s] where the mesh frequency z1 w / 2 pi meets the highest natural
    frequency of the linearised structure (the mesh mode of this pair)."""
    from ..model import build_model, modes
    m = build_model(dict(p, friction_model="none"))
    return 2.0 * math.pi * max(modes(m)["frequencies_hz"]) / m.geo.z1


def config(args) -> dict:
    from ..cli import _overrides
    q = bool(args.quick)
    ov = _overrides(args.set)
    p = _params(ov)
    w_res = resonance_speed(p)
    speeds = args.speeds or [round(f * w_res, 1) for f in (QUICK_SWEEP_FACTORS if q else SWEEP_FACTORS)]
    from ..parameters import ParameterError
    from ..tribo import CouplingSettings
    bad = [w for w in speeds if not (w > 0 and math.isfinite(w))]
    if bad:
        raise ParameterError(f"option --speeds: {bad[0]!r} is invalid: expected pinion speeds > 0 rad/s")
    for c in (args.cycles, args.sweep_cycles):
        if c is not None and not c > 0:
            raise ParameterError(f"option --cycles/--sweep-cycles = {c!r} is invalid: expected > 0 mesh cycles")
    CouplingSettings(cycles=args.cycles or 1.0, warmup_cycles=float(args.warmup_cycles),
                     samples_per_cycle=args.samples_per_cycle or 20, tol=float(args.tol)).check()
    return dict(case=CASE, overrides=ov, quick=q, w_operating=float(p["w_pinion_start"]),
                w_resonance=float(round(w_res, 1)), speeds=speeds,
                cycles=args.cycles or (2.0 if q else 10.0),
                samples_per_cycle=args.samples_per_cycle or (20 if q else 50),
                warmup_cycles=float(args.warmup_cycles),
                sweep_cycles=args.sweep_cycles or (3.0 if q else 4.0),
                coupled_sweep=not args.no_coupled_sweep, tol=float(args.tol))


def _settings(pt, cycles=None, spc=None):
    from ..tribo import CouplingSettings
    return CouplingSettings(cycles=cycles or pt["cycles"], warmup_cycles=pt["warmup_cycles"],
                            samples_per_cycle=spc or pt["samples_per_cycle"], tol=pt["tol"], max_iterations=12)


def map_point(pt: dict) -> dict:
    """One point: kind 'coupled' (iteration, static reference, findings, time histories) or
    'sweep' (the amplitudes at one speed without friction, with the table law, coupled)."""
    from .. import tribo
    p = _params(dict(pt["overrides"], w_pinion_start=pt["w"]))
    if pt["kind"] == "coupled":
        r = tribo.coupled_iteration(p, _settings(pt))
        t0 = time.perf_counter()
        sref = tribo.static_reference(r)
        f = tribo.findings(r, sref)
        d, e, s = r.dynamics, r.ehl, sref.ehl
        on_d = d.in_mesh & (d.F > 0)
        on_s = np.isfinite(s.mu) & (sref.F > 0)
        hmin = lambda h, on: np.nanmin(np.where(on, h, np.nan), axis=1)  # noqa: E731
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            arrays = dict(t=d.t - r.t0, mu_dyn=tribo._weighted_mean_t(e.mu, d.F, on_d),
                          mu_static=tribo._weighted_mean_t(s.mu, sref.F, on_s),
                          h_min_dyn=hmin(e.h_min, on_d), h_min_static=hmin(s.h_min, on_s),
                          F_mesh_dyn=d.F_mesh, F_mesh_static=sref.F.sum(axis=1), dte=d.out["dte"],
                          mu_contacts_dyn=np.where(on_d, e.mu, np.nan), mu_contacts_static=np.where(on_s, s.mu, np.nan),
                          h_contacts_dyn=np.where(on_d, e.h_min, np.nan),
                          h_contacts_static=np.where(on_s, s.h_min, np.nan))
        its = r.iterations
        return dict(kind="coupled", w=pt["w"], converged=r.converged, iterations=its, n_iterations=len(its),
                    findings=f, mesh_period=r.mesh_period, warmup_time=r.warmup_time, wall_time=r.wall_time,
                    static_reference_time=time.perf_counter() - t0,
                    time_per_iteration=float(np.mean([i["dynamics_time"] + i["ehl_time"] for i in its])),
                    energy_residual=r.dynamics.energy_residual(), **arrays)
    modes = ("none", "table", "coupled") if pt["coupled"] else ("none", "table")
    out = tribo.speed_sweep(p, [pt["w"]], modes=modes, settings=_settings(pt, cycles=pt["sweep_cycles"],
                                                                          spc=25))
    row = dict(kind="sweep", w=pt["w"])
    for m in modes:
        for k, v in out["response"][m][0].items():
            row[f"{m}_{k}"] = v
    return row


def _key(pt):
    tag = runner.safe_key(f"{pt['kind']}_{pt['w']:g}")
    import hashlib
    import json
    h = hashlib.sha1(json.dumps(pt, sort_keys=True, default=str).encode()).hexdigest()[:8]
    return f"{tag}_{h}"


def _statements(pts: dict, peaks: dict) -> dict:
    """What is reproduced of the source study, from the numbers."""
    st = {}
    for name, r in pts.items():
        f = r["findings"]
        d, s = f["dynamic"], f["static"]
        st[f"{name}_mu"] = (f"{name}: the dynamic mu (load-weighted over the contacts) fluctuates by "
                            f"{100 * d['mu_t_fluctuation']:.0f} % of its mean over the window (static load: "
                            f"{100 * s['mu_t_fluctuation']:.0f} %); its mean over the loaded contact samples is "
                            f"{100 * (f['mu_mean_ratio'] - 1):+.1f} % against static load, the load-weighted mean "
                            f"{100 * (f['mu_eff_ratio'] - 1):+.1f} %; mu_dynamic < mu_static at "
                            f"{100 * f['share_mu_lower']:.0f} % of the loaded contact samples")
        st[f"{name}_film"] = (f"{name}: h_min under dynamic load is down to {f['h_ratio_min']:.3f} x (and up to "
                              f"{f['h_ratio_max']:.3f} x) the static-load film at the same instant; its coefficient "
                              f"of variation {d['h_min_cv']:.3f} vs {s['h_min_cv']:.3f}; the thinnest film "
                              f"{1e6 * d['h_min_min']:.3f} vs {1e6 * s['h_min_min']:.3f} um")
    if peaks:
        a, b = peaks["none"]["dte_std"], peaks.get("coupled", peaks["table"])["dte_std"]
        fa, fb = peaks["none"]["F_std"], peaks.get("coupled", peaks["table"])["F_std"]
        lab = "coupled" if "coupled" in peaks else "table law"
        st["resonance"] = (f"resonance peak of the DTE (std) at {a['speed']:.1f} rad/s without friction, "
                           f"{b['speed']:.1f} rad/s {lab} ({100 * (b['speed'] / a['speed'] - 1):+.2f} %); height "
                           f"{100 * (b['value'] / a['value'] - 1):+.2f} %; mesh-force std peak "
                           f"{100 * (fb['value'] / fa['value'] - 1):+.2f} % at "
                           f"{100 * (fb['speed'] / fa['speed'] - 1):+.2f} % speed")
    return st


SOURCE = "Analysis of Friction Dynamic Characteristics of High-Speed and Heavy-Load Helical Gear Transmission"
MU_FLUCTUATION_MIN = 0.10  # "substantial fluctuations over a mesh cycle": (max - min)/mean of mu_t >= 10 %
MU_LOWER = 0.99  # "generally lower": the mean at least 1 % lower and lower at more than half of the samples
H_THINNER = 0.95  # "thinner at certain instants": h_min,dynamic / h_min,static below 0.95 at some sample
F_AROUND = 0.05  # "oscillates around the nominal static load": mean within 5 %, min below and max above it
PEAK_RISE_PCT = 1.0  # "resonance peaks more pronounced": the peak height rises by at least 1 % ...
PEAK_SHIFT_PCT = 0.2  # ... "at slightly shifted frequencies": and its speed moves by at least 0.2 %


def summary_findings(points: dict, peaks: dict, s: dict) -> list[dict]:
    """The source study's findings, each per point (operating point, resonance) or per friction
    mode of the sweep (table law, coupled): {"seed", "finding", "model", "value", "reproduced", "why"},
    built from ``tribo.findings`` of every point (``points[name]``, with its ``F_mesh_dyn`` history)
    and from the sweep peaks."""
    out = []
    base = {"case": CASE, "friction": "coupled iteration: dynamics - transient mixed EHL per contact",
            "cycles": s["cycles"], "samples_per_cycle": s["samples_per_cycle"], "tol": s["tol"]}
    if s["overrides"]:
        base["overrides"] = dict(s["overrides"])
    for name, r in points.items():
        f = r["findings"]
        d, st = f["dynamic"], f["static"]
        model = dict(base, point=name, w_pinion=r["w"], compared_with="static-load reference (same angles and "
                                                                      "kinematics, the static contact loads)")
        fl = d["mu_t_fluctuation"]
        rep = fl >= MU_FLUCTUATION_MIN
        out.append({
            "seed": "001", "finding": "under dynamic load mu fluctuates substantially over a mesh cycle",
            "model": model,
            "value": {"mu_t_fluctuation_dynamic": fl, "mu_t_fluctuation_static": st["mu_t_fluctuation"],
                      "mu_t_min": d["mu_t_min"], "mu_t_max": d["mu_t_max"],
                      "criterion": f"(max - min)/mean of the load-weighted mean mu over the window >= "
                                   f"{MU_FLUCTUATION_MIN:g}"},
            "reproduced": bool(rep),
            "why": ("the contacts unload and overload with the mesh-mode vibration"
                    if rep and fl > 2 * st["mu_t_fluctuation"] else
                    "mostly the fluctuation under static load too: the kinematics along the path and the changing "
                    "load sharing" if rep else "the load and the kinematics hardly change over the cycle")})
        lower = f["mu_mean_ratio"] <= MU_LOWER and f["share_mu_lower"] > 0.5
        out.append({
            "seed": "001", "finding": "the dynamic mu is generally lower than under static load", "model": model,
            "value": {"mu_mean_ratio": f["mu_mean_ratio"], "mu_eff_ratio": f["mu_eff_ratio"],
                      "share_mu_lower": f["share_mu_lower"],
                      "criterion": f"mean mu over the loaded contact samples at most {MU_LOWER:g} x the static "
                                   "one and mu_dynamic < mu_static at more than half of them"},
            "reproduced": bool(lower),
            "why": ("the dynamic load lowers mu at most samples" if lower else
                    "in this isothermal model mu rises with the line load (the pressure-viscosity rise of the Eyring "
                    "stress), so overloads raise mu where the load is; the source study's lower dynamic mu (film "
                    "damping, transient mixed regime) may need a thermal film" if f["mu_mean_ratio"] >= 1.0 else
                    "dynamic and static mu agree to "
                    f"{100 * abs(f['mu_mean_ratio'] - 1):.2f} %: the load varies too little to move mu")})
        thin = f["h_ratio_min"] < H_THINNER and d["h_min_cv"] > st["h_min_cv"]
        out.append({
            "seed": "001", "finding": "under dynamic load the film is more variable and thinner at certain instants",
            "model": model,
            "value": {"h_ratio_min": f["h_ratio_min"], "h_ratio_max": f["h_ratio_max"],
                      "h_min_cv_dynamic": d["h_min_cv"], "h_min_cv_static": st["h_min_cv"],
                      "h_min_min_ratio": f["h_min_min_ratio"],
                      "criterion": f"h_min dynamic/static at the same contact and instant below {H_THINNER:g} "
                                   "somewhere, and a larger coefficient of variation of h_min"},
            "reproduced": bool(thin),
            "why": ("the film follows the dynamic load (h ~ w^-0.13 and the squeeze of the transient EHL)" if thin else
                    f"the mesh force varies by {100 * (d['F_mesh_max'] / st['F_mesh_mean'] - 1):+.0f} / "
                    f"{100 * (d['F_mesh_min'] / st['F_mesh_mean'] - 1):+.0f} % of the static load here: the film "
                    "(h ~ w^-0.13) changes by a few % at most")})
        F_dyn = np.asarray(r["F_mesh_dyn"], float)  # the signed mesh force (back-flank contact counts < 0)
        ratio = float(F_dyn.mean()) / st["F_mesh_mean"]
        around = abs(ratio - 1) < F_AROUND and d["F_mesh_min"] < st["F_mesh_mean"] < d["F_mesh_max"]
        out.append({
            "seed": "001", "finding": "the dynamic load oscillates around the nominal static load", "model": model,
            "value": {"F_mesh_mean_over_static": ratio, "F_mesh_min_over_static": d["F_mesh_min"] / st["F_mesh_mean"],
                      "F_mesh_max_over_static": d["F_mesh_max"] / st["F_mesh_mean"], "F_static_N": st["F_mesh_mean"],
                      "criterion": f"mean dynamic mesh force within {100 * F_AROUND:g} % of the static one, its "
                                   "minimum below and its maximum above it"},
            "reproduced": bool(around),
            "why": ("the mesh carries the torque on average; the vibration adds the oscillation"
                    + (" (down to back-flank contact at the resonance)" if d["F_mesh_min"] < 0 else "")
                    if around else "the mean mesh force departs from the torque balance")})
    if peaks:
        mu_level = float(np.mean([r["findings"]["dynamic"]["mu_eff"] for r in points.values()])) if points else 0.0
        for mode in [m for m in ("table", "coupled") if m in peaks]:
            val = {}
            for k in ("dte_std", "F_std"):
                a, b = peaks["none"][k], peaks[mode][k]
                val[f"{k}_peak_speed_shift_pct"] = 100 * (b["speed"] / a["speed"] - 1)
                val[f"{k}_peak_height_change_pct"] = 100 * (b["value"] / a["value"] - 1)
                val[f"{k}_peak_speed_none"] = a["speed"]
                val[f"{k}_peak_speed_{mode}"] = b["speed"]
            val["criterion"] = (f"the DTE peak with friction at least {PEAK_RISE_PCT:g} % higher and at least "
                                f"{PEAK_SHIFT_PCT:g} % away in speed from the peak without friction")
            rep = (val["dte_std_peak_height_change_pct"] >= PEAK_RISE_PCT
                   and abs(val["dte_std_peak_speed_shift_pct"]) >= PEAK_SHIFT_PCT)
            out.append({
                "seed": "001", "finding": "coupling the friction makes the resonance peaks more pronounced and "
                                          "shifts them slightly",
                "model": dict(base, friction=("coupled iteration" if mode == "coupled" else
                                              "table law (steady EHL at the dynamic load)"),
                              sweep_speeds=list(s["speeds"]), sweep_cycles=s["sweep_cycles"],
                              compared_with="friction none (the uncoupled dynamics)"),
                "value": val, "reproduced": bool(rep),
                "why": ("the friction moves and raises the peak" if rep else
                        f"mu of about {mu_level:.3f} acts across the line of action: the peak moves by "
                        f"{val['dte_std_peak_speed_shift_pct']:+.2f} % in speed and changes by "
                        f"{val['dte_std_peak_height_change_pct']:+.2f} % in height"
                        + ("; the friction damps it slightly rather than sharpening it"
                           if val["dte_std_peak_height_change_pct"] < 0 else ""))})
    return out


def run(args) -> dict:
    from .. import tribo
    out = runner.out_dir(args, NAME)
    s = config(args)
    t_start = time.perf_counter()
    base = dict(overrides=s["overrides"], cycles=s["cycles"], samples_per_cycle=s["samples_per_cycle"],
                warmup_cycles=s["warmup_cycles"], tol=s["tol"], sweep_cycles=s["sweep_cycles"],
                coupled=s["coupled_sweep"])
    names = {"operating": s["w_operating"], "resonance": s["w_resonance"]}
    pts = [dict(base, kind="coupled", w=w) for w in names.values()]
    pts += [dict(base, kind="sweep", w=float(w)) for w in s["speeds"]]
    log: dict = {}
    res = runner.map_points(map_point, pts, args, key=_key, out=out, desc=NAME, log=log)
    coupled = {name: r for name, r in zip(names, res[:2])}
    sweep = res[2:]
    modes = ("none", "table", "coupled") if s["coupled_sweep"] else ("none", "table")
    rows = [{k: v for k, v in r.items() if not isinstance(v, np.ndarray)} for r in sweep]
    runner.write_csv(out / "sweep.csv", rows)
    peaks = {m: {k: tribo.peak(s["speeds"], [r[f"{m}_{k}"] for r in sweep]) for k in ("dte_std", "F_std")}
             for m in modes} if len(sweep) >= 3 else {}
    for name, r in coupled.items():
        np.savez_compressed(out / f"tribo_{name}.npz", **{k: v for k, v in r.items() if isinstance(v, np.ndarray)})
    points = {name: {k: v for k, v in r.items() if not isinstance(v, np.ndarray)} for name, r in coupled.items()}
    statements = _statements(points, peaks)
    fnd = summary_findings({name: dict(points[name], F_mesh_dyn=coupled[name]["F_mesh_dyn"]) for name in points},
                           peaks, s)
    summary = {
        "study": NAME,
        "source_studies": [SOURCE],
        "case": CASE, "settings": s, "points": points, "sweep": rows, "sweep_peaks": peaks,
        "findings": fnd,
        "coupled_sweep_iterations": [r.get("coupled_iterations") for r in sweep],
        "reproduced": statements,
        "statement": "; ".join(statements.values()),
        "run": {"computed": log.get("computed", []), "cached": log.get("cached", []), "failed": log.get("failed", {})},
        "wall_time": time.perf_counter() - t_start,
    }
    runner.write_summary(out, summary)
    plot(out)
    return summary


def plot(result_dir) -> list[Path]:
    out = Path(result_dir)
    summ = runner.read_summary(out)
    files = []
    for name in summ["points"]:
        f = out / f"tribo_{name}.npz"
        if not f.exists():
            continue
        d = np.load(f)
        fig, ax = runner.figure(3, 1, figsize=(9, 8), sharex=True)
        T = summ["points"][name]["mesh_period"]
        x = d["t"] / T
        ax[0].plot(x, d["F_mesh_dyn"] / 1e3, label="dynamic")
        ax[0].plot(x, d["F_mesh_static"] / 1e3, "--", label="static")
        ax[0].set_ylabel("mesh force [kN]")
        ax[1].plot(x, d["mu_dyn"], label="dynamic load, transient EHL")
        ax[1].plot(x, d["mu_static"], "--", label="static load")
        ax[1].set_ylabel("mu (load-weighted mean)")
        ax[2].plot(x, d["h_min_dyn"] * 1e6, label="dynamic")
        ax[2].plot(x, d["h_min_static"] * 1e6, "--", label="static")
        ax[2].set_ylabel("thinnest film h_min [um]")
        ax[2].set_xlabel("time [mesh cycles]")
        for a in ax:
            a.legend(fontsize=8)
            a.grid(alpha=0.3)
        ax[0].set_title(f"helical_hshl at {summ['points'][name]['w']:g} rad/s ({name})")
        files.append(runner.save_figure(fig, out / f"mu_film_{name}.png"))
    rows = summ.get("sweep") or []
    if rows:
        fig, ax = runner.figure(2, 1, figsize=(8, 6), sharex=True)
        w = [r["w"] for r in rows]
        for m, st in (("none", "o-"), ("table", "s--"), ("coupled", "^:")):
            if f"{m}_dte_std" in rows[0]:
                ax[0].plot(w, [r[f"{m}_dte_std"] * 1e6 for r in rows], st, label=m)
                ax[1].plot(w, [r[f"{m}_F_std"] / 1e3 for r in rows], st, label=m)
        ax[0].set_ylabel("DTE std [um]")
        ax[1].set_ylabel("mesh force std [kN]")
        ax[1].set_xlabel("pinion speed [rad/s]")
        for a in ax:
            a.legend(fontsize=8)
            a.grid(alpha=0.3)
        files.append(runner.save_figure(fig, out / "sweep.png"))
    return files
