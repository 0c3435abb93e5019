"""Numerical line-contact EHL (issue 9, part 1) against independent numbers.

Independent references:
* Pan & Hamrock (1989) line-contact fits H_c = 2.922 W'^-0.166 U^0.692 G^0.470 and
  H_min = 1.714 W'^-0.128 U^0.694 G^0.568 (written out here, not taken from the library);
* Hertz: p_h = sqrt(w E'/(2 pi R)), b = sqrt(8 w R/(pi E')), <x^2> = b^2/4 of the elliptic profile;
* Martin's rigid-isoviscous solution (Reynolds exit condition) by quadrature with scipy for the
  same finite inlet: w = C eta0 u_e R / h_0;
* the Eyring, Roelands and Dowson-Higginson formulas and the Greenwood-Tripp integral evaluated
  here by hand (quadrature) on the solved fields;
* a readable numpy/scipy implementation of the discrete equations (gearmesh_fmu.ehl_reference)
  solved by MINPACK, and central finite differences of the residual for the Jacobian.
"""
from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.optimize import brentq

from gearmesh_fmu import ehl
from gearmesh_fmu import ehl_reference as ref
from gearmesh_fmu.parameters import PARAMETERS, ParameterError, resolve

E_STEEL = 2.0 / (2 * (1 - 0.3 ** 2) / 206e9)
ROUGH = ehl.ehl_params(sigma=0.4e-6)  # the default oil (10 mPa.s, alpha 2.2e-8) on gear-like roughness
SMOOTH = ehl.ehl_params(sigma=1e-9)


def ph_fits(W, U, G):
    return 2.922 * W ** -0.166 * U ** 0.692 * G ** 0.470, 1.714 * W ** -0.128 * U ** 0.694 * G ** 0.568


# ------------------------------------------------------------------ film thickness vs Pan-Hamrock
@pytest.mark.parametrize("G", [2500.0, 5000.0])
def test_film_thickness_pan_hamrock(G):
    """Smooth surfaces, grid of load W' (2e-5 .. 2e-4), speed U (1e-12, 1e-11) and material G
    (via E' at alpha = 2.2e-8, eta0 = 40 mPa.s: Roelands z = 0.67): both films within 10 %."""
    alpha, eta0, R = 2.2e-8, 0.04, 0.02
    E = G / alpha
    for W in (2e-5, 1e-4, 2e-4):
        for U in (1e-12, 1e-11):
            w, ue = W * E * R, U * E * R / eta0
            ep = ehl.ehl_params(sigma=1e-9, alpha=alpha, e_red=E, eta0=eta0)
            s = ehl.solve_steady(w, R, ue, 0.0, ep, n=321)
            assert s.converged
            Hc, Hm = ph_fits(W, U, G)
            assert s.h_central / R == pytest.approx(Hc, rel=0.10), (W, U, G)
            assert s.h_min / R == pytest.approx(Hm, rel=0.10), (W, U, G)


def test_rigid_isoviscous_limit_martin():
    """E' -> inf, alpha = 0, low pressure (incompressible): h_0 = C eta0 u_e R / w with C from
    Martin's Reynolds equation integrated by quadrature for the same inlet (-20 sqrt(2 R h0))."""
    s_in = -20.0

    def P(s, se):
        he = 1 + se ** 2
        return quad(lambda t: ((1 + t * t) - he) / (1 + t * t) ** 3, s_in, s, limit=200)[0]

    se = brentq(lambda x: P(x, x), 0.1, 1.0)
    C = 24.0 * quad(lambda x: P(x, se), s_in, se, limit=200)[0]
    assert se == pytest.approx(0.4751, abs=2e-4)  # Reynolds exit of the classical solution
    ep = ehl.ehl_params(sigma=1e-12, alpha=0.0, e_red=1e17)
    w, R, ue = 200.0, 0.02, 10.0
    h0 = C * 0.01 * ue * R / w
    b, _ = ehl.hertz(w, R, 1e17)
    L = math.sqrt(2 * R * h0)
    s = ehl.solve_steady(w, R, ue, 0.0, ep, n=401, x_range=(s_in * L / b, L / b), nested=False)
    assert s.converged
    assert s.h_min == pytest.approx(h0, rel=2e-3)
    x_exit = s.x[np.nonzero(s.active > 0.5)[0][-1]]
    assert x_exit / L == pytest.approx(se, abs=2 * (s.x[1] - s.x[0]) / L)


