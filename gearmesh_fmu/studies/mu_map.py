"""Seeds 000 and 002: friction coefficient along the path of contact, mean mu and mesh efficiency
against speed and torque, film parameter and lubrication regime (``gearmesh study mu-map``).

For each friction law (``xu``, ``mixed``), pinion speed and drive torque, a steady run of the
helical_stickslip pair (stick-slip off: kinetic friction) is measured over ``--cycles`` mesh
cycles after a discarded warm-up. Per point:

* mean mu: load-weighted over all contacts and output samples, sum(mu_c |F_c|) / sum(|F_c|);
* mesh efficiency: 1 - P_loss/P_in with P_loss = sum_c |f_c v_s,c| (kernel output) and
  P_in = tau_drive w_pinion, both averaged over the window; also from the work integrals
  (1 - dW_friction / dW_in);
* for ``mixed``: film parameter lambda (load-weighted mean, min, max over contacts in mesh) and
  the regime of each contact sample (friction.regime: boundary < 0.2 < mixed < 2 < full film);
* mu, lambda, F, v_s and s of the middle slice of every slot (half 0) along the path of contact.

Per point also the profile along the path (middle slices, in-mesh samples; ``path_metrics``):
min/max of mu along the path and where its minimum lies relative to the pitch point, the mean mu
in the approach (s < s_pitch) and in the recess, and the peak-to-peak of the mesh's load-weighted
mean mu over the window.

``summary.json -> findings``: each finding of the source studies, per friction law
(``xu``: the helical study's Xu fit; ``mixed``: the hypoid study's mixed-EHL law)::

    {"seed", "finding", "model": {case, friction_model, lubricant, drive}, "value", "reproduced", "why"}

Outputs in ``--out``: summary.json, map.csv (one row per point), points/*.json|npz,
mu_path.png, lambda_path.png, maps.png (mean mu and efficiency maps), trends.png.
"""
from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from . import runner
from ._steady import CASE, mesh_period, overrides_tag, steady_simulator
from ..friction import regime

NAME = "mu-map"
HELP = "mu along the path of contact, mean mu and efficiency maps, lambda and regime (helical pair)"

LAWS = ("xu", "mixed")
DEFAULT_SPEEDS = [100, 300, 1000, 3000, 5000]
DEFAULT_TORQUES = [50, 250, 500, 1000, 2000, 4000]
QUICK_SPEEDS = [300, 3000]
QUICK_TORQUES = [250, 2000]
REGIMES = ("boundary", "mixed", "full film")


def add_arguments(parser):
    parser.add_argument("--case", default=CASE, help="parameter set (default helical_stickslip)")
    parser.add_argument("--laws", nargs="+", default=list(LAWS), choices=["constant", "xu", "mixed"],
                        help="friction laws (default xu mixed)")
    parser.add_argument("--speeds", type=float, nargs="+", default=None, help="pinion speeds [rpm]")
    parser.add_argument("--torques", type=float, nargs="+", default=None, help="drive torques [N.m]")
    parser.add_argument("--cycles", type=float, default=None, help="measured mesh cycles (default 2, quick 1)")
    parser.add_argument("--warmup-cycles", type=float, default=None, help="discarded mesh cycles (default 2, quick 1)")
    parser.add_argument("--samples-per-cycle", type=int, default=None, help="output samples per mesh cycle (default 400, quick 200)")
    parser.add_argument("--drive", choices=["pi", "torque"], default="pi",
                        help="steady-run drive: 'pi' holds the speed (default), 'torque' constant drive torque "
                             "(the speed then drifts down by the friction loss)")
    parser.add_argument("--set", action="append", metavar="NAME=VALUE", default=None,
                        help="parameter override for all runs (repeatable), e.g. roughness=0.07e-6")
    runner.add_common_arguments(parser, default_out="results/mu-map")


def _regime_vec(lam):
    lam = np.asarray(lam, float)
    return np.where(lam < 0.2, 0, np.where(lam < 2.0, 1, 2))


