"""Friction models in a herringbone acceleration run (seed 004): ``gearmesh study friction-models``.

Six library runs of the ``herringbone_accel`` case (speed-PI drive following a set-point ramp from
rest, quadratic load): friction ``none``, ``constant`` (mu_const, 0.02) and ``xu``, each with the
random profile error (``te_model = profile_random``) and without it (``te_model = none``).  The
runs are independent points of :func:`runner.map_points` (parallel, stored, resumable).

Outputs in ``--out``:
  summary.json                  RMS amplitudes per run and the seed's comparisons, computed from the data
  rms.csv                       the RMS table (one row per run)
  timeseries_<run>.csv          t, x1, y1, z1, w1, alpha1, F_mesh, mu_mean, tau_drive per sample
  tf_maps.npz                   SPWVD and spectrogram of every signal of every run
  time_histories.png, tf_<signal>.png, mu_xu.png

Amplitude measure (documented in docs/study_friction_models.md): the "AC RMS" of a signal is the
RMS of the signal minus its least-squares cubic trend in time, over t >= t_skip (the start-up from
rest is excluded).  The trend removes the slowly varying mean (mesh force and y1 follow the drive
torque, w1 the ramp) so what remains is the vibration.
"""
from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np

from . import runner
from . import timefreq
from .timefreq import choose_time_half, detrend_poly, spectrogram, spwvd, spwvd_time_average

NAME = "friction-models"
HELP = "herringbone acceleration run with friction none / constant 0.02 / xu, profile error on and off"

CASE = "herringbone_accel"
# the source study's own choices (no damping, constant drive torque, ideal friction sign): the
# mirror runs, friction none / constant / xu with the profile error (--mirror)
MIRROR_CASE = "herringbone_accel_seed004"
FRICTIONS = ("none", "constant", "xu")
TES = ("profile_random", "none")
SIGNALS = ("x1", "y1", "z1", "alpha1", "w1", "F_mesh")
LABELS = {"x1": "x1 [m]", "y1": "y1 [m]", "z1": "z1 [m]", "alpha1": "pinion angular acceleration [rad/s2]",
          "w1": "pinion speed [rad/s]", "F_mesh": "mesh force [N]"}
COLUMNS = ("t", "x1", "y1", "z1", "w1", "alpha1", "F_mesh", "mu_mean", "tau_drive")


def run_name(friction: str, te: str) -> str:
    return f"{friction}_{'te' if te != 'none' else 'note'}"


def add_arguments(parser) -> None:
    runner.add_common_arguments(parser, default_out="results/friction-models")
    parser.add_argument("--t-end", type=float, default=None,
                        help="simulated time [s] (default: the case's 1 s ramp; --quick 0.25 s)")
    parser.add_argument("--dt-output", type=float, default=1e-4, help="output interval [s] (default 1e-4)")
    parser.add_argument("--mu-const", type=float, default=0.02, help="constant friction coefficient (0.02)")
    parser.add_argument("--set", action="append", metavar="NAME=VALUE", default=[],
                        help="override a parameter of the case for all six runs (repeatable)")
    parser.add_argument("--frames", type=int, default=300, help="time frames of the SPWVD (300)")
    import argparse
    parser.add_argument("--mirror", action=argparse.BooleanOptionalAction, default=True,
                        help=f"also run the source study's choices (case {MIRROR_CASE}: no damping, constant "
                             f"drive torque) with friction none / constant / xu and the profile error (default on)")


def _overrides(pairs) -> dict:
    from ..cli import _overrides as parse
    return parse(pairs)


