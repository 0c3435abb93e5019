"""The hypoid gear pair (``gear_type = 'hypoid'``, the hypoid study): mean-point geometry from the
blank data, the tooth-contact table (built in or read from a ``tca_file``), the 14-DOF structure and
the mesh vectors of the contact-ellipse cells for the general kernel.  Docs: docs/hypoid.md.

Frame (the hypoid study's).  One fixed right-handed frame (X, Y, Z): the gear axis is Z (through the
origin), the pinion axis is parallel to Y through (-E, 0, 0) -- the offset E runs along X from the
pinion axis to the gear axis.  The pinion turns forward about +Y; the gear about -Z for a left-hand
pinion (the hypoid study's pair) and about +Z for a right-hand one (its mirror image z -> -z).  Both
bodies translate along X, Y, Z; the pinion tilts about X and Z (``thx``, ``thy``), the gear about X
and Y.  Relative sliding velocity at a point r (pinion minus gear, rigid rotation at w2 = w1 z1/z2,
left-hand pinion): v = w1 [z - (z1/z2) y, (z1/z2) x, -x - E] (the hypoid study's expression).

Mean-point geometry (``hypoid_geometry``).  The pitch cones touch at the mean point P; their common
tangent plane (the pitch plane) contains both cones' generatrices through P, which meet at the
offset angle eps' of the pitch plane.  For perpendicular axes

    cos eps' = tan(gamma1) tan(Gamma2),      E = sin(eps') (r2 cos(gamma1) + r1 cos(Gamma2)),
    psi2 = psi1 - eps',                       r1 / r2 = (z1 / z2) cos(psi2) / cos(psi1)

(the last: equal normal pitch).  So the pitch angles fix eps', the pinion spiral angle psi1 fixes
psi2 and r1/r2, and the offset fixes the size.  The tooth runs along the relative velocity at P (pure
lengthwise sliding at the pitch point); its normal n = cos(alpha_n) p + sin(alpha_n) m (p in the
pitch plane across the tooth, m the pitch-plane normal from pinion to gear) then satisfies the
meshing condition n . v(P) = 0, so the directional rotation radii lambda_p = e1 . ((P - O_P) x n),
lambda_g = e2 . ((P - O_G) x n) are in the ratio z2/z1 exactly.

Tooth pairs and cells.  Up to floor(contact ratio) + 1 tooth pairs are in mesh (kernel slots); a pair
is in mesh while its roll position sigma = r_ref (pinion roll angle since its entry) lies in
[0, g_alpha] (r_ref = lambda_p, g_alpha = contact ratio x 2 pi lambda_p / z1).  Its contact point
C(sigma), normal n(sigma), stiffness k(sigma), unloaded error e(sigma), principal relative radii
Rx, Ry and major-axis direction d(sigma) come from the table.  The Hertz ellipse of the pair (at the
nominal load |T_drive| / (lambda_p x contact ratio), at least 1 N.m) is cut into ``n_slices`` cells
of equal length along its major axis; cell k carries the Hertzian share w_k = 3/4 int (1 - xi^2) dxi
of the pair's stiffness and load and sits at its load centroid xi_k: r_k = C + xi_k a d.  Each cell
has its own sliding direction (the tangential relative velocity at r_k under rigid rotation) and
entrainment direction (the tangential mean surface velocity), so friction opposes the local sliding
cell by cell; its mu comes from friction.contact_mu_point.
"""
from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from . import kernel as K
from .friction import friction_params, hertz_ellipse, law_code, reduced_modulus
from .log import warn_once
from .parameters import ParameterError
from .topology import KINDS6, NVEC, Body, Structure, _add_spring, _disc, _rows, assemble

GT_SC = NVEC  # gtab row of the per-group scalars (ca, cb, Re, Rs) = kernel.GT_SC

TCA_COLUMNS = ("roll_angle", "x", "y", "z", "nx", "ny", "nz", "k", "te_unloaded", "Rx", "Ry", "ux", "uy", "uz")
TCA_OPTIONAL = ("te_loaded",)
TCA_UNITS = {"roll_angle": "rad", "x": "m", "y": "m", "z": "m", "nx": "1", "ny": "1", "nz": "1", "k": "N/m",
             "te_unloaded": "m", "Rx": "m", "Ry": "m", "ux": "1", "uy": "1", "uz": "1", "te_loaded": "m"}
TE_GRID = 32  # points per mesh pitch of a tabulated tooth-pair error (kernel profile-error path)
N_BUILTIN = 65  # rows of the built-in table over one engagement


