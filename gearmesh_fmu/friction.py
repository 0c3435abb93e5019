"""Friction laws (SPEC 6): scalar constitutive functions, the one source used by the compiled
kernel and by the readable reference (``reference.py``).

Sign convention (SPEC 6): the kinetic friction force on the pinion acts along x and opposes the
sliding ``v_s = u1 - u2``: ``f1 = -sgn(v_s) mu |F_c|``, ``f2 = -f1``; the power it dissipates is
``|f1 v_s|``.  With ``friction_sign_width`` eps > 0 the direction is regularised:
``f1 = -tanh(v_s / eps) mu |F_c|`` (:func:`friction_direction`), still dissipative, continuous
through v_s = 0 (no reversal events; not combined with stick-slip).

Law codes (the FMU ``friction_model`` Integer): 0 none, 1 constant, 2 xu, 3 mixed, 4 ehl (the mu
table of the numerical line-contact EHL solver, ``ehl.py``/``ehl_law.py``); internal code 5
``prescribed``: mu per contact given as a table over time (the coupled tribo-dynamic iteration,
``tribo.py``), interpolated linearly, exact at its nodes.

Guards of the Xu formula (documented in docs/physics.md):
* the entrainment speed is floored at ``ve_floor`` (default 0.05 m/s) both in ``Ve^b6`` and in
  ``SR = v_s / Ve`` (start from rest);
* ``Ph = 0`` (no load) or ``SR = 0`` gives mu = 0 (the formula's limit);
* mu is capped at ``mu_cap`` (default 0.15).
"""
from __future__ import annotations

import math

import numpy as np

from ._jit import njit
from .ehl import ehl_table_mu_flat

LAW_NONE, LAW_CONSTANT, LAW_XU, LAW_MIXED, LAW_EHL, LAW_PRESCRIBED = 0, 1, 2, 3, 4, 5

# layout of the float parameter vector ``fp`` passed to the kernel
FP_MU_CONST, FP_E_RED, FP_NU0_CP, FP_S_UM, FP_VE_FLOOR, FP_MU_CAP = 0, 1, 2, 3, 4, 5
FP_B = 6  # 9 coefficients b1..b9 at fp[6:15]
FP_ETA0, FP_PV, FP_SIGMA, FP_MU_BD, FP_LOAD_FLOOR = 15, 16, 17, 18, 19
# constants of the Xu formula precomputed once: E'/2pi, log10(nu0), b1 + b9 exp(S) + b7 ln(nu0)
FP_E_2PI, FP_LG_NU0, FP_XU_CONST = 20, 21, 22
FP_SIGN_EPS = 23  # width of the regularised friction direction tanh(v_s / eps); 0 = sgn(v_s)
# offsets of the blocks appended after the N_FP scalars (0 = absent): the ehl mu table
# (``ehl.pack_table``: axis vector, then the packed table) and the prescribed mu
# (``ehl_law.attach_prescribed``: n, n_contacts, n times, then n rows of n_contacts values)
FP_TAB, FP_PRE = 24, 25
N_FP = 26

# fast-math flags without nnan/ninf (non-finite checks must survive)
FAST = {"nsz", "arcp", "contract", "afn", "reassoc"}

LAMBDA_PEAK = 2.26  # f_lambda reaches 1 here; held at 1 above


def friction_params(p, geo=None) -> np.ndarray:
    """The float vector ``fp`` from a resolved parameter dict; with friction_model 'ehl' the mu table
    over the ranges of this gear pair (``geo``, ``ehl_law.case_table``) is appended."""
    fp = np.zeros(N_FP)
    fp[FP_MU_CONST] = p["mu_const"]
    fp[FP_E_RED] = reduced_modulus(p["E_pinion"], p["nu_pinion"], p["E_gear"], p["nu_gear"])
    fp[FP_NU0_CP] = p["viscosity"] * 1e3  # Pa.s -> cP
    fp[FP_S_UM] = p["roughness"] * 1e6  # m -> um
    fp[FP_VE_FLOOR] = p["ve_floor"]
    fp[FP_MU_CAP] = p["mu_cap"]
    for i in range(9):
        fp[FP_B + i] = p[f"xu_b{i + 1}"]
    fp[FP_ETA0] = p["viscosity"]
    fp[FP_PV] = p["pv_coeff"]
    fp[FP_SIGMA] = p["roughness"]
    fp[FP_MU_BD] = p["mu_boundary"]
    fp[FP_LOAD_FLOOR] = p["load_floor"]
    fp[FP_SIGN_EPS] = p.get("friction_sign_width", 0.0)
    fp[FP_E_2PI] = fp[FP_E_RED] / (2.0 * math.pi)
    fp[FP_LG_NU0] = math.log10(fp[FP_NU0_CP])
    fp[FP_XU_CONST] = fp[FP_B] + fp[FP_B + 8] * math.exp(fp[FP_S_UM]) + fp[FP_B + 6] * math.log(fp[FP_NU0_CP])
    if p["friction_model"] == "ehl":
        from .ehl_law import attach_table, case_table
        if geo is None or p["gear_type"] == "hypoid":
            from .parameters import ParameterError
            raise ParameterError(f"parameter 'friction_model' = 'ehl' is invalid for gear_type = {p['gear_type']!r}: "
                                 "the line-contact EHL law needs a parallel-axis pair (helical or herringbone); "
                                 "expected friction_model none, constant, xu or mixed")
        fp = attach_table(fp, case_table(p, geo))
    return fp