def map_point(point: dict) -> dict:
    ov = dict(point["overrides"])
    ov["stick_slip"] = False
    ov["friction_model"] = point["law"]
    sim = steady_simulator(point["case"], point["rpm"], point["torque"], ov, drive=point.get("drive", "pi"))
    Tm = mesh_period(sim, point["rpm"])
    t_w = point["warmup_cycles"] * Tm
    t0 = time.perf_counter()
    sim.run(t_w, dt_output=t_w)  # warm-up, discarded
    n = int(round(point["samples_per_cycle"] * point["cycles"]))
    t_meas = point["cycles"] * Tm
    r = sim.run(t_w + t_meas, dt_output=t_meas / n, contacts=True)
    C = r.contacts
    F = np.abs(C[:, :, 0]); mu = C[:, :, 3]; lam = C[:, :, 6]
    f1 = C[:, :, 1]; vs = C[:, :, 2]
    act = F > 0
    mu_mean = float((mu * F).sum() / F.sum())
    P_in = r["tau_drive"] * r["w_pinion"]
    P_loss = r["P_loss"]
    eff = 1.0 - float(P_loss.mean() / P_in.mean())
    dWin = r["W_in"][-1] - r["W_in"][0]
    dWf = r["W_friction"][-1] - r["W_friction"][0]
    eff_W = 1.0 - float(dWf / dWin) if dWin > 0 else float("nan")
    res = {
        "law": point["law"], "rpm": point["rpm"], "torque": point["torque"],
        "mesh_period": Tm, "t_measured": t_meas, "step": sim.h,
        "mu_mean": mu_mean, "mu_max": float(mu[act].max()) if act.any() else 0.0,
        "mu_mean_row_avg": float(r["mu_mean"].mean()),
        "P_in_mean": float(P_in.mean()), "P_loss_mean": float(P_loss.mean()),
        "efficiency": eff, "efficiency_work": eff_W,
        "P_loss_check": float(np.abs(f1 * vs).sum(axis=1).mean()),
        "F_mesh_mean": float(r["F_mesh"].mean()),
        "w_pinion_mean": float(r["w_pinion"].mean()),
    }
    if point["law"] == "mixed" and act.any():
        la = lam[act]
        reg = _regime_vec(la)
        res.update(lambda_mean=float((lam * F).sum() / F.sum()), lambda_min=float(la.min()),
                   lambda_max=float(la.max()),
                   regime_fraction={REGIMES[i]: float(np.mean(reg == i)) for i in range(3)})
        res["regime"] = regime(res["lambda_mean"])
    # path-of-contact record: middle slice of every slot, half 0
    ci = np.asarray(sim.model.ci)
    N = int(sim.p["n_slices"])
    sel = np.where((ci[:, 0] == 0) & (ci[:, 2] == N // 2))[0]
    res.update(
        t=r["t"], P_loss=P_loss, tau_drive=r["tau_drive"], w_pinion=r["w_pinion"], w_gear=r["w_gear"],
        F_mesh=r["F_mesh"], mu_mean_row=r["mu_mean"], W_in=r["W_in"], W_friction=r["W_friction"],
        path_contacts=sel.astype(np.int32),
        path_F=C[:, sel, 0], path_f=C[:, sel, 1], path_vs=C[:, sel, 2], path_mu=C[:, sel, 3],
        path_s=C[:, sel, 4], path_lambda=C[:, sel, 6],
    )
    res["wall_time"] = time.perf_counter() - t0
    return res


SCALARS = ["law", "rpm", "torque", "mu_mean", "mu_max", "efficiency", "efficiency_work", "P_in_mean",
           "P_loss_mean", "F_mesh_mean", "w_pinion_mean", "lambda_mean", "lambda_min", "lambda_max", "regime",
           "frac_boundary", "frac_mixed", "frac_full_film", "t_measured", "mesh_period", "step"]
PATH_METRICS = ["mu_path_min", "mu_path_max", "mu_path_min_over_max", "s_mu_min_from_pitch_mm", "mu_approach_mean",
                "mu_recess_mean", "mu_approach_over_recess", "dmu_dvs_approach", "dmu_dvs_recess", "mu_mesh_p2p_pct"]


def path_metrics(r: dict, s_pitch: float) -> dict:
    """The profile of mu along the path of contact (in-mesh samples of the recorded middle slices):
    its min and max, the position of the minimum from the pitch point [mm], the mean mu in the
    approach (s < s_pitch) and in the recess (s > s_pitch), the slope of a straight-line fit of mu
    on |v_s| on each side [s/m], and the peak-to-peak of the mesh's load-weighted mean mu over the
    window in % of its mean."""
    F, s, mu = np.asarray(r["path_F"]), np.asarray(r["path_s"]), np.asarray(r["path_mu"])
    m = (F > 0) & np.isfinite(s)
    if not m.any():
        return {k: None for k in PATH_METRICS}
    sm, mm = s[m], mu[m]
    i = int(np.argmin(mm))
    ap, rc = mm[sm < s_pitch], mm[sm > s_pitch]
    va = np.abs(np.asarray(r["path_vs"])[m])

    def slope(k):
        return float(np.polyfit(va[k], mm[k], 1)[0]) if k.sum() >= 3 else None
    row = np.asarray(r["mu_mean_row"], float)
    a = float(ap.mean()) if ap.size else None
    b = float(rc.mean()) if rc.size else None
    return {"mu_path_min": float(mm.min()), "mu_path_max": float(mm.max()),
            "mu_path_min_over_max": float(mm.min() / mm.max()) if mm.max() > 0 else None,
            "s_mu_min_from_pitch_mm": float((sm[i] - s_pitch) * 1e3),
            "mu_approach_mean": a, "mu_recess_mean": b,
            "mu_approach_over_recess": a / b if a is not None and b else None,
            "dmu_dvs_approach": slope(sm < s_pitch), "dmu_dvs_recess": slope(sm > s_pitch),
            "mu_mesh_p2p_pct": 100.0 * float(np.ptp(row) / row.mean()) if row.mean() > 0 else None}


def _row(r: dict) -> dict:
    row = {k: r.get(k) for k in SCALARS}
    rf = r.get("regime_fraction") or {}
    row["frac_boundary"] = rf.get("boundary")
    row["frac_mixed"] = rf.get("mixed")
    row["frac_full_film"] = rf.get("full film")
    return row


def _key(p):
    return (f"{p['law']}_rpm{p['rpm']:g}_T{p['torque']:g}_c{p['cycles']:g}_w{p['warmup_cycles']:g}_"
            f"n{p['samples_per_cycle']}_{overrides_tag(p['overrides'])}_{p.get('drive', 'pi')}_{p['case']}")


def _rel_change(a, b):
    return (b - a) / a if a else None


def trends(rows: list[dict], laws, speeds, torques) -> dict:
    """Seed 002's statements tested on the map: mean mu falls with speed, rises slightly with load."""
    out = {}
    for law in laws:
        R = {(r["rpm"], r["torque"]): r for r in rows if r["law"] == law}
        sp, tq = sorted(speeds), sorted(torques)
        d_speed = {f"{T:g}": _rel_change(R[(sp[0], T)]["mu_mean"], R[(sp[-1], T)]["mu_mean"]) for T in tq}
        d_load = {f"{w:g}": _rel_change(R[(w, tq[0])]["mu_mean"], R[(w, tq[-1])]["mu_mean"]) for w in sp}
        e_speed = {f"{T:g}": R[(sp[-1], T)]["efficiency"] - R[(sp[0], T)]["efficiency"] for T in tq}
        vs = [v for v in d_speed.values() if v is not None]
        vl = [v for v in d_load.values() if v is not None]
        dec_speed = bool(vs) and all(v < 0 for v in vs)
        inc_load = bool(vl) and all(v > 0 for v in vl)
        st_speed = (f"{law}: mean mu {'decreases' if dec_speed else 'does not decrease at every torque'} from "
                    f"{sp[0]:g} to {sp[-1]:g} rpm (relative change "
                    f"{min(vs) * 100:+.1f}% ... {max(vs) * 100:+.1f}% over the torques)") if vs else f"{law}: -"
        st_load = (f"{law}: mean mu {'increases' if inc_load else 'does not increase at every speed'} from "
                   f"{tq[0]:g} to {tq[-1]:g} N.m (relative change "
                   f"{min(vl) * 100:+.1f}% ... {max(vl) * 100:+.1f}% over the speeds)") if vl else f"{law}: -"
        out[law] = {
            "mu_rel_change_lowest_to_highest_speed_at_torque": d_speed,
            "mu_rel_change_lowest_to_highest_torque_at_speed": d_load,
            "efficiency_change_lowest_to_highest_speed_at_torque": e_speed,
            "mu_decreases_with_speed": dec_speed, "mu_increases_with_load": inc_load,
            "statement_speed": st_speed, "statement_load": st_load,
        }
        if law == "mixed":
            lam = {f"{w:g}": R[(w, tq[len(tq) // 2])].get("lambda_mean") for w in sp}
            out[law]["lambda_mean_vs_speed_at_torque"] = {"torque": tq[len(tq) // 2], "lambda": lam}
            out[law]["regimes_seen"] = sorted({r.get("regime") for r in R.values() if r.get("regime")})
    return out


SEED_SPEEDS = (1000.0, 5000.0)  # the hypoid study's "e.g. 1000 to 5000 rpm"
SEED_TORQUES = (50.0, 2000.0)  # and "e.g. 50 to 2000 N.m"
PITCH_RATIO = 0.1  # "near zero at the pitch point": the profile's minimum below 10 % of its maximum ...
PITCH_DS_MM = 1.0  # ... and within 1 mm of the pitch point
# the hypoid study's statements, judged by the criteria of gearmesh study hypoid (one declaration):
# a fall of at least 10 % at every torque, a rise of 0-30 % at every speed, a phase-folded
# peak-to-peak below 20 % of the mean
from .hypoid import FALL_MIN as FALL_SIGNIFICANT, P2P_MAX_PCT as CYCLE_P2P_PCT, RISE_MAX as RISE_SLIGHT  # noqa: E402


def _ends(grid, seed_ends):
    """The seed's range when both ends are on the grid, else the grid's lowest and highest."""
    g = sorted(float(x) for x in grid)
    return (float(seed_ends[0]), float(seed_ends[1])) if all(float(e) in g for e in seed_ends) else (g[0], g[-1])


def _changes(R, law, a, b, across, along_speed):
    """Relative change of the mean mu from a to b (speeds if along_speed, else torques) at every
    value of ``across``."""
    out = {}
    for x in sorted(across):
        k0, k1 = ((law, a, x), (law, b, x)) if along_speed else ((law, x, a), (law, x, b))
        out[f"{x:g}"] = _rel_change(R[k0]["mu_mean"], R[k1]["mu_mean"])
    return out


def findings(rows: list[dict], s: dict, model_base: dict, s_pitch_mm: float) -> list[dict]:
    """The source studies' findings on mu along the path and mu against speed and load, for each
    friction law: {"seed", "finding", "model", "value", "reproduced", "why"} (module docstring).
    ``rows``: the map.csv rows with the path metrics."""
    R = {(r["law"], float(r["rpm"]), float(r["torque"])): r for r in rows}
    sp, tq = sorted(float(w) for w in s["speeds"]), sorted(float(T) for T in s["torques"])
    out = []
    for law in s["laws"]:
        model = dict(model_base, friction_model=law)
        L = [r for r in rows if r["law"] == law]

        def valid(k):
            return [r[k] for r in L if r.get(k) is not None]
        # helical study: mu near zero at the pitch point (V-shaped profile)
        rat, ds = valid("mu_path_min_over_max"), [abs(v) for v in valid("s_mu_min_from_pitch_mm")]
        rep = bool(rat) and max(rat) < PITCH_RATIO and max(ds) < PITCH_DS_MM
        worst = max(L, key=lambda r: r["mu_path_min_over_max"] or 0.0)
        out.append({
            "seed": "000", "finding": "mu is near zero at the pitch point and grows away from it along the path",
            "model": model,
            "value": {"min_over_max_largest": max(rat) if rat else None, "min_over_max_smallest": min(rat) if rat else None,
                      "min_from_pitch_mm_largest": max(ds) if ds else None, "n_points": len(rat),
                      "criterion": f"min/max of mu along the path < {PITCH_RATIO:g} and its minimum within "
                                   f"{PITCH_DS_MM:g} mm of the pitch point at every point"},
            "reproduced": bool(rep),
            "why": ("mu of the Xu fit grows with |SR|^1.04, so it vanishes with the sliding at the pitch point"
                    if rep else
                    f"the boundary share mu_bd (1 - f_lambda) lifts the minimum at the pitch point to "
                    f"{worst['mu_path_min']:.3g} ({100 * worst['mu_path_min_over_max']:.0f} % of the profile's "
                    f"maximum at {worst['rpm']:g} rpm, {worst['torque']:g} N.m, lambda {worst.get('lambda_mean') or 0:.2f})"
                    if law == "mixed" else "the minimum of the profile is not at the pitch point")})
        # helical study: higher in the approach than in the recess
        ar = valid("mu_approach_over_recess")
        rep = bool(ar) and min(ar) > 1.0
        out.append({
            "seed": "000", "finding": "mu is higher in the approach than in the recess (driving pinion)",
            "model": model,
            "value": {"approach_over_recess_smallest": min(ar) if ar else None,
                      "approach_over_recess_largest": max(ar) if ar else None, "s_pitch_mm": s_pitch_mm,
                      "criterion": "mean mu over the approach (s < s_pitch) / mean over the recess > 1 at every point"},
            "reproduced": bool(rep),
            "why": ("at the same distance from the pitch point the sliding speed is the same, but near the pinion "
                    "root the entrainment speed and the relative radius of curvature are smaller: a larger "
                    "slide-to-roll ratio and Hertzian pressure; the approach is also the longer part of the path "
                    f"({s_pitch_mm:.1f} mm of it)" if rep else
                    "in the mixed regime the boundary share, which does not depend on the sliding, evens the two "
                    "sides out" if law == "mixed" else "the recess side carries the larger mu")})
        # helical study: negative slope against the sliding velocity
        sl = valid("dmu_dvs_approach") + valid("dmu_dvs_recess")
        rep = bool(sl) and max(sl) < 0
        out.append({
            "seed": "000", "finding": "mu has a negative slope against the sliding velocity", "model": model,
            "value": {"dmu_dvs_largest": max(sl) if sl else None, "dmu_dvs_smallest": min(sl) if sl else None,
                      "share_negative": float(np.mean(np.array(sl) < 0)) if sl else None,
                      "criterion": "slope of a straight-line fit of mu on |v_s| < 0 in the approach and in the "
                                   "recess at every point [s/m]"},
            "reproduced": bool(rep),
            "why": "mu falls with the sliding speed" if rep else
                   ("the Xu fit rises with |SR| (exponent 1.04) until SR Ph lg(nu0) is about 0.5 (Ph in GPa, nu0 in "
                    "cP); on this pair's path |SR| <= 0.64 at Ph below 1 GPa, so mu grows with the sliding speed on both "
                    "sides of the pitch point" + ("; the boundary share follows the film (entrainment speed and load), "
                                                  "not the sliding" if law == "mixed" else ""))})
        # trends: the helical study (sign only) and the hypoid study (sizes)
        d_load = _changes(R, law, tq[0], tq[-1], sp, along_speed=False)
        d_speed = _changes(R, law, sp[0], sp[-1], tq, along_speed=True)
        vl = [v for v in d_load.values() if v is not None]
        vs = [v for v in d_speed.values() if v is not None]
        out.append({
            "seed": "000", "finding": "mu increases with the applied load", "model": model,
            "value": {"rel_change_smallest": min(vl) if vl else None, "rel_change_largest": max(vl) if vl else None,
                      "torques": [tq[0], tq[-1]], "rel_change_at_speed": d_load,
                      "criterion": "mean mu higher at the highest torque than at the lowest, at every speed"},
            "reproduced": bool(vl) and min(vl) > 0,
            "why": ("the Hertzian pressure grows with the load (Ph^1.03 in the Xu fit)" if law == "xu" else
                    "the Hertzian pressure grows with the load and the film parameter falls with it (more "
                    "boundary share)") if vl and min(vl) > 0 else "mean mu does not rise at every speed"})
        out.append({
            "seed": "000", "finding": "mu decreases with increasing rotational speed", "model": model,
            "value": {"rel_change_smallest": min(vs) if vs else None, "rel_change_largest": max(vs) if vs else None,
                      "speeds": [sp[0], sp[-1]], "rel_change_at_torque": d_speed,
                      "criterion": "mean mu lower at the highest speed than at the lowest, at every torque"},
            "reproduced": bool(vs) and max(vs) < 0,
            "why": ("the slide-to-roll ratio does not change with speed, the entrainment speed does "
                    "(Ve^-0.10 in the Xu fit)" if law == "xu" else
                    "the film parameter grows with the entrainment speed and moves the load from the asperities "
                    "(mu_bd = 0.15) to the film") if vs and max(vs) < 0 else "mean mu does not fall at every torque"})
        w0, w1 = _ends(sp, SEED_SPEEDS)
        T0, T1 = _ends(tq, SEED_TORQUES)
        d_speed2 = _changes(R, law, w0, w1, tq, along_speed=True)
        d_load2 = _changes(R, law, T0, T1, sp, along_speed=False)
        vs2 = [v for v in d_speed2.values() if v is not None]
        vl2 = [v for v in d_load2.values() if v is not None]
        rep = bool(vs2) and max(vs2) <= FALL_SIGNIFICANT
        out.append({
            "seed": "002", "finding": "mean mu falls significantly with speed (e.g. 1000 -> 5000 rpm)", "model": model,
            "value": {"rel_change_smallest": min(vs2) if vs2 else None, "rel_change_largest": max(vs2) if vs2 else None,
                      "speeds": [w0, w1], "rel_change_at_torque": d_speed2,
                      "criterion": f"a fall of at least {-100 * FALL_SIGNIFICANT:g} % at every torque"},
            "reproduced": bool(rep),
            "why": ("the hypoid study's mechanism: lambda and f_lambda grow with speed, the load moves to the "
                    "low-shear film" if rep and law == "mixed" else
                    f"the Xu fit's Ve^-0.10 alone: {w1 / w0:g} x the speed gives {(w1 / w0) ** -0.1 - 1:+.0%} "
                    "(the slide-to-roll ratio and the pressure do not change with speed)"
                    if rep else "the Xu fit depends on the entrainment speed only as Ve^-0.10: a fall of "
                    f"{-100 * max(vs2):.0f} % at most" if vs2 and law == "xu" else "no significant fall")})
        rep = bool(vl2) and all(0.0 < v <= RISE_SLIGHT for v in vl2)
        out.append({
            "seed": "002", "finding": "mean mu rises very slightly with load (e.g. 50 -> 2000 N.m)", "model": model,
            "value": {"rel_change_smallest": min(vl2) if vl2 else None, "rel_change_largest": max(vl2) if vl2 else None,
                      "torques": [T0, T1], "rel_change_at_speed": d_load2,
                      "criterion": f"a rise of 0-{100 * RISE_SLIGHT:g} % at every speed"},
            "reproduced": bool(rep),
            "why": ("a small rise at every speed" if rep else
                    f"the direction is reproduced but not the size (up to {100 * max(vl2):+.0f} %): the Xu fit grows "
                    "with the Hertzian pressure (~Ph^1.03, Ph ~ sqrt(load)) on this line contact"
                    + (", and lambda falls with load" if law == "mixed" else "")
                    if vl2 and min(vl2) > 0 else "mean mu does not rise at every speed")})
        p2p = valid("mu_mesh_p2p_pct")
        rep = bool(p2p) and max(p2p) < CYCLE_P2P_PCT
        out.append({
            "seed": "002", "finding": "mu varies very little within a mesh cycle", "model": model,
            "value": {"mesh_mu_p2p_pct_largest": max(p2p) if p2p else None,
                      "mesh_mu_p2p_pct_smallest": min(p2p) if p2p else None,
                      "criterion": f"peak-to-peak of the mesh's load-weighted mean mu over the window < "
                                   f"{CYCLE_P2P_PCT:g} % of its mean at every point"},
            "reproduced": bool(rep),
            "why": ("on this helical pair the contact lines cross the pitch point at every instant, so the mesh "
                    "average over all contacts stays nearly constant although each contact's mu goes through "
                    "zero (the hypoid study's reason is its kinematics: the sliding does not reverse)" if rep else
                    "each contact's mu goes through zero at the pitch point and the number of loaded slices "
                    "changes over the cycle, so the mesh average swings (the hypoid's sliding does not reverse)")})
        if law == "mixed":
            lam = {f"{T:g}": (R[(law, sp[-1], T)].get("lambda_mean") or 0.0) / R[(law, sp[0], T)]["lambda_mean"]
                   if R[(law, sp[0], T)].get("lambda_mean") else None for T in tq}
            vlam = [v for v in lam.values() if v is not None]
            regs = sorted({r["regime"] for r in L if r.get("regime")})
            rep = bool(vlam) and min(vlam) > 1.0
            out.append({
                "seed": "002", "finding": "speed raises the film parameter lambda and moves the load to the film",
                "model": model,
                "value": {"lambda_ratio_smallest": min(vlam) if vlam else None,
                          "lambda_ratio_largest": max(vlam) if vlam else None, "speeds": [sp[0], sp[-1]],
                          "lambda_ratio_at_torque": lam, "regimes_seen": regs,
                          "criterion": "load-weighted mean lambda at the highest speed / at the lowest > 1 at every torque"},
                "reproduced": bool(rep),
                "why": ("the film thickness grows with the entrainment speed (U^0.70); regimes seen: "
                        + ", ".join(regs)) if rep else "lambda does not grow with speed at every torque"})
    return out


def run(args) -> dict:
    out = runner.out_dir(args, NAME)
    q = args.quick
    from ..cli import _overrides
    s = {
        "case": args.case, "laws": list(args.laws),
        "speeds": args.speeds or (QUICK_SPEEDS if q else DEFAULT_SPEEDS),
        "torques": args.torques or (QUICK_TORQUES if q else DEFAULT_TORQUES),
        "cycles": args.cycles or (1.0 if q else 2.0),
        "warmup_cycles": args.warmup_cycles if args.warmup_cycles is not None else (1.0 if q else 2.0),
        "samples_per_cycle": args.samples_per_cycle or (200 if q else 400),
        "overrides": _overrides(args.set), "drive": args.drive, "quick": bool(q),
    }
    t_start = time.perf_counter()
    pts = [dict(case=s["case"], law=law, rpm=float(w), torque=float(T), cycles=s["cycles"],
                warmup_cycles=s["warmup_cycles"], samples_per_cycle=s["samples_per_cycle"],
                overrides=s["overrides"], drive=s["drive"])
           for law in s["laws"] for w in s["speeds"] for T in s["torques"]]
    log: dict = {}
    res = runner.map_points(map_point, pts, args, key=_key, out=out, desc="mu-map", log=log)
    from ..parameters import resolve
    from ..geometry import build_geometry
    import warnings
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        p = resolve(s["case"], overrides=s["overrides"] or None)
    s_pitch = float(build_geometry(p).s_pitch)
    rows = [dict(_row(r), **path_metrics(r, s_pitch)) for r in res]
    runner.write_csv(out / "map.csv", rows, SCALARS + PATH_METRICS)
    tr = trends(rows, s["laws"], s["speeds"], s["torques"])
    model = {"case": s["case"], "viscosity_Pa_s": p["viscosity"], "roughness_m": p["roughness"],
             "mu_boundary": p["mu_boundary"], "stick_slip": False,
             "drive": "speed_pi" if s["drive"] == "pi" else "constant torque"}
    if s["overrides"]:
        model["overrides"] = dict(s["overrides"])
    fnd = findings(rows, s, model, 1e3 * s_pitch)
    summary = {
        "study": NAME, "source_studies": ["Stick-slip dynamics of a helical gear pair with time-varying friction", "Effect of Time-Varying Friction on Hypoid Bevel Gear Dynamics"], "case": s["case"], "settings": s,
        "lubricant": {"viscosity_Pa_s": p["viscosity"], "roughness_m": p["roughness"],
                      "pv_coeff": p["pv_coeff"], "mu_boundary": p["mu_boundary"], "mu_cap": p["mu_cap"]},
        "points": [dict(row, key=_key(pt)) for row, pt in zip(rows, pts)],
        "csv": "map.csv", "s_pitch_m": s_pitch,
        "trends": tr, "findings": fnd,
        "statement": " ".join(tr[l]["statement_speed"] + "; " + tr[l]["statement_load"] + "." for l in tr),
        "run": {"computed": log.get("computed", []), "cached": log.get("cached", []),
                "failed": log.get("failed", {})},
        "wall_time": time.perf_counter() - t_start,
    }
    runner.write_summary(out, summary)
    summary["figures"] = [str(f) for f in plot(out)]
    runner.write_summary(out, summary)
    return summary


# ----------------------------------------------------------------------------- plots

def _path_profile(d: dict, g_alpha: float | None = None):
    """mu, lambda vs s for every in-mesh sample of the recorded middle slices (sorted by s)."""
    F, s, mu, lam = d["path_F"], d["path_s"], d["path_mu"], d["path_lambda"]
    m = (F > 0) & np.isfinite(s)
    order = np.argsort(s[m])
    return s[m][order], mu[m][order], lam[m][order]


def plot(result_dir) -> list[Path]:
    out = Path(result_dir)
    S = runner.read_summary(out)
    st = S["settings"]
    laws, speeds, torques = st["laws"], sorted(st["speeds"]), sorted(st["torques"])
    P = {(p["law"], p["rpm"], p["torque"]): p for p in S["points"]}
    figs = []
    import matplotlib.cm as cm

    def load(law, w, T):
        return runner.load_point(out, P[(law, float(w), float(T))]["key"])

    T_mid = torques[len(torques) // 2]
    w_mid = speeds[len(speeds) // 2]
    # mu along the path of contact
    fig, axes = runner.figure(2, len(laws), figsize=(5.5 * len(laws), 7), squeeze=False)
    for j, law in enumerate(laws):
        for i, w in enumerate(speeds):
            d = load(law, w, T_mid)
            if d is None:
                continue
            s_, mu_, _ = _path_profile(d)
            axes[0, j].plot(s_ * 1e3, mu_, ".", ms=2, color=cm.viridis(i / max(1, len(speeds) - 1)),
                            label=f"{w:g} rpm")
        axes[0, j].set_title(f"{law}: mu along the path, {T_mid:g} N.m", fontsize=9)
        for i, T in enumerate(torques):
            d = load(law, w_mid, T)
            if d is None:
                continue
            s_, mu_, _ = _path_profile(d)
            axes[1, j].plot(s_ * 1e3, mu_, ".", ms=2, color=cm.plasma(i / max(1, len(torques) - 1)),
                            label=f"{T:g} N.m")
        axes[1, j].set_title(f"{law}: mu along the path, {w_mid:g} rpm", fontsize=9)
        for ax in axes[:, j]:
            ax.set_xlabel("position on the path of contact s [mm] (middle slice)")
            ax.set_ylabel("mu")
            ax.legend(fontsize=7, markerscale=4)
    figs.append(runner.save_figure(fig, out / "mu_path.png"))

    # lambda along the path (mixed)
    if "mixed" in laws:
        fig, axes = runner.figure(1, 2, figsize=(11, 4))
        for i, w in enumerate(speeds):
            d = load("mixed", w, T_mid)
            if d is None:
                continue
            s_, _, lam_ = _path_profile(d)
            axes[0].semilogy(s_ * 1e3, lam_, ".", ms=2, color=cm.viridis(i / max(1, len(speeds) - 1)),
                             label=f"{w:g} rpm")
        for ax in axes:
            ax.axhspan(1e-3, 0.2, color="tab:red", alpha=0.08, lw=0)
            ax.axhspan(0.2, 2.0, color="tab:orange", alpha=0.08, lw=0)
            ax.axhspan(2.0, 1e3, color="tab:green", alpha=0.08, lw=0)
        axes[0].set_xlabel("s [mm] (middle slice)"); axes[0].set_ylabel("film parameter lambda")
        axes[0].set_title(f"mixed: lambda along the path, {T_mid:g} N.m (bands: boundary/mixed/full film)",
                          fontsize=8)
        axes[0].legend(fontsize=7, markerscale=4)
        for i, T in enumerate(torques):
            lam = [P[("mixed", float(w), float(T))].get("lambda_mean") for w in speeds]
            axes[1].loglog(speeds, lam, "o-", color=cm.plasma(i / max(1, len(torques) - 1)), label=f"{T:g} N.m")
        axes[1].set_xlabel("pinion speed [rpm]"); axes[1].set_ylabel("load-weighted mean lambda")
        axes[1].legend(fontsize=7)
        lo = min([v for v in [P[k].get("lambda_min") for k in P if k[0] == "mixed"] if v] + [0.01])
        hi = max([v for v in [P[k].get("lambda_max") for k in P if k[0] == "mixed"] if v] + [10])
        for ax in axes:
            ax.set_ylim(lo * 0.7, hi * 1.4)
        figs.append(runner.save_figure(fig, out / "lambda_path.png"))

    # maps
    fig, axes = runner.figure(2, len(laws), figsize=(5.5 * len(laws), 8), squeeze=False)
    for j, law in enumerate(laws):
        for i, (qty, lab) in enumerate((("mu_mean", "mean mu"), ("efficiency", "mesh efficiency"))):
            Z = np.array([[P[(law, float(w), float(T))][qty] for w in speeds] for T in torques], float)
            ax = axes[i, j]
            im = ax.pcolormesh(np.arange(len(speeds) + 1), np.arange(len(torques) + 1), Z, shading="flat",
                               cmap="viridis")
            for a in range(len(torques)):
                for b in range(len(speeds)):
                    txt = f"{Z[a, b]:.4f}" if qty == "mu_mean" else f"{Z[a, b] * 100:.2f}%"
                    if law == "mixed" and qty == "mu_mean":
                        rg = P[(law, float(speeds[b]), float(torques[a]))].get("regime") or ""
                        txt += "\n" + rg
                    ax.text(b + 0.5, a + 0.5, txt, ha="center", va="center", fontsize=6, color="w")
            ax.set_xticks(np.arange(len(speeds)) + 0.5, [f"{w:g}" for w in speeds])
            ax.set_yticks(np.arange(len(torques)) + 0.5, [f"{T:g}" for T in torques])
            ax.set_xlabel("pinion speed [rpm]"); ax.set_ylabel("drive torque [N.m]")
            ax.set_title(f"{law}: {lab}", fontsize=9)
            fig.colorbar(im, ax=ax)
    figs.append(runner.save_figure(fig, out / "maps.png"))

    # trends: mean mu vs speed and vs torque
    fig, axes = runner.figure(1, 2, figsize=(11, 4))
    for law, mk in zip(laws, ("o-", "s--", "^:")):
        for i, T in enumerate(torques):
            axes[0].semilogx(speeds, [P[(law, float(w), float(T))]["mu_mean"] for w in speeds], mk,
                             color=cm.plasma(i / max(1, len(torques) - 1)), label=f"{law} {T:g} N.m", ms=4)
        for i, w in enumerate(speeds):
            axes[1].semilogx(torques, [P[(law, float(w), float(T))]["mu_mean"] for T in torques], mk,
                             color=cm.viridis(i / max(1, len(speeds) - 1)), label=f"{law} {w:g} rpm", ms=4)
    axes[0].set_xlabel("pinion speed [rpm]"); axes[1].set_xlabel("drive torque [N.m]")
    for ax in axes:
        ax.set_ylabel("mean mu (load-weighted)")
        ax.legend(fontsize=6, ncol=2)
    figs.append(runner.save_figure(fig, out / "trends.png"))
    return figs
