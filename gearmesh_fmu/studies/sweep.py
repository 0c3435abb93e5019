"""Amplitude-frequency response of the marine herringbone pair (seed 003): ``gearmesh study sweep``.

The dimensionless dynamic transmission error Delta = delta / B (B = half the total backlash 2B)
is recorded at constant mean pinion speed over a grid of Omega = omega_mesh / omega_n, swept up
and then down; every point starts from the previous point's final state (``get_state`` /
``set_state``: deflections, velocities, contact modes and the drive's integrator carried over,
only the rigid-body speed is moved to the new set-point).  With and without friction that makes
four chains, run in parallel as points of :func:`runner.map_points`.

Conventions (docs/study_sweep.md):
* omega_n = sqrt(k_mean / m_n) with k_mean the mean *normal* mesh stiffness of model.py and
  m_n = m_e / cos^2(beta_b) the effective mass along the normal deflection (m_e the transverse
  equivalent mass 1/(r_b1^2/J1 + r_b2^2/J2)); equivalently sqrt(k_t / m_e) with the transverse
  stiffness k_t = k_mean cos^2(beta_b).  It is the frequency the mesh damping ratio refers to.
* omega_mesh = z1 w1 (the fourier stiffness and TE repeat once per base pitch of theta1), so the
  pinion speed at Omega is w1 = Omega omega_n / z1.  A speed-PI drive holds it (set-point
  constant), the load is a constant torque T_drive z2/z1 (``load_tau0``).
* delta(t) = (dte + y1 - y2) cos(beta_b) - e(tau), the normal deflection shared by all contacts of
  the fourier stiffness/TE model; half h adds h (z1 - z2) sin(beta_b).  The contact state of a
  point follows from the minimum over both halves and over every contact in mesh of the sampled
  deflections (6-DOF bodies: the tilts spread it along the contact lines, :func:`deflections`):
  no impact (delta_min >= 0), single-sided impact (-2B <= delta_min < 0: free flight, never the
  back flank), double-sided impact (delta_min < -2B).
* Jumps and hysteresis (:func:`hysteresis`, per friction setting, from the up and the down
  sweep): the response is multivalued where the two sweeps differ by more than
  ``DIFFER_FRACTION`` (5 %) of their largest Delta_pp; the up sweep must leave such an interval
  at its top, the down sweep at its bottom, each with a step larger than ``JUMP_FRACTION``
  (0.25) of that maximum towards the other sweep's branch. Jump frequency = midpoint of the
  step; band = Omega_jump,up - Omega_jump,down; a loop reaching the grid edge gives
  ">= Omega_max" / "<= Omega_min" and a band ">= value". A steep flank that both sweeps
  traverse alike is not a jump (``largest_step`` per chain still reports the steepest step).
"""
from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

import numpy as np

from . import runner

NAME = "sweep"
HELP = "marine herringbone pair: amplitude-frequency response (Delta_pp vs Omega), up/down sweeps with and without friction"

CASE = "herringbone_marine"
CASES = {8: CASE, 24: "herringbone_marine_24dof"}  # --dofs
FRICTION_ON = "xu"
PORTRAIT_OMEGAS = (1.0, 0.5, 1.0 / 3.0)
STATES = ("no_impact", "single_sided_impact", "double_sided_impact")
JUMP_FRACTION = 0.25
DIFFER_FRACTION = 0.05  # the two sweeps differ (multivalued response) by more than this x their maximum
# the fourier stiffness is shared equally by the contacts in mesh and the fourier TE is the same
# for every contact of a half, so the slice count only resolves the friction (sliding speed and
# moment arm along the contact lines): 5 slices per half keep the sweep fast (--set n_slices=N)
N_SLICES = 5
# the steep flank / jump region: the full grid adds points at FLANK_STEP there (the jump of the
# source study is at 0.89; with its damping reading, damping_convention 'xi', the band is
# 0.8325-0.8825 -- a 0.02 grid cannot resolve it)
FLANK = (0.80, 0.96)
FLANK_STEP = 0.005
# the seed-mirroring chains (--mirror): the source study's damping reading, over the flank region
MIRROR = {"damping_convention": "xi"}
MIRROR_QUICK_FLANK = (0.825, 0.895)


def add_arguments(parser) -> None:
    runner.add_common_arguments(parser, default_out="results/sweep")
    parser.add_argument("--omega-min", type=float, default=None, help="lowest Omega (0.3)")
    parser.add_argument("--omega-max", type=float, default=None, help="highest Omega (2.0; --quick 1.6)")
    parser.add_argument("--omega-step", type=float, default=None, help="grid step (0.02; --quick 0.05)")
    parser.add_argument("--flank-step", type=float, default=None,
                        help="extra grid step over Omega 0.80-0.96, the jump region (0.005; --quick and 0: none)")
    parser.add_argument("--mirror", action=argparse.BooleanOptionalAction, default=None,
                        help="also sweep the flank region with the source study's damping reading "
                             "(damping_convention xi), up and down, with and without friction (default: on; "
                             "--quick: off)")
    parser.add_argument("--transient-periods", type=int, default=None, help="mesh periods integrated before recording (100; --quick 40)")
    parser.add_argument("--record-periods", type=int, default=None, help="mesh periods recorded (50; --quick 20)")
    parser.add_argument("--samples-per-period", type=int, default=64, help="output samples per mesh period (64)")
    parser.add_argument("--friction", default=FRICTION_ON, help="friction law of the 'with friction' chains (xu)")
    parser.add_argument("--dofs", type=int, choices=(8, 24), default=8,
                        help="8: rigid halves on one pinion and one gear body (herringbone_marine); 24: the "
                             "halves as four 6-DOF bodies joined by intermediate shafts (herringbone_marine_24dof)")
    parser.add_argument("--set", action="append", metavar="NAME=VALUE", default=[],
                        help="override a parameter of the case for all chains (repeatable)")


def _overrides(pairs) -> dict:
    from ..cli import _overrides as parse
    return parse(pairs)