@njit(cache=True, inline="always")
def friction_direction(vs, eps):
    """Direction of sliding used by the friction force: sgn(vs) (sgn(0) = 0), or tanh(vs / eps)
    for a regularisation width eps > 0."""
    if eps > 0.0:
        return math.tanh(vs / eps)
    return 1.0 if vs > 0.0 else (-1.0 if vs < 0.0 else 0.0)


def law_code(name: str) -> int:
    return {"none": LAW_NONE, "constant": LAW_CONSTANT, "xu": LAW_XU, "mixed": LAW_MIXED, "ehl": LAW_EHL}[name]


@njit(cache=True)
def reduced_modulus(E1, nu1, E2, nu2):
    """E' = 2 / [(1 - nu1^2)/E1 + (1 - nu2^2)/E2]."""
    return 2.0 / ((1.0 - nu1 * nu1) / E1 + (1.0 - nu2 * nu2) / E2)


@njit(cache=True, inline="always")
def hertz_pressure(w, E_red, R):
    """Maximum Hertzian line-contact pressure Ph = sqrt(w E' / (2 pi R)) [Pa]; w line load [N/m]."""
    if w <= 0.0 or R <= 0.0:
        return 0.0
    return math.sqrt(w * E_red / (2.0 * math.pi * R))


@njit(cache=True)
def xu_mu(Ph_GPa, SR, Ve, nu0_cP, R, S_um, b1, b2, b3, b4, b5, b6, b7, b8, b9):
    """Xu et al. (2007) EHL friction coefficient, the corrected form of SPEC 6 (no guards).

    mu = exp(f) Ph^b2 |SR|^b3 Ve^b6 nu0^b7 R^b8,
    f  = b1 + b4 |SR| Ph log10(nu0) + b5 exp(-|SR| Ph log10(nu0)) + b9 exp(S)
    Units: Ph GPa, nu0 cP, S um, Ve m/s, R m.
    """
    aSR = abs(SR)
    if Ph_GPa <= 0.0 or aSR <= 0.0:
        return 0.0
    g = aSR * Ph_GPa * math.log10(nu0_cP)
    f = b1 + b4 * g + b5 * math.exp(-g) + b9 * math.exp(S_um)
    return math.exp(f + b2 * math.log(Ph_GPa) + b3 * math.log(aSR) + b6 * math.log(Ve)
                    + b7 * math.log(nu0_cP) + b8 * math.log(R))


@njit(cache=True, fastmath=FAST, inline="always")
def xu_mu_beta(w, R, vs, Ve, ve_floor, e_2pi, lg_nu0, c0, b2, b3, b4, b5, b6, b8, mu_cap):
    """Xu mu with the guards of SPEC 6, scalar arguments only (the kernel's hot path), and its
    load exponent beta = d ln(mu) / d ln(w) = (b2 + g (b4 - b5 exp(-g))) / 2 (Ph ~ w^1/2, g ~ Ph;
    0 where mu is capped or zero).

    The same formula as :func:`xu_mu`, the powers written as exp of a sum of logarithms, with the
    constant factors precomputed: e_2pi = E'/2pi, lg_nu0 = log10(nu0 [cP]),
    c0 = b1 + b9 exp(S [um]) + b7 ln(nu0 [cP]).
    """
    ve = abs(Ve)
    if ve < ve_floor:
        ve = ve_floor
    avs = abs(vs)
    if w <= 0.0 or R <= 0.0 or avs <= 0.0:
        return 0.0, 0.0
    Ph = math.sqrt(w * e_2pi / R) * 1e-9  # GPa
    SR = avs / ve
    g = SR * Ph * lg_nu0  # |SR| Ph log10(nu0)
    eg = math.exp(-g)
    f = c0 + b4 * g + b5 * eg
    mu = math.exp(f + b2 * math.log(Ph) + b3 * math.log(SR) + b6 * math.log(ve) + b8 * math.log(R))
    if mu > mu_cap:
        return mu_cap, 0.0
    return mu, 0.5 * (b2 + g * (b4 - b5 * eg))