# ------------------------------------------------------------------ dry / heavy-load limit: Hertz
def _pmax_and_half_width(s):
    q = s.p + s.p_asp
    return q.max(), math.sqrt(4.0 * np.sum(q * s.x ** 2) / np.sum(q))


@pytest.mark.parametrize("case", ["smooth heavy load", "dry (asperities, u_e -> 0)"])
def test_high_load_limit_recovers_hertz(case):
    R = 0.02
    if case == "smooth heavy load":  # W' = 5e-4, U = 1e-12
        w, ue, ep = 5e-4 * E_STEEL * R, 1e-12 * E_STEEL * R / 0.01, SMOOTH
    else:  # small roughness, almost no entrainment: the asperities and a trapped film
        w, ue, ep = 5e5, 1e-5, ehl.ehl_params(sigma=0.05e-6, ve_floor=1e-7)
    s = ehl.solve_steady(w, R, ue, 0.0, ep)
    assert s.converged
    ph = math.sqrt(w * E_STEEL / (2 * math.pi * R))
    b = math.sqrt(8 * w * R / (math.pi * E_STEEL))
    pmax, a = _pmax_and_half_width(s)
    assert pmax == pytest.approx(ph, rel=0.02)
    assert a == pytest.approx(b, rel=0.02)  # from <x^2> = b^2/4 of p_h sqrt(1 - x^2/b^2)


# ------------------------------------------------------------------ discrete mass conservation
def _face_flux(s, ep):
    """Face mass fluxes recomputed with the reference's (independent) field evaluation."""
    X, Q, H0 = s.state
    pr = ref.Problem(s.w, s.R, s.ue, ep, X.size, x_range=(X[0], X[-1]))
    f = pr.fields(Q, H0)
    _, flux = pr.reynolds(f)
    return pr, f, flux


@pytest.mark.parametrize("w, ue", [(4e5, 10.0), (1e6, 2.0)])
def test_steady_mass_flow_conservation(w, ue):
    s = ehl.solve_steady(w, 0.02, ue, 0.0, ROUGH)
    pr, f, flux = _face_flux(s, ROUGH)
    act = s.active > 0.5
    last = np.nonzero(act)[0][-1]  # last full-film node; faces 0 .. last are in the film
    q = flux[: last + 1]
    assert np.ptp(q) / q.mean() < 1e-8  # the same flux through every face of the full film
    # in the Hertz zone the flow is pure Couette: flux = rho h there (Hertz units); downstream the
    # partly filled gap carries the same flux (theta = q/(rho h) <= 1)
    i0 = int(np.argmin(np.abs(pr.X)))
    assert q.mean() == pytest.approx(f["m"][i0], rel=2e-3)
    assert np.all(q.mean() <= f["m"][last + 1:] * (1 + 1e-3))
    # dimensional: rho0 u_e h_c rho(0) per unit length, h_c the oil film at x = 0
    q_si = q.mean() * s.ue * s.b ** 2 / s.R
    assert q_si == pytest.approx(ue * s.h_central * s.rho[i0], rel=2e-3)