@dataclass(frozen=True)
class HypoidGeometry:
    """Mean-point geometry of a hypoid pair (lengths m, angles rad), in the frame of the module docstring.

    r_b1, r_b2 (= lambda_p, lambda_g), p_bt, g_alpha, eps_alpha, z1, z2 carry the names of the
    parallel-axis Geometry where they play the same role (reference radii of the mesh phase and of
    the DTE output, roll length per tooth, roll length of one engagement, contact ratio)."""
    z1: int
    z2: int
    offset: float
    gamma1: float
    Gamma2: float
    psi1: float
    psi2: float
    eps_prime: float
    alpha_n: float
    hand: int
    r1m: float  # mean pitch radii
    r2m: float
    A1m: float  # mean cone distances
    A2m: float
    face_width: float
    P: tuple  # mean point
    O_P: tuple  # body centres: feet of P on the axes
    O_G: tuple
    e1: tuple  # forward spin axes
    e2: tuple
    m: tuple  # pitch-plane normal (pinion -> gear)
    t: tuple  # tooth direction at P (along the relative velocity)
    n: tuple  # tooth normal at P (direction of the force on the gear)
    Rx: float  # principal relative radii at P (profile, lengthwise)
    Ry: float
    r_b1: float
    r_b2: float
    p_bt: float
    g_alpha: float
    eps_alpha: float
    beta_b: float = 0.0
    eps_beta: float = 0.0

    @property
    def eps_gamma(self) -> float:
        return self.eps_alpha

    @property
    def center_distance(self) -> float:
        """The offset (the shortest distance between the axes)."""
        return self.offset

    @property
    def ratio(self) -> float:
        return self.z1 / self.z2

    def summary(self) -> dict[str, Any]:
        d = {k: getattr(self, k) for k in ("z1", "z2", "offset", "hand", "r1m", "r2m", "A1m", "A2m", "face_width",
                                            "Rx", "Ry", "r_b1", "r_b2", "p_bt", "g_alpha", "eps_alpha")}
        for k in ("gamma1", "Gamma2", "psi1", "psi2", "eps_prime", "alpha_n"):
            d[k + "_deg"] = math.degrees(getattr(self, k))
        for k in ("P", "O_P", "O_G", "e1", "e2", "n", "t", "m"):
            d[k] = list(getattr(self, k))
        return d


def _unit(v):
    v = np.asarray(v, dtype=float)
    return v / np.linalg.norm(v)


def _foot(Pt, O, e):
    """Foot of point Pt on the line O + s e."""
    return O + ((Pt - O) @ e) * e


def _spiral_hand(t, e, Pt, O):
    """+1 right, -1 left: sign of (t . c)(t . e) with c = e x r_hat (as for a helix; bevel: gamma < 90 deg)."""
    rh = _unit(Pt - _foot(Pt, O, e))
    return int(np.sign((t @ np.cross(e, rh)) * (t @ e)))


def _pitch_plane(gamma1, Gamma2, eps, psi1, z1, z2, E, mirror):
    """Pitch-plane construction in the study frame; returns P, O1, O2, e1 (=+Y), e2 (forward, +-Z), m, r1, r2."""
    q = z1 / z2 * math.cos(psi1 - eps) / math.cos(psi1)
    r2 = E / (math.sin(eps) * (math.cos(gamma1) + q * math.cos(Gamma2)))
    r1 = q * r2
    A1, A2 = r1 / math.sin(gamma1), r2 / math.sin(Gamma2)
    # abstract frame: pitch plane z = 0, m = +z (pinion below, gear above), P at the origin,
    # gear generatrix toward its apex along +x, pinion generatrix at the offset angle
    m = np.array([0.0, 0.0, 1.0])
    g2 = np.array([1.0, 0.0, 0.0])
    g1 = np.array([math.cos(eps), mirror * math.sin(eps), 0.0])
    apex1, apex2 = A1 * g1, A2 * g2
    u1 = -math.cos(gamma1) * g1 - math.sin(gamma1) * m  # axis directions from the apexes into the bodies
    u2 = -math.cos(Gamma2) * g2 + math.sin(Gamma2) * m
    # feet of the common perpendicular
    w0 = apex1 - apex2
    b = u1 @ u2
    d, e = u1 @ w0, u2 @ w0
    den = 1.0 - b * b
    F1 = apex1 + ((b * e - d) / den) * u1
    F2 = apex2 + ((e - b * d) / den) * u2
    X = _unit(F2 - F1)
    Y = u1
    Z = np.cross(X, Y)
    R = np.array([X, Y, Z])
    P = R @ (-F2)
    O1 = R @ (F1 - F2)
    mm = R @ m
    e1 = np.array([0.0, 1.0, 0.0])
    e2 = np.array([0.0, 0.0, -1.0])
    V1 = np.cross(e1, P - O1)
    V2 = z1 / z2 * np.cross(e2, P)
    if V1 @ V2 < 0.0:  # the gear turns the other way in this mirror image
        e2 = -e2
    return P, O1, np.zeros(3), e1, e2, mm, r1, r2, A1, A2