def omega_grid(lo: float, hi: float, step: float, extra=PORTRAIT_OMEGAS) -> np.ndarray:
    n = int(round((hi - lo) / step))
    g = lo + step * np.arange(n + 1)
    g = np.concatenate([g, [w for w in extra if lo - 1e-12 <= w <= hi + 1e-12]])
    g = np.unique(np.round(g, 10))
    return g


def config(args) -> dict:
    q = bool(args.quick)
    pick = lambda v, full, quick: v if v is not None else (quick if q else full)  # noqa: E731
    lo = pick(getattr(args, "omega_min", None), 0.3, 0.3)
    hi = pick(getattr(args, "omega_max", None), 2.0, 1.6)
    step = pick(getattr(args, "omega_step", None), 0.02, 0.05)
    fstep = pick(getattr(args, "flank_step", None), FLANK_STEP, 0.0)
    mirror = pick(getattr(args, "mirror", None), True, False)
    ov = dict(_overrides(getattr(args, "set", []) or []))
    case = CASES[int(getattr(args, "dofs", 8) or 8)]
    g = omega_grid(lo, hi, step)
    if fstep > 0:
        a, b = max(lo, FLANK[0]), min(hi, FLANK[1])
        if b > a:
            g = np.unique(np.round(np.concatenate([g, omega_grid(a, b, fstep, extra=())]), 10))
    ma, mb = MIRROR_QUICK_FLANK if q else FLANK
    mgrid = omega_grid(ma, mb, FLANK_STEP, extra=()).tolist() if mirror else []
    return {"case": case, "overrides": ov, "omegas": g.tolist(), "mirror_omegas": mgrid,
            "transient_periods": int(pick(getattr(args, "transient_periods", None), 100, 40)),
            "record_periods": int(pick(getattr(args, "record_periods", None), 50, 20)),
            "samples_per_period": int(getattr(args, "samples_per_period", 64) or 64),
            "friction": getattr(args, "friction", FRICTION_ON) or FRICTION_ON}


def chain_params(cfg: dict, friction: str, omega0: float, extra: dict | None = None) -> dict:
    """Resolved parameters of a chain: the case, the study's drive/load set-up, the user's overrides
    (and ``extra``: the seed-mirroring option of a mirror chain)."""
    from ..parameters import resolve
    base = resolve(cfg["case"], overrides=cfg["overrides"])
    ov = {"drive_mode": "speed_pi", "t_ramp_start": 0.0, "t_ramp_end": 0.0,
          "load_tau0": base["T_drive"] * base["z_gear"] / base["z_pinion"], "load_c1": 0.0, "load_c2": 0.0,
          "load_ramp_time": 0.0, "n_slices": N_SLICES}
    ov.update(cfg["overrides"])
    ov.update(extra or {})
    ov["friction_model"] = friction
    p = resolve(cfg["case"], overrides=ov)
    return p


def omega_n(model) -> float:
    """omega_n = sqrt(k_mean / m_n), m_n = m_e / cos^2(beta_b) (normal convention throughout)."""
    cb = math.cos(model.geo.beta_b)
    return math.sqrt(model.k_mean * cb * cb / model.m_e)


def mesh_mode_omega(model) -> float:
    """Omega of the linearised 8-DOF mode with the largest mesh-deflection participation."""
    from scipy.linalg import eigh
    from ..model import linear_matrices, mean_mesh_vector
    M, Kmat = linear_matrices(model)
    w2, V = eigh(Kmat, M)
    a = mean_mesh_vector(model)  # mean normal deflection per unit of each DOF
    best, wbest = -1.0, float("nan")
    for i in range(len(w2)):
        if w2[i] <= 1e-6 * w2.max():
            continue
        v = V[:, i]
        part = (a @ v) ** 2 / (v @ M @ v)
        if part > best:
            best, wbest = part, math.sqrt(w2[i])
    return wbest / omega_n(model)


def _set_rp(model, name, value) -> None:
    from .. import kernel as K
    model.rp[K.RP_NAMES.index(name)] = value


def te_of_tau(p: dict, tau: np.ndarray) -> np.ndarray:
    """The fourier/sine transmission error e(tau) of excitation.py (te_model none -> 0)."""
    if p["te_model"] == "none":
        return np.zeros_like(tau)
    if p["te_model"] not in ("sine", "fourier"):
        raise ValueError("the sweep study needs te_model none, sine or fourier (a function of the mesh phase)")
    e = p["te_amplitude"] * np.sin(2 * np.pi * tau + p["te_phase"])
    if p["te_model"] == "fourier":
        e = e + p["te_e2"] * np.sin(4 * np.pi * tau + p["te_phi2"]) + p["te_e3"] * np.sin(6 * np.pi * tau + p["te_phi3"])
    return e