def test_transient_step_mass_balance():
    """Over one implicit step of a load increase the oil in the contact changes by inflow minus
    outflow (physical units, across the change of Hertz scaling between the steps)."""
    ep = ROUGH
    s0 = ehl.solve_steady(4e5, 0.02, 10.0, 0.0, ep)
    dt = 2e-6
    s1, st = ehl._transient_step(s0, dt, 5e5, 0.02, 10.0, 0.0, ep, s0.x.size, (s0.state[0][0], s0.state[0][-1]))
    assert s1.converged
    pr, f, flux = _face_flux(s1, ep)
    act = s1.active > 0.5
    last = np.nonzero(act)[0][-1]
    dx = s1.x[1] - s1.x[0]
    rho_h1 = s1.rho * s1.h
    rho_h0 = np.interp(s1.x, s0.x, s0.rho * s0.h)
    stored = np.sum((rho_h1 - rho_h0)[1: last + 1]) * dx / dt  # d/dt of the oil mass per length / rho0
    scale = s1.ue * s1.b ** 2 / s1.R  # Hertz-unit flux -> m^2/s
    net_in = (flux[0] - flux[last]) * scale
    assert stored == pytest.approx(net_in, rel=1e-6)
    assert stored < 0  # the approaching surfaces squeeze oil out


def test_reference_equations_vanish_at_a_transient_step():
    ep = ROUGH
    s0 = ehl.solve_steady(4e5, 0.02, 10.0, 0.0, ep)
    s1, st = ehl._transient_step(s0, 2e-6, 5e5, 0.021, 9.0, 0.0, ep, s0.x.size, (s0.state[0][0], s0.state[0][-1]))
    assert s1.converged
    X, Q, H0 = s1.state
    b = st["b"]
    m_old = np.interp(X * b, s0.x, s0.rho * s0.h) * s1.R / b ** 2  # previous rho h, Hertz units of step 1
    pr = ref.Problem(s1.w, s1.R, s1.ue, ep, X.size, x_range=(X[0], X[-1]), ct=b / (s1.ue * 2e-6), m_old=m_old)
    act = s1.active > 0.5
    F = pr.equations(np.append(Q, H0), act)
    f = pr.fields(Q, H0)
    assert np.abs(np.where(act, F[:-1] * pr.dX / f["m"].max(), F[:-1])).max() < 1e-8


def test_transient_constant_history_equals_steady():
    t = np.linspace(0.0, 5e-4, 6)
    r = ehl.solve_transient(t, 4e5, 10.0, 0.3, 0.02, ROUGH)
    s = ehl.solve_steady(4e5, 0.02, 10.0, 0.3, ROUGH)
    assert r.converged.all()
    for k, v in (("h_c", s.h_central), ("h_min", s.h_min), ("mu", s.mu), ("p_max", s.p_max)):
        assert np.allclose(getattr(r, k), v, rtol=1e-8), k


def test_transient_load_step_lags_and_settles():
    """After a load step the central film thins gradually (squeeze film) towards the steady film
    of the new load; out-of-mesh samples (w = 0) give mu = 0 and restart from steady state."""
    t = np.arange(0.0, 41) * 5e-6
    w = np.where(t < 2e-5, 4e5, 8e5)
    w[-3] = 0.0
    r = ehl.solve_transient(t, w, 10.0, 0.3, 0.02, ROUGH)
    assert r.converged.all()
    hc_lo = ehl.solve_steady(4e5, 0.02, 10.0, 0.3, ROUGH).h_central
    hc_hi = ehl.solve_steady(8e5, 0.02, 10.0, 0.3, ROUGH).h_central
    k = int(np.argmax(t >= 2e-5))
    assert r.h_c[k] > hc_hi * 1.01 and r.h_c[k] < hc_lo  # squeeze: not yet the new steady film
    assert r.h_c[k: -3].max() > 1.1 * hc_hi  # the thicker film entrained before the step passes
    assert r.h_c[-4] == pytest.approx(hc_hi, rel=0.02)  # ... and after ~15 transit times it is steady
    assert r.mu[-3] == 0.0 and math.isnan(r.h_c[-3])
    assert r.h_c[-2] == pytest.approx(hc_hi, rel=1e-8)