def config(args) -> dict:
    """Run configuration from the options (the ramp keeps the case's acceleration when shortened)."""
    from ..parameters import resolve
    base = resolve(CASE)
    t_end = args.t_end if getattr(args, "t_end", None) else (0.25 if args.quick else base["t_end"])
    ov = dict(_overrides(getattr(args, "set", []) or []))
    ov.setdefault("t_end", t_end)
    ov.setdefault("dt_output", getattr(args, "dt_output", 1e-4) or 1e-4)
    ov.setdefault("mu_const", getattr(args, "mu_const", 0.02))
    if ov["t_end"] < base["t_ramp_end"] and "w_end" not in ov:
        # same set-point slope as the full ramp, ending at t_end
        slope = (base["w_end"] - base["w_start"]) / (base["t_ramp_end"] - base["t_ramp_start"])
        ov.setdefault("t_ramp_end", ov["t_end"])
        ov["w_end"] = base["w_start"] + slope * (ov["t_ramp_end"] - base["t_ramp_start"])
    # the mirror runs keep the user's settings but not the set-point ramp (a constant-torque drive)
    mov = {k: v for k, v in ov.items() if k not in ("t_ramp_end", "w_end")}
    return {"case": CASE, "overrides": ov, "t_skip": 0.05 * ov["t_end"],
            "frames": int(getattr(args, "frames", 300) or 300),
            "mirror": bool(getattr(args, "mirror", True)), "mirror_overrides": mov}


