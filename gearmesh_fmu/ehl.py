"""Numerical line-contact EHL (mixed lubrication) and the friction it gives (friction law ``ehl``).

Each contact (a slice of a tooth pair) is treated as an infinitely long line contact with its own
reduced radius R, load per unit length w, entrainment speed u_e = (u1 + u2)/2 and slide-to-roll
ratio SR = (u1 - u2)/u_e.  The model (equations in docs/ehl.md):

* Reynolds equation in the rolling direction x, isothermal, with the squeeze term
  ``d/dx(rho hT^3/(12 eta) dp/dx) = u_e d(rho hT)/dx + d(rho hT)/dt``;
* Roelands viscosity ``eta = eta0 exp{(ln eta0 + 9.67)[(1 + p/p0)^z - 1]}``, p0 = 1.96e8 Pa
  (z derived from the pressure-viscosity coefficient alpha unless given:
  ``z = alpha p0 / (ln eta0 + 9.67)``, eta0 in Pa.s);
* Dowson-Higginson density ``rho/rho0 = 1 + 0.6e-9 p / (1 + 1.7e-9 p)`` (p in Pa);
* film ``h(x) = h0 + x^2/(2R) + v(x)``, v the elastic deflection of the two half-spaces under the
  *total* pressure q = p + p_a, ``v = -(4/(pi E')) int q(s) ln|x - s| ds``, discretised with the
  exact influence coefficients of piecewise-constant pressure;
* mixed lubrication (Greenwood-Tripp): h is the separation of the mean planes of the rough
  surfaces (composite RMS sigma, Gaussian heights).  The asperities carry
  ``p_a = K E' F_5/2(h/sigma)``, ``K = (8 sqrt 2 / 15) pi (n beta sigma)^2 sqrt(sigma/beta)``;
  the oil fills the mean gap ``hT = sigma [lam Phi(lam) + phi(lam)]`` (lam = h/sigma), which
  tends to h for lam > 3 and stays positive when the mean planes overlap;
* load balance ``int (p + p_a) dx = w`` through the rigid separation h0; cavitation p >= 0 as a
  complementarity condition (Reynolds' exit condition emerges);
* traction: Eyring shear ``tau = tau0 asinh(eta u_s / (tau0 hT))`` of the Couette flow
  (u_s = SR u_e), optionally limited to ``lss p``, integrated over the film, plus boundary
  friction ``mu_bd p_a`` on the asperities; ``mu = (int tau dx + mu_bd int p_a dx) / w``.

Nondimensionalisation (Hertz): X = x/b, P = p/p_h, H = h R/b^2, with b = sqrt(8 w R/(pi E')),
p_h = sqrt(w E'/(2 pi R)).  Then ``d/dX(eps dP/dX) - d(rho H)/dX - dT(rho H) = 0``,
``eps = rho H^3/(eta lam_bar)``, ``lam_bar = 12 eta0 u_e R^2/(b^3 p_h)``, ``H = H0 + X^2/2 -
(1/pi) int Q ln|X - X'| dX'``, ``int Q dX = pi/2``.

Method: the total pressure Q and H0 are the unknowns (so the film is explicit in them), finite
volumes with second-order upwinding of the wedge term, and a damped (semismooth) Newton method
with the dense Jacobian, the cavitation condition min(P, -c R) = 0 deciding per node between the
Reynolds equation and P = 0.  The Jacobian is assembled in O(N^2) from a banded part times the
influence matrix and factorised by LAPACK; a steady solution from the Hertzian start takes
~6-12 iterations (see docs/ehl.md and benchmarks/ehl_solver.py).

The numba functions take only floats, ints and arrays; ``ehl_reference.py`` holds a readable
numpy oracle of the same discrete equations.  Fast path for long runs: :func:`build_table` /
:func:`ehl_table_mu` (a mu(w, u_e, R, SR) table from the steady solver, interpolated like
``friction.xu_mu_scalar``).  Along one contact's load/speed history: :func:`solve_transient`.
"""
from __future__ import annotations

import hashlib
import json
import math
import os
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ._jit import njit
from .parameters import ParameterError

# --------------------------------------------------------------------------- constants
ROELANDS_P0 = 1.96e8  # Pa
ROELANDS_ETA_INF = 9.67  # ln(eta_inf [Pa.s]) = -9.67 (eta_inf = 6.31e-5 Pa.s)
DH_A, DH_B = 0.6e-9, 1.7e-9  # Dowson-Higginson density constants [1/Pa]
GT_COEF = 8.0 * math.sqrt(2.0) / 15.0 * math.pi  # Greenwood-Tripp constant with E' = 2/(...)
EXP_CAP = 600.0  # cap on the Roelands exponent (viscosity ratio ~ 1e260; eps underflows anyway)

# layout of the EHL parameter vector ``ep`` (floats) handed to the compiled solver
(EP_E_RED, EP_ETA0, EP_ALPHA, EP_Z, EP_TAU0, EP_SIGMA, EP_NBS, EP_SB, EP_MU_BD, EP_VE_FLOOR,
 EP_LSS, EP_N, EP_X_IN, EP_X_OUT, EP_TOL, EP_MAXIT) = range(16)
N_EP = 16

# --------------------------------------------------------------------------- parameters


def roelands_z(eta0: float, alpha: float, z: float = 0.0) -> float:
    """Roelands index: ``z`` if > 0, else the value matching alpha at p = 0:
    ``z = alpha p0 / (ln eta0 + 9.67)`` (eta0 in Pa.s)."""
    if z > 0.0:
        return z
    A = math.log(eta0) + ROELANDS_ETA_INF
    if A <= 0.0:
        raise ParameterError(f"parameter 'viscosity' = {eta0!r} is invalid for the Roelands law: "
                             f"expected > {math.exp(-ROELANDS_ETA_INF):.3g} Pa.s")
    return alpha * ROELANDS_P0 / A


def ehl_params(p=None, **kw) -> np.ndarray:
    """The float vector ``ep`` from a resolved parameter dict (``parameters.resolve``) and/or
    keyword overrides (e_red, eta0, alpha, z, tau0, sigma, nbs, sigma_beta, mu_bd, ve_floor, lss,
    n, x_in, x_out, tol, max_iter)."""
    from .friction import reduced_modulus
    from .parameters import resolve
    if p is None:
        p = resolve()
    v = dict(
        e_red=reduced_modulus(p["E_pinion"], p["nu_pinion"], p["E_gear"], p["nu_gear"]),
        eta0=p["viscosity"], alpha=p["pv_coeff"], z=p["ehl_roelands_z"], tau0=p["ehl_tau0"],
        sigma=p["roughness"], nbs=p["ehl_asperity_nbs"], sigma_beta=p["ehl_asperity_sigma_beta"],
        mu_bd=p["mu_boundary"], ve_floor=p["ve_floor"], lss=p["ehl_lss"], n=p["ehl_grid_points"],
        x_in=p["ehl_x_inlet"], x_out=p["ehl_x_outlet"], tol=1e-9, max_iter=60)
    for k, x in kw.items():
        if k not in v:
            raise ParameterError(f"unknown EHL input {k!r}; expected one of {', '.join(v)}")
        if x is not None:
            v[k] = x
    what = dict(e_red="reduced modulus E' [Pa]", eta0="viscosity [Pa.s]", sigma="roughness [m]",
                tau0="Eyring stress [Pa]", nbs="n beta sigma", sigma_beta="sigma/beta",
                ve_floor="entrainment speed floor [m/s]", alpha="pressure-viscosity coefficient [1/Pa]",
                z="Roelands index", mu_bd="boundary friction coefficient", lss="limiting shear coefficient")
    for k in ("e_red", "eta0", "sigma", "tau0", "nbs", "sigma_beta", "ve_floor", "alpha", "z", "mu_bd", "lss"):
        try:
            x = float(v[k])
        except (TypeError, ValueError):
            x = float("nan")
        strict = k in ("e_red", "eta0", "sigma", "tau0", "nbs", "sigma_beta", "ve_floor")
        if not (math.isfinite(x) and (x > 0.0 if strict else x >= 0.0)):
            raise ParameterError(f"EHL input {k!r} ({what[k]}) = {v[k]!r} is invalid: expected a finite "
                                 f"number {'> 0' if strict else '>= 0'}")
    if int(v["n"]) < 21:
        raise ParameterError(f"EHL input 'n' = {v['n']!r} is invalid: expected an integer >= 21")
    ep = np.zeros(N_EP)
    ep[EP_E_RED] = v["e_red"]
    ep[EP_ETA0] = v["eta0"]
    ep[EP_ALPHA] = v["alpha"]
    ep[EP_Z] = roelands_z(v["eta0"], v["alpha"], v["z"])
    ep[EP_TAU0] = v["tau0"]
    ep[EP_SIGMA] = v["sigma"]
    ep[EP_NBS] = v["nbs"]
    ep[EP_SB] = v["sigma_beta"]
    ep[EP_MU_BD] = v["mu_bd"]
    ep[EP_VE_FLOOR] = v["ve_floor"]
    ep[EP_LSS] = v["lss"]
    ep[EP_N] = int(v["n"])
    ep[EP_X_IN] = v["x_in"]
    ep[EP_X_OUT] = v["x_out"]
    ep[EP_TOL] = v["tol"]
    ep[EP_MAXIT] = int(v["max_iter"])
    return ep


# --------------------------------------------------------------------------- closed forms