# ------------------------------------------------------------------ grid convergence
def test_grid_convergence_of_h_min():
    h = [ehl.solve_steady(4e5, 0.02, 10.0, 0.0, SMOOTH, n=n).h_min for n in (81, 161, 321, 641)]
    e = np.abs(np.diff(h))
    assert e[1] < 0.5 * e[0] and e[2] < 0.5 * e[1]  # at least first order, converging
    order = math.log2(e[1] / e[2])
    assert order > 1.3
    h_inf = h[3] + (h[3] - h[2]) / (2 ** order - 1)  # Richardson
    assert abs(h[1] / h_inf - 1) < 0.03  # the default grid (161) within 3 %


# ------------------------------------------------------------------ traction by hand
@pytest.mark.parametrize("lss", [0.0, 0.03])
def test_traction_is_the_eyring_integral(lss):
    """mu = (int tau dx + mu_bd int p_a dx)/w with tau = tau0 asinh(eta u_s/(tau0 h)) (capped at
    lss p), eta from the Roelands formula evaluated here on the solved pressure."""
    p = resolve(overrides=dict(roughness=0.4e-6, ehl_lss=lss))
    ep = ehl.ehl_params(p)
    w, R, ue, sr = 6e5, 0.02, 4.0, 0.4
    s = ehl.solve_steady(w, R, ue, sr, ep)
    assert s.converged and s.asperity_share > 1e-3  # a mixed case: both terms matter
    eta0, alpha, tau0 = p["viscosity"], p["pv_coeff"], p["ehl_tau0"]
    z = alpha * 1.96e8 / (math.log(eta0) + 9.67)
    eta = eta0 * np.exp((math.log(eta0) + 9.67) * ((1 + s.p / 1.96e8) ** z - 1))
    assert np.allclose(eta, s.eta, rtol=1e-10)
    us = sr * ue
    tau = tau0 * np.arcsinh(eta * us / (tau0 * s.h))
    if lss:
        tau = np.where(s.p > 0, np.minimum(tau, lss * s.p), tau)
    # downstream of the full film the oil fills the fraction theta = q / (rho h) of the gap
    last = np.nonzero(s.active > 0.5)[0][-1]
    theta = np.ones_like(tau)
    theta[last + 1:] = np.minimum(1.0, s.rho[last] * s.h[last] / (s.rho[last + 1:] * s.h[last + 1:]))
    dx = s.x[1] - s.x[0]
    F = np.sum(theta * tau) * dx
    Wa = np.sum(s.p_asp) * dx
    assert s.traction == pytest.approx(F, rel=1e-9)
    assert s.mu == pytest.approx((F + p["mu_boundary"] * Wa) / w, rel=1e-9)
    # in the Hertz zone the Eyring stress is in its logarithmic branch
    i0 = int(np.argmin(np.abs(s.x)))
    if not lss:
        assert tau[i0] == pytest.approx(tau0 * math.log(2 * eta[i0] * us / (tau0 * s.h[i0])), rel=1e-6)


def test_mu_nonnegative_symmetric_and_increasing_in_sr():
    s = ehl.solve_steady(4e5, 0.02, 10.0, 0.0, ROUGH)
    srs = np.array([0.0, 1e-4, 1e-3, 0.01, 0.05, 0.2, 0.5, 1.0, 2.0])
    mu = np.array([s.mu_at(x, ROUGH) for x in srs])
    mu_neg = np.array([s.mu_at(-x, ROUGH) for x in srs])
    assert np.all(mu >= 0.0)
    assert np.array_equal(mu, mu_neg)
    assert np.all(np.diff(mu) > 0)
    assert mu[0] == pytest.approx(ROUGH[ehl.EP_MU_BD] * s.asperity_share, rel=1e-12)
    # the solver gives the same with sr passed directly
    assert ehl.solve_steady(4e5, 0.02, 10.0, -0.5, ROUGH).mu == pytest.approx(mu[6], rel=1e-9)


