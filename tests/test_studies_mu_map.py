"""gearmesh study mu-map (--quick): mu against the Xu / mixed-EHL formulas evaluated by hand at
saved contact states, mean mu and efficiency recomputed from the saved series, regimes, re-plot."""
import json
import math

import numpy as np
import pytest

from gearmesh_fmu.cli import main
from gearmesh_fmu.studies import runner

# SPEC 6, typed in (not imported from the library)
B = (-8.916465, 1.03303, 1.036077, -0.354068, 2.812084, -0.100601, 0.752755, -0.390958, 0.620305)


@pytest.fixture(scope="module")
def result(tmp_path_factory):
    out = tmp_path_factory.mktemp("mumap")
    assert main(["study", "mu-map", "--quick", "--out", str(out), "--workers", "1", "--no-progress"]) == 0
    return out, json.loads((out / "summary.json").read_text())


@pytest.fixture(scope="module")
def geo():
    from gearmesh_fmu.geometry import build_geometry
    from gearmesh_fmu.parameters import resolve
    p = resolve("helical_stickslip")
    return p, build_geometry(p)


def _states(d, p, g):
    """In-mesh samples of the recorded middle slices: line load, R, v_s, V_e, mu, lambda."""
    F, s, vs, mu, lam = d["path_F"], d["path_s"], d["path_vs"], d["path_mu"], d["path_lambda"]
    w1 = d["w_pinion"][:, None] * np.ones_like(F)
    w2 = d["w_gear"][:, None] * np.ones_like(F)
    m = (F > 0) & np.isfinite(s)
    cb = math.cos(g.beta_b)
    rho1 = g.T1A + s[m]
    rho2 = g.T1T2 - rho1
    r1n, r2n = rho1 / cb, rho2 / cb
    R = r1n * r2n / (r1n + r2n)
    dl = (g.b / p["n_slices"]) / cb
    ve = 0.5 * (w1[m] * rho1 + w2[m] * rho2)  # bearing x-velocities (um/s) neglected
    return F[m] / dl, R, vs[m], ve, mu[m], lam[m]


def _xu_by_hand(w, R, vs, ve, p):
    E = 2.0 / ((1 - p["nu_pinion"] ** 2) / p["E_pinion"] + (1 - p["nu_gear"] ** 2) / p["E_gear"])
    Ph = np.sqrt(w * E / (2 * math.pi * R)) / 1e9  # GPa
    ve = np.maximum(np.abs(ve), 0.05)
    SR = np.abs(vs) / ve
    nu = p["viscosity"] * 1e3  # cP
    S = p["roughness"] * 1e6  # um
    g = SR * Ph * math.log10(nu)
    f = B[0] + B[3] * g + B[4] * np.exp(-g) + B[8] * math.exp(S)
    mu = np.exp(f) * Ph ** B[1] * SR ** B[2] * ve ** B[5] * nu ** B[6] * R ** B[7]
    return np.minimum(mu, 0.15), E


def test_files_and_grid(result):
    out, S = result
    assert S["study"] == "mu-map"
    for f in ("map.csv", "mu_path.png", "lambda_path.png", "maps.png", "trends.png"):
        assert (out / f).is_file()
    st = S["settings"]
    assert len(S["points"]) == len(st["laws"]) * len(st["speeds"]) * len(st["torques"])
    assert {p["law"] for p in S["points"]} == {"xu", "mixed"}


def test_xu_mu_matches_hand_formula(result, geo):
    out, S = result
    p, g = geo
    n = 0
    for pt in S["points"]:
        if pt["law"] != "xu":
            continue
        d = runner.load_point(out, pt["key"])
        w, R, vs, ve, mu, _ = _states(d, p, g)
        ok = np.abs(vs) > 0.02  # away from the pitch point (relative error of the neglected x-velocities)
        hand, _ = _xu_by_hand(w[ok], R[ok], vs[ok], ve[ok], p)
        np.testing.assert_allclose(mu[ok], hand, rtol=2e-3)
        n += ok.sum()
    assert n > 100


