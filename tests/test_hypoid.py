"""The 14-DOF hypoid pair (gear_type 'hypoid', case 'hypoid'; seed 002) against independent numbers.

* mean-point geometry: pitch angles, spiral angles and hand re-measured from the constructed point
  and axes (the pitch plane spanned by the two surface velocities), the meshing condition;
* sliding velocity of every ellipse cell under rigid rotation against seed 002's expression;
* Hertz point contact against the exact Hertz solution (elliptic integrals), the Hamrock-Dowson
  film, Xu and the mixed law of a cell against hand-typed formulas;
* rigid-kinematics limit, static force and moment balance of every body, energy balance, the
  linearised 14-DOF eigenvalues against M and K assembled here from the contact geometry;
* a tooth-contact table: the built-in geometry written as a table reproduces the built-in model,
  bad tables and stick-slip are refused with one-line ParameterErrors.
"""
from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np
import pytest
from scipy.linalg import eigh
from scipy.optimize import brentq
from scipy.special import ellipe, ellipk

from gearmesh_fmu import kernel as K
from gearmesh_fmu.friction import contact_mu_point, friction_params, hertz_point
from gearmesh_fmu.hypoid import builtin_table, hypoid_geometry, seed_sliding_velocity, write_tca
from gearmesh_fmu.model import build_model, natural_frequencies
from gearmesh_fmu.parameters import ParameterError, resolve
from gearmesh_fmu.simulation import Simulator

TCA = Path(__file__).resolve().parent / "data" / "hypoid_tca_example.csv"
Z1, Z2, E_OFF = 10, 43, 0.0317  # seed 002, typed in


def make(start=True, **ov):
    p = resolve("hypoid", overrides=ov)
    sim = Simulator(p)
    if start:
        sim.initialize(p["T_drive"], 0.0)
    return sim


def unit(v):
    return np.asarray(v, float) / np.linalg.norm(v)


# ------------------------------------------------------------------ geometry
def test_mean_point_geometry_remeasured():
    p = resolve("hypoid")
    g = hypoid_geometry(p)
    P, O1 = np.array(g.P), np.array([-E_OFF, 0.0, 0.0])
    e1, e2 = np.array(g.e1), np.array(g.e2)
    assert np.allclose(e1, [0, 1, 0]) and np.allclose(e2, [0, 0, -1])  # seed 002's spins (left hand)
    # distances to the axes = the mean pitch radii
    r1 = math.hypot(P[0] + E_OFF, P[2])
    r2 = math.hypot(P[0], P[1])
    assert r1 == pytest.approx(g.r1m, rel=1e-12) and r2 == pytest.approx(g.r2m, rel=1e-12)
    # pitch plane: spanned by the surface velocities of rigid rotation at P
    V1 = np.cross(e1, P - O1)
    V2 = Z1 / Z2 * np.cross(e2, P)
    m = unit(np.cross(V1, V2))
    g1 = unit(np.cross(m, V1))  # generatrices: in the pitch plane, across the circumferential direction
    g2 = unit(np.cross(m, V2))
    gamma1 = math.degrees(math.acos(abs(g1 @ e1)))
    Gamma2 = math.degrees(math.acos(abs(g2 @ e2)))
    assert gamma1 == pytest.approx(16.9, abs=1e-9) and Gamma2 == pytest.approx(72.7, abs=1e-9)
    # the tooth runs along the relative velocity; spiral angles against the generatrices
    t = unit(V1 - V2)
    psi1 = math.degrees(math.acos(abs(t @ g1)))
    psi2 = math.degrees(math.acos(abs(t @ g2)))
    assert psi1 == pytest.approx(45.0, abs=1e-9)
    assert psi1 - psi2 == pytest.approx(math.degrees(math.acos(math.tan(math.radians(16.9))
                                                               * math.tan(math.radians(72.7)))), abs=1e-9)
    # equal normal pitch
    assert r2 * math.cos(math.radians(psi2)) / (r1 * math.cos(math.radians(psi1))) == pytest.approx(Z2 / Z1, rel=1e-12)
    # left hand: viewed along the pinion axis the tooth turns like a left-hand helix
    rh = unit(P - np.array([-E_OFF, P[1], 0.0]))
    assert (t @ np.cross(e1, rh)) * (t @ e1) < 0
    # normal: unit, across the tooth, at the pressure angle to the pitch plane, meshing condition
    n = np.array(g.n)
    assert np.linalg.norm(n) == pytest.approx(1.0, abs=1e-14)
    assert abs(n @ t) < 1e-14
    assert math.degrees(math.asin(abs(n @ m))) == pytest.approx(22.5, abs=1e-9)
    assert abs(n @ (V1 - V2)) < 1e-15
    lam_p = e1 @ np.cross(P - np.array(g.O_P), n)
    lam_g = e2 @ np.cross(P - np.array(g.O_G), n)
    assert lam_p > 0 and lam_g / lam_p == pytest.approx(Z2 / Z1, rel=1e-12)