# ------------------------------------------------------------------ oracle and Jacobian
@pytest.mark.parametrize("w, ue", [(1e5, 5.0), (4e5, 10.0)])
def test_reference_solver_agrees(w, ue):
    ep = ehl.ehl_params(sigma=0.2e-6)
    s = ehl.solve_steady(w, 0.02, ue, 0.0, ep, n=61)
    X, Q, H0 = s.state
    pr, Qr, H0r, act, ok = ref.solve(w, 0.02, ue, ep, n=61, x_range=(X[0], X[-1]))
    assert ok
    assert np.array_equal(act, s.active > 0.5)
    assert np.abs(Qr - Q).max() < 1e-8 and abs(H0r - H0) < 1e-9


def test_reference_equations_vanish_at_mixed_solution():
    """A mixed-lubrication case (lambda < 1, asperities carry load): the independently written
    discrete equations are satisfied by the compiled solution."""
    ep = ehl.ehl_params(sigma=0.4e-6)
    s = ehl.solve_steady(1e5, 0.02, 0.5, 0.0, ep)
    assert s.converged and s.lam < 1.0 and s.asperity_share > 0.02
    X, Q, H0 = s.state
    pr = ref.Problem(s.w, s.R, s.ue, ep, X.size, x_range=(X[0], X[-1]))
    act = s.active > 0.5
    F = pr.equations(np.append(Q, H0), act)
    f = pr.fields(Q, H0)
    scaled = np.where(act, F[:-1] * pr.dX / f["m"].max(), F[:-1])
    assert np.abs(scaled).max() < 1e-8 and abs(F[-1]) < 1e-10
    assert np.array_equal(pr.active_set(f), act)  # complementarity: the same cavitation set


def test_jacobian_matches_finite_differences():
    ep = ehl.ehl_params(sigma=0.3e-6)
    st = ehl._setup(4e5, 0.02, 10.0, ep, n=41)
    X, K = st["X"], st["K"]
    Q, H0 = ehl._hertz_start(X, K, st["Hc"])
    Q = Q + 0.05 * np.sin(3 * X) * (np.abs(X) < 1.2) + 0.02 * np.exp(-X ** 2) + 2e-3  # P > 0 everywhere
    n = X.size
    args = (X, K, st["dX"], st["lam_bar"], st["ph"], st["A"], ep[ehl.EP_Z], st["Sig"], st["PA"],
            ehl.gt_table(), 0.3, np.full(n, 0.05))
    act = np.zeros(n)
    F = np.zeros(n + 1)
    J = np.zeros((n + 1, n + 1))
    ehl._state(Q, H0, *args, act, F, J, False)
    Jfd = np.zeros_like(J)
    for j in range(n + 1):
        Fs = []
        for sgn in (1.0, -1.0):
            Qp, H0p = Q.copy(), H0
            if j < n:
                Qp[j] += sgn * 1e-6
            else:
                H0p += sgn * 1e-6
            Fp = np.zeros(n + 1)
            ehl._state(Qp, H0p, *args, act, Fp, np.zeros_like(J), True)
            Fs.append(Fp)
        Jfd[:, j] = (Fs[0] - Fs[1]) / 2e-6
    scale = np.abs(J).max(axis=1, keepdims=True)
    assert np.abs(J - Jfd).max(axis=None, initial=0) / scale.max() < 1e-6
    assert (np.abs(J - Jfd) / scale).max() < 1e-4