def hertz(w: float, R: float, E_red: float) -> tuple[float, float]:
    """Hertzian half-width b = sqrt(8 w R/(pi E')) [m] and maximum pressure p_h = 2w/(pi b) [Pa]."""
    b = math.sqrt(8.0 * w * R / (math.pi * E_red))
    return b, 2.0 * w / (math.pi * b)


def dimensionless(w, R, ue, eta0, alpha, E_red):
    """Load, speed and material parameters W' = w/(E'R), U = eta0 u_e/(E'R), G = alpha E'."""
    return w / (E_red * R), eta0 * ue / (E_red * R), alpha * E_red


def pan_hamrock(w, R, ue, eta0, alpha, E_red):
    """Pan & Hamrock (1989) line-contact fits: central and minimum film thickness [m].

    H_c = 2.922 W'^-0.166 U^0.692 G^0.470,  H_min = 1.714 W'^-0.128 U^0.694 G^0.568,  H = h/R.
    """
    W, U, G = dimensionless(w, R, ue, eta0, alpha, E_red)
    return (R * 2.922 * W ** -0.166 * U ** 0.692 * G ** 0.470,
            R * 1.714 * W ** -0.128 * U ** 0.694 * G ** 0.568)


# --------------------------------------------------------------------------- Greenwood-Tripp
GT_L0, GT_L1, GT_DL = -10.0, 8.0, 0.01


def gt_integral(n: float, lam):
    """F_n(lam) = (2 pi)^-1/2 int_lam^inf (s - lam)^n exp(-s^2/2) ds (Gaussian heights).

    Closed form with the parabolic cylinder function: F_n = Gamma(n+1) e^{-lam^2/4} D_{-n-1}(lam)
    / sqrt(2 pi)."""
    from scipy.special import gamma, pbdv
    lam = np.asarray(lam, dtype=float)
    d, _ = pbdv(-n - 1.0, lam)
    return gamma(n + 1.0) * np.exp(-lam * lam / 4.0) * d / math.sqrt(2.0 * math.pi)


_GT_TABLE = None


def gt_table() -> np.ndarray:
    """Rows F_5/2 and dF_5/2/dlam = -2.5 F_3/2 on lam = GT_L0 .. GT_L1 step GT_DL (cached)."""
    global _GT_TABLE
    if _GT_TABLE is None:
        lam = np.linspace(GT_L0, GT_L1, int(round((GT_L1 - GT_L0) / GT_DL)) + 1)
        _GT_TABLE = np.ascontiguousarray(np.vstack([gt_integral(2.5, lam), -2.5 * gt_integral(1.5, lam)]))
    return _GT_TABLE


@njit(cache=True, inline="always")
def gt_f52(lam, tab):
    """F_5/2(lam) and its derivative, cubic Hermite on the table (asymptotic below, 0 above)."""
    if lam >= GT_L1:
        return 0.0, 0.0
    if lam <= GT_L0:  # F_n(lam) ~ |lam|^n (1 + n(n-1)/(2 lam^2)) for lam -> -inf
        a = -lam
        f = a ** 2.5 * (1.0 + 1.875 / (a * a))
        df = -(2.5 * a ** 1.5 * (1.0 + 1.875 / (a * a)) - a ** 2.5 * 3.75 / (a * a * a))
        return f, df
    s = (lam - GT_L0) / GT_DL
    i = int(s)
    if i >= tab.shape[1] - 1:
        i = tab.shape[1] - 2
    t = s - i
    f0, f1 = tab[0, i], tab[0, i + 1]
    d0, d1 = tab[1, i] * GT_DL, tab[1, i + 1] * GT_DL
    t2 = t * t
    t3 = t2 * t
    f = (2 * t3 - 3 * t2 + 1) * f0 + (t3 - 2 * t2 + t) * d0 + (-2 * t3 + 3 * t2) * f1 + (t3 - t2) * d1
    df = ((6 * t2 - 6 * t) * f0 + (3 * t2 - 4 * t + 1) * d0 + (-6 * t2 + 6 * t) * f1
          + (3 * t2 - 2 * t) * d1) / GT_DL
    return f, df


@njit(cache=True, inline="always")
def mean_gap(lam):
    """Mean oil gap over Gaussian roughness in units of sigma, g = lam Phi(lam) + phi(lam), and g' = Phi."""
    if lam > 9.0:
        return lam, 1.0
    Phi = 0.5 * math.erfc(-lam / math.sqrt(2.0))
    phi = math.exp(-0.5 * lam * lam) / math.sqrt(2.0 * math.pi)
    return lam * Phi + phi, Phi


# --------------------------------------------------------------------------- lubricant laws


@njit(cache=True, inline="always")
def roelands(p, A, z):
    """eta/eta0 and d(eta/eta0)/dp [1/Pa] (Roelands; A = ln eta0 + 9.67)."""
    if p <= 0.0:
        return 1.0, A * z / ROELANDS_P0
    s = 1.0 + p / ROELANDS_P0
    sz = s ** z
    e = A * (sz - 1.0)
    if e > EXP_CAP:
        return math.exp(EXP_CAP), 0.0
    r = math.exp(e)
    return r, r * A * z * sz / s / ROELANDS_P0


@njit(cache=True, inline="always")
def dowson_higginson(p):
    """rho/rho0 and d(rho/rho0)/dp [1/Pa]."""
    if p <= 0.0:
        return 1.0, DH_A
    d = 1.0 + DH_B * p
    return 1.0 + DH_A * p / d, DH_A / (d * d)


# --------------------------------------------------------------------------- discretisation


def influence_matrix(n: int, dX: float) -> np.ndarray:
    """K_ij = -(1/pi) int_{X_j - dX/2}^{X_j + dX/2} ln|X_i - s| ds on a uniform grid (Toeplitz)."""
    m = np.arange(n, dtype=float)
    a = (m - 0.5) * dX
    b = (m + 0.5) * dX

    def F(u):
        au = np.abs(u)
        return np.where(au > 0, u * np.log(np.where(au > 0, au, 1.0)) - u, 0.0)

    k = -(F(b) - F(a)) / math.pi
    i = np.arange(n)
    return np.ascontiguousarray(k[np.abs(i[:, None] - i[None, :])])


_K_CACHE: dict = {}


def _kmat(n, dX):
    key = (n, round(dX, 14))
    K = _K_CACHE.get(key)
    if K is None:
        if len(_K_CACHE) > 16:
            _K_CACHE.clear()
        K = _K_CACHE[key] = influence_matrix(n, dX)
    return K


@njit(cache=True)
def _fields(Q, H0, X, K, Sig, PA, ph, A, z, gt, H, P, pa, dpa, hT, dhT, rho, drho, eta, deta):
    """Film and lubricant fields from the total pressure Q (all nodes) and H0.

    H = H0 + X^2/2 + K Q (mean-plane separation), hT = Sig g(H/Sig) (oil gap), pa = PA F_5/2(H/Sig)
    (asperity pressure), P = Q - pa (fluid pressure); properties at max(P, 0)."""
    n = X.shape[0]
    for k in range(n):
        s = 0.0
        for j in range(n):
            s += K[k, j] * Q[j]
        H[k] = H0 + 0.5 * X[k] * X[k] + s
    for k in range(n):
        lam = H[k] / Sig
        g, dg = mean_gap(lam)
        hT[k] = Sig * g
        dhT[k] = dg
        f, df = gt_f52(lam, gt)
        pa[k] = PA * f
        dpa[k] = PA * df / Sig
        P[k] = Q[k] - pa[k]
        pp = P[k] * ph
        r, dr = dowson_higginson(pp)
        rho[k] = r
        drho[k] = dr * ph if P[k] >= 0.0 else 0.0  # right derivative at P = 0
        e, de = roelands(pp, A, z)
        eta[k] = e
        deta[k] = de * ph if P[k] >= 0.0 else 0.0


@njit(cache=True)
def _residual(P, hT, rho, eta, dX, lam_bar, ct, m_old, Rres, m, eps):
    """Reynolds residuals R_i (interior nodes), wedge flux m = rho hT, eps = rho hT^3/(eta lam_bar).

    Finite volumes: R_i = [eps_{i+1/2}(P_{i+1}-P_i) - eps_{i-1/2}(P_i-P_{i-1})]/dX^2
    - (phi_{i+1/2} - phi_{i-1/2})/dX - ct (m_i - m_old_i), face values eps_{i+1/2} the mean of the
    nodes, phi_{i+1/2} = 1.5 m_i - 0.5 m_{i-1} (second-order upwind; first order at the inlet face)."""
    n = P.shape[0]
    for k in range(n):
        m[k] = rho[k] * hT[k]
        eps[k] = rho[k] * hT[k] ** 3 / (eta[k] * lam_bar)
    idx2 = 1.0 / (dX * dX)
    for i in range(1, n - 1):
        ep = 0.5 * (eps[i] + eps[i + 1])
        em = 0.5 * (eps[i - 1] + eps[i])
        pois = (ep * (P[i + 1] - P[i]) - em * (P[i] - P[i - 1])) * idx2
        if i >= 2:
            wedge = (1.5 * m[i] - 2.0 * m[i - 1] + 0.5 * m[i - 2]) / dX
        else:
            wedge = (1.5 * m[i] - 1.5 * m[i - 1]) / dX
        Rres[i] = pois - wedge - ct * (m[i] - m_old[i])
    Rres[0] = 0.0
    Rres[n - 1] = 0.0