def test_mixed_mu_matches_hand_formula(result, geo):
    out, S = result
    p, g = geo
    n = 0
    for pt in S["points"]:
        if pt["law"] != "mixed":
            continue
        d = runner.load_point(out, pt["key"])
        w, R, vs, ve, mu, lam = _states(d, p, g)
        ok = np.abs(vs) > 0.02
        mu_xu, E = _xu_by_hand(w[ok], R[ok], vs[ok], ve[ok], p)
        U = p["viscosity"] * np.abs(ve[ok]) / (E * R[ok])
        G = p["pv_coeff"] * E
        W = np.maximum(w[ok], p["load_floor"]) / (E * R[ok])
        h = 2.65 * R[ok] * U ** 0.70 * G ** 0.54 * W ** -0.13
        lam_h = h / p["roughness"]
        np.testing.assert_allclose(lam[ok], lam_h, rtol=3e-3)
        fl = np.where(lam_h >= 2.26, 1.0, np.clip(1.21 * lam_h ** 0.64 / (1 + 0.37 * lam_h ** 1.26), 0, 1))
        hand = mu_xu * fl ** 1.2 + p["mu_boundary"] * (1 - fl)
        np.testing.assert_allclose(mu[ok], hand, rtol=3e-3)
        n += ok.sum()
    assert n > 100


def test_mean_mu_and_efficiency_from_saved_series(result):
    out, S = result
    for pt in S["points"]:
        d = runner.load_point(out, pt["key"])
        # load-weighted mean: row means weighted by the row's total normal force
        mu_w = float((d["mu_mean_row"] * d["F_mesh"]).sum() / d["F_mesh"].sum())
        assert pt["mu_mean"] == pytest.approx(mu_w, rel=1e-6)
        P_in = (d["tau_drive"] * d["w_pinion"]).mean()
        eff = 1 - d["P_loss"].mean() / P_in
        assert pt["efficiency"] == pytest.approx(eff, rel=1e-12)
        assert 0.9 < pt["efficiency"] < 1.0
        # the work integrals give the same efficiency over the window (to the sampling error)
        eff_W = 1 - (d["W_friction"][-1] - d["W_friction"][0]) / (d["W_in"][-1] - d["W_in"][0])
        assert pt["efficiency_work"] == pytest.approx(eff_W, rel=1e-12)
        assert 1 - pt["efficiency_work"] == pytest.approx(1 - eff, rel=0.02)
        # P_loss = sum |f v_s| >= 0, and of the order mu * F_n * |v_s|
        assert np.all(d["P_loss"] >= 0)


def test_lambda_and_regime(result):
    out, S = result
    for pt in S["points"]:
        if pt["law"] != "mixed":
            assert pt["lambda_mean"] is None
            continue
        lam = pt["lambda_mean"]
        exp = "boundary" if lam < 0.2 else ("mixed" if lam < 2 else "full film")
        assert pt["regime"] == exp
        fr = [pt["frac_boundary"], pt["frac_mixed"], pt["frac_full_film"]]
        assert sum(fr) == pytest.approx(1.0)
        assert pt["lambda_min"] <= lam <= pt["lambda_max"]
        d = runner.load_point(out, pt["key"])
        m = d["path_F"] > 0
        assert d["path_lambda"][m].min() >= pt["lambda_min"] * (1 - 1e-9)
        # full film: mixed equals xu at the same point (f_lambda = 1)
        if pt["lambda_min"] >= 2.26:
            xu = next(q for q in S["points"] if q["law"] == "xu" and q["rpm"] == pt["rpm"]
                      and q["torque"] == pt["torque"])
            assert pt["mu_mean"] == pytest.approx(xu["mu_mean"], rel=1e-6)