def tf_settings(fs: float, n: int) -> dict:
    """SPWVD / spectrogram settings for a record of n samples at fs: lag window L = 256 samples
    (resolution fs/(2L+2), 19.5 Hz at 10 kHz; shorter records: n/8); the time window is chosen
    per signal from the signal (:func:`timefreq.choose_time_half`), at most L."""
    lag = int(min(256, max(16, n // 8)))
    return {"lag_half": lag, "nperseg": int(min(2 * lag, n)), "f_max": min(fs / 2.0, 3000.0),
            "cross_term_level": CROSS_TERM_LEVEL}


# cross-terms between components at the signal's typical small spacing are brought down to this
# level relative to the auto-terms, unless the chirp rate limits the time window (then stated)
CROSS_TERM_LEVEL = 0.1
# a series whose largest |value| is below this fraction of the same signal's largest |value| in
# any run is round-off, drawn as "= 0" (e.g. z1 without profile error: 1e-22 m vs 1e-6 m)
NOISE_FRACTION = 1e-9
POINT_VERSION = "tf2"  # part of the point keys: stored points of an older analysis are recomputed


def simulate_point(point: dict, cfg: dict) -> dict:
    """One run (module-level: runs in a worker). Returns arrays of the time histories and TF maps."""
    from ..parameters import resolve
    from ..simulation import simulate
    mirror = bool(point.get("mirror"))
    ov = dict(cfg["mirror_overrides"] if mirror else cfg["overrides"])
    ov.update(friction_model=point["friction"], te_model=point["te"])
    p = resolve(MIRROR_CASE if mirror else cfg["case"], overrides=ov)
    t0 = time.perf_counter()
    res = simulate(p)
    wall = time.perf_counter() - t0
    t = res["t"]
    d = {"t": t, "x1": res["x_pinion"], "y1": res["y_pinion"], "z1": res["z_pinion"], "w1": res["w_pinion"],
         "alpha1": np.gradient(res["w_pinion"], t), "F_mesh": res["F_mesh"], "mu_mean": res["mu_mean"],
         "tau_drive": res["tau_drive"]}
    out = {k: np.asarray(v, float) for k, v in d.items()}
    fs = 1.0 / p["dt_output"]
    sel = t >= cfg["t_skip"]  # the start-up from rest is left out of the maps
    ta = t[sel]
    st = tf_settings(fs, ta.size)
    # the fastest component the maps show is twice the mesh order: its rate, from the run's
    # measured speed, limits the time window (the order must not move by more than a resolution
    # width within it); the signal's component spacing then gives the cross-term level reached
    # (speed slope from its cubic trend: the vibration in the sampled acceleration is not the ramp)
    w_trend = d["w1"][sel] - detrend_poly(ta, d["w1"][sel])
    rate = float(2 * p["z_pinion"] * np.max(np.abs(np.gradient(w_trend, ta))) / (2 * math.pi)) if ta.size > 1 else 0.0
    info = {}
    for s in SIGNALS:
        x = detrend_poly(ta, d[s][sel])
        P, inf = choose_time_half(x, fs, st["lag_half"], level=st["cross_term_level"], nperseg=st["nperseg"],
                                  rate=rate)
        tw, fw, W = spwvd(x, fs, n_frames=cfg["frames"], lag_half=st["lag_half"], time_half=P, f_max=st["f_max"])
        fa, Wa = spwvd_time_average(x, fs, lag_half=st["lag_half"], time_half=P, f_max=st["f_max"])
        ts, fsg, S = spectrogram(x, fs, nperseg=st["nperseg"], f_max=st["f_max"])
        out[f"wvd_{s}"] = W.astype(np.float32)
        out[f"wvd_mean_{s}"] = Wa
        out[f"wvd_t_{s}"] = tw + ta[0]
        out[f"spec_{s}"] = S.astype(np.float32)
        info[s] = inf
        if s == SIGNALS[0]:
            out["wvd_f"], out["spec_t"], out["spec_f"] = fw, ts + ta[0], fsg
    out["tf_info"] = info
    out["lag_half"] = st["lag_half"]
    out["wall_time"] = wall
    out["steps"] = float(res.stats["steps"])
    out["z_pinion_teeth"] = int(p["z_pinion"])
    return out


def ac_rms(t: np.ndarray, x: np.ndarray, t_skip: float) -> float:
    """RMS of x minus its cubic trend over t >= t_skip (the study's amplitude measure)."""
    s = t >= t_skip
    return float(np.sqrt(np.mean(detrend_poly(t[s], x[s]) ** 2)))


def run_metrics(d: dict, t_skip: float) -> dict:
    t = d["t"]
    s = t >= t_skip
    m = {f"rms_{k}": ac_rms(t, d[k], t_skip) for k in SIGNALS}
    m.update(max_abs_x1=float(np.max(np.abs(d["x1"]))), max_abs_z1=float(np.max(np.abs(d["z1"]))),
             mean_mu=float(np.mean(d["mu_mean"][s])), mean_tau_drive=float(np.mean(d["tau_drive"][s])),
             mean_F_mesh=float(np.mean(d["F_mesh"][s])), w1_final=float(d["w1"][-1]))
    return m


def _ratio(a, b):
    return a / b if b else (math.inf if a else float("nan"))


def comparisons(metrics: dict) -> dict:
    """The seed's qualitative claims, decided from the per-run metrics."""
    c: dict = {}
    for te in TES:
        tag = "with_profile_error" if te != "none" else "without_profile_error"
        n, k, x = (metrics[run_name(f, te)] for f in FRICTIONS)
        block = {}
        for sig in ("y1", "F_mesh", "alpha1"):
            block[f"{sig}_rms_ratio_constant_to_none"] = _ratio(k[f"rms_{sig}"], n[f"rms_{sig}"])
            block[f"{sig}_rms_ratio_xu_to_none"] = _ratio(x[f"rms_{sig}"], n[f"rms_{sig}"])
            block[f"friction_lowers_{sig}"] = bool(k[f"rms_{sig}"] < n[f"rms_{sig}"] and x[f"rms_{sig}"] < n[f"rms_{sig}"])
            block[f"{sig}_xu_larger_than_constant"] = bool(x[f"rms_{sig}"] > k[f"rms_{sig}"])
        block["x1_rms_ratio_xu_to_constant"] = _ratio(x["rms_x1"], k["rms_x1"])
        block["x1_xu_smaller_than_constant"] = bool(x["rms_x1"] < k["rms_x1"])
        block["x1_exactly_zero_without_friction"] = bool(n["max_abs_x1"] == 0.0)
        block["max_abs_x1_without_friction"] = n["max_abs_x1"]
        c[tag] = block
    wo = [metrics[run_name(f, "none")] for f in FRICTIONS]
    wi = [metrics[run_name(f, "profile_random")] for f in FRICTIONS]
    c["x1_exactly_zero_without_friction"] = bool(all(metrics[run_name("none", te)]["max_abs_x1"] == 0.0 for te in TES))
    c["max_abs_z1_without_profile_error"] = max(m["max_abs_z1"] for m in wo)
    c["min_rms_z1_with_profile_error"] = min(m["rms_z1"] for m in wi)
    c["z1_exactly_zero_without_profile_error"] = bool(all(m["max_abs_z1"] == 0.0 for m in wo))
    c["z1_vanishes_without_profile_error"] = bool(
        c["max_abs_z1_without_profile_error"] <= 1e-6 * max(c["min_rms_z1_with_profile_error"], 1e-300))
    for sig in ("y1", "F_mesh", "alpha1"):
        c[f"profile_error_enhances_{sig}"] = bool(all(
            metrics[run_name(f, "profile_random")][f"rms_{sig}"] > metrics[run_name(f, "none")][f"rms_{sig}"]
            for f in FRICTIONS))
    # is the friction effect larger without profile error (relative)?
    for sig in ("y1", "F_mesh"):
        rel = {}
        for te in TES:
            n = metrics[run_name("none", te)][f"rms_{sig}"]
            k = metrics[run_name("constant", te)][f"rms_{sig}"]
            rel[te] = abs(k - n) / n if n else float("nan")
        c[f"{sig}_relative_friction_effect"] = {"with_profile_error": rel["profile_random"],
                                                "without_profile_error": rel["none"]}
        c[f"{sig}_friction_effect_larger_without_profile_error"] = bool(rel["none"] > rel["profile_random"])
    c["mean_mu_xu_below_constant"] = bool(metrics[run_name("xu", "profile_random")]["mean_mu"]
                                          < metrics[run_name("constant", "profile_random")]["mean_mu"])
    return c


def _point_name(pt: dict) -> str:
    return ("seed004_" if pt.get("mirror") else "") + run_name(pt["friction"], pt["te"])


def findings(metrics: dict, mirror: bool) -> list[dict]:
    """The source study's friction findings for our case and (``mirror``) for its own choices:
    {"seed", "finding", "model", "value", "reproduced", "why"} (values: AC RMS ratios, profile
    error on)."""
    out = []
    models = [("", {"case": CASE, "damping": "mesh xi 0.07, bearings zeta 0.05", "drive": "speed_pi"})]
    if mirror:
        models.append(("seed004_", {"case": MIRROR_CASE, "damping": "none", "drive": "constant torque"}))
    for prefix, model in models:
        n = metrics[prefix + run_name("none", TES[0])]
        for sig, what in (("y1", "y1 (line of action)"), ("F_mesh", "the mesh-force fluctuation")):
            rk = _ratio(metrics[prefix + run_name("constant", TES[0])][f"rms_{sig}"], n[f"rms_{sig}"])
            rx = _ratio(metrics[prefix + run_name("xu", TES[0])][f"rms_{sig}"], n[f"rms_{sig}"])
            rep = bool(rk < 0.95 and rx < 0.95)
            why = ("the friction dissipation is small against the mesh and bearing damping; the friction that "
                   "reverses at the pitch line excites as much as it damps" if prefix == "" else
                   "with no other damping friction is the only dissipation" if rep else
                   "even without damping the friction that reverses at the pitch line excites as well as damps "
                   "(mu 0.02 / xu: too small to win)")
            out.append({"seed": "004", "finding": f"friction lowers {what} like damping",
                        "model": dict(model, friction_model=["constant", "xu"]),
                        "value": {"rms_ratio_constant_to_none": rk, "rms_ratio_xu_to_none": rx},
                        "reproduced": rep, "why": why})
        w = {law: metrics[prefix + run_name(law, TES[0])]["w1_final"] for law in FRICTIONS}
        rep = bool(w["none"] > w["constant"] and w["none"] > w["xu"]) and prefix != ""
        out.append({"seed": "004", "finding": "the pinion speed rises faster without friction",
                    "model": dict(model, friction_model=list(FRICTIONS)),
                    "value": {f"w1_final_{law}": w[law] for law in FRICTIONS}, "reproduced": rep,
                    "why": ("the speed-PI drive holds the set-point: friction shows as a higher drive torque"
                            if prefix == "" else "the constant drive torque also covers the friction loss"
                            if rep else "no measurable difference")})
    return out


def dominant_frequencies(f: np.ndarray, M: np.ndarray, n: int = 3) -> list[float]:
    """Frequencies of the n largest peaks (f > 20 Hz, at least 5 % of the largest) of the
    time-averaged SPWVD M (signed: cross-terms cancel; see :func:`timefreq.dominant_frequencies`)."""
    return timefreq.dominant_frequencies(f, M, n=n, f_min=20.0, rel_height=0.05, min_sep=40.0)


def run(args) -> dict:
    out = runner.out_dir(args, NAME)
    cfg = config(args)
    points = [{"friction": f, "te": te} for te in TES for f in FRICTIONS]
    if cfg["mirror"]:
        points += [{"friction": f, "te": TES[0], "mirror": True} for f in FRICTIONS]
    log: dict = {}
    t0 = time.perf_counter()
    ov = cfg["overrides"]
    import hashlib
    tag = hashlib.sha1(repr(sorted(ov.items())).encode()).hexdigest()[:10]  # changed settings: new points
    results = runner.map_points(simulate_point, points, args,
                                key=lambda p: f"{_point_name(p)}_{tag}_{POINT_VERSION}",
                                fn_args=(cfg,), out=out, desc=NAME, log=log)
    wall = time.perf_counter() - t0
    metrics, rows, tf, tfinfo = {}, [], {}, {}
    for pt, r in zip(points, results):
        name = _point_name(pt)
        runner.write_csv(out / f"timeseries_{name}.csv", {c: r[c] for c in COLUMNS})
        m = run_metrics(r, cfg["t_skip"])
        m["wall_time_s"] = float(r["wall_time"])
        metrics[name] = m
        rows.append({"run": name, "friction": pt["friction"], "te_model": pt["te"], **m})
        for s in SIGNALS:
            tf[f"{name}__wvd_{s}"] = r[f"wvd_{s}"]
            tf[f"{name}__spec_{s}"] = r[f"spec_{s}"]
            tf[f"{name}__wvd_t_{s}"] = r[f"wvd_t_{s}"]
            tf[f"{name}__wvd_mean_{s}"] = r[f"wvd_mean_{s}"]
            tf[f"{name}__time_half_{s}"] = np.array(r["tf_info"][s]["time_half"])
            tf[f"{name}__suppressed_above_{s}"] = np.array(r["tf_info"][s]["suppressed_above_Hz"])
        tf[f"{name}__w1_frames"] = np.interp(r["spec_t"], r["t"], r["w1"])
        tf["wvd_f"], tf["spec_t"], tf["spec_f"] = r["wvd_f"], r["spec_t"], r["spec_f"]
        tf[f"{name}__dominant"] = np.array([(dominant_frequencies(r["wvd_f"], r[f"wvd_mean_{s}"]) + [np.nan] * 3)[:3]
                                            for s in SIGNALS])
        tfinfo[name] = r["tf_info"]
    np.savez_compressed(out / "tf_maps.npz", **tf)
    runner.write_csv(out / "rms.csv", rows)
    from ..parameters import resolve
    p = resolve(CASE, overrides=ov)
    # a signal that is exactly 0 or round-off (e.g. z1 without profile error) has no dominant
    # frequency: its map is the spectrum of rounding noise
    amax = {(_point_name(pt), sg): float(np.max(np.abs(r[sg][r["t"] >= cfg["t_skip"]])))
            for pt, r in zip(points, results) for sg in SIGNALS}
    ref = {sg: max(v for (n, q), v in amax.items() if q == sg) for sg in SIGNALS}
    dom = {name: {sg: ([] if amax[(name, sg)] <= NOISE_FRACTION * ref[sg] else
                       [x for x in tf[f"{name}__dominant"][i].tolist() if x == x])
                  for i, sg in enumerate(SIGNALS)} for name in metrics}
    summary = {
        "study": NAME,
        "case": CASE,
        "quick": bool(args.quick),
        "overrides": ov,
        "t_skip": cfg["t_skip"],
        "amplitude_measure": "AC RMS: RMS of the signal minus its least-squares cubic trend in t, over t >= t_skip",
        "z_pinion": int(p["z_pinion"]),
        "mesh_frequency_final_Hz": p["z_pinion"] * metrics[run_name("none", "none")]["w1_final"] / (2 * math.pi),
        "runs": metrics,
        "comparisons": comparisons(metrics),
        "mirror_case": MIRROR_CASE if cfg["mirror"] else None,
        "findings": findings(metrics, cfg["mirror"]),
        "mean_mu_xu": {te: metrics[run_name("xu", te)]["mean_mu"] for te in TES},
        "spwvd_dominant_frequencies_Hz": dom,
        "spwvd": {"lag_half": int(results[0]["lag_half"]), "fs_Hz": 1.0 / ov["dt_output"],
                  "resolution_Hz": timefreq.spwvd_resolution(1.0 / ov["dt_output"], int(results[0]["lag_half"])),
                  "scale": "density [signal unit^2/Hz]: the sum over frequency times df is the mean square",
                  "cross_term_level_target": CROSS_TERM_LEVEL,
                  "cross_term_level_definition": "peak of the cross-term of two components relative to the "
                                                 "geometric mean of their auto-terms, 2|G(spacing)|",
                  "time_smoothing": tfinfo},
        "wall_time_s": wall,
        "points": {k: log.get(k) for k in ("computed", "cached", "failed")},
        "files": ["rms.csv", "tf_maps.npz"] + [f"timeseries_{n}.csv" for n in metrics],
    }
    runner.write_summary(out, summary)  # the plots read it (t_skip, z_pinion)
    summary["plots"] = [str(pth.name) for pth in plot(out)]
    runner.write_summary(out, summary)
    return summary


# ----------------------------------------------------------------------------- plots

def _load_series(out: Path, name: str) -> dict:
    rows = np.genfromtxt(out / f"timeseries_{name}.csv", delimiter=",", names=True)
    return {c: np.asarray(rows[c], float) for c in rows.dtype.names}


FRICTION_LABELS = {"none": "no friction", "constant": "constant \u03bc", "xu": "xu (variable \u03bc)"}
UNITS = {"x1": "m", "y1": "m", "z1": "m", "alpha1": "rad/s2", "w1": "rad/s", "F_mesh": "N"}


def history_panels(series: dict, t_skip: float) -> dict:
    """What time_histories.png draws: for (te, signal), one entry per friction law with the
    samples t >= t_skip (the start-up from rest is left out: it holds a large transient, e.g. a
    mesh-force spike of tens of kN, that is not part of the run-up) and ``zero`` = True when the
    series is exactly 0 or round-off (max |value| <= NOISE_FRACTION x the same signal's largest
    max |value| over all runs): it is then drawn as the line 0, labelled "= 0"."""
    ref = {}
    for sig in SIGNALS:
        ref[sig] = max(float(np.max(np.abs(d[sig][d["t"] >= t_skip]))) for d in series.values())
    panels = {}
    for te in TES:
        for sig in SIGNALS:
            lst = []
            for f in FRICTIONS:
                d = series[run_name(f, te)]
                sel = d["t"] >= t_skip
                y = d[sig][sel]
                amax = float(np.max(np.abs(y))) if y.size else 0.0
                zero = amax == 0.0 or amax <= NOISE_FRACTION * ref[sig]
                lst.append({"friction": f, "t": d["t"][sel], "y": np.zeros_like(y) if zero else y,
                            "zero": bool(zero), "max_abs": amax})
            panels[(te, sig)] = lst
    return panels


def zero_note(entries: list, sig: str) -> str:
    """The panel note for the series drawn as 0 (exactly zero or round-off)."""
    z = [e for e in entries if e["zero"]]
    if not z:
        return ""
    who = "all three" if len(z) == len(entries) else ", ".join(FRICTION_LABELS[e["friction"]] for e in z)
    m = max(e["max_abs"] for e in z)
    return f"{who}: {sig} \u2261 0" + (" (exactly)" if m == 0.0 else
                                        f" (max |{sig}| \u2264 {m:.0e} {UNITS[sig]}: round-off)")


def plot(result_dir) -> list[Path]:
    out = Path(result_dir)
    summ = runner.read_summary(out) if (out / "summary.json").exists() else {}
    z1 = summ.get("z_pinion", 25)
    t_skip = summ.get("t_skip", 0.0)
    series = {run_name(f, te): _load_series(out, run_name(f, te)) for te in TES for f in FRICTIONS}
    paths = []
    colors = {"none": "k", "constant": "tab:red", "xu": "tab:blue"}
    styles = {"none": ":", "constant": "--", "xu": "-"}
    # time histories: rows = signals, columns = with / without profile error
    panels = history_panels(series, t_skip)
    fig, axes = runner.figure(len(SIGNALS), 2, figsize=(13, 15.5), sharex=True)
    for j, te in enumerate(TES):
        for i, s in enumerate(SIGNALS):
            ax = axes[i, j]
            for e in panels[(te, s)][::-1]:
                f = e["friction"]
                ax.plot(e["t"], e["y"], styles[f], color=colors[f], lw=0.6,
                        label=FRICTION_LABELS[f] if (i, j) == (0, 0) else None)
            ax.set_ylabel(LABELS[s])
            note = zero_note(panels[(te, s)], s)
            if note:  # above the panel, not over the data
                ax.set_title(note, loc="right", fontsize=7)
            if i == 0:
                ax.set_title("profile error included" if te != "none" else "profile error ignored",
                             loc="left", fontsize=10, fontweight="bold")
        axes[-1, j].set_xlabel(f"t [s]  (t \u2265 {t_skip:g} s: the start-up from rest is left out)")
    fig.legend(loc="upper center", bbox_to_anchor=(0.5, 0.998), ncol=3, fontsize=9, frameon=False)
    paths.append(runner.save_figure(fig, out / "time_histories.png", rect=(0, 0, 1, 0.975)))
    # ours beside the source study's choices (no damping, constant torque), profile error on
    if summ.get("mirror_case") and (out / f"timeseries_seed004_{run_name('none', TES[0])}.csv").exists():
        fig, axes = runner.figure(2, 2, figsize=(13, 7.5))
        for j, (prefix, title) in enumerate((("", f"{CASE} (mesh and bearing damping, speed PI)"),
                                             ("seed004_", f"{summ['mirror_case']} (no damping, constant torque)"))):
            for f in FRICTIONS:
                d = _load_series(out, prefix + run_name(f, TES[0]))
                sel = d["t"] >= t_skip
                for i, sig in enumerate(("y1", "F_mesh")):
                    x = detrend_poly(d["t"][sel], d[sig][sel])
                    axes[i, j].plot(d["t"][sel], x, styles[f], color=colors[f], lw=0.6,
                                    label=f"{FRICTION_LABELS[f]} (AC RMS {np.sqrt(np.mean(x ** 2)):.3g})")
            for i, sig in enumerate(("y1", "F_mesh")):
                axes[i, j].set_ylabel(f"{LABELS[sig]}, cubic trend removed")
                axes[i, j].legend(fontsize=7)
            axes[0, j].set_title(title, fontsize=9)
            axes[1, j].set_xlabel("t [s]")
        paths.append(runner.save_figure(fig, out / "mirror_time_histories.png"))

    tf = np.load(out / "tf_maps.npz")
    fw, ts, fsg = tf["wvd_f"], tf["spec_t"], tf["spec_f"]
    runs = [run_name(f, te) for te in TES for f in FRICTIONS]
    for s in SIGNALS:
        fig, axes = runner.figure(len(runs), 2, figsize=(12, 3.0 * len(runs)), sharex=True, sharey=True)
        for i, name in enumerate(runs):
            d = series[name]
            sel = d["t"] >= t_skip
            fm = z1 * d["w1"][sel] / (2 * math.pi)
            P = int(tf[f"{name}__time_half_{s}"])
            sup = float(tf[f"{name}__suppressed_above_{s}"])
            for j, (key, tt, ff, title) in enumerate((
                    (f"{name}__wvd_{s}", tf[f"{name}__wvd_t_{s}"], fw,
                     f"SPWVD (P = {P}: cross-terms \u2264 -10 dB for spacings > {sup:.0f} Hz)"),
                    (f"{name}__spec_{s}", ts, fsg, "spectrogram"))):
                ax = axes[i, j]
                A = np.clip(np.asarray(tf[key], float), 0, None)
                top = A.max() if A.size and A.max() > 0 else 1.0
                Adb = 10 * np.log10(np.maximum(A / top, 1e-4))
                ax.pcolormesh(tt, ff, Adb.T, shading="auto", cmap="viridis", vmin=-40, vmax=0, rasterized=True)
                ax.plot(d["t"][sel], fm, "w--", lw=0.8)
                ax.plot(d["t"][sel], 2 * fm, "w:", lw=0.8)
                ax.set_ylim(ff[0], ff[-1])
                ax.set_title(f"{name}: {title}", fontsize=8)
                if j == 0:
                    ax.set_ylabel("f [Hz]")
        for ax in axes[-1]:
            ax.set_xlabel("t [s]")
        fig.suptitle(f"{LABELS[s]}: dB re the map's max (negative values shown as the floor); "
                     "dashed f_mesh = z1 w1/2pi, dotted 2 f_mesh", fontsize=10)
        axes[0, 0].set_xlim(t_skip, max(float(d["t"][-1]), t_skip + 1e-9))
        paths.append(runner.save_figure(fig, out / f"tf_{s}.png", rect=(0, 0, 1, 0.985)))

    fig, ax = runner.figure(1, 1, figsize=(8, 3.5))
    for te in TES:
        d = series[run_name("xu", te)]
        ax.plot(d["t"], d["mu_mean"], lw=0.6, label=f"xu, {'profile error' if te != 'none' else 'no profile error'}")
    mc = summ.get("overrides", {}).get("mu_const", 0.02)
    ax.axhline(mc, color="tab:red", ls="--", lw=1, label=f"constant \u03bc = {mc:g}")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("load-weighted mean \u03bc")
    ax.legend(fontsize=8)
    paths.append(runner.save_figure(fig, out / "mu_xu.png"))

    # order maps (Campbell diagrams) and resonance crossings of the xu runs, with / without profile error
    from ..orders_plot import write_order_map
    from ..parameters import resolve
    for te in TES:
        name = run_name("xu", te)
        d = series[name]
        paths += write_order_map(out / f"order_map_{name}.png", d["t"], {"w_pinion": d["w1"], "F_mesh": d["F_mesh"],
                                 "y1": d["y1"]}, resolve(CASE, overrides=summ.get("overrides", {})),
                                 signals=("F_mesh", "y1"), title=f"friction-models study, run {name}",
                                 json_path=out / f"order_map_{name}.json")
    return paths