@njit(cache=True)
def _active_set(P, Rres, eps, dX, act):
    """Cavitation (P >= 0, R <= 0, P R = 0): node i is pressurised if P_i > 0, or if P_i <= 0 and
    its Reynolds residual with P_i set to 0 is positive (net inflow: the pressure there would
    rise).  This is the c -> 0+ limit of the semismooth form min(P, -c R) = 0; a finite c (e.g.
    the Gauss-Seidel scaling dX^2/eps) misclassifies the Couette-dominated Hertz zone (eps ~ 0).
    The two boundary nodes always carry P = 0 (ambient pressure)."""
    n = P.shape[0]
    for i in range(1, n - 1):
        if P[i] > 1e-12:  # (a cavitated node's P = Q - p_a is zero only to round-off)
            act[i] = 1.0
        else:  # R at P_i = 0 (the fluid properties are constant for P <= 0)
            r0 = Rres[i] + 0.5 * (eps[i - 1] + 2.0 * eps[i] + eps[i + 1]) * P[i] / (dX * dX)
            act[i] = 1.0 if r0 > 0.0 else 0.0
    act[0] = 0.0
    act[n - 1] = 0.0


@njit(cache=True)
def _system(Q, P, Rres, m, act, dX, F):
    """Equations F (index = node; Reynolds where pressurised, P = 0 where cavitated and at the two
    boundary nodes; F[n] the load balance dX sum Q = pi/2) and the scaled residual: the largest
    of |R_i| dX / max(m) (flux imbalance per cell), |P_i| and the relative load error."""
    n = P.shape[0]
    mmax = 0.0
    for k in range(n):
        if m[k] > mmax:
            mmax = m[k]
    res = 0.0
    for i in range(n):
        if act[i] > 0.5:
            F[i] = Rres[i]
            r = abs(Rres[i]) * dX / mmax
        else:
            F[i] = P[i]
            r = abs(P[i])
        if r > res:
            res = r
    sQ = 0.0
    for j in range(n):
        sQ += Q[j]
    F[n] = sQ * dX - 0.5 * math.pi
    rl = abs(F[n]) / (0.5 * math.pi)
    if rl > res:
        res = rl
    return res


@njit(cache=True)
def _merit(P, Rres, eps, m, Q, dX, act):
    """Sum of squares of the scaled equations, with the active set of this state (so that a step
    that only moves the cavitation boundary is not mistaken for progress)."""
    n = P.shape[0]
    _active_set(P, Rres, eps, dX, act)
    mmax = 0.0
    for k in range(n):
        if m[k] > mmax:
            mmax = m[k]
    s = 0.0
    for i in range(n):
        if act[i] > 0.5:
            r = Rres[i] * dX / mmax
        else:
            r = P[i]
        s += r * r
    sQ = 0.0
    for j in range(n):
        sQ += Q[j]
    r = (sQ * dX - 0.5 * math.pi) / (0.5 * math.pi)
    return s + r * r


@njit(cache=True)
def _jacobian(K, dX, ct, P, hT, dhT, rho, drho, eta, deta, eps, dpa, act, J):
    """Dense Jacobian of :func:`_system` w.r.t. (Q_0..Q_{n-1}, H0).

    Row i depends on P_k and H_k of nodes k = i-2 .. i+1 (coefficients a_ik, c_ik); with
    dP_k = dQ_k - pa'_k dH_k and dH_k = sum_j K_kj dQ_j + dH0 this gives
    J_ij = a_ij + sum_k (c_ik - a_ik pa'_k) K_kj, J_i,H0 = sum_k (c_ik - a_ik pa'_k);
    O(n^2) to assemble."""
    n = P.shape[0]
    idx2 = 1.0 / (dX * dX)
    a = np.zeros(4)
    c = np.zeros(4)
    for i in range(n):
        for j in range(n + 1):
            J[i, j] = 0.0
        if act[i] < 0.5:  # P_i = Q_i - pa(H_i) = 0
            for j in range(n):
                J[i, j] = -dpa[i] * K[i, j]
            J[i, i] += 1.0
            J[i, n] = -dpa[i]
            continue
        for q in range(4):
            a[q] = 0.0
            c[q] = 0.0
        ep = 0.5 * (eps[i] + eps[i + 1])
        em = 0.5 * (eps[i - 1] + eps[i])
        dPp = P[i + 1] - P[i]
        dPm = P[i] - P[i - 1]
        # Poiseuille term: slots 1, 2, 3 = nodes i-1, i, i+1
        for q in range(3):
            k = i - 1 + q
            de_dP = eps[k] * (drho[k] / rho[k] - deta[k] / eta[k])
            de_dH = 3.0 * eps[k] * dhT[k] / hT[k] if hT[k] > 0.0 else 0.0
            if q == 0:
                wgt = -0.5 * dPm * idx2
            elif q == 1:
                wgt = 0.5 * (dPp - dPm) * idx2
            else:
                wgt = 0.5 * dPp * idx2
            a[q + 1] += wgt * de_dP
            c[q + 1] += wgt * de_dH
        a[1] += em * idx2
        a[2] -= (ep + em) * idx2
        a[3] += ep * idx2
        # wedge (second-order upwind) and squeeze: slots 0, 1, 2 = nodes i-2, i-1, i;
        # dm_k = rho'_k hT_k dP_k + rho_k hT'_k dH_k
        if i >= 2:
            w0, w1, w2 = 0.5 / dX, -2.0 / dX, 1.5 / dX + ct
        else:
            w0, w1, w2 = 0.0, -1.5 / dX, 1.5 / dX + ct
        for q in range(3):
            k = i - 2 + q
            if k < 0:
                continue
            wq = w0 if q == 0 else (w1 if q == 1 else w2)
            a[q] -= wq * drho[k] * hT[k]
            c[q] -= wq * rho[k] * dhT[k]
        sH0 = 0.0
        for q in range(4):
            k = i - 2 + q
            if k < 0 or k >= n:
                continue
            cik = c[q] - a[q] * dpa[k]
            if cik != 0.0:
                for j in range(n):
                    J[i, j] += cik * K[k, j]
            sH0 += cik
            J[i, k] += a[q]
        J[i, n] = sH0
    for j in range(n):
        J[n, j] = dX
    J[n, n] = 0.0


@njit(cache=True)
def _newton(X, K, dX, lam_bar, ph, A, z, Sig, PA, gt, ct, m_old, Q, H0, tol, max_iter, out, hist):
    """Damped semismooth Newton for (Q, H0).  Q is updated in place; returns (H0, iterations,
    converged, residual).  ``out`` (10 x N) receives H, P, pa, hT, rho, eta, m, eps, R, active;
    ``hist`` (max_iter x 3) the scaled residual, the step length and the number of nodes whose
    cavitation state changed, per iteration.

    Globalisation: the step is scaled so that no pressure changes by more than 2 p_h and the
    oil gap does not shrink below a quarter of its minimum, then halved until the merit
    (sum of squared scaled equations, active set re-evaluated) decreases."""
    n = X.shape[0]
    H = out[0]
    P = out[1]
    pa = out[2]
    hT = out[3]
    rho = out[4]
    eta = out[5]
    m = out[6]
    eps = out[7]
    Rres = out[8]
    act = out[9]
    dpa = np.zeros(n)
    dhT = np.zeros(n)
    drho = np.zeros(n)
    deta = np.zeros(n)
    Qt = np.empty(n)
    J = np.zeros((n + 1, n + 1))
    F = np.zeros(n + 1)
    prev = np.zeros(n)
    act_t = np.zeros(n)
    dmax_step = 2.0
    converged = False
    res = 1e300
    it = 0
    _fields(Q, H0, X, K, Sig, PA, ph, A, z, gt, H, P, pa, dpa, hT, dhT, rho, drho, eta, deta)
    _residual(P, hT, rho, eta, dX, lam_bar, ct, m_old, Rres, m, eps)
    for it in range(1, max_iter + 1):
        _active_set(P, Rres, eps, dX, act)
        res = _system(Q, P, Rres, m, act, dX, F)
        same = True
        nflip = 0
        for i in range(n):
            if act[i] != prev[i]:
                same = False
                nflip += 1
            prev[i] = act[i]
        hist[it - 1, 0] = res
        hist[it - 1, 2] = nflip
        if res < tol and (same or res < 1e-3 * tol) and it > 1:
            converged = True
            break
        _jacobian(K, dX, ct, P, hT, dhT, rho, drho, eta, deta, eps, dpa, act, J)
        for j in range(n + 1):
            F[j] = -F[j]
        dz = np.linalg.solve(J, F)
        dmax = 0.0
        for j in range(n):
            if abs(dz[j]) > dmax:
                dmax = abs(dz[j])
        alpha = 1.0
        if dmax > dmax_step:
            alpha = dmax_step / dmax
        hmin_old = 1e300
        for k in range(n):
            if hT[k] < hmin_old:
                hmin_old = hT[k]
        merit0 = _merit(P, Rres, eps, m, Q, dX, act_t)
        H0t = H0
        for ls in range(10):
            for j in range(n):
                Qt[j] = Q[j] + alpha * dz[j]
            H0t = H0 + alpha * dz[n]
            _fields(Qt, H0t, X, K, Sig, PA, ph, A, z, gt, H, P, pa, dpa, hT, dhT, rho, drho, eta, deta)
            hmin_new = 1e300
            for k in range(n):
                if hT[k] < hmin_new:
                    hmin_new = hT[k]
            if hmin_new >= 0.25 * hmin_old:
                _residual(P, hT, rho, eta, dX, lam_bar, ct, m_old, Rres, m, eps)
                merit = _merit(P, Rres, eps, m, Qt, dX, act_t)
                if merit < (1.0 - 1e-4 * alpha) * merit0 or ls == 9 or res < 1e-6:
                    break
            elif ls == 9:
                _residual(P, hT, rho, eta, dX, lam_bar, ct, m_old, Rres, m, eps)
                break
            alpha *= 0.5
        hist[it - 1, 1] = alpha
        for j in range(n):
            Q[j] = Qt[j]
        H0 = H0t
    return H0, it, converged, res