def test_trend_statements_match_data(result):
    out, S = result
    st = S["settings"]
    sp, tq = sorted(st["speeds"]), sorted(st["torques"])
    P = {(p["law"], p["rpm"], p["torque"]): p["mu_mean"] for p in S["points"]}
    for law in st["laws"]:
        t = S["trends"][law]
        dec = all(P[(law, sp[-1], T)] < P[(law, sp[0], T)] for T in tq)
        inc = all(P[(law, w, tq[-1])] > P[(law, w, tq[0])] for w in sp)
        assert t["mu_decreases_with_speed"] == dec
        assert t["mu_increases_with_load"] == inc
        assert ("mean mu decreases" in t["statement_speed"]) == dec
        assert ("mean mu increases" in t["statement_load"]) == inc
        for T in tq:
            rel = (P[(law, sp[-1], T)] - P[(law, sp[0], T)]) / P[(law, sp[0], T)]
            assert t["mu_rel_change_lowest_to_highest_speed_at_torque"][f"{T:g}"] == pytest.approx(rel)


def test_replot(result):
    out, S = result
    (out / "maps.png").unlink()
    assert main(["plot", str(out)]) == 0
    assert (out / "maps.png").is_file()


def _profile_by_hand(d):
    """The path profile from the saved middle slices, split at the sign change of v_s (the approach
    is the side of the smaller s), the pitch point where |v_s| is smallest."""
    F, s, vs, mu = d["path_F"], d["path_s"], d["path_vs"], d["path_mu"]
    m = (F > 0) & np.isfinite(s)
    s, vs, mu = s[m], vs[m], mu[m]
    pos, neg = vs > 0, vs < 0
    ap, rc = (neg, pos) if s[neg].mean() < s[pos].mean() else (pos, neg)
    s_pitch = s[np.argmin(np.abs(vs))]
    row = d["mu_mean_row"]
    return {"min_over_max": mu.min() / mu.max(), "min_from_pitch_mm": abs(s[np.argmin(mu)] - s_pitch) * 1e3,
            "approach_over_recess": mu[ap].mean() / mu[rc].mean(),
            "slopes": [np.polyfit(np.abs(vs[k]), mu[k], 1)[0] for k in (ap, rc)],
            "p2p_pct": 100 * (row.max() - row.min()) / row.mean(), "s_pitch_mm": s_pitch * 1e3}