def deflections(res, model) -> dict:
    """Normal mesh deflection (mean and per half) from a run's outputs (see module docstring).

    Per half: delta_h = h_h . phi - e at the middle of the path of contact and of the face (the
    half's mesh vector on the deviations phi = q - ratio theta_ref of every DOF; with 4-DOF
    bodies the same for every slice).  With 6-DOF bodies (tilts) the deflection varies along the
    contact lines, delta_c = (H0 + s H1 + b H2) . phi - e (s along the line of action, b the
    face coordinate of the slice, as in the kernel): ``contact_min`` is its minimum over the
    contacts in mesh at each sample (equal to the half minimum for 4-DOF bodies, H1 = H2 = 0)."""
    from .. import kernel as K
    from ..model import contact_positions
    p = model.params
    g = model.geo
    tau = g.r_b1 * res["phi_pinion"] / g.p_bt + p["mesh_phase"]
    e = te_of_tau(p, tau)
    th = res["phi_pinion"]
    phi = np.stack([res[f"q_{d}"] - model.ratio[j] * th for j, d in enumerate(model.dof_names)], axis=1)
    s_mid = 0.5 * g.g_alpha
    halves = []
    for gi in range(model.ginfo.shape[0]):
        h = model.gtab[gi, K.GV_H0] + s_mid * model.gtab[gi, K.GV_H1]
        halves.append(phi @ h - e)
    halves = np.array(halves)
    # every contact: its group's projections, its position s along the line of action (0 at
    # entry, g_alpha at exit) and face coordinate b; only contacts in mesh count
    off = model.ginfo[model.ci[:, K.CI_GROUP], K.GI_OFF]
    Hc = model.gtab[off]  # (contacts, NVEC, n): parallel pairs, one table row per group
    P0 = phi @ Hc[:, K.GV_H0].T
    P1 = phi @ Hc[:, K.GV_H1].T
    P2 = phi @ Hc[:, K.GV_H2].T
    sc, _ = contact_positions(model, res["phi_pinion"])
    act = (sc >= 0.0) & (sc <= g.g_alpha)
    dc = P0 + sc * P1 + model.cs[None, :, K.CS_B] * P2 - e[:, None]
    any_act = act.any(axis=1)
    contact_min = np.where(any_act, np.where(act, dc, np.inf).min(axis=1), halves.min(axis=0))
    contact_max = np.where(any_act, np.where(act, dc, -np.inf).max(axis=1), halves.max(axis=0))
    return {"tau": tau, "delta": halves.mean(axis=0), "halves": halves, "contact_min": contact_min,
            "contact_spread": contact_max - contact_min}


def classify(delta_min: float, backlash_2B: float) -> str:
    if delta_min >= 0.0:
        return "no_impact"
    if delta_min >= -backlash_2B:
        return "single_sided_impact"
    return "double_sided_impact"


def poincare(tau: np.ndarray, x: np.ndarray, v: np.ndarray):
    """Samples of (x, v) once per mesh period: linear interpolation at the integer crossings of tau."""
    k = np.floor(tau)
    idx = np.nonzero(np.diff(k) > 0)[0]
    if idx.size == 0:
        return np.zeros(0), np.zeros(0)
    tgt = k[idx + 1]
    fr = (tgt - tau[idx]) / (tau[idx + 1] - tau[idx])
    return x[idx] + fr * (x[idx + 1] - x[idx]), v[idx] + fr * (v[idx + 1] - v[idx])


def run_chain(point: dict, cfg: dict) -> dict:
    """One sequential sweep (module-level: runs in a worker)."""
    from ..simulation import Simulator
    omegas = list(point["omegas"])
    p = chain_params(cfg, point["friction"], omegas[0], point.get("extra"))
    sim = Simulator(p)
    model = sim.model
    wn = omega_n(model)
    z1 = int(p["z_pinion"])
    B2 = float(p["backlash"])
    B = B2 / 2.0 if B2 > 0 else float("nan")
    scale = B if B2 > 0 else 1e-6  # Delta = delta / B (delta in um when there is no backlash)
    w_first = omegas[0] * wn / z1
    p_start = dict(p)
    _set_rp(model, "w_start", w_first)
    _set_rp(model, "w_end", w_first)
    sim.p["w_pinion_start"] = w_first
    sim.initialize(0.0, 0.0)
    rows, keep = [], {}
    t_wall = time.perf_counter()
    for om in omegas:
        w1 = om * wn / z1
        T = 2 * math.pi / (z1 * w1)
        sim.set_rigid_speed(w1)  # rigid-body speed change, deflection rates kept
        _set_rp(model, "w_start", w1)
        _set_rp(model, "w_end", w1)
        sim.advance(sim.t + cfg["transient_periods"] * T)
        n_s = cfg["samples_per_period"]
        res = sim.run(t_end=sim.t + cfg["record_periods"] * T, dt_output=T / n_s)
        df = deflections(res, model)
        D = df["delta"] / scale
        # contact state from the lowest deflection of any contact in mesh (tilts spread it along
        # the contact lines of 6-DOF bodies; 4-DOF bodies: the half's value)
        dmin = float(min(df["halves"].min(), df["contact_min"].min()))
        row = {"omega": om, "w_pinion": w1, "f_mesh_Hz": z1 * w1 / (2 * math.pi),
               "Delta_pp": float(D.max() - D.min()), "Delta_mean": float(D.mean()),
               "Delta_min": float(D.min()), "Delta_max": float(D.max()),
               "delta_min_m": dmin, "delta_min_mean_m": float(df["delta"].min()),
               "state": classify(dmin, B2),
               "contact_spread_max_m": float(df["contact_spread"].max()),
               "free_flight_fraction": float(np.mean(df["halves"].min(axis=0) < 0.0)),
               "zero_force_fraction": float(np.mean(res["F_mesh"] == 0.0)),
               "F_mesh_min": float(res["F_mesh"].min()), "F_mesh_max": float(res["F_mesh"].max()),
               "mu_mean": float(np.mean(res["mu_mean"])), "w_pinion_mean": float(np.mean(res["w_pinion"]))}
        rows.append(row)
        for target in PORTRAIT_OMEGAS:
            if abs(om - target) < 1e-9:
                t = res["t"]
                tbar = wn * (t - t[0])
                v = np.gradient(D, tbar)  # dDelta / d(omega_n t)
                px, pv = poincare(df["tau"], D, v)
                tag = f"{target:.4f}"
                keep[f"portrait_{tag}_tbar"] = tbar
                keep[f"portrait_{tag}_Delta"] = D
                keep[f"portrait_{tag}_dDelta"] = v
                keep[f"poincare_{tag}_Delta"] = px
                keep[f"poincare_{tag}_dDelta"] = pv
    out = {k: np.array([r[k] for r in rows]) for k in rows[0] if k != "state"}
    out["state"] = [r["state"] for r in rows]
    out.update(keep)
    out["omega_n"] = wn
    out["omega_mesh_mode"] = mesh_mode_omega(model)
    out["wall_time"] = time.perf_counter() - t_wall
    out["B"] = B
    out["delta_scale"] = scale
    del p_start
    return out