@njit(cache=True)
def _state(Q, H0, X, K, dX, lam_bar, ph, A, z, Sig, PA, gt, ct, m_old, act, F, J, fixed_active):
    """One evaluation of the discrete system (for tests and the reference comparison): fills F and
    J at (Q, H0); the active set is recomputed unless ``fixed_active``.  Returns the scaled
    residual."""
    n = X.shape[0]
    H = np.zeros(n)
    P = np.zeros(n)
    pa = np.zeros(n)
    dpa = np.zeros(n)
    hT = np.zeros(n)
    dhT = np.zeros(n)
    rho = np.zeros(n)
    drho = np.zeros(n)
    eta = np.zeros(n)
    deta = np.zeros(n)
    Rres = np.zeros(n)
    m = np.zeros(n)
    eps = np.zeros(n)
    _fields(Q, H0, X, K, Sig, PA, ph, A, z, gt, H, P, pa, dpa, hT, dhT, rho, drho, eta, deta)
    _residual(P, hT, rho, eta, dX, lam_bar, ct, m_old, Rres, m, eps)
    if not fixed_active:
        _active_set(P, Rres, eps, dX, act)
    res = _system(Q, P, Rres, m, act, dX, F)
    _jacobian(K, dX, ct, P, hT, dhT, rho, drho, eta, deta, eps, dpa, act, J)
    return res


# --------------------------------------------------------------------------- traction


@njit(cache=True)
def _traction(P, pa, hT, eta, m, act, dX, b, ph, eta0, us, tau0, lss, mu_bd, w):
    """mu = (int tau dx + mu_bd int p_a dx)/w; returns (mu, F_fluid [N/m], W_asperity [N/m]).

    Couette shear of the Eyring fluid ``tau = tau0 asinh(eta us/(tau0 hT))`` (limited to lss p if
    lss > 0).  Downstream of the cavitation point the oil occupies the fraction
    theta = q / (rho hT u_e) of the gap (q the flux through the last pressurised face)."""
    n = P.shape[0]
    aus = abs(us)
    Ft = 0.0
    Wa = 0.0
    # flux leaving the pressurised zone (in units of rho0 u_e b^2/R, as m)
    last = -1
    for i in range(n):
        if act[i] > 0.5:
            last = i
    qc = m[last] if last >= 0 else m[0]
    for i in range(n):
        theta = 1.0
        if i > last and last >= 0 and m[i] > 0.0:
            theta = qc / m[i]
            if theta > 1.0:
                theta = 1.0
        h = hT[i]  # the caller passes the dimensional oil gap [m]
        tau = 0.0
        if aus > 0.0 and h > 0.0:
            tau = tau0 * math.asinh(eta[i] * eta0 * aus / (tau0 * h))
            if lss > 0.0:
                pl = P[i] * ph
                if pl < 0.0:
                    pl = 0.0
                tl = lss * pl
                if tau > tl and pl > 0.0:
                    tau = tl
        Ft += theta * tau * dX * b
        Wa += pa[i] * ph * dX * b
    mu = (Ft + mu_bd * Wa) / w if w > 0.0 else 0.0
    return mu, Ft, Wa


# --------------------------------------------------------------------------- steady solution


@dataclass
class EhlSolution:
    """One line-contact solution (SI units).  ``h_central``/``h_min`` are oil-film (mean gap)
    thicknesses; ``lam`` = mean-plane separation at x = 0 over sigma."""
    w: float
    R: float
    ue: float
    sr: float
    h_central: float
    h_min: float
    p_max: float
    mu: float
    converged: bool
    iterations: int
    residual: float
    lam: float
    asperity_share: float
    traction: float
    b: float
    p_h: float
    x: np.ndarray = field(repr=False)
    p: np.ndarray = field(repr=False)  # fluid pressure [Pa]
    p_asp: np.ndarray = field(repr=False)  # asperity pressure [Pa]
    h: np.ndarray = field(repr=False)  # oil film (mean gap) [m]
    h_sep: np.ndarray = field(repr=False)  # mean-plane separation [m]
    eta: np.ndarray = field(repr=False)  # viscosity [Pa.s]
    rho: np.ndarray = field(repr=False)  # density / rho0
    active: np.ndarray = field(repr=False)  # 1 where the Reynolds equation holds (full film)
    time: float = 0.0
    state: tuple = field(default=(), repr=False)  # (X, Q, H0) for warm starts
    levels: tuple = ()  # grid sizes of the nested iteration
    fine_iterations: int = 0  # Newton iterations on the finest grid
    history: list = field(default_factory=list, repr=False)  # per fine-grid iteration: (scaled
    # residual, step length, number of nodes whose cavitation state changed)

    def summary(self) -> dict:
        return {"h_central": self.h_central, "h_min": self.h_min, "p_max": self.p_max, "mu": self.mu,
                "converged": bool(self.converged), "iterations": int(self.iterations)}

    def mu_at(self, sr: float, ep: np.ndarray) -> float:
        """mu of this film at another slide-to-roll ratio (the film does not depend on SR)."""
        return _mu_profile(self, sr, ep)


def _check_inputs(w, R, ue, sr):
    for name, v, lo in (("w", w, 0.0), ("R", R, 0.0)):
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > lo):
            unit = "N/m" if name == "w" else "m"
            raise ParameterError(f"EHL input {name!r} = {v!r} is invalid: expected a finite number > 0 {unit}")
    if not (isinstance(ue, (int, float)) and math.isfinite(ue)):
        raise ParameterError(f"EHL input 'ue' = {ue!r} is invalid: expected a finite number (m/s)")
    if not (isinstance(sr, (int, float)) and math.isfinite(sr) and abs(sr) <= 2.0):
        raise ParameterError(f"EHL input 'sr' = {sr!r} is invalid: expected a finite number in [-2, 2] "
                             "(|u1 - u2| <= u1 + u2)")


def _hertz_gap(X):
    """Gap outside a dry Hertzian line contact (Hertz units, 0 at |X| <= 1):
    |X| sqrt(X^2 - 1) - ln(|X| + sqrt(X^2 - 1))."""
    a = abs(X)
    if a <= 1.0:
        return 0.0
    r = math.sqrt(a * a - 1.0)
    return a * r - math.log(a + r)


def _domain(ep, Hc_est, Sig):
    """Grid limits in Hertz half-widths: as given (ep x_in < 0, x_out > 0) or automatic.

    Automatic inlet: fully flooded -- the larger of the elastic-regime rule 1 + 7.5 H^0.58 and
    1 + 5 L (L = sqrt(2H): the rigid-regime pressure length sqrt(2 R h) in half-widths); outlet
    beyond the Reynolds exit of either regime (1 + 0.6 L, at least 1.25).  Both also beyond the
    reach of asperity contact: where the dry Hertzian gap exceeds 5 sigma (+ 0.1, inlet + 0.3)."""
    x_in = ep[EP_X_IN]
    x_out = ep[EP_X_OUT]
    L = math.sqrt(2.0 * Hc_est)
    lo, hi = 1.0, 50.0  # dry gap = 5 Sig
    if _hertz_gap(hi) < 5.0 * Sig:
        x_asp = hi
    else:
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            if _hertz_gap(mid) < 5.0 * Sig:
                lo = mid
            else:
                hi = mid
        x_asp = hi
    if x_in >= 0.0:
        x_in = -max(1.0 + max(7.5 * Hc_est ** 0.58, 5.0 * L), x_asp + 0.3)
    if x_out <= 0.0:
        x_out = max(1.25, 1.0 + 0.6 * L, x_asp + 0.1)
    return x_in, x_out


def _estimate_Hc(w, R, ue, ep):
    """First estimate of the central film in Hertz units (Pan-Hamrock / rigid-isoviscous)."""
    E = ep[EP_E_RED]
    hc, _ = pan_hamrock(w, R, ue, ep[EP_ETA0], max(ep[EP_ALPHA], 1e-9), E)
    h_ri = 4.9 * ep[EP_ETA0] * ue * R / w  # Martin, rigid isoviscous minimum film
    h = max(hc, h_ri)
    b, _ = hertz(w, R, E)
    return h * R / (b * b)