def hypoid_geometry(p) -> HypoidGeometry:
    """Mean-point geometry from the blank data (module docstring); raises ParameterError if inconsistent."""
    z1, z2 = int(p["z_pinion"]), int(p["z_gear"])
    E = float(p["offset"])
    g1 = math.radians(p["pitch_angle_pinion_deg"])
    G2 = math.radians(p["pitch_angle_gear_deg"])
    c = math.tan(g1) * math.tan(G2)
    if not c < 1.0:
        raise ParameterError(
            f"parameters 'pitch_angle_pinion_deg' = {p['pitch_angle_pinion_deg']!r} and 'pitch_angle_gear_deg' = "
            f"{p['pitch_angle_gear_deg']!r} are invalid for a hypoid: tan(gamma1) tan(Gamma2) = {c:.4g} must be < 1 "
            f"(it is the cosine of the offset angle in the pitch plane)")
    eps = math.acos(c)
    psi1 = math.radians(p["spiral_angle_deg"])
    if psi1 - eps <= 0.0:
        raise ParameterError(
            f"parameter 'spiral_angle_deg' = {p['spiral_angle_deg']!r} is invalid: the pinion spiral angle must exceed "
            f"the offset angle eps' = {math.degrees(eps):.3f} deg of these pitch angles (the gear's is psi1 - eps')")
    alpha = math.radians(p["alpha_n_deg"])
    want = int(p["hand"]) or 1
    sol = None
    for mirror in (-1.0, 1.0):
        P, O1, O2, e1, e2, m, r1, r2, A1, A2 = _pitch_plane(g1, G2, eps, psi1, z1, z2, E, mirror)
        V1 = np.cross(e1, P - O1)
        V2 = z1 / z2 * np.cross(e2, P - O2)
        t = _unit(V1 - V2)
        if _spiral_hand(t, e1, P, O1) == want:
            sol = (P, O1, O2, e1, e2, m, r1, r2, A1, A2, t)
            break
    if sol is None:  # pragma: no cover - one of the mirror images has each hand
        raise RuntimeError("hypoid geometry: no mirror image with the requested hand")
    P, O1, O2, e1, e2, m, r1, r2, A1, A2, t = sol
    O_P, O_G = _foot(P, O1, e1), _foot(P, O2, e2)
    pdir = np.cross(m, t)
    n = math.cos(alpha) * pdir + math.sin(alpha) * m
    if e1 @ np.cross(P - O_P, n) < 0.0:
        n = -math.cos(alpha) * pdir + math.sin(alpha) * m
    lam_p = float(e1 @ np.cross(P - O_P, n))
    lam_g = float(e2 @ np.cross(P - O_G, n))
    # relative radii: profile from the equivalent (normal-section, back-cone) involutes at P,
    # lengthwise from the crowning parameter
    psi2 = psi1 - eps
    rv1 = r1 / (math.cos(g1) * math.cos(psi1) ** 2)
    rv2 = r2 / (math.cos(G2) * math.cos(psi2) ** 2)
    rho1, rho2 = rv1 * math.sin(alpha), rv2 * math.sin(alpha)
    Rx = rho1 * rho2 / (rho1 + rho2)
    eps_c = float(p["contact_ratio"])
    p_bt = lam_p * 2.0 * math.pi / z1
    tup = lambda v: tuple(float(x) for x in v)  # noqa: E731
    return HypoidGeometry(z1=z1, z2=z2, offset=E, gamma1=g1, Gamma2=G2, psi1=psi1, psi2=psi2, eps_prime=eps,
                          alpha_n=alpha, hand=want, r1m=r1, r2m=r2, A1m=A1, A2m=A2, face_width=float(p["face_width"]),
                          P=tup(P), O_P=tup(O_P), O_G=tup(O_G), e1=tup(e1), e2=tup(e2), m=tup(m), t=tup(t), n=tup(n),
                          Rx=Rx, Ry=float(p["R_lengthwise"]), r_b1=lam_p, r_b2=lam_g, p_bt=p_bt,
                          g_alpha=eps_c * p_bt, eps_alpha=eps_c)


def seed_sliding_velocity(r, w1, z1, z2, E):
    """Relative sliding velocity (pinion minus gear) at r under rigid rotation, in the study's form
    v = w1 [z - (z1/z2) y, (z1/z2) x, -x - E] (left-hand pinion frame).  (The study prints the first
    component with z2/z1; its own vector expression (w1 - w2) x r + w1 x [E, 0, 0] gives z1/z2.)"""
    x, y, z = r
    q = z1 / z2
    return w1 * np.array([z - q * y, q * x, -x - E])


# ------------------------------------------------------------------------------------------------
# the tooth-pair table
# ------------------------------------------------------------------------------------------------
@dataclass
class PairTable:
    """One tooth pair over its engagement, on a uniform roll-angle grid (rows).

    roll: pinion roll angle [rad] since the pair's entry (0 .. roll[-1]); C, n, d: contact point,
    unit normal (force on the gear), unit major-axis direction (fixed frame, rows x 3); k: tooth-pair
    stiffness [N/m]; te: unloaded error [m] (+ = flanks apart); Rx, Ry: principal relative radii [m]
    (Rx across, Ry along the major axis); te_loaded: optional loaded TE [m] (for comparison only)."""
    roll: np.ndarray
    C: np.ndarray
    n: np.ndarray
    d: np.ndarray
    k: np.ndarray
    te: np.ndarray
    Rx: np.ndarray
    Ry: np.ndarray
    te_loaded: np.ndarray | None = None
    source: str = "built-in"

    @property
    def rows(self) -> int:
        return self.roll.size

    def constant_geometry(self) -> bool:
        return all(np.all(a == a[0]) for a in (self.C, self.n, self.d, self.Rx, self.Ry))


def builtin_table(geo: HypoidGeometry, p) -> PairTable:
    """The built-in table: every pair contacts at the mean point with the mean-point normal; its
    stiffness rises and falls as k_tooth_pair sin(pi sigma / g_alpha) over the engagement; no error."""
    nt = N_BUILTIN
    roll = np.linspace(0.0, geo.eps_alpha * 2.0 * math.pi / geo.z1, nt)
    one = np.ones((nt, 1))
    k = float(p["k_tooth_pair"]) * np.sin(math.pi * np.linspace(0.0, 1.0, nt))
    k[0] = k[-1] = 0.0
    return PairTable(roll=roll, C=one * np.array(geo.P), n=one * np.array(geo.n), d=one * np.array(geo.t), k=k,
                     te=np.zeros(nt), Rx=np.full(nt, geo.Rx), Ry=np.full(nt, geo.Ry))