def _finite_pairs(omega, A):
    omega = np.asarray(omega, float)
    A = np.asarray(A, float)
    ok = np.isfinite(omega) & np.isfinite(A)
    return omega[ok], A[ok], int((~ok).sum())


def detect_jump(omega: np.ndarray, A: np.ndarray, fraction: float = JUMP_FRACTION, direction: str | None = None):
    """Largest step between consecutive points of one sweep (in sweep order) if it exceeds
    fraction * max|A|; with ``direction`` ('up': A rises, 'down': A falls, in sweep order) only
    steps of that sign count. Points with NaN are skipped (a step may then span them:
    ``spans_missing``). One sweep alone cannot tell a jump from a steep single-valued flank:
    :func:`hysteresis` decides that from both sweeps.

    Returns dict(omega=midpoint, from_omega, to_omega, size, direction, spans_missing) or None."""
    omega = np.asarray(omega, float)
    A = np.asarray(A, float)
    idx = np.nonzero(np.isfinite(omega) & np.isfinite(A))[0]
    if idx.size < 2:
        return None
    Af = A[idx]
    d = np.diff(Af)
    if direction == "up":
        cand = np.where(d > 0, d, 0.0)
    elif direction == "down":
        cand = np.where(d < 0, -d, 0.0)
    elif direction is None:
        cand = np.abs(d)
    else:
        raise ValueError(f"direction = {direction!r}: expected 'up', 'down' or None")
    i = int(np.argmax(cand))
    if not cand[i] > fraction * np.max(np.abs(Af)):
        return None
    a, b = idx[i], idx[i + 1]
    return {"omega": 0.5 * (omega[a] + omega[b]), "from_omega": float(omega[a]), "to_omega": float(omega[b]),
            "size": float(d[i]), "direction": "up" if d[i] > 0 else "down", "spans_missing": bool(b - a > 1)}


def _fmt(x: float) -> str:
    return f"{x:.4g}"


def hysteresis(omega_up, A_up, omega_down, A_down, fraction: float = JUMP_FRACTION,
               differ: float = DIFFER_FRACTION) -> dict:
    """Jumps and hysteresis band from an up sweep and a down sweep over the same Omega grid.

    The response is multivalued at the grid points where both sweeps have a value and differ by
    more than ``differ`` x the larger of their maxima. Each run of consecutive such points
    [Omega_a, Omega_b] is a hysteresis loop: the up sweep must leave it at the top with a jump (a
    step of more than ``fraction`` x that maximum from Omega_b to the next point, towards the down
    sweep's branch) and the down sweep at the bottom (from Omega_a to the point below, towards the
    up sweep's branch); a jump is the midpoint of its step, the band their distance. A loop
    reaching the top (bottom) of the grid has its up (down) jump beyond the grid: reported as
    ">= Omega_max" ("<= Omega_min") and the band as ">= value". Without any multivalued point
    there is no jump, however steep the curve: both sweeps are the same single-valued curve (any
    band is narrower than the grid step there). Points with NaN in either sweep are left out.
    The loop with the largest difference between the sweeps is the primary one (its values are
    the top-level fields).
    """
    ou, au, nu = _finite_pairs(omega_up, A_up)
    od, ad, nd = _finite_pairs(omega_down, A_down)
    du = {round(float(o), 9): float(v) for o, v in zip(ou, au)}
    dd = {round(float(o), 9): float(v) for o, v in zip(od, ad)}
    g = np.array(sorted(set(du) & set(dd)))
    res = {"hysteresis": False, "jump_up_sweep_omega": None, "jump_up_sweep_text": None,
           "jump_down_sweep_omega": None, "jump_down_sweep_text": None, "band": None, "band_text": None,
           "band_interval": None, "band_is_lower_bound": False, "multivalued_interval": None, "type": None,
           "loops": [], "missing_points": {"up": nu, "down": nd}, "differ_fraction": differ,
           "jump_fraction": fraction}
    if g.size < 2:
        res["band_text"] = "undetermined (fewer than 2 points with values in both sweeps)"
        return res
    Au = np.array([du[o] for o in g])
    Ad = np.array([dd[o] for o in g])
    scale = max(np.max(np.abs(Au)), np.max(np.abs(Ad)))
    diff = Au - Ad
    multi = np.abs(diff) > differ * scale
    h = float(np.max(np.diff(g)))
    if not multi.any():
        res["band_text"] = (f"none: the sweeps agree within {differ:g} of the maximum at every point, so the "
                            f"response is single-valued on this grid (a band, if any, is narrower than the "
                            f"grid step {_fmt(h)})")
        return res
    m = np.concatenate([[False], multi, [False]]).astype(int)
    starts = np.nonzero(np.diff(m) == 1)[0]
    ends = np.nonzero(np.diff(m) == -1)[0] - 1
    thr = fraction * scale
    loops = []
    for a, b in zip(starts, ends):
        sgn = float(np.sign(np.mean(diff[a:b + 1])))  # < 0: the up sweep is on the lower branch
        loop = {"multivalued_interval": [float(g[a]), float(g[b])], "n_points": int(b - a + 1),
                "max_difference": float(np.max(np.abs(diff[a:b + 1]))),
                "type": ("up sweep on the lower branch (softening-type: jumps up on the way up, down on the "
                         "way down)") if sgn < 0 else
                        ("up sweep on the upper branch (hardening-type: jumps down on the way up, up on the "
                         "way down)"),
                "up": None, "down": None, "up_text": None, "down_text": None, "notes": []}
        # the up sweep leaves the loop at its top
        if b == g.size - 1:
            loop["up"], loop["up_text"], loop["up_beyond_grid"] = float(g[b]), f">= {_fmt(g[b])}", True
        else:
            step = Au[b + 1] - Au[b]
            if abs(step) > thr and np.sign(step) == -sgn:
                loop["up"], loop["up_text"] = 0.5 * (g[b] + g[b + 1]), _fmt(0.5 * (g[b] + g[b + 1]))
                loop["up_step"] = {"from_omega": float(g[b]), "to_omega": float(g[b + 1]), "size": float(step)}
            else:
                loop["notes"].append(f"the up sweep leaves the multivalued interval at {_fmt(g[b])} without a jump "
                                     f"(step {step:.3g}, needs {'+' if sgn < 0 else '-'}{thr:.3g})")
        # the down sweep leaves the loop at its bottom (step in sweep order: to the lower Omega)
        if a == 0:
            loop["down"], loop["down_text"], loop["down_beyond_grid"] = float(g[a]), f"<= {_fmt(g[a])}", True
        else:
            step = Ad[a - 1] - Ad[a]
            if abs(step) > thr and np.sign(step) == sgn:
                loop["down"], loop["down_text"] = 0.5 * (g[a - 1] + g[a]), _fmt(0.5 * (g[a - 1] + g[a]))
                loop["down_step"] = {"from_omega": float(g[a]), "to_omega": float(g[a - 1]), "size": float(step)}
            else:
                loop["notes"].append(f"the down sweep leaves the multivalued interval at {_fmt(g[a])} without a "
                                     f"jump (step {step:.3g}, needs {'-' if sgn < 0 else '+'}{thr:.3g})")
        if loop["up"] is not None and loop["down"] is not None:
            bound = bool(loop.get("up_beyond_grid") or loop.get("down_beyond_grid"))
            band = loop["up"] - loop["down"]
            loop.update(band=band, band_is_lower_bound=bound, band_interval=[loop["down"], loop["up"]],
                        band_text=(">= " if bound else "") + _fmt(band))
        else:
            loop.update(band=None, band_is_lower_bound=False, band_interval=None,
                        band_text=f"multivalued over {_fmt(g[a])}..{_fmt(g[b])} but not bounded by jumps")
        loops.append(loop)
    prim = max(loops, key=lambda lp: lp["max_difference"])
    res.update(hysteresis=True, jump_up_sweep_omega=prim["up"], jump_up_sweep_text=prim["up_text"],
               jump_down_sweep_omega=prim["down"], jump_down_sweep_text=prim["down_text"], band=prim["band"],
               band_text=prim["band_text"], band_interval=prim["band_interval"],
               band_is_lower_bound=prim["band_is_lower_bound"], multivalued_interval=prim["multivalued_interval"],
               type=prim["type"], loops=loops)
    return res