def _setup(w, R, ue, ep, n=None, x_range=None):
    E = ep[EP_E_RED]
    b, ph = hertz(w, R, E)
    ue_eff = max(abs(ue), ep[EP_VE_FLOOR])
    Hc = _estimate_Hc(w, R, ue_eff, ep)
    Sig = ep[EP_SIGMA] * R / (b * b)
    n = int(ep[EP_N]) if n is None else int(n)
    x_in, x_out = _domain(ep, Hc, Sig) if x_range is None else x_range
    X = np.linspace(x_in, x_out, n)
    dX = X[1] - X[0]
    K = _kmat(n, dX)
    lam_bar = 12.0 * ep[EP_ETA0] * ue_eff * R * R / (b ** 3 * ph)
    A = math.log(ep[EP_ETA0]) + ROELANDS_ETA_INF
    K_gt = GT_COEF * (ep[EP_NBS]) ** 2 * math.sqrt(ep[EP_SB])
    PA = K_gt * E / ph
    return dict(b=b, ph=ph, ue_eff=ue_eff, Hc=Hc, X=X, dX=dX, K=K, lam_bar=lam_bar, A=A, Sig=Sig, PA=PA)


def _hertz_start(X, K, Hc):
    """Hertzian pressure (widened to a few cells on grids coarser than the contact) and the H0
    that puts the film at Hc in the centre."""
    dX = X[1] - X[0]
    a = max(1.0, 4.0 * dX)
    Q = np.sqrt(np.clip(1.0 - (X / a) ** 2, 0.0, None))
    Q *= 0.5 * math.pi / (Q.sum() * dX)
    i0 = int(np.argmin(np.abs(X)))
    H0 = Hc - (0.5 * X[i0] ** 2 + K[i0] @ Q)
    return Q, H0


def _finish(w, R, ue, sr, ep, s, Q, H0, it, conv, res, out, t0, levels=(), fine_iterations=0, history=()):
    b, ph = s["b"], s["ph"]
    X = s["X"]
    scale_h = b * b / R
    H, P, pa, hT, rho, eta, m, eps, Rres, act = out
    x = X * b
    h = hT * scale_h
    hsep = H * scale_h
    p = np.maximum(P, 0.0) * ph
    pasp = pa * ph
    i0 = int(np.argmin(np.abs(X)))
    # minimum film: smallest oil gap downstream of the inlet, over the contact and its exit
    lo = int(np.searchsorted(X, -1.0))
    hmin = float(h[lo:].min())
    us = sr * s["ue_eff"]
    mu, Ft, Wa = _traction(P, pa, h, eta, m, act, s["dX"], b, ph, ep[EP_ETA0], us,
                           ep[EP_TAU0], ep[EP_LSS], ep[EP_MU_BD], w)
    return EhlSolution(
        w=w, R=R, ue=ue, sr=sr, h_central=float(h[i0]), h_min=hmin, p_max=float((p + pasp).max()),
        mu=float(mu), converged=bool(conv), iterations=int(it), residual=float(res),
        lam=float(hsep[i0] / ep[EP_SIGMA]), asperity_share=float(Wa / w), traction=float(Ft),
        b=b, p_h=ph, x=x, p=p, p_asp=pasp, h=h, h_sep=hsep, eta=eta * ep[EP_ETA0], rho=rho.copy(),
        active=act.copy(), time=time.perf_counter() - t0, state=(X, Q.copy(), H0),
        levels=tuple(levels), fine_iterations=int(fine_iterations), history=list(history))


def _mu_profile(sol: EhlSolution, sr: float, ep: np.ndarray) -> float:
    mf, ma = _mu_parts(sol, sr, ep)
    return float(mf + ma)