def test_findings_recomputed_from_the_saved_points(result):
    """Every finding's value and verdict from map.csv and the saved path records, by hand (criteria
    typed in here)."""
    out, S = result
    F = S["findings"]
    assert F and all(set(f) == {"seed", "finding", "model", "value", "reproduced", "why"} for f in F)
    assert all(isinstance(f["reproduced"], bool) and f["seed"] in ("000", "002") and f["why"] for f in F)
    st = S["settings"]
    sp, tq = sorted(st["speeds"]), sorted(st["torques"])
    rows = runner.read_csv(out / "map.csv")
    mu = {(r["law"], r["rpm"], r["torque"]): r["mu_mean"] for r in rows}
    keys = {(p["law"], p["rpm"], p["torque"]): p["key"] for p in S["points"]}
    for law in st["laws"]:
        G = {f["finding"]: f for f in F if f["model"]["friction_model"] == law}
        assert all(f["model"]["case"] == "helical_stickslip" for f in G.values())
        prof = [_profile_by_hand(runner.load_point(out, keys[(law, w, T)])) for w in sp for T in tq]
        f = G["mu is near zero at the pitch point and grows away from it along the path"]
        r = max(p["min_over_max"] for p in prof)
        ds = max(p["min_from_pitch_mm"] for p in prof)
        assert f["value"]["min_over_max_largest"] == pytest.approx(r, rel=1e-9)
        assert f["value"]["min_from_pitch_mm_largest"] == pytest.approx(ds, abs=0.1)
        assert f["reproduced"] == (r < 0.1 and ds < 1.0)
        f = G["mu is higher in the approach than in the recess (driving pinion)"]
        ar = min(p["approach_over_recess"] for p in prof)
        # the study splits at the geometric pitch point, here at the sign change of v_s (a strip of
        # hundredths of a mm where the bearing velocities shift it): within 1 %
        assert f["value"]["approach_over_recess_smallest"] == pytest.approx(ar, rel=1e-2)
        assert f["value"]["s_pitch_mm"] == pytest.approx(prof[0]["s_pitch_mm"], abs=0.1)
        assert f["reproduced"] == (ar > 1)
        f = G["mu has a negative slope against the sliding velocity"]
        sl = [x for p in prof for x in p["slopes"]]
        assert f["value"]["dmu_dvs_largest"] == pytest.approx(max(sl), rel=1e-2)
        assert f["reproduced"] == (max(sl) < 0)
        f = G["mu varies very little within a mesh cycle"]
        p2p = max(p["p2p_pct"] for p in prof)
        assert f["value"]["mesh_mu_p2p_pct_largest"] == pytest.approx(p2p, rel=1e-9)
        assert f["reproduced"] == (p2p < 20)
        # trends: the helical study's signs over the whole grid, the hypoid study's sizes over its
        # ranges where the grid has them (1000 -> 5000 rpm, 50 -> 2000 N.m), else the whole grid
        dl = [mu[(law, w, tq[-1])] / mu[(law, w, tq[0])] - 1 for w in sp]
        dv = [mu[(law, sp[-1], T)] / mu[(law, sp[0], T)] - 1 for T in tq]
        f = G["mu increases with the applied load"]
        assert f["value"]["rel_change_smallest"] == pytest.approx(min(dl), rel=1e-6)
        assert f["reproduced"] == (min(dl) > 0)
        f = G["mu decreases with increasing rotational speed"]
        assert f["value"]["rel_change_largest"] == pytest.approx(max(dv), rel=1e-6)
        assert f["reproduced"] == (max(dv) < 0)
        w0, w1 = (1000.0, 5000.0) if {1000.0, 5000.0} <= set(sp) else (sp[0], sp[-1])
        T0, T1 = (50.0, 2000.0) if {50.0, 2000.0} <= set(tq) else (tq[0], tq[-1])
        dv2 = [mu[(law, w1, T)] / mu[(law, w0, T)] - 1 for T in tq]
        dl2 = [mu[(law, w, T1)] / mu[(law, w, T0)] - 1 for w in sp]
        f = G["mean mu falls significantly with speed (e.g. 1000 -> 5000 rpm)"]
        assert f["value"]["speeds"] == [w0, w1] and f["value"]["rel_change_largest"] == pytest.approx(max(dv2))
        assert f["reproduced"] == (max(dv2) <= -0.1)
        f = G["mean mu rises very slightly with load (e.g. 50 -> 2000 N.m)"]
        assert f["value"]["torques"] == [T0, T1] and f["value"]["rel_change_largest"] == pytest.approx(max(dl2))
        assert f["reproduced"] == all(0 < v <= 0.3 for v in dl2)
        if law == "mixed":
            lam = {(r["rpm"], r["torque"]): r["lambda_mean"] for r in rows if r["law"] == "mixed"}
            ratio = [lam[(sp[-1], T)] / lam[(sp[0], T)] for T in tq]
            f = G["speed raises the film parameter lambda and moves the load to the film"]
            assert f["value"]["lambda_ratio_smallest"] == pytest.approx(min(ratio), rel=1e-6)
            assert f["reproduced"] == (min(ratio) > 1)
        else:
            assert not any("lambda" in k for k in G)
    # the Xu fit: V-shaped profile, larger in the approach (measured on the quick grid, 0.2 % / 1.8x)
    xu = {f["finding"]: f for f in F if f["model"]["friction_model"] == "xu"}
    assert xu["mu is near zero at the pitch point and grows away from it along the path"]["reproduced"] is True
    assert xu["mu is higher in the approach than in the recess (driving pinion)"]["reproduced"] is True