def run(args) -> dict:
    import hashlib

    from ..model import build_model
    out = runner.out_dir(args, NAME)
    cfg = config(args)
    om = cfg["omegas"]
    chains = []
    for fr in ("none", cfg["friction"]):
        chains.append({"friction": fr, "direction": "up", "omegas": om})
        chains.append({"friction": fr, "direction": "down", "omegas": om[::-1]})
    mom = cfg.get("mirror_omegas") or []
    if mom:
        for fr in ("none", cfg["friction"]):
            for d, oo in (("up", mom), ("down", mom[::-1])):
                chains.append({"friction": fr, "direction": d, "omegas": oo, "extra": dict(MIRROR), "mirror": True})
    tag = hashlib.sha1(repr((cfg["case"], sorted(cfg["overrides"].items()), om, cfg["transient_periods"], cfg["record_periods"],
                             cfg["samples_per_period"], mom)).encode()).hexdigest()[:10]
    log: dict = {}
    t0 = time.perf_counter()
    results = runner.map_points(run_chain, chains, args, key=lambda c: f"{_chain_name(c)}_{tag}",
                                fn_args=(cfg,), out=out, desc=NAME, log=log)
    wall = time.perf_counter() - t0
    p = chain_params(cfg, "none", om[0])
    rows = []
    chain_summ = {}
    arrays = {}
    for c, r in zip(chains, results):
        name = _chain_name(c)
        n = len(r["omega"])
        for i in range(n):
            rows.append({"chain": name, "model": "seed003" if c.get("mirror") else "ours",
                         "friction": c["friction"], "direction": c["direction"], "order": i,
                         **{k: (r[k][i] if k != "state" else r["state"][i]) for k in
                            ("omega", "f_mesh_Hz", "Delta_pp", "Delta_mean", "Delta_min", "Delta_max",
                             "delta_min_m", "contact_spread_max_m", "state", "free_flight_fraction", "zero_force_fraction",
                             "F_mesh_min", "F_mesh_max", "mu_mean", "w_pinion_mean")}})
        states = list(r["state"])
        ipk = int(np.nanargmax(r["Delta_pp"]))
        chain_summ[name] = {
            "jump": None, "largest_step": detect_jump(r["omega"], r["Delta_pp"]),
            "peak_omega": float(r["omega"][ipk]), "peak_Delta_pp": float(r["Delta_pp"][ipk]),
            "state_counts": {s: states.count(s) for s in STATES},
            "state_intervals": _intervals(np.asarray(r["omega"]), states),
            "wall_time_s": float(r["wall_time"]),
        }
        for k, v in r.items():
            if k.startswith(("portrait_", "poincare_")):
                arrays[f"{name}__{k}"] = np.asarray(v)
    runner.write_csv(out / "sweep.csv", rows)
    np.savez_compressed(out / "portraits.npz", **arrays)
    hyst, hyst_mirror = {}, {}
    for fr in ("none", cfg["friction"]):
        for mir, dest in ((False, hyst), (True, hyst_mirror)):
            sel = [i for i, c in enumerate(chains) if c["friction"] == fr and bool(c.get("mirror")) == mir]
            if not sel:
                continue
            ru = results[[i for i in sel if chains[i]["direction"] == "up"][0]]
            rd = results[[i for i in sel if chains[i]["direction"] == "down"][0]]
            dest[fr] = hysteresis(ru["omega"], ru["Delta_pp"], rd["omega"], rd["Delta_pp"])
        for d, key in (("up", "jump_up_sweep"), ("down", "jump_down_sweep")):
            if hyst[fr][f"{key}_omega"] is not None:
                chain_summ[f"{fr}_{d}"]["jump"] = {"omega": hyst[fr][f"{key}_omega"], "text": hyst[fr][f"{key}_text"]}
    r0 = results[0]
    chains_main = [(c, r) for c, r in zip(chains, results) if not c.get("mirror")]
    at = {}
    for target in PORTRAIT_OMEGAS:
        at[f"{target:.4f}"] = {}
        for c, r in chains_main:
            i = int(np.argmin(np.abs(np.asarray(r["omega"]) - target)))
            if abs(r["omega"][i] - target) < 1e-9:
                name = f"{c['friction']}_{c['direction']}"
                at[f"{target:.4f}"][name] = {"Delta_pp": float(r["Delta_pp"][i]), "state": r["state"][i],
                                             "n_poincare": int(np.asarray(r.get(f"poincare_{target:.4f}_Delta", [])).size)}
    fr = cfg["friction"]
    summary = {
        "study": NAME, "case": cfg["case"], "n_dof": int(build_model(p).n_dof), "quick": bool(args.quick),
        "overrides": cfg["overrides"],
        "friction_model_with_friction": fr,
        "omega_n_rad_s": float(r0["omega_n"]), "f_n_Hz": float(r0["omega_n"]) / (2 * math.pi),
        "omega_n_definition": "sqrt(k_mean / m_n), k_mean mean normal mesh stiffness, m_n = m_e / cos^2(beta_b)",
        "omega_linear_mesh_mode": float(r0["omega_mesh_mode"]),
        "B_m": float(r0["B"]), "backlash_2B_m": float(p["backlash"]),
        "static_normal_deflection_m": p["T_drive"] / (math.cos(_beta_b(p)) * _rb1(p)) / _k_mean(p),
        "te_amplitude_m": p["te_amplitude"], "T_drive": p["T_drive"],
        "grid": {"omega_min": om[0], "omega_max": om[-1], "n_points": len(om),
                 "transient_periods": cfg["transient_periods"], "record_periods": cfg["record_periods"],
                 "samples_per_period": cfg["samples_per_period"]},
        "jump_fraction": JUMP_FRACTION,
        "differ_fraction": DIFFER_FRACTION,
        "chains": chain_summ,
        "hysteresis": hyst,
        "mirror": {"option": dict(MIRROR), "omegas": mom, "hysteresis": hyst_mirror} if mom else None,
        "friction_effect": _friction_effect(rows, fr),
        "findings": findings(p, hyst, hyst_mirror, _friction_effect(rows, fr), fr),
        "portrait_points": at,
        "wall_time_s": wall,
        "points": {k: log.get(k) for k in ("computed", "cached", "failed")},
        "files": ["sweep.csv", "portraits.npz"],
    }
    runner.write_summary(out, summary)
    summary["plots"] = [pth.name for pth in plot(out)]
    runner.write_summary(out, summary)
    return summary