def _levels(n: int, n_min: int = 41) -> list[int]:
    """Grid sizes of the nested iteration, coarsest first (each about half the next)."""
    out = [n]
    while (out[-1] + 1) // 2 >= n_min:
        out.append((out[-1] + 1) // 2)
    return out[::-1]


def _solve_on(w, R, ue, ep, s, Q, H0, tol, max_iter, ct=0.0, m_old=None):
    X = s["X"]
    out = np.zeros((10, X.size))
    if m_old is None:
        m_old = np.zeros(X.size)
    hist = np.zeros((max_iter, 3))
    H0, it, conv, res = _newton(X, s["K"], s["dX"], s["lam_bar"], s["ph"], s["A"], ep[EP_Z], s["Sig"],
                                s["PA"], gt_table(), ct, m_old, Q, H0, tol, max_iter, out, hist)
    return Q, H0, it, conv, res, out, [tuple(float(v) for v in r) for r in hist[:it]]


def _run_levels(w, R, ue, ep, s, levels, Q=None, H0=None):
    """Newton on each grid of ``levels`` (coarse to fine), each solution the next start."""
    X = s["X"]
    n = X.size
    tol = ep[EP_TOL]
    max_iter = int(ep[EP_MAXIT])
    work = 0.0
    it, conv, res, out, hist = 0, False, 0.0, None, []
    for nl in levels:
        sl = s if nl == n else _setup(w, R, ue, ep, n=nl, x_range=(X[0], X[-1]))
        Xl = sl["X"]
        if Q is None:
            Q, H0 = _hertz_start(Xl, sl["K"], sl["Hc"])
        elif Q.size != nl:
            Q = np.interp(Xl, np.linspace(X[0], X[-1], Q.size), Q)
            Q *= 0.5 * math.pi / (Q.sum() * sl["dX"])
        lev_tol = tol if nl == n else max(tol, 1e-6)
        Q, H0, it, conv, res, out, hist = _solve_on(w, R, ue, ep, sl, Q, H0, lev_tol, max_iter)
        work += it * (nl / n) ** 3
        if not conv:
            break
    return Q, H0, it, conv, res, out, hist, work


def solve_steady(w: float, R: float, ue: float, sr: float = 0.0, ep: np.ndarray | None = None, *,
                 n: int | None = None, x_range=None, start: EhlSolution | None = None,
                 nested: bool = True, refine: int = 2) -> EhlSolution:
    """Steady line-contact EHL solution for load per length ``w`` [N/m], reduced radius ``R`` [m],
    entrainment speed ``ue`` [m/s] (its magnitude; floored at ``ve_floor``) and slide-to-roll ratio
    ``sr`` (traction only).  ``ep`` from :func:`ehl_params` (defaults if None).

    Method (docs/ehl.md): nested iteration -- Newton from the Hertzian pressure on the coarsest
    grid (41+ nodes), each solution interpolated as the start on a grid about twice as fine, up
    to ``n`` nodes.  If that fails, Newton on the fine grid from the Hertzian start; if that fails
    too, the whole on a grid twice as fine, at most ``refine`` times (ultra-thin films need it; the
    returned solution then has 2n - 1 or 4n - 3 nodes).  A solution with ``converged`` False is
    not meaningful.  ``start``: a previous solution to start the fine grid from
    (warm start; the nested levels are skipped).  ``iterations`` counts the Newton iterations of
    all levels weighted by (n_level / n)^3, i.e. in fine-grid equivalents."""
    t0 = time.perf_counter()
    w, R, ue, sr = (float(v) if isinstance(v, (int, float, np.floating)) and not isinstance(v, bool) else v
                    for v in (w, R, ue, sr))
    _check_inputs(w, R, ue, sr)
    ep = ehl_params() if ep is None else ep
    n = int(ep[EP_N]) if n is None else int(n)
    s = _setup(w, R, ue, ep, n=n, x_range=x_range)
    X = s["X"]
    work = 0.0
    conv = False
    if start is not None and start.state:
        Xs, Qs, _ = start.state
        Q = np.interp(X, Xs * (start.b / s["b"]), Qs * (start.p_h / s["ph"]), left=0.0, right=0.0)
        Q *= 0.5 * math.pi / (Q.sum() * s["dX"])
        i0 = int(np.argmin(np.abs(X)))
        Hc_start = float(np.interp(0.0, start.x / start.b, start.h_sep)) * R / s["b"] ** 2
        H0 = Hc_start - (0.5 * X[i0] ** 2 + s["K"][i0] @ Q)
        levels = [n]
        Q, H0, it, conv, res, out, hist, wk = _run_levels(w, R, ue, ep, s, levels, Q, H0)
        work += wk
    if not conv:
        levels = _levels(n) if nested else [n]
        Q, H0, it, conv, res, out, hist, wk = _run_levels(w, R, ue, ep, s, levels)
        work += wk
    if not conv and len(levels) > 1:
        levels = [n]
        Q, H0, it, conv, res, out, hist, wk = _run_levels(w, R, ue, ep, s, levels)
        work += wk
    if not conv and refine:
        fine = solve_steady(w, R, ue, sr, ep, n=2 * n - 1, x_range=(X[0], X[-1]), nested=nested,
                            refine=int(refine) - 1)
        fine.iterations += int(math.ceil(work / 8.0))
        fine.time = time.perf_counter() - t0
        if fine.converged:
            return fine
    return _finish(w, R, ue, sr, ep, s, Q, H0, int(math.ceil(work)), conv, res, out, t0,
                   levels=levels, fine_iterations=it, history=hist)


# --------------------------------------------------------------------------- transient


@dataclass
class TransientResult:
    """EHL along one contact's history (SI units); arrays over the time samples."""
    t: np.ndarray
    mu: np.ndarray
    h_min: np.ndarray
    h_c: np.ndarray
    p_max: np.ndarray
    lam: np.ndarray
    asperity_share: np.ndarray
    converged: np.ndarray
    iterations: np.ndarray
    time: float = 0.0

    def as_dict(self) -> dict:
        return {k: getattr(self, k) for k in ("t", "mu", "h_min", "h_c", "p_max", "lam", "asperity_share",
                                               "converged", "iterations")}


def _warm_start(prev: EhlSolution, s, R):
    """Start on the grid of ``s`` from a solution at other loads/speeds: the total pressure mapped
    in physical x and scaled by p_h, H0 such that the central separation is kept."""
    X = s["X"]
    Q = np.interp(X * s["b"], prev.x, (prev.p + prev.p_asp) / s["ph"], left=0.0, right=0.0)
    ssum = Q.sum() * s["dX"]
    Q = Q * (0.5 * math.pi / ssum) if ssum > 0 else _hertz_start(X, s["K"], s["Hc"])[0]
    i0 = int(np.argmin(np.abs(X)))
    Hc = float(np.interp(0.0, prev.x, prev.h_sep)) * R / s["b"] ** 2
    H0 = Hc - (0.5 * X[i0] ** 2 + s["K"][i0] @ Q)
    return Q, H0


def _transient_step(prev: EhlSolution, dt, w, R, ue, sr, ep, n, x_range):
    """One implicit (backward Euler) step of the transient Reynolds equation from ``prev``.

    The grid is the same in Hertz units (X = x/b(t)); the previous rho h is interpolated in
    physical x onto the new nodes for the squeeze term d(rho h)/dt."""
    t0 = time.perf_counter()
    s = _setup(w, R, ue, ep, n=n, x_range=x_range)
    X = s["X"]
    b = s["b"]
    rho_h_old = np.interp(X * b, prev.x, prev.rho * prev.h, left=prev.rho[0] * prev.h[0],
                          right=prev.rho[-1] * prev.h[-1])
    m_old = rho_h_old * R / (b * b)  # in Hertz units of this step
    ct = b / (s["ue_eff"] * dt)
    Q, H0 = _warm_start(prev, s, R)
    Q, H0, it, conv, res, out, hist = _solve_on(w, R, ue, ep, s, Q, H0, ep[EP_TOL], int(ep[EP_MAXIT]), ct,
                                                m_old)
    return _finish(w, R, ue, sr, ep, s, Q, H0, it, conv, res, out, t0, levels=(n,), fine_iterations=it,
                   history=hist), s


def _safe_step(prev, dt, w, R, ue, sr, ep, n, x_range):
    """One transient step, or None when its Newton iteration met a singular Jacobian (a contact
    that unloads or reloads within a step at a resonance); the caller retries or restarts."""
    try:
        return _transient_step(prev, dt, w, R, ue, sr, ep, n, x_range)[0]
    except np.linalg.LinAlgError:
        return None


def solve_transient(t, w, ue, sr, R, ep: np.ndarray | None = None, *, n: int | None = None,
                    substeps: int = 1) -> TransientResult:
    """Transient line-contact EHL along one contact's history: arrays (or scalars, for R etc.)
    t [s], w [N/m], ue [m/s], sr [-], R [m] of the same length.  The first loaded sample starts
    from the steady solution; each further sample is one implicit step of the Reynolds equation
    with the squeeze term (``substeps`` steps per sample interval).  Samples with w <= 0 (contact
    out of mesh) give mu = 0 and NaN films; the next loaded sample restarts from steady state.
    Returns mu(t), h_min(t), h_c(t), p_max(t), lambda(t), asperity share, convergence flags."""
    t0 = time.perf_counter()
    t = np.asarray(t, dtype=float)
    m = t.size
    w, ue, sr, R = (np.broadcast_to(np.asarray(v, dtype=float), t.shape) for v in (w, ue, sr, R))
    if m < 1 or np.any(np.diff(t) <= 0) or not np.all(np.isfinite(t)):
        raise ParameterError("EHL input 't' is invalid: expected increasing finite times")
    for name, v in (("w", w), ("ue", ue), ("sr", sr), ("R", R)):
        if not np.all(np.isfinite(v)):
            raise ParameterError(f"EHL input {name!r} is invalid: expected finite values")
    if np.any(R <= 0):
        raise ParameterError("EHL input 'R' is invalid: expected values > 0 m")
    if np.any(np.abs(sr) > 2.0):
        raise ParameterError("EHL input 'sr' is invalid: expected values in [-2, 2]")
    ep = ehl_params() if ep is None else ep
    n = int(ep[EP_N]) if n is None else int(n)
    out = {k: np.full(m, np.nan) for k in ("mu", "h_min", "h_c", "p_max", "lam", "asperity_share")}
    conv = np.zeros(m, dtype=bool)
    iters = np.zeros(m, dtype=int)
    prev = None
    x_range = None
    for k in range(m):
        if w[k] <= 0.0:
            out["mu"][k] = 0.0
            out["asperity_share"][k] = 0.0
            conv[k] = True
            prev = None
            continue
        if prev is None:
            sol = solve_steady(w[k], R[k], ue[k], sr[k], ep, n=n)
            x_range = (sol.state[0][0], sol.state[0][-1])
            if sol.state[0].size != n:  # refined: keep the finer grid for the whole run
                n = sol.state[0].size
        else:
            dt = (t[k] - t[k - 1]) / substeps
            for j in range(1, substeps + 1):
                f = j / substeps  # sub-steps: loads and speeds interpolated linearly
                wk = w[k - 1] + f * (w[k] - w[k - 1])
                uk = ue[k - 1] + f * (ue[k] - ue[k - 1])
                Rk = R[k - 1] + f * (R[k] - R[k - 1])
                sol = _safe_step(prev, dt, wk, Rk, uk, sr[k], ep, n, x_range)
                if sol is None or not sol.converged:  # retry with four smaller steps
                    p2 = prev
                    for q in range(1, 5):
                        fq = (j - 1 + q / 4.0) / substeps
                        sol = _safe_step(p2, dt / 4.0, w[k - 1] + fq * (w[k] - w[k - 1]),
                                         R[k - 1] + fq * (R[k] - R[k - 1]),
                                         ue[k - 1] + fq * (ue[k] - ue[k - 1]), sr[k], ep, n, x_range)
                        if sol is None:
                            break
                        p2 = sol
                if sol is None:
                    break
                prev = sol
            if sol is None or not sol.converged:  # give up on the history at this sample: restart steady
                st = solve_steady(w[k], R[k], ue[k], sr[k], ep, n=n, x_range=x_range)
                st.converged = False
                sol = st
        prev = sol
        out["mu"][k] = sol.mu
        out["h_min"][k] = sol.h_min
        out["h_c"][k] = sol.h_central
        out["p_max"][k] = sol.p_max
        out["lam"][k] = sol.lam
        out["asperity_share"][k] = sol.asperity_share
        conv[k] = sol.converged
        iters[k] = sol.iterations
    return TransientResult(t=t, converged=conv, iterations=iters, time=time.perf_counter() - t0, **out)


# --------------------------------------------------------------------------- table (fast path)
# layout of the float axis vector ``ax`` of a table (the kernel passes it unchanged)
(AX_LW0, AX_DLW, AX_NW, AX_LU0, AX_DLU, AX_NU, AX_LR0, AX_DLR, AX_NR, AX_S0, AX_TSCALE, AX_NS,
 AX_VE_FLOOR, AX_SR_MAX) = range(14)
N_AX = 14
# packed table ``tab`` (n_w, n_ue, n_R, n_sr + 1): [.., 0] ln(asperity part mu_bd W_a/w), [.., 1]
# lambda, [.., 1 + q] ln(fluid part of mu) at the SR node q = 1 .. n_sr - 1 (the fluid part is 0 at
# SR = 0); logarithms because both parts vary about exponentially with the film (interpolating
# them linearly made errors of 10-20 % at small SR); cubic in (ln w, ln u_e, ln R) because the
# fluid part is curved there in the mixed regime (multilinear: up to 7 % at SR ~ 0.1)
TB_ASP, TB_LAM, TB_LMU = 0, 1, 1
LOG_TINY = -60.0
TABLE_DEFAULTS = dict(w_range=(1e3, 4e6), ue_range=(0.05, 60.0), R_range=(2e-3, 0.25), n_w=15, n_ue=13,
                      n_R=11, n_sr=21, sr_max=2.0, s0=1e-5)


@dataclass
class EhlTable:
    """mu(w, u_e, R, SR) from the steady solver on a grid: log-uniform in w, u_e and R, uniform in
    t = asinh(SR/s0)/asinh(sr_max/s0).  ``tab`` is the packed array the kernel reads (layout
    ``TB_*``); ``mu`` (n_w, n_ue, n_R, n_sr) the solver's mu at the nodes; ``lam``, ``h_min``,
    ``h_c`` and ``converged`` (n_w, n_ue, n_R).  Nodes where the solver did not converge (False in
    ``converged``) hold the values of their nearest converged node."""
    ax: np.ndarray
    tab: np.ndarray
    mu: np.ndarray
    lam: np.ndarray
    h_min: np.ndarray
    h_c: np.ndarray
    converged: np.ndarray
    ep: np.ndarray
    key: str = ""
    build_time: float = 0.0

    _FIELDS = ("ax", "tab", "mu", "lam", "h_min", "h_c", "converged", "ep")

    def axes(self):
        a = self.ax
        w = np.exp(a[AX_LW0] + a[AX_DLW] * np.arange(int(a[AX_NW])))
        u = np.exp(a[AX_LU0] + a[AX_DLU] * np.arange(int(a[AX_NU])))
        R = np.exp(a[AX_LR0] + a[AX_DLR] * np.arange(int(a[AX_NR])))
        tt = np.linspace(0.0, 1.0, int(a[AX_NS]))
        sr = a[AX_S0] * np.sinh(tt / a[AX_TSCALE])
        return w, u, R, sr

    def save(self, path) -> Path:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(path.name + ".tmp.npz")
        np.savez_compressed(tmp, key=np.array(self.key), build_time=np.array(self.build_time),
                            **{k: getattr(self, k) for k in self._FIELDS})
        os.replace(tmp, path)
        return path

    @classmethod
    def load(cls, path) -> "EhlTable":
        with np.load(path) as d:
            return cls(key=str(d["key"]), build_time=float(d["build_time"]),
                       **{k: np.ascontiguousarray(d[k]) for k in cls._FIELDS})

    def mu_at(self, w, R, vs, Ve):
        """Vectorised :func:`ehl_table_mu`: (mu, lambda) for arrays of contacts."""
        w, R, vs, Ve = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (w, R, vs, Ve)))
        mu = np.empty(w.shape)
        lam = np.empty(w.shape)
        for i in np.ndindex(w.shape):
            mu[i], lam[i] = ehl_table_mu(w[i], R[i], vs[i], Ve[i], self.ax, self.tab)
        return mu, lam