# ------------------------------------------------------------------ constitutive laws
def test_greenwood_tripp_and_mean_gap_by_quadrature():
    tab = ehl.gt_table()
    for lam in (-12.0, -7.3, -2.5, 0.0, 0.7, 2.0, 3.5):
        F = quad(lambda s: (s - lam) ** 2.5 * math.exp(-s * s / 2) / math.sqrt(2 * math.pi), lam, np.inf)[0]
        f, df = ehl.gt_f52(lam, tab)
        assert f == pytest.approx(F, rel=2e-3 if lam < ehl.GT_L0 else 1e-7)
        F32 = quad(lambda s: (s - lam) ** 1.5 * math.exp(-s * s / 2) / math.sqrt(2 * math.pi), lam, np.inf)[0]
        assert df == pytest.approx(-2.5 * F32, rel=2e-3 if lam < ehl.GT_L0 else 1e-5)
        g = quad(lambda s: (lam - s) * math.exp(-s * s / 2) / math.sqrt(2 * math.pi), -np.inf, lam)[0]
        assert ehl.mean_gap(lam)[0] == pytest.approx(g, rel=1e-9 if lam > -5 else 1e-6, abs=1e-300)
    # Dowson-Higginson at 1 GPa: 1 + 0.6/(1 + 1.7); Roelands slope at p = 0 is alpha
    assert ehl.dowson_higginson(1e9)[0] == pytest.approx(1 + 0.6 / 2.7, rel=1e-14)
    z = ehl.roelands_z(0.01, 2.2e-8)
    d = (ehl.roelands(1.0, math.log(0.01) + 9.67, z)[0] - 1.0) / 1.0
    assert d == pytest.approx(2.2e-8, rel=1e-6)


# ------------------------------------------------------------------ table fast path
SMALL = dict(w_range=(1e5, 1e6), ue_range=(2.0, 20.0), R_range=(0.01, 0.04), n_w=5, n_ue=5, n_R=4)


@pytest.fixture(scope="module")
def small_table():
    """A table over a gear-like box at the default table's density per decade."""
    return ehl.build_table(ROUGH, **SMALL)


def test_table_reproduces_nodes_and_bounds_interpolation_error(small_table):
    T = small_table
    assert T.converged.all()
    W, U, Rs, SR = T.axes()
    # at the nodes: the solver's value (exactly up to the exp/log round trip)
    for (i, j, k, q) in [(0, 0, 0, 0), (2, 3, 1, 7), (4, 4, 2, 20), (1, 2, 2, 13)]:
        m, lam = ehl.ehl_table_mu(W[i], Rs[k], SR[q] * U[j], U[j], T.ax, T.tab)
        assert m == pytest.approx(T.mu[i, j, k, q], rel=1e-12)
        assert lam == pytest.approx(T.lam[i, j, k], rel=1e-12)
    # between the nodes: against the solver (measured bound, see docs/ehl.md)
    rng = np.random.default_rng(7)
    err = []
    for _ in range(12):
        w = 10 ** rng.uniform(5, 6)
        ue = 10 ** rng.uniform(math.log10(2), math.log10(20))
        R = 10 ** rng.uniform(-2, math.log10(0.04))
        sr = 10 ** rng.uniform(-1.3, math.log10(2))  # SR >= 0.05
        s = ehl.solve_steady(w, R, ue, sr, ROUGH)
        m, _ = ehl.ehl_table_mu(w, R, sr * ue, ue, T.ax, T.tab)
        err.append(m / s.mu - 1)
    assert np.abs(err).max() < 0.02
    # guards: no load, reversed sliding, clamped outside the box
    assert ehl.ehl_table_mu(0.0, 0.02, 1.0, 10.0, T.ax, T.tab) == (0.0, 0.0)
    a = ehl.ehl_table_mu(3e5, 0.02, 1.0, 10.0, T.ax, T.tab)
    assert ehl.ehl_table_mu(3e5, 0.02, -1.0, -10.0, T.ax, T.tab) == a
    assert ehl.ehl_table_mu(1e9, 0.02, 1.0, 10.0, T.ax, T.tab) == ehl.ehl_table_mu(1e6, 0.02, 1.0, 10.0, T.ax, T.tab)


def test_table_save_load_and_cache(small_table, tmp_path):
    T = small_table
    p = T.save(tmp_path / "t.npz")
    T2 = ehl.EhlTable.load(p)
    assert np.array_equal(T2.tab, T.tab) and np.array_equal(T2.ax, T.ax) and T2.key == T.key
    spec = SMALL
    assert T.key == ehl.table_key(ROUGH, **spec)
    (tmp_path / f"ehl_table_{T.key}.npz").write_bytes(p.read_bytes())
    T3 = ehl.get_table(ROUGH, directory=tmp_path, **spec)  # from the cache: no build
    assert T3.build_time == T.build_time and np.array_equal(T3.tab, T.tab)
    other = ROUGH.copy()
    other[ehl.EP_TAU0] *= 2
    assert ehl.table_key(other, **spec) != T.key