def _chain_name(c: dict) -> str:
    return ("mirror_" if c.get("mirror") else "") + f"{c['friction']}_{c['direction']}"


SEED_JUMP_UP = 0.89  # the source study's jump frequency without friction (0.94 with friction)
SEED_JUMP_SHIFT = 0.05  # its shift of the jump by friction, 0.89 -> 0.94


def findings(p: dict, hyst: dict, hyst_mirror: dict, effect: dict, fr: str) -> list[dict]:
    """The source study's findings, each for our model and (where this study runs it) for the
    seed-mirroring option: {"seed", "finding", "model", "value", "reproduced", "why"}."""
    ours = {"damping_convention": p["damping_convention"], "damping_ratio": p["damping_ratio"]}
    mirror = dict(ours, **MIRROR)
    out = []
    for label, h, model in (("ours", hyst, ours), ("seed003", hyst_mirror, mirror)):
        hn = h.get("none")
        if hn is None:
            continue
        band = hn["band"]
        rep = band is not None and hn["jump_up_sweep_omega"] is not None \
            and abs(hn["jump_up_sweep_omega"] - SEED_JUMP_UP) <= 0.03
        out.append({
            "seed": "003", "finding": "primary resonance with a jump and hysteresis; up-jump near Omega = 0.89 "
                                      "(no friction)",
            "model": dict(model, friction_model="none"),
            "value": {"band": band, "band_text": hn["band_text"], "jump_up": hn["jump_up_sweep_omega"],
                      "jump_down": hn["jump_down_sweep_omega"]},
            "reproduced": bool(rep),
            "why": ("with c = 2 xi sqrt(k m) at xi = 0.145 the softening flank is steep but single-valued: "
                    "the damping suppresses the fold" if label == "ours" and not rep else
                    "with xi read as c/(m omega_n) (half the damping) the flank folds over: a hysteresis band "
                    "opens with its up-jump at the source study's place" if rep else
                    "no band bounded by jumps on this grid")})
        hf = h.get(fr)
        if hf is not None:
            shift = (hf["jump_up_sweep_omega"] - hn["jump_up_sweep_omega"]
                     if hf["jump_up_sweep_omega"] is not None and hn["jump_up_sweep_omega"] is not None else None)
            rep = shift is not None and shift >= 0.5 * SEED_JUMP_SHIFT
            out.append({
                "seed": "003", "finding": "friction moves the up-jump higher, 0.89 -> 0.94",
                "model": dict(model, friction_model=fr),
                "value": {"jump_shift": shift, "jump_up_friction": hf["jump_up_sweep_omega"],
                          "jump_up_none": hn["jump_up_sweep_omega"]},
                "reproduced": bool(rep),
                "why": ("no jump to shift" if shift is None else
                        "the friction damping (from d mu / d v_s only) is about 0.1 % of the mesh damping, so the "
                        "jump stays within one grid step" if not rep else "the jump moves by at least half the "
                        "source study's shift")})
    for band, (lo, hi) in (("low (Omega < 0.89)", (0.0, 0.89)), ("high (1.42-2.0)", (1.42, 2.0))):
        e = effect.get(band, {}).get("up", {})
        r = e.get("mean_ratio")
        out.append({
            "seed": "003", "finding": f"friction lowers the amplitude 'significantly' in the {band} band",
            "model": dict(ours, friction_model=fr),
            "value": {"mean_ratio_friction_over_none": r, "n_points": e.get("n")},
            "reproduced": bool(r is not None and r < 0.95),
            "why": "the xu friction coefficient here is small (mean mu about 0.005) and its damping term "
                   "d mu / d v_s is about 0.1 % of the mesh damping: amplitude ratios within 0.1 % of 1 (the "
                   "seed-mirroring choices -- no damping, a regularised sign -- are in the friction-models "
                   "study)"})
    return out