@njit(cache=True, fastmath=FAST)
def xu_mu_scalar(w, R, vs, Ve, ve_floor, e_2pi, lg_nu0, c0, b2, b3, b4, b5, b6, b8, mu_cap):
    """Xu mu with the guards of SPEC 6, scalar arguments only (:func:`xu_mu_beta` without beta)."""
    return xu_mu_beta(w, R, vs, Ve, ve_floor, e_2pi, lg_nu0, c0, b2, b3, b4, b5, b6, b8, mu_cap)[0]


@njit(cache=True, inline="always")
def xu_mu_guarded(w, R, vs, Ve, fp):
    """Xu mu at a contact with line load w [N/m], radius R [m], sliding vs and entrainment Ve [m/s]
    (SI units; the guards of SPEC 6); parameters from ``fp`` (:func:`friction_params`)."""
    return xu_mu_scalar(w, R, vs, Ve, fp[FP_VE_FLOOR], fp[FP_E_2PI], fp[FP_LG_NU0], fp[FP_XU_CONST],
                        fp[FP_B + 1], fp[FP_B + 2], fp[FP_B + 3], fp[FP_B + 4], fp[FP_B + 5], fp[FP_B + 7],
                        fp[FP_MU_CAP])


@njit(cache=True, inline="always")
def film_thickness_dh(R, Ve, w, eta0, pv, E_red, load_floor):
    """Dowson-Higginson minimum film thickness of a line contact [m].

    h_min = 2.65 R U^0.70 G^0.54 W'^-0.13, U = eta0 Ve/(E' R), G = alpha E', W' = w/(E' R);
    the line load is floored at ``load_floor`` because W' -> 0 is singular.
    """
    if R <= 0.0:
        return 0.0
    ve = abs(Ve)
    U = eta0 * ve / (E_red * R)
    G = pv * E_red
    ww = w if w > load_floor else load_floor
    W = ww / (E_red * R)
    if U <= 0.0 or G <= 0.0:
        return 0.0
    return 2.65 * R * U ** 0.70 * G ** 0.54 * W ** (-0.13)


@njit(cache=True, inline="always")
def load_share(lam):
    """Film load share f_lambda = 1.21 lam^0.64 / (1 + 0.37 lam^1.26), in [0, 1], 1 above its peak."""
    if lam <= 0.0:
        return 0.0
    if lam >= LAMBDA_PEAK:
        return 1.0
    f = 1.21 * lam ** 0.64 / (1.0 + 0.37 * lam ** 1.26)
    if f > 1.0:
        return 1.0
    return f


@njit(cache=True, inline="always")
def mixed_mu(w, R, vs, Ve, fp):
    """Mixed-EHL friction (seed 002): mu = mu_EHL f^1.2 + mu_bd (1 - f); returns (mu, lambda)."""
    h = film_thickness_dh(R, Ve, w, fp[FP_ETA0], fp[FP_PV], fp[FP_E_RED], fp[FP_LOAD_FLOOR])
    lam = h / fp[FP_SIGMA]
    f = load_share(lam)
    mu_ehl = xu_mu_guarded(w, R, vs, Ve, fp)
    return mu_ehl * f ** 1.2 + fp[FP_MU_BD] * (1.0 - f), lam


@njit(cache=True, inline="always")
def contact_mu(law, w, R, vs, Ve, fp):
    """Kinetic friction coefficient (>= 0) and film parameter lambda (0 unless law is mixed or ehl).
    (The prescribed law, code 5, depends on time and contact: see :func:`prescribed_slot`.)"""
    if law == LAW_NONE:
        return 0.0, 0.0
    if law == LAW_CONSTANT:
        return fp[FP_MU_CONST], 0.0
    if law == LAW_XU:
        return xu_mu_guarded(w, R, vs, Ve, fp), 0.0
    if law == LAW_EHL:  # the steady-EHL table (ehl.ehl_table_mu on the packed table)
        return ehl_table_mu_flat(w, R, vs, Ve, fp, int(fp[FP_TAB]))
    return mixed_mu(w, R, vs, Ve, fp)


