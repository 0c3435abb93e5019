"""sweep study (seed 003): summary numbers against independent recomputation from the saved data."""
from __future__ import annotations

import math

import numpy as np
import pytest

from gearmesh_fmu.studies import runner
from gearmesh_fmu.studies import sweep as sw


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    out = tmp_path_factory.mktemp("sweep")
    args = runner.default_args(out=str(out), quick=True, no_progress=True, workers=2)
    for k, v in dict(omega_min=None, omega_max=None, omega_step=None, transient_periods=None,
                     record_periods=None, samples_per_period=64, friction="xu", set=[], mirror=True).items():
        setattr(args, k, v)
    return out, sw.run(args)


def _chain(out, name):
    rows = [r for r in runner.read_csv(out / "sweep.csv") if r["chain"] == name]
    rows.sort(key=lambda r: r["order"])
    return rows


def _hysteresis(up_rows, down_rows, fraction, differ):
    # independent of sweep.hysteresis: plain loops over the grid. Returns None when the two sweeps
    # agree everywhere (single-valued, no jump), else (jump_up, jump_down) of the loop with the
    # largest difference (None for an end beyond the grid or without a jump)
    up = {round(r["omega"], 9): r["Delta_pp"] for r in up_rows}
    dn = {round(r["omega"], 9): r["Delta_pp"] for r in down_rows}
    g = sorted(o for o in up if o in dn and up[o] == up[o] and dn[o] == dn[o])
    scale = max(max(abs(up[o]) for o in g), max(abs(dn[o]) for o in g))
    flag = [abs(up[o] - dn[o]) > differ * scale for o in g]
    if not any(flag):
        return None
    runs, i = [], 0
    while i < len(g):
        if flag[i]:
            j = i
            while j + 1 < len(g) and flag[j + 1]:
                j += 1
            runs.append((i, j))
            i = j + 1
        else:
            i += 1
    a, b = max(runs, key=lambda ab: max(abs(up[g[k]] - dn[g[k]]) for k in range(ab[0], ab[1] + 1)))
    sign = 1 if sum(up[g[k]] - dn[g[k]] for k in range(a, b + 1)) > 0 else -1
    ju = jd = None
    if b + 1 < len(g):
        step = up[g[b + 1]] - up[g[b]]
        if abs(step) > fraction * scale and step * sign < 0:
            ju = 0.5 * (g[b] + g[b + 1])
    if a > 0:
        step = dn[g[a - 1]] - dn[g[a]]
        if abs(step) > fraction * scale and step * sign > 0:
            jd = 0.5 * (g[a - 1] + g[a])
    return ju, jd


def test_hysteresis_band_recomputed_from_the_saved_curves(quick):
    out, s = quick
    for fr in ("none", s["friction_model_with_friction"]):
        ref = _hysteresis(_chain(out, f"{fr}_up"), _chain(out, f"{fr}_down"), s["jump_fraction"],
                          s["differ_fraction"])
        h = s["hysteresis"][fr]
        if ref is None:
            assert h["hysteresis"] is False and h["band"] is None
            assert h["jump_up_sweep_omega"] is None and h["jump_down_sweep_omega"] is None
            assert s["chains"][f"{fr}_up"]["jump"] is None and s["chains"][f"{fr}_down"]["jump"] is None
            continue
        up, down = ref
        assert h["hysteresis"] is True
        if up is not None:
            assert h["jump_up_sweep_omega"] == pytest.approx(up)
        if down is not None:
            assert h["jump_down_sweep_omega"] == pytest.approx(down)
        if up is not None and down is not None:
            assert h["band"] == pytest.approx(up - down, abs=1e-12)


def test_findings_recomputed_from_the_saved_curves(quick):
    """The findings list (our damping reading and the source study's, c = xi sqrt(k m)) from the
    saved chains: bands by the independent loop above, friction ratios by hand."""
    out, s = quick
    fr = s["friction_model_with_friction"]
    F = s["findings"]
    assert all(set(f) == {"seed", "finding", "model", "value", "reproduced", "why"} for f in F)
    jumps = [f for f in F if f["finding"].startswith("primary resonance")]
    assert [f["model"]["damping_convention"] for f in jumps] == ["two_xi", "xi"]
    for f, prefix in zip(jumps, ("", "mirror_")):
        ref = _hysteresis(_chain(out, prefix + "none_up"), _chain(out, prefix + "none_down"), s["jump_fraction"],
                          s["differ_fraction"])
        if ref is None:
            assert f["value"]["band"] is None and f["reproduced"] is False
        else:
            up, down = ref
            assert f["value"]["jump_up"] == pytest.approx(up) and f["value"]["band"] == pytest.approx(up - down)
            assert f["reproduced"] == (abs(up - 0.89) <= 0.03)
    # the source study's reading reproduces the jump and the band (measured 0.8825 / 0.05)
    assert jumps[1]["reproduced"] is True and 0.03 <= jumps[1]["value"]["band"] <= 0.065
    # amplitude reduction by friction in the low band: mean ratio over the up sweep, by hand
    low = [f for f in F if "low" in f["finding"]][0]
    a = {r["omega"]: r["Delta_pp"] for r in _chain(out, "none_up")}
    b = {r["omega"]: r["Delta_pp"] for r in _chain(out, f"{fr}_up")}
    ratio = np.mean([b[o] / a[o] for o in a if o < 0.89])
    assert low["value"]["mean_ratio_friction_over_none"] == pytest.approx(ratio, rel=1e-9)
    assert low["reproduced"] == (ratio < 0.95)
    assert (out / "mirror_flank.png").exists()