def test_right_hand_is_the_mirror_image():
    gl = hypoid_geometry(resolve("hypoid"))
    gr = hypoid_geometry(resolve("hypoid", overrides=dict(hand=1)))
    assert np.allclose(gr.P, np.array(gl.P) * [1, 1, -1], atol=1e-15)
    assert np.allclose(gr.e2, [0, 0, 1])
    assert gr.r_b1 == pytest.approx(gl.r_b1, rel=1e-12)


def test_inconsistent_blank_data_refused():
    with pytest.raises(ParameterError, match="pitch_angle_pinion_deg"):
        build_model(resolve("hypoid", overrides=dict(pitch_angle_pinion_deg=20.0, pitch_angle_gear_deg=75.0)))
    with pytest.raises(ParameterError, match="spiral_angle_deg"):
        build_model(resolve("hypoid", overrides=dict(spiral_angle_deg=12.0)))


# ------------------------------------------------------------------ kinematics
def test_sliding_velocity_of_every_cell_against_seed_formula():
    sim = make(start=False, friction_model="constant", mu_const=0.1)
    m = sim.model
    w = 314.159
    y = np.zeros(m.ny)
    y[m.iy_v(0):m.iy_v(0) + m.n_dof] = w * m.ratio  # rigid rotation, no deflection
    mi = np.zeros((m.n_contacts, 3), dtype=np.int64)
    mi[:, K.MI_ACTIVE] = 1
    mi[:, K.MI_FLANK] = 1
    dy = np.zeros(m.ny)
    W = m.W()
    K.evaluate(0.0, y, dy, *sim.M, mi, np.ones((m.n_contacts, 2)), sim.ext, *W)
    vs = W[0][:, K.CW_VS]
    hm = m.hypoid
    n = hm.table.n[0]
    for c in range(m.n_contacts):
        k = int(m.ci[c, K.CI_SLICE])
        r = hm.r[k, 0]
        v = seed_sliding_velocity(r, w, Z1, Z2, E_OFF)
        v_t = v - (v @ n) * n  # friction acts in the tangent plane
        assert vs[c] == pytest.approx(np.linalg.norm(v_t), rel=1e-12)
    # the middle cell is the mean point: no normal component there (meshing condition)
    mid = int(m.params["n_slices"]) // 2
    P = np.array(m.geo.P)
    assert np.allclose(hm.r[mid, 0], P, atol=1e-15)
    v = seed_sliding_velocity(P, w, Z1, Z2, E_OFF)
    assert abs(v @ n) < 1e-12 * np.linalg.norm(v)
    assert np.linalg.norm(v) == pytest.approx(3.1511, rel=1e-3)  # 10.03 mm/s per rad/s at this mean point


def test_rigid_kinematics_limit():
    errs = {}
    for ks in (1.0, 10.0, 100.0):
        sim = make(friction_model="none", k_scale=ks)
        r = sim.run(0.006, 1e-5)
        errs[ks] = float(np.abs(r["w_gear"] / r["w_pinion"] - Z1 / Z2).max())
    assert errs[10.0] < errs[1.0] and errs[100.0] < errs[10.0]
    assert errs[100.0] < errs[1.0] / 5
    assert errs[100.0] / (Z1 / Z2) < 1e-4