def example_table(geo: HypoidGeometry, p, rows: int = 41) -> PairTable:
    """A synthetic tooth-contact table (not a TCA result) that exercises every column: the contact
    point moves along the mean-point normal over the engagement (by g_alpha / 2 in all) (which keeps the meshing condition
    n . v = 0 exactly), the major axis turns by +-5 deg about the normal, Rx varies by +-20 %, the
    stiffness is the built-in sine shape with a 10 % ripple, the unloaded error is a parabola of
    4 um at entry and exit (a localised bearing), te_loaded a smaller parabola."""
    roll = np.linspace(0.0, geo.eps_alpha * 2.0 * math.pi / geo.z1, rows)
    u = np.linspace(-1.0, 1.0, rows)
    n0, t0 = np.array(geo.n), np.array(geo.t)
    b0 = np.cross(n0, t0)
    half = 0.25 * geo.g_alpha
    C = np.array(geo.P) + (u * half)[:, None] * n0
    ang = np.radians(5.0) * u
    d = np.cos(ang)[:, None] * t0 + np.sin(ang)[:, None] * b0
    k = float(p["k_tooth_pair"]) * np.sin(math.pi * (u + 1.0) / 2.0) * (1.0 + 0.1 * np.cos(3.0 * math.pi * u))
    k[0] = k[-1] = 0.0
    return PairTable(roll=roll, C=C, n=np.tile(n0, (rows, 1)), d=d, k=k, te=4e-6 * u ** 2,
                     Rx=geo.Rx * (1.0 + 0.2 * u), Ry=np.full(rows, geo.Ry), te_loaded=1.5e-6 * u ** 2,
                     source="example")


def write_tca(path, table: PairTable) -> Path:
    """Write a table in the ``tca_file`` format (docs/hypoid.md)."""
    path = Path(path)
    cols = list(TCA_COLUMNS) + (["te_loaded"] if table.te_loaded is not None else [])
    with path.open("w", newline="") as fh:
        fh.write("# gearmesh hypoid tooth-contact table: one tooth pair over its engagement; units: "
                 + ", ".join(f"{c} [{TCA_UNITS[c]}]" for c in cols) + "\n")
        w = csv.writer(fh)
        w.writerow(cols)
        for i in range(table.rows):
            row = [table.roll[i], *table.C[i], *table.n[i], table.k[i], table.te[i], table.Rx[i], table.Ry[i],
                   *table.d[i]]
            if table.te_loaded is not None:
                row.append(table.te_loaded[i])
            w.writerow([repr(float(x)) for x in row])
    return path