# ------------------------------------------------------------------ inputs, parameters, CLI
def test_bad_inputs_raise_parameter_error():
    for args, name in (((-1.0, 0.02, 10.0), "'w'"), ((1e5, 0.0, 10.0), "'R'"),
                       ((1e5, 0.02, float("nan")), "'ue'"), ((1e5, 0.02, 1.0, 2.5), "'sr'")):
        with pytest.raises(ParameterError, match=name):
            ehl.solve_steady(*args, ep=SMOOTH)
    with pytest.raises(ParameterError, match="e_red"):
        ehl.ehl_params(e_red=-1.0)
    with pytest.raises(ParameterError, match="'t'"):
        ehl.solve_transient([0.0, 0.0], 1e5, 1.0, 0.0, 0.02, SMOOTH)


def test_registry_declares_the_ehl_inputs():
    for name, unit in (("ehl_roelands_z", "1"), ("ehl_tau0", "Pa"), ("ehl_lss", "1"),
                       ("ehl_asperity_nbs", "1"), ("ehl_asperity_sigma_beta", "1"), ("ehl_grid_points", "1"),
                       ("ehl_x_inlet", "1"), ("ehl_x_outlet", "1")):
        par = PARAMETERS[name]
        assert par.unit == unit and par.description and par.group == "ehl"
    # the law 'ehl' is friction_model code 4 (the FMU's Integer; tests/test_ehl_law.py runs it)
    assert PARAMETERS["friction_model"].choices.index("ehl") == 4
    with pytest.raises(ParameterError, match="ehl_tau0"):
        resolve(overrides=dict(ehl_tau0=-1.0))
    ep = ehl.ehl_params(resolve(overrides=dict(ehl_roelands_z=0.6, viscosity=0.02)))
    assert ep[ehl.EP_Z] == 0.6 and ep[ehl.EP_ETA0] == 0.02


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "gearmesh_fmu.cli", "ehl", *args], capture_output=True,
                          text=True, timeout=300)


def test_cli_ehl_json_and_plot(tmp_path):
    png = tmp_path / "ehl.png"
    p = _cli("--w", "4e5", "--R", "0.02", "--ue", "10", "--sr", "0.3", "--viscosity", "0.01", "--alpha", "2.2e-8",
             "--E-reduced", str(E_STEEL), "--roughness", "0.4e-6", "--json", "--plot", str(png))
    assert p.returncode == 0, p.stderr
    d = json.loads(p.stdout)
    assert set(d) == {"h_central", "h_min", "p_max", "mu", "converged", "iterations"}
    s = ehl.solve_steady(4e5, 0.02, 10.0, 0.3, ROUGH)
    assert d["converged"] and d["h_central"] == pytest.approx(s.h_central, rel=1e-9)
    assert d["mu"] == pytest.approx(s.mu, rel=1e-9)
    assert png.stat().st_size > 10000


def test_cli_ehl_bad_input_one_line_exit_2(capsys):
    from gearmesh_fmu.cli import main
    for bad, word in ((("--w", "-3", "--R", "0.02", "--ue", "1"), "'w'"),
                      (("--w", "abc", "--R", "0.02", "--ue", "1"), "--w"),
                      (("--R", "0.02", "--ue", "1"), "--w"),
                      (("--w", "1e5", "--R", "0.02", "--ue", "1", "--sr", "2.5"), "'sr'"),
                      (("--w", "1e5", "--R", "0.02", "--ue", "1", "--E-reduced", "0"), "e_red"),
                      (("--w", "1e5", "--R", "0.02", "--ue", "1", "--viscosity", "-1"), "viscosity")):
        assert main(["ehl", *bad]) == 2
        err = capsys.readouterr().err
        assert word in err and len(err.strip().splitlines()) == 1, err