# ------------------------------------------------------------------ contact mechanics
def hertz_exact(F, Rx, Ry, E_red):
    """Exact Hertz point contact (Johnson, Contact Mechanics, 4.2): semi-axes a > b, p0."""
    A, B = 0.5 / Ry, 0.5 / Rx  # A < B: the long axis a lies along Ry
    def ratio(e):
        m = e * e
        k2 = 1.0 - m  # (b/a)^2
        return ((ellipe(m) / k2 - ellipk(m)) / (ellipk(m) - ellipe(m))) - B / A
    e = brentq(ratio, 1e-6, 1.0 - 1e-15)
    m = e * e
    ba = math.sqrt(1.0 - m)
    Re = 0.5 / math.sqrt(A * B)
    Estar = E_red / 2.0  # 1/E* = (1 - nu1^2)/E1 + (1 - nu2^2)/E2
    F1 = (4.0 / (math.pi * m)) ** (1 / 3) * ba ** 0.5 * ((ellipe(m) / ba ** 2 - ellipk(m))
                                                            * (ellipk(m) - ellipe(m))) ** (1 / 6)
    c = (3.0 * F * Re / (4.0 * Estar)) ** (1 / 3) * F1
    a = c / math.sqrt(ba)
    b = c * math.sqrt(ba)
    return a, b, 3.0 * F / (2.0 * math.pi * a * b)


@pytest.mark.parametrize("Ry_over_Rx", [1.0, 1.01, 5.0, 36.0, 300.0])
def test_hertz_point_against_exact_solution(Ry_over_Rx):
    """friction.hertz_point against Johnson's closed form through c = sqrt(a b) (another route through
    the same theory), the sphere formula, and the Hamrock-Brewe approximations (within their ~3 %)."""
    E_red = 2.0 / (2 * (1 - 0.3 ** 2) / 206e9)
    F, Rx = 9000.0, 0.0274
    Ry = Rx * Ry_over_Rx
    a, b, p, k = hertz_point(F, Rx, Ry, E_red)
    assert p == pytest.approx(3 * F / (2 * math.pi * a * b), rel=1e-14) and k == pytest.approx(a / b, rel=1e-14)
    if Ry_over_Rx == 1.0:  # two spheres: a = (3 F R / (4 E*))^(1/3), E* = E'/2
        a0 = (3 * F * Rx / (4 * E_red / 2)) ** (1 / 3)
        assert a == pytest.approx(a0, rel=1e-12) and b == pytest.approx(a0, rel=1e-12)
        return
    ae, be, pe = hertz_exact(F, Rx, Ry, E_red)
    assert a == pytest.approx(ae, rel=1e-8) and b == pytest.approx(be, rel=1e-8) and p == pytest.approx(pe, rel=1e-8)
    kh = 1.0339 * Ry_over_Rx ** 0.636
    eh = 1.0003 + 0.5968 / Ry_over_Rx
    R = Rx * Ry / (Rx + Ry)
    ah = (6 * kh * kh * eh * F * R / (math.pi * E_red)) ** (1 / 3)
    if Ry_over_Rx <= 100.0:  # the approximations' range
        assert a == pytest.approx(ah, rel=0.05)
    if Ry_over_Rx == 36.0:  # the hypoid cell: 1.2 % apart
        assert a == pytest.approx(ah, rel=0.015)