def _beta_b(p):
    from ..model import build_model
    return build_model(p).geo.beta_b


def _rb1(p):
    from ..model import build_model
    return build_model(p).geo.r_b1


def _k_mean(p):
    from ..model import build_model
    return build_model(p).k_mean


def _intervals(omega: np.ndarray, states: list[str]) -> list[dict]:
    """Runs of equal contact state along the sweep order."""
    out = []
    for i, s in enumerate(states):
        if out and out[-1]["state"] == s:
            out[-1]["to"] = float(omega[i])
        else:
            out.append({"state": s, "from": float(omega[i]), "to": float(omega[i])})
    return out


def _friction_effect(rows: list[dict], fr: str) -> dict:
    """Mean ratio Delta_pp(friction)/Delta_pp(none) per band, same sweep direction and Omega."""
    bands = {"low (Omega < 0.89)": (0.0, 0.89), "resonance (0.95-1.23)": (0.95, 1.23), "high (1.42-2.0)": (1.42, 2.0 + 1e-9)}
    res = {}
    for d in ("up", "down"):
        a = {round(r["omega"], 8): r["Delta_pp"] for r in rows
             if r["friction"] == "none" and r["direction"] == d and r.get("model", "ours") == "ours"}
        b = {round(r["omega"], 8): r["Delta_pp"] for r in rows
             if r["friction"] == fr and r["direction"] == d and r.get("model", "ours") == "ours"}
        for name, (lo, hi) in bands.items():
            ratios = [b[o] / a[o] for o in a if lo <= o < hi and o in b and a[o] > 0]
            res.setdefault(name, {})[d] = {"mean_ratio": float(np.mean(ratios)) if ratios else None,
                                           "all_lower": bool(ratios and all(x < 1 for x in ratios)),
                                           "n": len(ratios)}
    return res


# ----------------------------------------------------------------------------- plots

def plot(result_dir) -> list[Path]:
    out = Path(result_dir)
    rows = runner.read_csv(out / "sweep.csv")
    summ = runner.read_summary(out) if (out / "summary.json").exists() else {}
    fr = summ.get("friction_model_with_friction", FRICTION_ON)
    paths = []
    fig, axes = runner.figure(2, 1, figsize=(9, 8), sharex=True)
    sty = {("none", "up"): ("k", "-", "o"), ("none", "down"): ("k", "--", "v"),
           (fr, "up"): ("tab:red", "-", "o"), (fr, "down"): ("tab:red", "--", "v")}
    for (f, d), (col, ls, mk) in sty.items():
        rr = [r for r in rows if r["friction"] == f and r["direction"] == d and r.get("model", "ours") == "ours"]
        rr.sort(key=lambda r: r["order"])
        o = np.array([r["omega"] for r in rr])
        A = np.array([r["Delta_pp"] for r in rr])
        lbl = f"{'no friction' if f == 'none' else f + ' friction'}, sweep {d}"
        # no friction wide and light underneath, friction thin on top: coinciding curves stay visible
        kw = dict(lw=3.0, alpha=0.35) if f == "none" else dict(lw=1.0)
        axes[0].plot(o, A, ls, color=col, label=lbl, **kw)
        axes[0].plot(o, A, mk, color=col, ms=2.5 if f != "none" else 4, alpha=kw.get("alpha", 1.0))
        dm = np.array([r["Delta_min"] for r in rr])
        axes[1].plot(o, dm, ls, color=col, label=lbl, **kw)
    notes = []
    for f in ("none", fr):
        h = summ.get("hysteresis", {}).get(f, {})
        col = "k" if f == "none" else "tab:red"
        om_all = sorted({r["omega"] for r in rows})
        half = 0.5 * (min(np.diff(om_all)) if len(om_all) > 1 else 0.0)
        for lp in h.get("loops", []):
            a, b = lp["multivalued_interval"]
            axes[0].axvspan(a - half, b + half, color=col, alpha=0.08, lw=0)
        for k in ("jump_up_sweep_omega", "jump_down_sweep_omega"):
            if h.get(k) is not None:
                axes[0].axvline(h[k], color=col, lw=0.6, ls=":")
        who = "no friction" if f == "none" else f"{f} friction"
        if h.get("hysteresis") and h.get("band") is not None:
            notes.append(f"{who}: jumps at {h.get('jump_up_sweep_text')} (up sweep) / "
                         f"{h.get('jump_down_sweep_text')} (down sweep), band {h.get('band_text')}")
        elif h.get("hysteresis"):
            notes.append(f"{who}: sweeps differ at {len(h.get('loops', []))} place(s), no hysteresis loop "
                         f"bounded by jumps")
        elif h:
            notes.append(f"{who}: no jump, no hysteresis (the up and down sweeps coincide)")
    axes[0].set_ylabel("Delta_pp = peak-to-peak delta / B")
    axes[0].legend(fontsize=8)
    axes[0].set_title("amplitude-frequency response (shaded: the sweeps differ, dotted: jumps)\n" + "\n".join(notes),
                      fontsize=9)
    axes[1].axhline(0.0, color="0.5", lw=0.8)
    axes[1].axhline(-2.0, color="0.5", lw=0.8, ls="--")
    axes[1].set_ylabel("Delta_min (0: separation, -2: back flank)")
    axes[1].set_xlabel("Omega = omega_mesh / omega_n")
    paths.append(runner.save_figure(fig, out / "amplitude_frequency.png"))

    mrows = [r for r in rows if r.get("model", "ours") == "seed003"]
    if mrows:
        fig, axes = runner.figure(1, 2, figsize=(12, 4.5), sharey=True)
        for ax, f in zip(axes, ("none", fr)):
            for model, col, lw in (("ours", "k", 2.5), ("seed003", "tab:blue", 1.0)):
                for d, ls, mk in (("up", "-", "o"), ("down", "--", "v")):
                    rr = sorted([r for r in rows if r.get("model", "ours") == model and r["friction"] == f
                                 and r["direction"] == d and FLANK[0] - 1e-9 <= r["omega"] <= FLANK[1] + 1e-9],
                                key=lambda r: r["order"])
                    if not rr:
                        continue
                    lbl = ("c = 2 xi sqrt(k m) (ours)" if model == "ours" else "c = xi sqrt(k m) (source study reading)")
                    ax.plot([r["omega"] for r in rr], [r["Delta_pp"] for r in rr], ls + mk, color=col, lw=lw,
                            ms=3, alpha=0.5 if model == "ours" else 1.0, label=f"{lbl}, sweep {d}")
            hm = summ.get("mirror", {}) or {}
            hmf = hm.get("hysteresis", {}).get(f, {})
            ax.set_title(f"{'no friction' if f == 'none' else f + ' friction'}: source-study reading band "
                         f"{hmf.get('band_text')}", fontsize=9)
            ax.axvline(SEED_JUMP_UP, color="0.5", lw=0.8, ls=":")
            ax.set_xlabel("Omega = omega_mesh / omega_n (dotted: the source study's jump, 0.89)")
            ax.legend(fontsize=7)
        axes[0].set_ylabel("Delta_pp")
        paths.append(runner.save_figure(fig, out / "mirror_flank.png"))

    z = np.load(out / "portraits.npz")
    targets = [f"{t:.4f}" for t in PORTRAIT_OMEGAS]
    fig, axes = runner.figure(3, len(targets), figsize=(5 * len(targets), 12))
    for j, tag in enumerate(targets):
        for f, col in (("none", "k"), (fr, "tab:red")):
            name = f"{f}_up"
            key = f"{name}__portrait_{tag}_Delta"
            if key not in z:
                continue
            D, V, tb = z[key], z[f"{name}__portrait_{tag}_dDelta"], z[f"{name}__portrait_{tag}_tbar"]
            lbl = "no friction" if f == "none" else f"{f} friction"
            axes[0, j].plot(tb, D, color=col, lw=0.7, label=lbl)
            axes[1, j].plot(D, V, color=col, lw=0.5, label=lbl)
            axes[2, j].plot(z[f"{name}__poincare_{tag}_Delta"], z[f"{name}__poincare_{tag}_dDelta"], ".",
                            color=col, ms=4, label=lbl)
        axes[0, j].set_title(f"Omega = {float(tag):.3f} (up sweep)")
        axes[0, j].set_xlabel("omega_n t")
        axes[0, j].set_ylabel("Delta")
        axes[1, j].set_xlabel("Delta")
        axes[1, j].set_ylabel("dDelta / d(omega_n t)")
        axes[1, j].set_title("phase portrait")
        axes[2, j].set_xlabel("Delta")
        axes[2, j].set_ylabel("dDelta / d(omega_n t)")
        axes[2, j].set_title("Poincare section (once per mesh period)")
        for i in range(3):
            if axes[i, j].get_legend_handles_labels()[0]:
                axes[i, j].legend(fontsize=7)
    paths.append(runner.save_figure(fig, out / "portraits.png"))
    return paths