def test_default_grid_resolves_the_flank():
    args = runner.default_args(quick=False)
    cfg = sw.config(args)
    g = np.array(cfg["omegas"])
    fl = g[(g >= 0.8 - 1e-9) & (g <= 0.96 + 1e-9)]
    assert np.max(np.diff(fl)) <= 0.005 + 1e-12 and fl[0] == pytest.approx(0.8) and fl[-1] == pytest.approx(0.96)
    assert np.max(np.diff(g)) == pytest.approx(0.02) and g[0] == pytest.approx(0.3) and g[-1] == pytest.approx(2.0)
    assert cfg["mirror_omegas"][0] == pytest.approx(0.8) and len(cfg["mirror_omegas"]) == 33


def test_sweeps_are_sequential_up_and_down(quick):
    out, s = quick
    for fr in ("none", s["friction_model_with_friction"]):
        up = [r["omega"] for r in _chain(out, f"{fr}_up")]
        down = [r["omega"] for r in _chain(out, f"{fr}_down")]
        assert up == sorted(up) and down == sorted(down, reverse=True) and sorted(up) == sorted(down)
        # the drive holds the set-point: mean pinion speed = Omega omega_n / z1
        for r in _chain(out, f"{fr}_up"):
            assert r["w_pinion_mean"] == pytest.approx(r["omega"] * s["omega_n_rad_s"] / 25, rel=2e-3)


def test_contact_state_agrees_with_saved_minimum_deflection(quick):
    out, s = quick
    B2 = s["backlash_2B_m"]
    rows = runner.read_csv(out / "sweep.csv")
    seen = set()
    for r in rows:
        dmin = r["delta_min_m"]
        expect = "no_impact" if dmin >= 0 else ("single_sided_impact" if dmin >= -B2 else "double_sided_impact")
        assert r["state"] == expect
        seen.add(expect)
        # the minimum over both halves is never above the minimum of the mean deflection
        assert dmin <= r["Delta_min"] * s["B_m"] + 1e-9 * s["B_m"]
        assert r["Delta_max"] - r["Delta_min"] == pytest.approx(r["Delta_pp"], rel=1e-9)
        if expect == "no_impact":
            assert r["free_flight_fraction"] == 0.0
        else:
            assert r["free_flight_fraction"] > 0.0
    assert "no_impact" in seen  # far from resonance the teeth stay in contact
    counts = {st: 0 for st in sw.STATES}
    for r in _chain(out, "none_up"):
        counts[r["state"]] += 1
    assert s["chains"]["none_up"]["state_counts"] == counts


def test_mean_deflection_is_the_static_one_far_below_resonance(quick):
    out, s = quick
    r = _chain(out, "none_up")[0]
    assert r["omega"] <= 0.35
    assert r["Delta_mean"] * s["B_m"] == pytest.approx(s["static_normal_deflection_m"], rel=0.1)


def test_poincare_of_the_period_one_response_at_resonance(quick):
    out, s = quick
    z = np.load(out / "portraits.npz")
    px = z["none_up__poincare_1.0000_Delta"]
    D = z["none_up__portrait_1.0000_Delta"]
    assert px.size >= 10
    assert np.ptp(px) < 0.05 * np.ptp(D)  # one point per mesh period: a period-1 orbit
    for name in ("amplitude_frequency.png", "portraits.png"):
        assert (out / name).stat().st_size > 10_000


def test_linear_peak_at_the_mesh_mode():
    """Small TE, no backlash contact (teeth never separate): the response peaks at the linearised
    8-DOF mesh mode, expressed in Omega = omega_mesh / omega_n."""
    step = 0.04
    cfg = {"case": sw.CASE, "overrides": {"te_amplitude": 0.5e-6, "k_eps1": 0.0},
           "omegas": sw.omega_grid(0.9, 1.4, step, extra=()).tolist(),
           "transient_periods": 40, "record_periods": 20, "samples_per_period": 32, "friction": "none"}
    r = sw.run_chain({"friction": "none", "omegas": cfg["omegas"]}, cfg)
    assert all(st == "no_impact" for st in r["state"])
    peak = r["omega"][int(np.argmax(r["Delta_pp"]))]
    # damped, acceleration-type (m e'') excitation: |H| ~ Omega^2 / |1 - Omega^2 + 2 i xi Omega|
    xi = 0.145
    expected = r["omega_mesh_mode"] / math.sqrt(1 - 2 * xi * xi)
    assert abs(peak - expected) <= 1.5 * step
    # and the first-order definition: omega_n = sqrt(k_mean cos^2(beta_b) / m_e)
    from gearmesh_fmu.model import build_model
    m = build_model(sw.chain_params(cfg, "none", 1.0))
    assert r["omega_n"] == pytest.approx(math.sqrt(m.k_mean / (m.m_e / math.cos(m.geo.beta_b) ** 2)), rel=1e-12)