@njit(cache=True, inline="always")
def prescribed_slot(t, fp):
    """Row and weight of time t in the prescribed-mu block of ``fp`` (law 5): (first value index,
    number of contacts, fraction).  mu_c = fp[i + c] + f (fp[i + nc + c] - fp[i + c]), and f = 0
    exactly at a node time (the value is then the node's, bit for bit) and outside the time range
    (the end rows are held)."""
    po = int(fp[FP_PRE])
    n = int(fp[po])
    nc = int(fp[po + 1])
    t0 = po + 2
    v0 = t0 + n
    if t <= fp[t0]:
        return v0, nc, 0.0
    if t >= fp[t0 + n - 1]:
        return v0 + (n - 1) * nc, nc, 0.0
    lo = 0
    hi = n - 1  # fp[t0 + lo] < t < fp[t0 + hi]
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if fp[t0 + mid] <= t:
            lo = mid
        else:
            hi = mid
    ta = fp[t0 + lo]
    return v0 + lo * nc, nc, (t - ta) / (fp[t0 + lo + 1] - ta)


def regime(lam: float) -> str:
    """Lubrication regime from the film parameter: boundary < 0.2 < mixed < 2 < full film."""
    if lam < 0.2:
        return "boundary"
    if lam < 2.0:
        return "mixed"
    return "full film"


# ------------------------------------------------------------------------------------------------
# point contacts (the cells of a hypoid contact ellipse)
# ------------------------------------------------------------------------------------------------
def hertz_ellipse(Rx, Ry, E_red):
    """Exact Hertz point contact (Johnson, Contact Mechanics, section 4.2) for principal relative radii
    Rx, Ry [m]: the coefficients (ca, cb) of the semi-axes a = ca F^(1/3) along the larger radius and
    b = cb F^(1/3) across it, for a load F [N].  With A = 1/(2 max(Rx, Ry)) <= B = 1/(2 min(Rx, Ry)),
    the eccentricity e = sqrt(1 - b^2/a^2) solves B/A = [(a/b)^2 E(e) - K(e)] / [K(e) - E(e)] and
    a^3 = 3 F (K - E) / (2 pi E* e^2 A), E* = E'/2 (K, E complete elliptic integrals of modulus e);
    a circle (Rx = Ry = R) gives a^3 = 3 F R / (4 E*)."""
    from scipy.optimize import brentq
    from scipy.special import ellipe, ellipk
    if Rx <= 0.0 or Ry <= 0.0:
        raise ValueError(f"hertz_ellipse: radii must be > 0 (Rx = {Rx!r}, Ry = {Ry!r})")
    R_big, R_small = max(Rx, Ry), min(Rx, Ry)
    Es = 0.5 * E_red
    if R_big / R_small - 1.0 < 1e-9:
        c = (3.0 * R_small / (4.0 * Es)) ** (1.0 / 3.0)
        return c, c
    A, B = 0.5 / R_big, 0.5 / R_small

    def g(e):
        m = e * e
        return (ellipe(m) / (1.0 - m) - ellipk(m)) / (ellipk(m) - ellipe(m)) - B / A

    e = brentq(g, 1e-6, 1.0 - 1e-15, xtol=1e-15, rtol=1e-15)
    m = e * e
    ca = (3.0 * (ellipk(m) - ellipe(m)) / (2.0 * math.pi * Es * m * A)) ** (1.0 / 3.0)
    return ca, ca * math.sqrt(1.0 - m)


def hertz_point(F, Rx, Ry, E_red):
    """Hertzian point contact for a load F [N]: semi-axes a (along the larger radius), b, maximum
    pressure p_max [Pa] and ellipticity k = a/b (:func:`hertz_ellipse`)."""
    ca, cb = hertz_ellipse(Rx, Ry, E_red)
    if F <= 0.0:
        return 0.0, 0.0, 0.0, ca / cb
    f3 = F ** (1.0 / 3.0)
    a, b = ca * f3, cb * f3
    return a, b, 3.0 * F / (2.0 * math.pi * a * b), ca / cb