def test_cell_friction_against_hand_formulas():
    """contact_mu_point of one cell: Hertz p_max (from its coefficients ca, cb), the cell's pressure p_max sqrt(1 - xi^2), Xu at R = Re,
    Hamrock-Dowson H_min = 3.63 U^0.68 G^0.49 W^-0.073 (1 - exp(-0.68 k)) in the entrainment frame,
    mixed mu = mu_EHL f^1.2 + mu_bd (1 - f); all typed in here with seed 002's lubricant."""
    p = resolve("hypoid")
    fp = friction_params(p)
    E_red = 2.0 / (2 * (1 - 0.3 ** 2) / 206e9)
    F_cell, frac, xi = 1500.0, 0.1578, 0.22
    Rx, Ry, Re, Rs = 0.0274, 1.0, 0.135, 0.033
    vs, ve = 3.15, 10.4
    a, b, pmax, k = hertz_point(F_cell / frac, Rx, Ry, E_red)
    ca, cb = a / (F_cell / frac) ** (1 / 3), b / (F_cell / frac) ** (1 / 3)
    Ph = pmax * math.sqrt(1 - xi ** 2) / 1e9  # GPa
    # Xu (SPEC 6 coefficients), nu0 10 cP, S 0.07 um
    B = (-8.916465, 1.03303, 1.036077, -0.354068, 2.812084, -0.100601, 0.752755, -0.390958, 0.620305)
    SR = vs / ve
    g = SR * Ph * math.log10(10.0)
    f = B[0] + B[3] * g + B[4] * math.exp(-g) + B[8] * math.exp(0.07)
    mu_ehl = math.exp(f) * Ph ** B[1] * SR ** B[2] * ve ** B[5] * 10.0 ** B[6] * Re ** B[7]
    mu_xu, _ = contact_mu_point(2, F_cell, frac, xi, ca, cb, Re, Rs, vs, ve, fp)
    assert mu_xu == pytest.approx(mu_ehl, rel=1e-12)
    # Hamrock-Dowson, entrainment frame: U = eta0 u/(E' Re), G = alpha E', W = F/(E' Re^2)
    U = 0.010 * ve / (E_red * Re)
    G = 2.2e-8 * E_red
    Wd = (F_cell / frac) / (E_red * Re ** 2)
    ke = 1.0339 * (Rs / Re) ** 0.636
    h = Re * 3.63 * U ** 0.68 * G ** 0.49 * Wd ** -0.073 * (1 - math.exp(-0.68 * ke))
    lam = h / 0.07e-6
    fl = min(1.0, 1.21 * lam ** 0.64 / (1 + 0.37 * lam ** 1.26)) if lam < 2.26 else 1.0
    mu_mix, lam_k = contact_mu_point(3, F_cell, frac, xi, ca, cb, Re, Rs, vs, ve, fp)
    assert lam_k == pytest.approx(lam, rel=1e-12)
    assert mu_mix == pytest.approx(mu_ehl * fl ** 1.2 + 0.15 * (1 - fl), rel=1e-12)
    # orders of magnitude of this hypoid cell at 3000 rpm: ~1.3 GPa, film ~0.1-0.3 um
    assert 1.0 < pmax / 1e9 < 2.0 and 0.05e-6 < h < 0.5e-6
    # slower entrainment: thinner film, boundary share, higher mu
    mu_slow, lam_slow = contact_mu_point(3, F_cell, frac, xi, ca, cb, Re, Rs, vs / 5, ve / 5, fp)
    assert lam_slow < lam and mu_slow > mu_mix


# ------------------------------------------------------------------ statics
def _cell_point(hm, c_slice, sigma):
    """The cell's point at roll position sigma: linear between the table rows (the kernel's rule)."""
    x = min(max(sigma / (hm.sigma[1] - hm.sigma[0]), 0.0), hm.table.rows - 1.0)
    i = min(int(x), hm.table.rows - 2)
    f = x - i
    return ((1 - f) * hm.r[c_slice, i] + f * hm.r[c_slice, i + 1],
            (1 - f) * hm.table.C[i] + f * hm.table.C[i + 1])