def _mu_parts(sol: EhlSolution, sr: float, ep: np.ndarray):
    """(fluid part, asperity part) of mu for a solution at slide-to-roll ratio sr."""
    X = sol.state[0]
    dX = X[1] - X[0]
    us = sr * max(abs(sol.ue), ep[EP_VE_FLOOR])
    _, Ft, Wa = _traction(sol.p / sol.p_h, sol.p_asp / sol.p_h, sol.h, sol.eta / ep[EP_ETA0],
                          sol.rho * sol.h, sol.active, dX, sol.b, sol.p_h, ep[EP_ETA0], us,
                          ep[EP_TAU0], ep[EP_LSS], ep[EP_MU_BD], sol.w)
    return Ft / sol.w, ep[EP_MU_BD] * Wa / sol.w


def _source_hash() -> str:
    try:
        return hashlib.sha1(Path(__file__).read_bytes()).hexdigest()[:12]
    except OSError:  # pragma: no cover
        return "nosource"


def table_key(ep: np.ndarray, **spec) -> str:
    """Cache key: the EHL parameters, the table grid and the solver source (so that a changed
    solver never reads an old table)."""
    sp = dict(TABLE_DEFAULTS)
    sp.update(spec)
    payload = json.dumps({"ep": [float(f"{v:.12g}") for v in ep], "spec": {k: sp[k] for k in sorted(sp)},
                          "src": _source_hash()}, sort_keys=True, default=float)
    return hashlib.sha1(payload.encode()).hexdigest()[:16]


def build_table(ep: np.ndarray | None = None, *, progress=None, **spec) -> EhlTable:
    """Build the mu(w, u_e, R, SR) table from :func:`solve_steady` (one solution per (w, u_e, R),
    warm-started along u_e; the SR axis costs only traction integrals since the film does not
    depend on SR).  ``spec``: w_range, ue_range, R_range [SI], n_w, n_ue, n_R, n_sr, sr_max, s0
    (defaults ``TABLE_DEFAULTS``).  ``progress``: optional callable(done, total)."""
    t0 = time.perf_counter()
    ep = ehl_params() if ep is None else np.asarray(ep, dtype=float)
    sp = dict(TABLE_DEFAULTS)
    for k in spec:
        if k not in sp:
            raise ParameterError(f"unknown table option {k!r}; expected one of {', '.join(sp)}")
    sp.update(spec)
    for name in ("w_range", "ue_range", "R_range"):
        lo, hi = sp[name]
        if not (0 < lo < hi and math.isfinite(hi)):
            raise ParameterError(f"table option {name!r} = {sp[name]!r} is invalid: expected 0 < min < max")
    for name in ("n_w", "n_ue", "n_R", "n_sr"):
        if int(sp[name]) < 2:
            raise ParameterError(f"table option {name!r} = {sp[name]!r} is invalid: expected an integer >= 2")
    if not (0 < sp["s0"] < sp["sr_max"] <= 2.0):
        raise ParameterError(f"table options s0 = {sp['s0']!r}, sr_max = {sp['sr_max']!r} are invalid: "
                             "expected 0 < s0 < sr_max <= 2")
    nw, nu, nr, ns = (int(sp[k]) for k in ("n_w", "n_ue", "n_R", "n_sr"))
    ax = np.zeros(N_AX)
    for (i0, i1, i2), rng, nn in (((AX_LW0, AX_DLW, AX_NW), sp["w_range"], nw),
                                  ((AX_LU0, AX_DLU, AX_NU), sp["ue_range"], nu),
                                  ((AX_LR0, AX_DLR, AX_NR), sp["R_range"], nr)):
        ax[i0] = math.log(rng[0])
        ax[i1] = (math.log(rng[1]) - math.log(rng[0])) / (nn - 1)
        ax[i2] = nn
    ax[AX_S0] = sp["s0"]
    ax[AX_SR_MAX] = sp["sr_max"]
    ax[AX_TSCALE] = 1.0 / math.asinh(sp["sr_max"] / sp["s0"])
    ax[AX_NS] = ns
    ax[AX_VE_FLOOR] = ep[EP_VE_FLOOR]
    shape = (nw, nu, nr)
    T = EhlTable(ax=ax, tab=np.zeros(shape + (ns + 1,)), mu=np.zeros(shape + (ns,)), lam=np.zeros(shape),
                 h_min=np.zeros(shape), h_c=np.zeros(shape), converged=np.zeros(shape, dtype=bool),
                 ep=ep.copy(), key=table_key(ep, **spec))
    W, U, Rs, SR = T.axes()
    done = 0
    total = nw * nr
    for i, w in enumerate(W):
        for k, R in enumerate(Rs):
            prev = None
            for j, u in enumerate(U):
                sol = solve_steady(w, R, u, 0.0, ep, start=prev)
                prev = sol if sol.converged else None
                for q, sr in enumerate(SR):
                    mf, ma = _mu_parts(sol, sr, ep)
                    T.mu[i, j, k, q] = mf + ma
                    if q == 0:
                        T.tab[i, j, k, TB_ASP] = math.log(ma) if ma > 0.0 else LOG_TINY
                    else:
                        T.tab[i, j, k, TB_LMU + q] = math.log(mf) if mf > 0.0 else LOG_TINY
                T.tab[i, j, k, TB_LAM] = sol.lam
                T.lam[i, j, k] = sol.lam
                T.h_min[i, j, k] = sol.h_min
                T.h_c[i, j, k] = sol.h_central
                T.converged[i, j, k] = sol.converged
            done += 1
            if progress is not None:
                progress(done, total)
    bad = np.argwhere(~T.converged)
    good = np.argwhere(T.converged)
    if len(bad) and len(good):  # a node the solver could not do takes its nearest converged neighbour
        for b_ in bad:
            g = tuple(good[np.argmin(np.abs(good - b_).sum(axis=1))])
            b_ = tuple(b_)
            for arr in (T.tab, T.mu, T.lam, T.h_min, T.h_c):
                arr[b_] = arr[g]
    T.build_time = time.perf_counter() - t0
    return T


def cache_dir() -> Path:
    """``GEARMESH_EHL_CACHE`` if set, else ~/.cache/gearmesh_fmu/ehl."""
    d = os.environ.get("GEARMESH_EHL_CACHE")
    return Path(d) if d else Path.home() / ".cache" / "gearmesh_fmu" / "ehl"


def get_table(ep: np.ndarray | None = None, *, cache: bool = True, directory=None, progress=None,
              **spec) -> EhlTable:
    """The table for these parameters and grid, from the cache (``<dir>/ehl_table_<key>.npz``,
    the key hashing the parameters, the grid and the solver source) or built and cached."""
    ep = ehl_params() if ep is None else np.asarray(ep, dtype=float)
    key = table_key(ep, **spec)
    path = Path(directory or cache_dir()) / f"ehl_table_{key}.npz"
    if cache and path.is_file():
        try:
            T = EhlTable.load(path)
            if T.key == key:
                return T
        except (OSError, ValueError, KeyError):
            pass
    T = build_table(ep, progress=progress, **spec)
    if cache:
        try:
            T.save(path)
        except OSError:
            pass
    return T


@njit(cache=True, inline="always")
def _axis(v, v0, dv, n):
    """Index and weight of v on a uniform axis v0 + dv k, k = 0..n-1 (clamped to the ends)."""
    s = (v - v0) / dv
    if s <= 0.0:
        return 0, 0.0
    if s >= n - 1:
        return n - 2, 1.0
    i = int(s)
    return i, s - i


@njit(cache=True, inline="always")
def _cr_weights(f, i, n):
    """Catmull-Rom weights of the nodes i-1 .. i+2 at fraction f of cell i (of n nodes); a node
    outside the axis is the linear extrapolation of the two edge nodes (so linear functions are
    reproduced everywhere)."""
    f2 = f * f
    f3 = f2 * f
    wm = 0.5 * (-f + 2.0 * f2 - f3)
    w0 = 0.5 * (2.0 - 5.0 * f2 + 3.0 * f3)
    w1 = 0.5 * (f + 4.0 * f2 - 3.0 * f3)
    w2 = 0.5 * (-f2 + f3)
    if i - 1 < 0:  # ghost node -1 = 2 v0 - v1
        w0 += 2.0 * wm
        w1 -= wm
        wm = 0.0
    if i + 2 > n - 1:  # ghost node n = 2 v_{n-1} - v_{n-2}
        w1 += 2.0 * w2
        w0 -= w2
        w2 = 0.0
    return wm, w0, w1, w2


