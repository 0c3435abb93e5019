"""Gear-pair geometry (SPEC 2; ISO 21771 / DIN 3960 notation).

All lengths in metres, angles in radians (``*_deg`` fields in degrees).
The transverse position along the path of contact ``s`` runs from A (start of contact, s = 0)
to E (end of contact, s = g_alpha); the distance from the pinion's base tangent point T1 is
``rho1 = T1A + s`` and ``rho2 = T1T2 - rho1``.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any, Mapping


from .parameters import ParameterError


def inv(a: float) -> float:
    """Involute function inv(a) = tan a - a."""
    return math.tan(a) - a


def inv_inverse(v: float) -> float:
    """Angle whose involute is v (0 <= v < ~1.5): Newton on tan a - a = v (slope tan^2 a) from the
    small-angle guess (3 v)^(1/3), kept inside a shrinking bracket (bisection when a step leaves
    it); converged to 1e-15 rad.  (Plain Python: scipy.optimize costs 0.4 s to import, and the
    FMUs build their geometry at start-up.)"""
    if v <= 0.0:
        return 0.0
    lo, hi = 1e-12, math.pi / 2 - 1e-9
    a = min((3.0 * v) ** (1.0 / 3.0), 0.5 * (lo + hi))
    for _ in range(200):
        f = inv(a) - v
        if f > 0.0:
            hi = a
        else:
            lo = a
        t = math.tan(a)
        step = f / (t * t) if t != 0.0 else 0.0
        an = a - step
        if not lo < an < hi:
            an = 0.5 * (lo + hi)
        if abs(an - a) <= 1e-15 or hi - lo <= 1e-15:
            return an
        a = an
    return a


@dataclass(frozen=True)
class Geometry:
    z1: int
    z2: int
    m_n: float
    alpha_n: float
    beta: float
    beta_b: float
    b: float  # face width of one helix (herringbone: of each half)
    n_halves: int  # 1 helical, 2 herringbone
    alpha_t: float
    m_t: float
    r1: float
    r2: float
    r_b1: float
    r_b2: float
    r_a1: float
    r_a2: float
    r_f1: float
    r_f2: float
    x1: float
    x2: float
    a0: float
    center_distance: float
    alpha_wt: float
    y_center: float
    k_tip: float
    p_bt: float
    T1T2: float
    T1A: float
    g_alpha: float
    eps_alpha: float
    eps_beta: float
    eps_gamma: float
    s_pitch: float  # pitch point position on the path of contact (from A)
    s_tip_n1: float  # normal tooth thickness at the tip, pinion
    s_tip_n2: float

    # convenient aliases of SPEC names
    @property
    def L_mean(self) -> float:
        """Mean total contact-line length of one helix: eps_alpha b / cos(beta_b)."""
        return self.eps_alpha * self.b / math.cos(self.beta_b)

    def points(self) -> dict[str, float]:
        """Path points A, B, C (pitch), D, E as rho1 (distance from T1) in metres."""
        A = self.T1A
        E = self.T1A + self.g_alpha
        return {"A": A, "B": E - self.p_bt, "C": self.T1A + self.s_pitch, "D": A + self.p_bt, "E": E}

    def contact_line_length(self, tau: float) -> float:
        """Analytic total contact-line length l(tau) of one helix at mesh phase tau (SPEC 3)."""
        if self.eps_beta <= 0:
            raise ValueError("contact_line_length needs a helical pair (eps_beta > 0)")
        ea, eb = self.eps_alpha, self.eps_beta
        scale = (self.b / math.cos(self.beta_b)) / eb
        total = 0.0
        f = tau % 1.0
        n = int(math.ceil(ea + eb)) + 1
        for i in range(-1, n + 1):
            t = f + i
            total += scale * max(0.0, min(t, ea) - max(t - eb, 0.0))
        return total

    def summary(self) -> dict[str, Any]:
        d = asdict(self)
        d["alpha_n_deg"] = math.degrees(self.alpha_n)
        d["alpha_t_deg"] = math.degrees(self.alpha_t)
        d["alpha_wt_deg"] = math.degrees(self.alpha_wt)
        d["beta_deg"] = math.degrees(self.beta)
        d["beta_b_deg"] = math.degrees(self.beta_b)
        d["sum_x"] = self.x1 + self.x2
        d["L_mean"] = self.L_mean
        d["path_points_rho1"] = self.points()
        for k in ("alpha_n", "alpha_t", "alpha_wt", "beta", "beta_b"):
            d.pop(k)
        return d


def build_geometry(p: Mapping[str, Any]) -> Geometry:
    """Geometry from a resolved parameter dict (see :mod:`gearmesh_fmu.parameters`)."""
    z1, z2 = int(p["z_pinion"]), int(p["z_gear"])
    m_n = float(p["m_n"])
    alpha_n = math.radians(p["alpha_n_deg"])
    if p["beta_b_deg"] > 0:
        beta_b = math.radians(p["beta_b_deg"])
        sb = math.sin(beta_b) / math.cos(alpha_n)
        if sb >= 1.0:
            raise ParameterError(f"parameter 'beta_b_deg' = {p['beta_b_deg']!r} is invalid: "
                                 f"sin(beta_b)/cos(alpha_n) must be < 1")
        beta = math.asin(sb)
    else:
        beta = math.radians(p["beta_deg"])
        beta_b = math.asin(math.sin(beta) * math.cos(alpha_n))
    b = float(p["face_width"])
    ha, cs = float(p["ha_star"]), float(p["c_star"])
    n_halves = 2 if p["gear_type"] == "herringbone" else 1

    alpha_t = math.atan(math.tan(alpha_n) / math.cos(beta))
    m_t = m_n / math.cos(beta)
    r1, r2 = z1 * m_t / 2, z2 * m_t / 2
    r_b1, r_b2 = r1 * math.cos(alpha_t), r2 * math.cos(alpha_t)
    a0 = r1 + r2

    a_set = float(p["center_distance_set"])
    if a_set > 0:
        c = a0 * math.cos(alpha_t) / a_set
        if not (c < 1.0):
            raise ParameterError(f"parameter 'center_distance_set' = {a_set!r} is invalid: "
                                 f"must exceed the base-circle sum {r_b1 + r_b2:.6g} m")
        alpha_wt = math.acos(c)
        sum_x = (inv(alpha_wt) - inv(alpha_t)) * (z1 + z2) / (2 * math.tan(alpha_n))
        x1 = sum_x * float(p["x_split"])
        x2 = sum_x - x1
        a = a_set
    else:
        x1, x2 = float(p["x_pinion_shift"]), float(p["x_gear_shift"])
        sum_x = x1 + x2
        alpha_wt = inv_inverse(inv(alpha_t) + 2 * math.tan(alpha_n) * sum_x / (z1 + z2))
        a = a0 * math.cos(alpha_t) / math.cos(alpha_wt)
    y = (a - a0) / m_n
    k = sum_x - y
    k_tip = k if k > 0 else 0.0  # tip shortening only when k > 0
    r_a1 = r1 + m_n * (ha + x1 - k_tip)
    r_a2 = r2 + m_n * (ha + x2 - k_tip)
    r_f1 = r1 - m_n * (ha + cs - x1)
    r_f2 = r2 - m_n * (ha + cs - x2)

    p_bt = math.pi * m_t * math.cos(alpha_t)
    T1T2 = a * math.sin(alpha_wt)
    ga1 = math.sqrt(max(r_a1**2 - r_b1**2, 0.0))
    ga2 = math.sqrt(max(r_a2**2 - r_b2**2, 0.0))
    g_alpha = ga1 + ga2 - T1T2
    T1A = T1T2 - ga2
    eps_alpha = g_alpha / p_bt
    eps_beta = b * math.sin(beta) / (math.pi * m_n)
    s_pitch = r_b1 * math.tan(alpha_wt) - T1A

    for name, r_a, r_b, x, z in (("pinion", r_a1, r_b1, "x_pinion_shift", "z_pinion"),
                                  ("gear", r_a2, r_b2, "x_gear_shift", "z_gear")):
        if not r_a > r_b:
            shifts = ("center_distance_set",) if a_set > 0 else ()
            raise ParameterError(
                f"the {name}'s tip circle (r_a = {r_a:.6g} m) is inside its base circle (r_b = {r_b:.6g} m): "
                f"no involute flank is left, with {_inputs(p, (z, x, 'ha_star', 'alpha_n_deg') + shifts)}; "
                f"raise {x} or ha_star" + (" or change center_distance_set" if shifts else ""))

    def tip_thickness_n(z, r, r_a, r_b, x):
        s_t = m_t * (math.pi / 2 + 2 * x * math.tan(alpha_n))
        alpha_at = math.acos(min(r_b / r_a, 1.0))
        s_at = 2 * r_a * (s_t / (2 * r) + inv(alpha_t) - inv(alpha_at))
        beta_a = math.atan(math.tan(beta) * r_a / r)
        return s_at * math.cos(beta_a)

    geo = Geometry(
        z1=z1, z2=z2, m_n=m_n, alpha_n=alpha_n, beta=beta, beta_b=beta_b, b=b, n_halves=n_halves,
        alpha_t=alpha_t, m_t=m_t, r1=r1, r2=r2, r_b1=r_b1, r_b2=r_b2, r_a1=r_a1, r_a2=r_a2,
        r_f1=r_f1, r_f2=r_f2, x1=x1, x2=x2, a0=a0, center_distance=a, alpha_wt=alpha_wt,
        y_center=y, k_tip=k_tip, p_bt=p_bt, T1T2=T1T2, T1A=T1A, g_alpha=g_alpha,
        eps_alpha=eps_alpha, eps_beta=eps_beta, eps_gamma=eps_alpha + eps_beta, s_pitch=s_pitch,
        s_tip_n1=tip_thickness_n(z1, r1, r_a1, r_b1, x1),
        s_tip_n2=tip_thickness_n(z2, r2, r_a2, r_b2, x2),
    )
    _check(geo, p)
    return geo


def _inputs(p: Mapping[str, Any], names) -> str:
    """'name = value' list of the input parameters a derived quantity follows from."""
    return ", ".join(f"{n} = {p[n]!r}" for n in names)


_TOOTH_INPUTS = ("z_pinion", "z_gear", "alpha_n_deg", "ha_star", "x_pinion_shift", "x_gear_shift")


def _check(g: Geometry, p: Mapping[str, Any]) -> None:
    """Derived-quantity checks; every message names the input parameters it follows from."""
    shifts = ("center_distance_set",) if p["center_distance_set"] > 0 else ()
    helix = ("beta_b_deg",) if p["beta_b_deg"] > 0 else ("beta_deg",)
    if g.T1A < 0:
        raise ParameterError(
            f"interference: the gear tip (r_a2 = {g.r_a2:.6g} m) reaches past the pinion's base "
            f"tangent point (T1A = {g.T1A:.6g} m < 0) with {_inputs(p, _TOOTH_INPUTS + helix + shifts)}; "
            f"increase x_pinion_shift, z_pinion or alpha_n_deg, or lower ha_star")
    if g.T1T2 - (g.T1A + g.g_alpha) < 0:
        raise ParameterError(
            f"interference: the pinion tip (r_a1 = {g.r_a1:.6g} m) reaches past the gear's base "
            f"tangent point with {_inputs(p, _TOOTH_INPUTS + helix + shifts)}; increase x_gear_shift, "
            f"z_gear or alpha_n_deg, or lower ha_star")
    for name, s, x, z in (("pinion", g.s_tip_n1, "x_pinion_shift", "z_pinion"),
                          ("gear", g.s_tip_n2, "x_gear_shift", "z_gear")):
        if s < 0.1 * g.m_n:
            raise ParameterError(
                f"tip too pointed: normal tip thickness of the {name} is {s / g.m_n:.3f} m_n "
                f"(allowed >= 0.1 m_n) with {_inputs(p, (x, z, 'alpha_n_deg', 'ha_star') + helix + shifts)}; "
                f"reduce {x} or the addendum (ha_star)")
    if not g.eps_alpha >= 1.0:
        raise ParameterError(
            f"transverse contact ratio eps_alpha = {g.eps_alpha:.4f} is invalid: must be >= 1; it follows "
            f"from {_inputs(p, _TOOTH_INPUTS + helix + shifts)} (shifts used: x1 = {g.x1:.4g}, "
            f"x2 = {g.x2:.4g}; a = {g.center_distance:.6g} m): raise the addendum (ha_star) or change "
            f"the shifts")
    if g.r_f1 <= 0 or g.r_f2 <= 0:
        raise ParameterError(
            f"root radius <= 0 (r_f1 = {g.r_f1:.4g} m, r_f2 = {g.r_f2:.4g} m) with "
            f"{_inputs(p, ('z_pinion', 'z_gear', 'ha_star', 'c_star', 'x_pinion_shift', 'x_gear_shift'))}: "
            f"too few teeth for the dedendum; raise z_pinion/z_gear or the shifts, or lower c_star")