@pytest.mark.parametrize("ov", [dict(), dict(tca_file=str(TCA))], ids=["builtin", "tca"])
def test_static_force_and_moment_balance_of_every_body(ov):
    """Balanced load (T_load = T_drive z2/z1): every body at rest in the deflected state.  Forces and
    moments assembled here from the cell forces, the contact geometry and the springs (parameters)."""
    T = 500.0
    sim = make(friction_model="none", w_pinion_start=0.0, T_drive=T, load_tau0=T * Z2 / Z1, **ov)
    m = sim.model
    p = m.params
    _, cw, aux = sim._evaluate()
    hm = m.hypoid
    q = {nm: sim.y[m.iy_phi(j)] for j, nm in enumerate(m.dof_names)}
    F = cw[:, K.CW_F]
    act = sim.mi[:, K.MI_ACTIVE] != 0
    assert np.count_nonzero(F[act] > 0) >= 2 * int(p["n_slices"]) and np.all(F[act] >= 0)
    n = hm.table.n[0]
    assert np.allclose(hm.table.n, n)  # both tables keep one normal
    X, Y, Z = np.eye(3)
    sums = {}
    scale = np.abs(F).sum()
    for side, O, sign in (("pinion", hm.O_P, -1.0), ("gear", hm.O_G, 1.0)):
        force = np.zeros(3)
        moment = np.zeros(3)  # tilt moments with the cell arms
        spin = 0.0  # spin moment with the contact point's arm (the ellipse moves with the contact)
        e = hm.e1 if side == "pinion" else hm.e2
        for c in np.flatnonzero(act):
            r, C = _cell_point(hm, int(m.ci[c, K.CI_SLICE]), cw[c, K.CW_S])
            f = sign * F[c] * n
            force += f
            moment += np.cross(r - O, f)
            spin += e @ np.cross(C - O, f)
        s = side
        bearing = -np.array([p[f"k_x_{s}"] * q[f"x_{s}"], p[f"k_y_{s}"] * q[f"y_{s}"], p[f"k_z_{s}"] * q[f"z_{s}"]])
        tilt_axes = (X, Z) if side == "pinion" else (X, Y)
        tilt = -p[f"k_tilt_{s}"] * (q[f"thx_{s}"] * tilt_axes[0] + q[f"thy_{s}"] * tilt_axes[1])
        np.testing.assert_allclose(force + bearing, 0.0, atol=1e-8 * scale)
        for ax in tilt_axes:
            assert (moment + tilt) @ ax == pytest.approx(0.0, abs=1e-8 * scale * 0.2)
        if side == "pinion":
            shaft = p["k_input_shaft"] * (q["theta_input"] - q["theta_pinion"])
        else:
            shaft = p["k_output_shaft"] * (q["theta_output"] - q["theta_gear"])
        assert spin + shaft == pytest.approx(0.0, abs=1e-8 * T)
        sums[side] = spin
    # the shafts carry the torques: the drive on the input, the load on the output
    assert p["k_input_shaft"] * (q["theta_input"] - q["theta_pinion"]) == pytest.approx(T, rel=1e-8)
    # the mesh turns the gear forward with T z2/z1 and holds the pinion back with T
    assert sums["gear"] == pytest.approx(T * Z2 / Z1, rel=1e-8)
    assert sums["pinion"] == pytest.approx(-T, rel=1e-8)
    # total normal force from the directional rotation radius (constant along these tables)
    assert F.sum() == pytest.approx(T / m.geo.r_b1, rel=1e-8)


# ------------------------------------------------------------------ energy
@pytest.mark.parametrize("ov", [
    dict(),  # built-in geometry, mixed friction, 3000 rpm
    dict(friction_model="constant", mu_const=0.1, backlash=20e-6, te_model="sine", te_amplitude=8e-6,
         T_drive=50.0, load_tau0=215.0),  # backlash separation, TE
    dict(tca_file=str(TCA), friction_model="mixed", w_pinion_start=104.72),  # table: moving point, error
], ids=["builtin_mixed", "backlash_sine_constant", "tca_mixed"])
def test_energy_balance(ov):
    sim = make(**ov)
    r = sim.run(0.01, 1e-5)
    E = r["E_kinetic"] + r["E_elastic"]
    lhs = r["W_in"] - r["W_out"] - (E - E[0])
    rhs = r["W_friction"] + r["W_damping"] + r["W_switch"] + r["W_excitation"]
    Win = r["W_in"][-1]
    assert Win > 0 and r["W_friction"][-1] > 0 and r["W_damping"][-1] > 0
    assert np.abs(lhs - rhs).max() <= 1e-4 * Win
    assert np.all(r["P_loss"] >= 0)