@njit(cache=True, inline="always")
def film_thickness_hd_point(Rx, k, Ve, F, eta0, pv, E_red, load_floor):
    """Hamrock-Dowson minimum film thickness of a point contact [m]:
    H_min = h_min/Rx = 3.63 U^0.68 G^0.49 W^-0.073 (1 - exp(-0.68 k)), U = eta0 Ve/(E' Rx),
    G = alpha E', W = F/(E' Rx^2); the load is floored (W -> 0 is singular)."""
    if Rx <= 0.0:
        return 0.0
    U = eta0 * abs(Ve) / (E_red * Rx)
    G = pv * E_red
    ff = F if F > load_floor * Rx else load_floor * Rx
    Wd = ff / (E_red * Rx * Rx)
    if U <= 0.0 or G <= 0.0:
        return 0.0
    return Rx * 3.63 * U ** 0.68 * G ** 0.49 * Wd ** (-0.073) * (1.0 - math.exp(-0.68 * k))


@njit(cache=True, inline="always")
def xu_mu_pressure(Ph, R, vs, Ve, fp):
    """Xu mu for a given maximum Hertzian pressure Ph [Pa] (point contacts), with the guards."""
    ve = abs(Ve)
    if ve < fp[FP_VE_FLOOR]:
        ve = fp[FP_VE_FLOOR]
    avs = abs(vs)
    if Ph <= 0.0 or R <= 0.0 or avs <= 0.0:
        return 0.0
    P = Ph * 1e-9
    SR = avs / ve
    g = SR * P * fp[FP_LG_NU0]
    f = fp[FP_XU_CONST] + fp[FP_B + 3] * g + fp[FP_B + 4] * math.exp(-g)
    mu = math.exp(f + fp[FP_B + 1] * math.log(P) + fp[FP_B + 2] * math.log(SR) + fp[FP_B + 5] * math.log(ve)
                  + fp[FP_B + 7] * math.log(R))
    return mu if mu < fp[FP_MU_CAP] else fp[FP_MU_CAP]


@njit(cache=True, inline="always")
def contact_mu_point(law, F_cell, frac, xi, ca, cb, Re, Rs, vs, Ve, fp):
    """Friction coefficient (>= 0) and film parameter lambda of one cell of a point-contact ellipse.

    The cell carries the share ``frac`` of the ellipse's load and lies at ``xi`` (its load centroid
    on the major axis, in semi-axes).  The ellipse (load F = F_cell / frac) has the Hertz semi-axes
    a = ca F^(1/3), b = cb F^(1/3) (:func:`hertz_ellipse`) and the maximum pressure
    p_max = 3 F / (2 pi a b); the cell's pressure is the peak across the ellipse at xi,
    Ph = p_max sqrt(1 - xi^2).  xu: mu_EHL(Ph, R = Re, vs, Ve) with Re the relative radius along the
    entrainment direction.  mixed: Hamrock-Dowson point-contact film written in the entrainment
    frame -- radius Re, ellipticity k = 1.0339 (Rs/Re)^0.636 (Rs the radius across the entrainment;
    for entrainment along the minor axis these are Rx and the Hertz ellipticity), load F -- then
    lambda = h_min / sigma, f_lambda, mu = mu_EHL f^1.2 + mu_bd (1 - f)."""
    if law == LAW_NONE:
        return 0.0, 0.0
    if law == LAW_CONSTANT:
        return fp[FP_MU_CONST], 0.0
    F = F_cell / frac if frac > 0.0 else 0.0
    Ph = 0.0
    x2 = xi * xi
    if F > 0.0 and x2 < 1.0:
        f3 = F ** (1.0 / 3.0)
        Ph = 3.0 * f3 / (2.0 * math.pi * ca * cb) * math.sqrt(1.0 - x2)
    mu_ehl = xu_mu_pressure(Ph, Re, vs, Ve, fp)
    if law == LAW_XU:
        return mu_ehl, 0.0
    ke = 1.0339 * (Rs / Re) ** 0.636 if Re > 0.0 else 1.0
    h = film_thickness_hd_point(Re, ke, Ve, F, fp[FP_ETA0], fp[FP_PV], fp[FP_E_RED], fp[FP_LOAD_FLOOR])
    lam = h / fp[FP_SIGMA]
    f = load_share(lam)
    return mu_ehl * f ** 1.2 + fp[FP_MU_BD] * (1.0 - f), lam