@njit(cache=True)
def ehl_table_mu(w, R, vs, Ve, ax, tab):
    """EHL friction coefficient and film parameter lambda at a contact from the table (the kernel's
    fast path: the arguments of ``friction.xu_mu_scalar`` plus the table's two arrays).

    w line load [N/m], R reduced radius [m], vs sliding and Ve entrainment speed [m/s]; Ve is
    floored at the ``ve_floor`` the table was built with and SR = |vs|/Ve limited to sr_max.
    Tensor Catmull-Rom (cubic) interpolation in (ln w, ln u_e, ln R) of ln(asperity part of mu),
    of lambda and of ln(fluid part of mu) at the two SR nodes around SR, then linear in
    t = asinh(SR/s0)/asinh(sr_max/s0) of the latter (the fluid part proportional to SR below the
    first SR node).  Outside the w, u_e and R ranges the edge value is used.  Returns
    (mu, lambda); w <= 0 gives (0, 0)."""
    if w <= 0.0 or R <= 0.0:
        return 0.0, 0.0
    ve = abs(Ve)
    if ve < ax[AX_VE_FLOOR]:
        ve = ax[AX_VE_FLOOR]
    sr = abs(vs) / ve
    if sr > ax[AX_SR_MAX]:
        sr = ax[AX_SR_MAX]
    ns = int(ax[AX_NS])
    nw = int(ax[AX_NW])
    nu = int(ax[AX_NU])
    nr = int(ax[AX_NR])
    i, fw = _axis(math.log(w), ax[AX_LW0], ax[AX_DLW], nw)
    j, fu = _axis(math.log(ve), ax[AX_LU0], ax[AX_DLU], nu)
    k, fr = _axis(math.log(R), ax[AX_LR0], ax[AX_DLR], nr)
    tt = math.asinh(sr / ax[AX_S0]) * ax[AX_TSCALE]
    q, fs = _axis(tt, 0.0, 1.0 / (ns - 1), ns)
    aw = _cr_weights(fw, i, nw)
    au = _cr_weights(fu, j, nu)
    ar = _cr_weights(fr, k, nr)
    asp = 0.0
    lam = 0.0
    l0 = 0.0  # ln mu_fluid at SR node q (q >= 1) and q + 1
    l1 = 0.0
    for a in range(4):
        ca = aw[a]
        if ca == 0.0:
            continue
        ia = i - 1 + a
        for b in range(4):
            cb = ca * au[b]
            if cb == 0.0:
                continue
            jb = j - 1 + b
            for c in range(4):
                cc = cb * ar[c]
                if cc == 0.0:
                    continue
                row = tab[ia, jb, k - 1 + c]
                asp += cc * row[TB_ASP]
                lam += cc * row[TB_LAM]
                if q >= 1:
                    l0 += cc * row[TB_LMU + q]
                l1 += cc * row[TB_LMU + q + 1]
    if q == 0:  # between SR = 0 and the first node: proportional to SR
        sr1 = ax[AX_S0] * math.sinh(1.0 / ((ns - 1) * ax[AX_TSCALE]))
        mf = math.exp(l1) * sr / sr1
    else:
        mf = math.exp(l0 + fs * (l1 - l0))
    return math.exp(asp) + mf, lam


@njit(cache=True, inline="always")
def ehl_table_mu_flat(w, R, vs, Ve, fp, off):
    """:func:`ehl_table_mu` with the table packed in one flat float array (the kernel's layout,
    ``pack_table``): ``fp[off:off + N_AX]`` the axis vector ``ax``, then ``tab`` in C order.  The same
    arithmetic as :func:`ehl_table_mu` (the tests compare the two); written out rather than shared
    because the kernel calls it per contact with scalars and one array (no views)."""
    if w <= 0.0 or R <= 0.0:
        return 0.0, 0.0
    ve = abs(Ve)
    if ve < fp[off + AX_VE_FLOOR]:
        ve = fp[off + AX_VE_FLOOR]
    sr = abs(vs) / ve
    if sr > fp[off + AX_SR_MAX]:
        sr = fp[off + AX_SR_MAX]
    ns = int(fp[off + AX_NS])
    nw = int(fp[off + AX_NW])
    nu = int(fp[off + AX_NU])
    nr = int(fp[off + AX_NR])
    i, fw = _axis(math.log(w), fp[off + AX_LW0], fp[off + AX_DLW], nw)
    j, fu = _axis(math.log(ve), fp[off + AX_LU0], fp[off + AX_DLU], nu)
    k, fr = _axis(math.log(R), fp[off + AX_LR0], fp[off + AX_DLR], nr)
    tt = math.asinh(sr / fp[off + AX_S0]) * fp[off + AX_TSCALE]
    q, fs = _axis(tt, 0.0, 1.0 / (ns - 1), ns)
    aw = _cr_weights(fw, i, nw)
    au = _cr_weights(fu, j, nu)
    ar = _cr_weights(fr, k, nr)
    nrow = ns + 1
    base = off + N_AX
    asp = 0.0
    lam = 0.0
    l0 = 0.0
    l1 = 0.0
    for a in range(4):
        ca = aw[a]
        if ca == 0.0:
            continue
        ia = i - 1 + a
        for b in range(4):
            cb = ca * au[b]
            if cb == 0.0:
                continue
            jb = j - 1 + b
            for c in range(4):
                cc = cb * ar[c]
                if cc == 0.0:
                    continue
                row = base + ((ia * nu + jb) * nr + (k - 1 + c)) * nrow
                asp += cc * fp[row + TB_ASP]
                lam += cc * fp[row + TB_LAM]
                if q >= 1:
                    l0 += cc * fp[row + TB_LMU + q]
                l1 += cc * fp[row + TB_LMU + q + 1]
    if q == 0:
        sr1 = fp[off + AX_S0] * math.sinh(1.0 / ((ns - 1) * fp[off + AX_TSCALE]))
        mf = math.exp(l1) * sr / sr1
    else:
        mf = math.exp(l0 + fs * (l1 - l0))
    return math.exp(asp) + mf, lam


def pack_table(T: "EhlTable") -> np.ndarray:
    """The flat array read by :func:`ehl_table_mu_flat` at offset 0: ``ax`` then ``tab`` (C order)."""
    return np.concatenate([np.asarray(T.ax, dtype=float), np.ascontiguousarray(T.tab, dtype=float).ravel()])


# --------------------------------------------------------------------------- one contact, plots


def steady_contact(w, R, ue, sr=0.0, params=None, *, e_reduced=None, n=None) -> EhlSolution:
    """One steady contact with the EHL inputs of a resolved parameter dict (``parameters.resolve``;
    defaults if None) and an optional reduced modulus E' [Pa] overriding the one of the elastic
    constants.  Raises ParameterError naming a bad input."""
    from .parameters import resolve
    p = resolve() if params is None else params
    ep = ehl_params(p, e_red=e_reduced, n=n)
    return solve_steady(w, R, ue, sr, ep)


def plot_solution(sol: EhlSolution, path) -> Path:
    """Pressure (fluid, asperity, Hertz) and film profiles of one solution, to ``path`` (PNG)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    x = sol.x / sol.b
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(7.5, 6.5), sharex=True)
    xh = np.linspace(-1, 1, 201)
    a1.plot(xh, sol.p_h * np.sqrt(1 - xh ** 2) * 1e-9, "k:", lw=1, label="Hertz (dry)")
    a1.plot(x, sol.p * 1e-9, label="fluid p")
    if sol.p_asp.max() > 1e-3 * sol.p_h:
        a1.plot(x, sol.p_asp * 1e-9, label="asperity p_a")
        a1.plot(x, (sol.p + sol.p_asp) * 1e-9, "--", lw=1, label="total")
    a1.set_ylabel("pressure [GPa]")
    a1.legend(loc="upper left", fontsize=8)
    a1.set_title(f"w = {sol.w:.4g} N/m, R = {sol.R * 1e3:.4g} mm, u_e = {sol.ue:.4g} m/s, SR = {sol.sr:.3g}: "
                 f"mu = {sol.mu:.4f}", fontsize=9)
    a1.grid(alpha=0.3)
    a2.plot(x, sol.h * 1e6, label="oil film h (mean gap)")
    if sol.asperity_share > 1e-9 or sol.lam < 4:
        a2.plot(x, sol.h_sep * 1e6, "--", lw=1, label="mean-plane separation")
    a2.axhline(sol.h_central * 1e6, color="C2", lw=0.8, ls=":", label=f"h_c = {sol.h_central * 1e6:.3g} um")
    a2.axhline(sol.h_min * 1e6, color="C3", lw=0.8, ls=":", label=f"h_min = {sol.h_min * 1e6:.3g} um")
    top = max(4.0 * sol.h_central, 3.0 * abs(sol.h_sep).min() + 1e-9) * 1e6
    a2.set_ylim(min(0.0, sol.h_sep.min() * 1.2e6), top)
    a2.set_xlabel("x / b (Hertz half-width b = %.3g mm)" % (sol.b * 1e3))
    a2.set_ylabel("film [um]")
    a2.legend(loc="upper right", fontsize=8)
    a2.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