# ------------------------------------------------------------------ linearised system
def test_eigenvalues_against_independent_matrices():
    p = resolve("hypoid")
    m = build_model(p)
    hm = m.hypoid
    names = m.dof_names
    idx = {nm: i for i, nm in enumerate(names)}
    N = len(names)
    Mm = np.zeros((N, N))
    for s in ("pinion", "gear"):
        for kind in ("x", "y", "z"):
            Mm[idx[f"{kind}_{s}"], idx[f"{kind}_{s}"]] = p[f"m_{s}"]
        for kind in ("thx", "thy"):
            Mm[idx[f"{kind}_{s}"], idx[f"{kind}_{s}"]] = p[f"I_tilt_{s}"]
        Mm[idx[f"theta_{s}"], idx[f"theta_{s}"]] = p[f"J_{s}"]
    Mm[idx["theta_input"], idx["theta_input"]] = p["J_input"]
    Mm[idx["theta_output"], idx["theta_output"]] = p["J_output"]
    Km = np.zeros((N, N))
    for s in ("pinion", "gear"):
        for kind in ("x", "y", "z"):
            Km[idx[f"{kind}_{s}"], idx[f"{kind}_{s}"]] = p[f"k_{kind}_{s}"]
        for kind in ("thx", "thy"):
            Km[idx[f"{kind}_{s}"], idx[f"{kind}_{s}"]] = p[f"k_tilt_{s}"]
    for a, b, k in (("input", "pinion", p["k_input_shaft"]), ("output", "gear", p["k_output_shaft"])):
        i, j = idx[f"theta_{a}"], idx[f"theta_{b}"]
        Km[np.ix_([i, j], [i, j])] += k * np.array([[1, -1], [-1, 1]])
    # mesh: the mean total stiffness of the sine-shaped tooth pairs is k_max * contact ratio * 2/pi
    k_tot = p["k_tooth_pair"] * p["contact_ratio"] * 2 / math.pi
    assert m.k_mean == pytest.approx(k_tot, rel=1e-3)  # (the table's linear interpolation)
    X, Y, Z = np.eye(3)
    n, C = hm.table.n[0], hm.table.C[0]
    for k in range(int(p["n_slices"])):
        r = hm.r[k, 0]
        h = np.zeros(N)
        for s, O, sg, tilts, e in (("pinion", hm.O_P, 1.0, (X, Z), hm.e1), ("gear", hm.O_G, -1.0, (X, Y), hm.e2)):
            h[idx[f"x_{s}"]], h[idx[f"y_{s}"]], h[idx[f"z_{s}"]] = sg * n
            h[idx[f"thx_{s}"]] = sg * tilts[0] @ np.cross(r - O, n)
            h[idx[f"thy_{s}"]] = sg * tilts[1] @ np.cross(r - O, n)
            h[idx[f"theta_{s}"]] = sg * e @ np.cross(C - O, n)
        Km += m.k_mean * hm.w[k] * np.outer(h, h)
    w2 = np.sort(eigh(Km, Mm, eigvals_only=True))
    assert abs(w2[0]) < 1e-9 * w2[-1]  # the rigid rotation of the train
    np.testing.assert_allclose(natural_frequencies(m), np.sqrt(w2[1:]), rtol=1e-8)
    assert m.n_dof == 14


# ------------------------------------------------------------------ tables and refusals
def test_builtin_geometry_as_table_reproduces_builtin(tmp_path):
    p = resolve("hypoid")
    m0 = build_model(p)
    path = write_tca(tmp_path / "builtin.csv", builtin_table(m0.geo, p))
    sim0 = make(friction_model="mixed")
    sim1 = make(friction_model="mixed", tca_file=str(path))
    assert sim1.model.n_contacts == sim0.model.n_contacts
    r0 = sim0.run(0.002, 1e-5)
    r1 = sim1.run(0.002, 1e-5)
    for k in ("F_mesh", "dte", "mu_mean", "F_mesh_x", "w_gear"):
        np.testing.assert_allclose(r1[k], r0[k], rtol=1e-9, atol=1e-9 * np.abs(r0[k]).max())