def test_sweep_on_the_24dof_model(tmp_path):
    """--dofs 24: the same sweep on the herringbone with its halves as four 6-DOF bodies.  Far
    below resonance the mean deflection of both halves is the static one (the torque shared
    equally by the symmetric halves), as for the 8-DOF model."""
    out = tmp_path / "sweep24"
    args = runner.default_args(out=str(out), quick=True, no_progress=True, workers=2)
    for k, v in dict(omega_min=0.3, omega_max=0.4, omega_step=0.1, transient_periods=20,
                     record_periods=10, samples_per_period=32, friction="xu", set=[], dofs=24).items():
        setattr(args, k, v)
    s = sw.run(args)
    assert s["case"] == "herringbone_marine_24dof" and s["n_dof"] == 24
    rows = [r for r in runner.read_csv(out / "sweep.csv") if r["chain"] == "none_up" and abs(r["omega"] - 0.3) < 1e-9]
    static = s["static_normal_deflection_m"] / s["B_m"]
    assert rows[0]["Delta_mean"] == pytest.approx(static, rel=0.1)


def test_contact_deflection_of_a_tilted_24dof_pinion():
    """deflections(): with 6-DOF bodies the lowest deflection of the contacts in mesh, not the
    mid-face value, sets the contact state.  A pure tilt alpha of the left pinion half (thx: a
    rotation about -x of the mesh frame, like the x DOF) moves its contact point
    r = (r_b1, T1A + s, b) along the normal n = (0, cos b_b, h sin b_b) by
    -alpha (r x n)_x = -alpha ((T1A + s) h sin b_b - b cos b_b) (hand value); the right half stays at 0."""
    from gearmesh_fmu import kernel as K
    from gearmesh_fmu.model import build_model, contact_positions
    from gearmesh_fmu.parameters import resolve
    m = build_model(resolve("herringbone_marine_24dof", overrides={"te_model": "none", "n_slices": 5}))
    g = m.geo
    th = np.linspace(0.0, 3.0 * g.p_bt / g.r_b1, 301)
    alpha = 2e-5
    res = {"phi_pinion": th}
    for j, d in enumerate(m.dof_names):
        res[f"q_{d}"] = m.ratio[j] * th + (alpha if d == "thx_pinion_L" else 0.0)
    df = sw.deflections(res, m)
    s, _ = contact_positions(m, th)
    act = (s >= 0.0) & (s <= g.g_alpha)
    left = m.ci[:, K.CI_HALF] == 0
    cb, sb = math.cos(g.beta_b), math.sin(g.beta_b)
    hand = m.cs[:, K.CS_H]
    d_hand = np.where(left, -alpha * ((g.T1A + s) * hand * sb - m.cs[:, K.CS_B] * cb), 0.0)
    lo = np.where(act, d_hand, np.inf).min(axis=1)
    hi = np.where(act, d_hand, -np.inf).max(axis=1)
    np.testing.assert_allclose(df["contact_min"], lo, rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose(df["contact_spread"], hi - lo, rtol=1e-9, atol=1e-15)
    assert df["contact_min"].min() < df["halves"].min() - 0.1 * alpha * g.b  # the edge lies below the mid-face value


def test_sweep_24dof_friction_and_states_from_the_csv(tmp_path):
    """--dofs 24, summary.json: the friction effect of the low band and every point's contact
    state recomputed from sweep.csv (independent of _friction_effect() / classify())."""
    out = tmp_path / "sweep24f"
    args = runner.default_args(out=str(out), quick=True, no_progress=True, workers=2)
    for k, v in dict(omega_min=0.3, omega_max=0.4, omega_step=0.1, transient_periods=20, record_periods=10,
                     samples_per_period=32, friction="constant", set=["mu_const=0.3"], dofs=24).items():
        setattr(args, k, v)
    s = sw.run(args)
    rows = runner.read_csv(out / "sweep.csv")
    for d in ("up", "down"):
        a = {round(r["omega"], 8): r["Delta_pp"] for r in rows if r["chain"] == f"none_{d}"}
        b = {round(r["omega"], 8): r["Delta_pp"] for r in rows if r["chain"] == f"constant_{d}"}
        ratio = np.mean([b[o] / a[o] for o in a if o < 0.89])
        assert s["friction_effect"]["low (Omega < 0.89)"][d]["mean_ratio"] == pytest.approx(ratio, rel=1e-12)
    B2 = s["backlash_2B_m"]
    for r in rows:
        dm = r["delta_min_m"]
        assert r["state"] == ("no_impact" if dm >= 0 else "single_sided_impact" if dm >= -B2 else "double_sided_impact")
        assert 0.0 <= r["contact_spread_max_m"] < 0.05 * B2  # tilts spread the deflection along the lines, slightly