def plot_comparison(result_dirs: dict, path) -> Path:
    """Delta_pp, Delta_min and the friction ratio of several sweeps over Omega in one figure
    (``result_dirs``: label -> result folder, e.g. {"8 DOF": "results/sweep", "24 DOF": ...})."""
    fig, axes = runner.figure(3, 1, figsize=(9, 10), sharex=True)
    for (label, d), col in zip(result_dirs.items(), ("k", "tab:blue", "tab:green", "tab:orange")):
        rows = runner.read_csv(Path(d) / "sweep.csv")
        summ = runner.read_summary(Path(d))
        fr = summ.get("friction_model_with_friction", FRICTION_ON)
        for f, dr, ls in (("none", "up", "-"), ("none", "down", "--"), (fr, "up", ":")):
            rr = sorted((r for r in rows if r["friction"] == f and r["direction"] == dr), key=lambda r: r["omega"])
            o = np.array([r["omega"] for r in rr])
            lbl = f"{label}, {'no friction' if f == 'none' else fr + ' friction'}, sweep {dr}"
            axes[0].plot(o, [r["Delta_pp"] for r in rr], ls, color=col, lw=1.0, label=lbl)
            axes[1].plot(o, [r["delta_min_m"] / summ["B_m"] for r in rr], ls, color=col, lw=1.0, label=lbl)
        for dr, ls in (("up", "-"), ("down", "--")):
            a = {round(r["omega"], 8): r["Delta_pp"] for r in rows if r["friction"] == "none" and r["direction"] == dr}
            b = {round(r["omega"], 8): r["Delta_pp"] for r in rows if r["friction"] == fr and r["direction"] == dr}
            o = sorted(set(a) & set(b))
            axes[2].plot(o, [b[x] / a[x] for x in o], ls, color=col, lw=1.0, label=f"{label}, sweep {dr}")
    axes[0].set_ylabel("Delta_pp = peak-to-peak delta / B")
    axes[1].axhline(0.0, color="0.5", lw=0.8)
    axes[1].set_ylabel("lowest contact deflection / B\n(< 0: single-sided impact)")
    axes[2].axhline(1.0, color="0.5", lw=0.8)
    axes[2].set_ylabel("Delta_pp(friction) / Delta_pp(none)")
    axes[2].set_xlabel("Omega = omega_mesh / omega_n")
    for ax in axes:
        ax.legend(fontsize=7)
    axes[0].set_title("marine herringbone pair: " + " vs ".join(result_dirs), fontsize=9)
    return runner.save_figure(fig, Path(path))