def test_conjugacy_of_tables(tmp_path):
    """The example table keeps n . v = 0 along its path (no warning, the rigid rotation loads no cell:
    K_mesh . ratio = 0); a table whose normal is turned away from conjugacy is flagged."""
    from gearmesh_fmu.hypoid import read_tca
    from gearmesh_fmu.log import capture
    from gearmesh_fmu.model import mesh_stiffness_matrix
    with capture() as msgs:
        m = build_model(resolve("hypoid", overrides=dict(tca_file=str(TCA))))
    assert not msgs
    Km = mesh_stiffness_matrix(m)
    assert np.abs(Km @ m.ratio).max() < 1e-9 * np.abs(Km).max()
    t = read_tca(TCA)
    t.n = t.n + 0.1 * np.array(m.geo.t)
    bad = write_tca(tmp_path / "turned.csv", t)
    with capture() as msgs:
        build_model(resolve("hypoid", overrides=dict(tca_file=str(bad))))
    assert any("not perpendicular to the relative velocity" in x for x in msgs)


@pytest.mark.parametrize("text,match", [
    ("roll_angle,x,y\n0,0,0\n1,0,0\n2,0,0\n", "missing column"),
    ("roll_angle,x,y,z,nx,ny,nz,k,te_unloaded,Rx,Ry,ux,uy,uz,foo\n" + "0,0,0,0,1,0,0,1,0,1,1,0,1,0,0\n" * 3,
     "unknown column"),
    ("roll_angle,x,y,z,nx,ny,nz,k,te_unloaded,Rx,Ry,ux,uy,uz\n" + "0,0,0,0,1,0,0,1,0,1,1,0,1,0\n" * 3,
     "increase strictly"),
    ("roll_angle,x,y,z,nx,ny,nz,k,te_unloaded,Rx,Ry,ux,uy,uz\n0,0,0,0,1,0,0,1,0,1,1,0,1,0\n1,0,0,0,1,0,0,1,0,x,1,0,1,0\n"
     "2,0,0,0,1,0,0,1,0,1,1,0,1,0\n", "not a number"),
    ("roll_angle,x,y,z,nx,ny,nz,k,te_unloaded,Rx,Ry,ux,uy,uz\n" + "".join(
        f"{0.1 * i},-0.0292,0.1354,0.0384,0.688,0.514,0.512,1e8,0,0.027,1.0,0.69,-0.68,-0.25\n" for i in range(3)),
     "less than one pitch"),
    ("roll_angle,x,y,z,nx,ny,nz,k,te_unloaded,Rx,Ry,ux,uy,uz\n" + "".join(
        f"{0.4 * i},-0.0292,0.1354,0.0384,0.688,0.514,0.512,1e8,0,0.5,0.1,0.69,-0.68,-0.25\n" for i in range(3)),
     "Ry .* must be >= Rx"),
])
def test_bad_table_refused(tmp_path, text, match):
    f = tmp_path / "t.csv"
    f.write_text(text)
    with pytest.raises(ParameterError, match=f"tca_file.*{match}"):
        build_model(resolve("hypoid", overrides=dict(tca_file=str(f))))
    with pytest.raises(ParameterError, match="no such file"):
        build_model(resolve("hypoid", overrides=dict(tca_file=str(tmp_path / "missing.csv"))))


def test_stick_slip_refused():
    with pytest.raises(ParameterError, match=r"'stick_slip' = True is invalid for gear_type 'hypoid'"):
        build_model(resolve("hypoid", overrides=dict(stick_slip=True)))


def test_outputs_are_the_mesh_force_on_the_gear():
    sim = make(friction_model="constant", mu_const=0.1)
    o = sim.outputs()
    _, cw, aux = sim._evaluate()
    hm = sim.model.hypoid
    act = sim.mi[:, K.MI_ACTIVE] != 0
    F = cw[act, K.CW_F]
    f1 = cw[act, K.CW_F1]
    ks = sim.model.ci[act, K.CI_SLICE]
    total = (F[:, None] * hm.table.n[0]).sum(0) - (f1[:, None] * hm.es[ks, 0]).sum(0)  # on the gear
    np.testing.assert_allclose([o["F_mesh_x"], o["F_mesh_y"], o["F_mesh_z"]], total, rtol=1e-10,
                               atol=1e-10 * np.abs(total).max())
    assert o["F_mesh"] == pytest.approx(F.sum(), rel=1e-12)
    names = sim.model.out_names
    assert "q_thx_pinion" in names and "v_theta_output" in names