def read_tca(path) -> PairTable:
    """Read and check a ``tca_file`` (columns TCA_COLUMNS, optional te_loaded; '#' comments); rows
    are resampled to a uniform roll-angle grid, normals and directions normalised, the major axis
    projected onto the tangent plane."""
    bad = lambda why: ParameterError(f"parameter 'tca_file' = {str(path)!r} is invalid: {why}")  # noqa: E731
    fp = Path(path)
    if not fp.is_file():
        raise bad("no such file")
    lines = [ln for ln in fp.read_text().splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
    if len(lines) < 3:
        raise bad("expected a header line and at least 2 data rows")
    rdr = csv.reader(lines)
    header = [h.strip() for h in next(rdr)]
    missing = [c for c in TCA_COLUMNS if c not in header]
    if missing:
        raise bad(f"missing column(s) {', '.join(missing)} (expected {', '.join(TCA_COLUMNS)}[, te_loaded])")
    unknown = [c for c in header if c not in TCA_COLUMNS + TCA_OPTIONAL]
    if unknown:
        raise bad(f"unknown column(s) {', '.join(unknown)}")
    rows = []
    for i, r in enumerate(rdr, start=2):
        if len(r) != len(header):
            raise bad(f"data row {i - 1} has {len(r)} values, the header {len(header)}")
        try:
            vals = [float(x) for x in r]
        except ValueError:
            raise bad(f"data row {i - 1} holds a value that is not a number") from None
        if not all(math.isfinite(v) for v in vals):
            raise bad(f"data row {i - 1} holds a non-finite value")
        rows.append(vals)
    a = np.array(rows)
    col = {h: a[:, j] for j, h in enumerate(header)}
    roll = col["roll_angle"]
    if np.any(np.diff(roll) <= 0):
        raise bad("roll_angle must increase strictly from row to row")
    for c in ("k", "Rx", "Ry"):
        if np.any(col[c] < 0) or (c != "k" and np.any(col[c] <= 0)):
            raise bad(f"column {c} must be {'>= 0' if c == 'k' else '> 0'}")
    if np.any(col["Ry"] < col["Rx"]):
        raise bad("Ry (along the major axis) must be >= Rx (across it) in every row")
    nt = roll.size
    grid = np.linspace(roll[0], roll[-1], nt)

    def rs(v):
        return np.interp(grid, roll, v)
    C = np.stack([rs(col[c]) for c in ("x", "y", "z")], axis=1)
    n = np.stack([rs(col[c]) for c in ("nx", "ny", "nz")], axis=1)
    d = np.stack([rs(col[c]) for c in ("ux", "uy", "uz")], axis=1)
    nn = np.linalg.norm(n, axis=1)
    if np.any(nn < 1e-9):
        raise bad("a normal (nx, ny, nz) is zero")
    n = n / nn[:, None]
    d = d - np.sum(d * n, axis=1)[:, None] * n
    dn = np.linalg.norm(d, axis=1)
    if np.any(dn < 1e-6):
        raise bad("a major-axis direction (ux, uy, uz) is zero or along the normal")
    d = d / dn[:, None]
    te_l = rs(col["te_loaded"]) if "te_loaded" in col else None
    return PairTable(roll=grid - grid[0], C=C, n=n, d=d, k=rs(col["k"]), te=rs(col["te_unloaded"]), Rx=rs(col["Rx"]),
                     Ry=rs(col["Ry"]), te_loaded=te_l, source=str(path))


# ------------------------------------------------------------------------------------------------
# cells of the contact ellipse
# ------------------------------------------------------------------------------------------------
def cell_shares(N: int) -> tuple[np.ndarray, np.ndarray]:
    """Hertzian load shares w_k and load centroids xi_k of N equal cells over the major axis [-1, 1]
    (line load along the major axis proportional to 1 - xi^2)."""
    e = np.linspace(-1.0, 1.0, N + 1)
    F = lambda x: 0.75 * (x - x ** 3 / 3.0)  # noqa: E731
    M = lambda x: 0.75 * (x ** 2 / 2.0 - x ** 4 / 4.0)  # noqa: E731
    w = F(e[1:]) - F(e[:-1])
    xi = (M(e[1:]) - M(e[:-1])) / w
    return w, xi


@dataclass
class HypoidMesh:
    """Everything the hypoid mesh is made of (kept on the Model as ``model.hypoid``; the oracle and
    the tests read it).  Arrays over (cell, table row)."""
    geo: HypoidGeometry
    table: PairTable
    sigma: np.ndarray  # roll length sigma of the table rows [m]
    w: np.ndarray  # cell shares (N,)
    xi: np.ndarray  # cell load centroids on the major axis (N,)
    a_nom: np.ndarray  # semi-major axis of the nominal ellipse per row
    ca: np.ndarray  # Hertz coefficients a = ca F^(1/3), b = cb F^(1/3) per row
    cb: np.ndarray
    F_nom: float
    O_P: np.ndarray
    O_G: np.ndarray
    e1: np.ndarray
    e2: np.ndarray
    ratio: float  # rigid speed ratio w2/w1 = z1/z2
    r: np.ndarray  # cell points (N, rows, 3)
    es: np.ndarray  # sliding directions (N, rows, 3)
    ee: np.ndarray  # entrainment directions (N, rows, 3)
    Re: np.ndarray  # relative radius along the entrainment (N, rows)
    Rs: np.ndarray  # ... across it
    n_slots: int = 1
    conjugacy: float = 0.0  # max |n . v| / |v| over the table (rigid rotation; 0 = conjugate)


def cell_directions(r, n, d, Rx, Ry, O_P, O_G, e1, e2, ratio):
    """Sliding and entrainment directions (unit, tangential) and the entrainment-frame radii at a cell
    point r (rigid rotation, w1 = 1, w2 = ratio):  v = e1 x (r - O_P) - ratio e2 x (r - O_G) (pinion
    minus gear), u = (e1 x (r - O_P) + ratio e2 x (r - O_G)) / 2;  with theta the angle between the
    entrainment and the minor axis n x d: 1/Re = cos^2/Rx + sin^2/Ry, 1/Rs = sin^2/Rx + cos^2/Ry."""
    V1 = np.cross(e1, r - O_P)
    V2 = ratio * np.cross(e2, r - O_G)
    v = V1 - V2
    u = 0.5 * (V1 + V2)
    vt = v - (v @ n) * n
    ut = u - (u @ n) * n
    es = vt / np.linalg.norm(vt) if np.linalg.norm(vt) > 1e-12 * np.linalg.norm(V1) else d.copy()
    ee = ut / np.linalg.norm(ut)
    s2 = float(ee @ d) ** 2
    c2 = 1.0 - s2
    Re = 1.0 / (c2 / Rx + s2 / Ry)
    Rs = 1.0 / (s2 / Rx + c2 / Ry)
    return es, ee, Re, Rs


def hypoid_mesh(geo: HypoidGeometry, table: PairTable, p, r_ref: float) -> HypoidMesh:
    N = int(p["n_slices"])
    w, xi = cell_shares(N)
    E_red = reduced_modulus(p["E_pinion"], p["nu_pinion"], p["E_gear"], p["nu_gear"])
    eps_c = table.roll[-1] * geo.z1 / (2.0 * math.pi)
    F_nom = max(abs(float(p["T_drive"])), 1.0) / r_ref / max(eps_c, 1.0)
    cab = np.array([hertz_ellipse(table.Rx[i], table.Ry[i], E_red) for i in range(table.rows)])
    a_nom = cab[:, 0] * F_nom ** (1.0 / 3.0)
    O_P, O_G = np.array(geo.O_P), np.array(geo.O_G)
    e1, e2 = np.array(geo.e1), np.array(geo.e2)
    ratio = geo.z1 / geo.z2
    nt = table.rows
    r = np.zeros((N, nt, 3)); es = np.zeros((N, nt, 3)); ee = np.zeros((N, nt, 3))
    Re = np.zeros((N, nt)); Rs = np.zeros((N, nt))
    conj = 0.0
    for i in range(nt):
        V1 = np.cross(e1, table.C[i] - O_P)
        v = V1 - ratio * np.cross(e2, table.C[i] - O_G)
        conj = max(conj, abs(float(v @ table.n[i])) / float(np.linalg.norm(v)))
        for k in range(N):
            r[k, i] = table.C[i] + xi[k] * a_nom[i] * table.d[i]
            es[k, i], ee[k, i], Re[k, i], Rs[k, i] = cell_directions(r[k, i], table.n[i], table.d[i], table.Rx[i],
                                                                     table.Ry[i], O_P, O_G, e1, e2, ratio)
    return HypoidMesh(geo=geo, table=table, sigma=table.roll * r_ref, w=w, xi=xi, a_nom=a_nom, ca=cab[:, 0],
                      cb=cab[:, 1], F_nom=F_nom, O_P=O_P,
                      O_G=O_G, e1=e1, e2=e2, ratio=ratio, r=r, es=es, ee=ee, Re=Re, Rs=Rs, conjugacy=conj)


# ------------------------------------------------------------------------------------------------
# structure
# ------------------------------------------------------------------------------------------------
def _inertias(p, geo: HypoidGeometry):
    """Masses and inertias: given values, else a steel disc at the mean pitch radius over the face
    width (bore ``bore_ratio`` r); a given mass scales the disc's inertias."""
    out = {}
    for side, r in (("pinion", geo.r1m), ("gear", geo.r2m)):
        m, J, I = _disc(p["density"], r, p["bore_ratio"] * r, geo.face_width)
        mg = p[f"m_{side}"] or m
        s = mg / m
        out[side] = (mg, (p[f"J_{side}"] or s * J) + p[f"J_{side}_extra"], p[f"I_tilt_{side}"] or s * I)
    return out


def hypoid_structure(p, geo: HypoidGeometry) -> Structure:
    """14 DOF: 6-DOF pinion and gear (x, y, z along X, Y, Z; tilts about the two axes across each spin
    axis; the spin) on bearings to ground, and the input / output inertias (J_input, J_output > 0) on
    torsional shafts to the pinion / gear spins.  Bearing damping c = 2 zeta sqrt(k m) per DOF, shaft
    damping c = 2 zeta_s sqrt(k J_red)."""
    X, Y, Z = (1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)
    inert = _inertias(p, geo)
    ratio = geo.z1 / geo.z2
    e2 = tuple(geo.e2)
    pin = Body("pinion", KINDS6, inert["pinion"][0], inert["pinion"][1], inert["pinion"][2], 1.0, 1.0, "pinion",
               axes={"x": X, "y": Y, "z": Z, "thx": X, "thy": Z, "theta": tuple(geo.e1)})
    gear = Body("gear", KINDS6, inert["gear"][0], inert["gear"][1], inert["gear"][2], 1.0, ratio, "gear",
                axes={"x": X, "y": Y, "z": Z, "thx": X, "thy": Y, "theta": e2})
    bodies = [pin, gear]
    if p["J_input"] > 0.0:
        bodies.append(Body("input", ("theta",), 0.0, p["J_input"], 0.0, 1.0, 1.0, "input",
                           axes={"theta": tuple(geo.e1)}))
    if p["J_output"] > 0.0:
        bodies.append(Body("output", ("theta",), 0.0, p["J_output"], 0.0, 1.0, ratio, "output", axes={"theta": e2}))
    names, mass, rvec = assemble(bodies)
    n = len(names)
    kc: list = []
    zb = p["bearing_damping_ratio"]
    for b in (pin, gear):
        s = b.side
        kb = {"x": p[f"k_x_{s}"], "y": p[f"k_y_{s}"], "z": p[f"k_z_{s}"], "thx": p[f"k_tilt_{s}"],
              "thy": p[f"k_tilt_{s}"]}
        for kind, j in b.index.items():
            if kind != "theta":
                _add_spring(kc, j, -1, kb[kind], 2.0 * zb * math.sqrt(kb[kind] * b.inertia(kind)))
    zs = p["shaft_damping_ratio"]
    for side, first, kname in (("input", pin, "k_input_shaft"), ("output", gear, "k_output_shaft")):
        b = next((x for x in bodies if x.side == side), None)
        if b is None:
            continue
        J_red = b.J * first.J / (b.J + first.J)
        _add_spring(kc, b.index["theta"], first.index["theta"], p[kname], 2.0 * zs * math.sqrt(p[kname] * J_red))
    wdrive, wload = np.zeros(n), np.zeros(n)
    wdrive[(bodies[2] if p["J_input"] > 0 else pin).index["theta"]] = 1.0
    out = next((x for x in bodies if x.side == "output"), gear)
    wload[out.index["theta"]] = 1.0
    roles = {f"{kind}_{side}": [b.index[kind]] for b, side in ((pin, "pinion"), (gear, "gear"))
             for kind in ("x", "y", "z")}
    roles["theta_pinion"] = [pin.index["theta"]]
    roles["theta_gear"] = [gear.index["theta"]]
    return Structure(bodies=bodies, dof_names=names, mass=mass, ratio=rvec, iref=pin.index["theta"], kc=kc,
                     wdrive=wdrive, wload=wload, groups=[{"P": pin, "G": gear, "half": 0, "hand": float(geo.hand)}],
                     roles=roles)


# ------------------------------------------------------------------------------------------------
# mesh vectors and the model
# ------------------------------------------------------------------------------------------------
def cell_vectors(P: Body, G: Body, mesh: HypoidMesh, k: int, i: int, n: int) -> np.ndarray:
    """The kernel rows of cell k at table row i: H0 (normal), G0 (sliding), E0 (entrainment sum) over
    the DOFs (topology.py: h_P = [d . n | k . (r_P x n)], h_G = -[d . n | k . (r_G x n)]; E_G = +), and
    the scalar row (ca, cb, Re, Rs).  r is the cell's point, except in the spin entries of H0, which
    take the contact point's (the ellipse moves with the contact)."""
    V = np.zeros((NVEC + 1, n))
    rc = mesh.r[k, i]
    rP, rG = rc - mesh.O_P, rc - mesh.O_G
    nrm, es, ee = mesh.table.n[i], mesh.es[k, i], mesh.ee[k, i]
    _rows(P, rP, nrm, 1.0, n, V[K.GV_H0], True)
    _rows(G, rG, nrm, -1.0, n, V[K.GV_H0], True)
    # the spins move the ellipse as a whole: every cell takes the spin arms of the contact point
    # (a rigid rotation of the train moves the contact along its path and loads no cell)
    C = mesh.table.C[i]
    jp, jg = P.index["theta"], G.index["theta"]
    V[K.GV_H0, jp] = float(P.direction("theta") @ np.cross(C - mesh.O_P, nrm))
    V[K.GV_H0, jg] = -float(G.direction("theta") @ np.cross(C - mesh.O_G, nrm))
    _rows(P, rP, es, 1.0, n, V[K.GV_G0], True)
    _rows(G, rG, es, -1.0, n, V[K.GV_G0], True)
    _rows(P, rP, ee, 1.0, n, V[K.GV_E0], True)
    _rows(G, rG, ee, 1.0, n, V[K.GV_E0], True)
    V[GT_SC, :4] = (mesh.ca[i], mesh.cb[i], mesh.Re[k, i], mesh.Rs[k, i])
    return V


def check_hypoid_params(p) -> None:
    if p["stick_slip"] and p["friction_model"] != "none":
        raise ParameterError(f"parameter 'stick_slip' = {p['stick_slip']!r} is invalid for gear_type 'hypoid': "
                             f"stick-slip is modelled for parallel-axis gears only (set stick_slip = false)")


def build_hypoid_model(p):
    """The Model of a hypoid pair (module docstring) for the general kernel."""
    from .excitation import random_fields, te_coeffs
    from .model import DRIVE_CODES, TE_CODES, _mesh_damping, _pack
    from .stiffness import fourier_coeffs

    check_hypoid_params(p)
    geo = hypoid_geometry(p)
    if p["tca_file"]:
        table = read_tca(p["tca_file"])
        geo = _geometry_for_table(geo, table)
    else:
        table = builtin_table(geo, p)
    st = hypoid_structure(p, geo)
    n = st.n
    P_body, G_body = st.groups[0]["P"], st.groups[0]["G"]
    mesh = hypoid_mesh(geo, table, p, geo.r_b1)
    if mesh.conjugacy > 0.02:
        warn_once(f"tca_file {table.source!r}: the normal is not perpendicular to the relative velocity of rigid "
                  f"rotation (|n . v|/|v| up to {mesh.conjugacy:.3g}); the table's kinematic error enters only "
                  f"through te_unloaded")
    N = int(p["n_slices"])
    eps_c = geo.eps_alpha
    Pn = int(math.floor(eps_c - 1e-9)) + 1
    mesh.n_slots = Pn
    nt = table.rows
    const = table.constant_geometry()
    ntg = 1 if const else nt
    gtab = np.zeros((N * ntg, NVEC + 1, n))
    for k in range(N):
        for i in range(ntg):
            gtab[k * ntg + i] = cell_vectors(P_body, G_body, mesh, k, i, n)
    # the kernel walks the contacts group by group: (table offset, rows, slot, half, c0, c1)
    if const:  # one group per cell, shared by the tooth-pair slots (constant vectors)
        ginfo = np.array([(k, 1, 0, 0, k * Pn, (k + 1) * Pn) for k in range(N)], dtype=np.int64)
        order = [(j, k) for k in range(N) for j in range(Pn)]
    else:
        ginfo = np.array([(k * nt, nt, j, 0, j * N + k, j * N + k + 1) for j in range(Pn) for k in range(N)],
                         dtype=np.int64)
        order = [(j, k) for j in range(Pn) for k in range(N)]
    gsig = np.zeros((ginfo.shape[0], 2))
    gsig[:, 1] = mesh.sigma[1] - mesh.sigma[0]
    nc = Pn * N
    cs = np.zeros((nc, K.N_CS))
    ci = np.zeros((nc, K.N_CI), dtype=np.int64)
    for c, (j, k) in enumerate(order):
        cs[c, K.CS_H] = 1.0
        cs[c, K.CS_NU] = 1.0
        cs[c, K.CS_WK] = mesh.w[k]
        cs[c, K.CS_XI] = mesh.xi[k]
        cs[c, K.CS_FRAC] = mesh.w[k]
        ci[c] = (0, j, k, k if const else j * N + k)

    # excitation: the table's unloaded error per tooth pair (the kernel's per-pair error-field path),
    # or the te_model of the parameters
    te_table = bool(np.any(table.te != 0.0))
    if te_table and p["te_model"] != "none":
        raise ParameterError(f"parameter 'te_model' = {p['te_model']!r} is invalid with a tca_file whose te_unloaded "
                             f"column is not zero: the table's error is the excitation (set te_model = 'none')")
    phases = [np.array([0.0, (geo.g_alpha / geo.p_bt) % 1.0])]
    if te_table:
        te_code, grid = 3, TE_GRID  # the per-pair error-field path of excitation.te_value
        u = np.arange(grid * Pn + 1) / grid
        e = np.interp(u * geo.p_bt, mesh.sigma, table.te)
        fpin = np.repeat(e[None, None, :, None], N, axis=3)
        fgear = np.zeros_like(fpin)
        phases.append(np.arange(grid) / grid)
    else:
        te_code, grid = TE_CODES[p["te_model"]], int(p["te_grid"])
        fpin, fgear = random_fields(p, 1, Pn, N)
        if p["te_model"] == "profile_random":
            phases.append(np.arange(grid) / grid)
    evph = np.sort(np.concatenate(phases))[None, :]
    stag = np.zeros(1)

    ip = np.zeros(K.N_IP, dtype=np.int64)
    ip[K.IP_NHALF] = 1
    ip[K.IP_P] = Pn
    ip[K.IP_N] = N
    ip[K.IP_LAW] = law_code(p["friction_model"])
    ip[K.IP_STIFF] = 1  # the tooth-pair stiffness table over sigma
    ip[K.IP_TE] = te_code
    ip[K.IP_STICK] = 0
    from .parameters import ParameterError
    if p.get("slice_events", "land") != "land":
        raise ParameterError(f"parameter 'slice_events' = {p['slice_events']!r} is invalid for gear_type 'hypoid': "
                             f"expected 'land' (the entry/exit correction is for the slices of parallel-axis pairs)")
    if p.get("mu_update", "stage") != "stage":
        raise ParameterError(f"parameter 'mu_update' = {p['mu_update']!r} is invalid for gear_type 'hypoid': "
                             f"expected 'stage' (the once-per-step law is for the xu law of parallel-axis pairs)")
    ip[K.IP_DRIVE] = DRIVE_CODES[p["drive_mode"]]
    ip[K.IP_LOAD] = 1
    ip[K.IP_FREEZE] = 1 if (p["friction_model"] in ("constant", "mixed") and p["friction_sign_width"] == 0.0) else 0
    ip[K.IP_TEGRID] = grid
    ip[K.IP_NDOF] = n
    ip[K.IP_IREF] = st.iref
    ip[K.IP_MESH] = K.MESH_HYPOID
    rp = np.zeros(K.N_RP)

    def setr(name, v):
        rp[K.RP_NAMES.index(name)] = v

    for name, v in (("r_b1", geo.r_b1), ("r_b2", geo.r_b2), ("p_bt", geo.p_bt), ("g_alpha", geo.g_alpha),
                    ("cb", 1.0), ("sb", 0.0), ("tau0", p["mesh_phase"]), ("dl", 1.0),
                    ("dte_r1", geo.r_b1), ("dte_r2", geo.r_b2), ("B2", p["backlash"]),
                    ("k_fourier", p["k_mesh_fourier"]), ("mu_s", p["mu_static"]), ("kappa", p["stick_stabilization"]),
                    ("T_drive", p["T_drive"]), ("T_drive_start", p["T_drive_start"]), ("w_start", p["w_start"]),
                    ("w_end", p["w_end"]), ("t0", p["t_ramp_start"]), ("t1", p["t_ramp_end"]), ("kp", p["kp"]),
                    ("ki", p["ki"]), ("tau_max", p["tau_max"]), ("w_base", p["w_base"]),
                    ("load_tau0", p["load_tau0"]), ("load_c1", p["load_c1"]), ("load_c2", p["load_c2"]),
                    ("load_ramp", p["load_ramp_time"]), ("k_scale", p["k_scale"]), ("pe_s0", 0.0),
                    ("pe_ds", mesh.sigma[1] - mesh.sigma[0]), ("v_tol", 1e-6)):
        setr(name, v)
    pet = np.ascontiguousarray(table.k, dtype=float)
    model = _pack(p, geo, st, ip, rp, cs, ci, friction_params(p), fourier_coeffs(p), pet, te_coeffs(p), fpin, fgear,
                  evph, stag, gtab, ginfo, gsig)
    model.hypoid = mesh
    _mesh_damping(model)
    return model


def _geometry_for_table(geo: HypoidGeometry, table: PairTable) -> HypoidGeometry:
    """A tca_file's pair in the blank data's frame: body centres at the feet of the table's middle
    point on the axes, the gear's forward spin the one the normal drives, the reference radius
    lambda_p at the middle row, the contact ratio from the table's roll-angle span."""
    i = table.rows // 2
    Cm, nm = table.C[i], table.n[i]
    e1 = np.array(geo.e1)
    O1 = np.array([-geo.offset, 0.0, 0.0])
    O_P = _foot(Cm, O1, e1)
    e2 = np.array([0.0, 0.0, 1.0])
    O_G = _foot(Cm, np.zeros(3), e2)
    if e2 @ np.cross(Cm - O_G, nm) < 0.0:
        e2 = -e2
    lam_p = float(e1 @ np.cross(Cm - O_P, nm))
    if lam_p <= 0.0:
        raise ParameterError(f"parameter 'tca_file' = {table.source!r} is invalid: at the middle row the normal does "
                             f"not drive the gear forward when the pinion turns about +Y (lambda_p = {lam_p:.4g} m)")
    eps_c = table.roll[-1] * geo.z1 / (2.0 * math.pi)
    if eps_c < 1.0:
        raise ParameterError(f"parameter 'tca_file' = {table.source!r} is invalid: its roll angles span "
                             f"{table.roll[-1]:.6g} rad, less than one pitch 2 pi / z_pinion = {2 * math.pi / geo.z1:.6g} "
                             f"rad (contact ratio {eps_c:.4g} < 1)")
    p_bt = lam_p * 2.0 * math.pi / geo.z1
    tup = lambda v: tuple(float(x) for x in v)  # noqa: E731
    return replace(geo, P=tup(Cm), O_P=tup(O_P), O_G=tup(O_G), e2=tup(e2), n=tup(nm), t=tup(table.d[i]),
                   Rx=float(table.Rx[i]), Ry=float(table.Ry[i]), r_b1=lam_p, r_b2=lam_p * geo.z2 / geo.z1, p_bt=p_bt,
                   g_alpha=eps_c * p_bt, eps_alpha=eps_c)
