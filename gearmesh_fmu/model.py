"""Build the numeric model (plain arrays for the kernel) from a resolved parameter dict.

The structure (bodies, bearings, shafts, drive/load DOFs, mesh groups) comes from
``topology.py``; this module adds the contacts (slices), the stiffness, friction and excitation
data, packs everything into the kernel's tuple ``Model.M`` and provides the linearised system
(``linear_matrices``, ``natural_frequencies``, ``modes``) and the step control (``nominal_step``).

Derived quantities (documented choices, docs/physics.md):
* masses/inertias not given (0) come from a steel disc at the reference radius with a bore of
  ``bore_ratio`` r and the total face width (herringbone: 2 b + gap);
* bearing damping c = 2 zeta_b sqrt(k m) per DOF, shaft damping c = 2 zeta_s sqrt(k m_red);
* mesh damping c = 2 xi sqrt(k_mean m_n) (``damping_convention = 'xi'``: c = xi sqrt(k_mean m_n)),
  m_n = m_e / cos^2(beta_b),
  m_e = 1/(r_b1^2/J1 + r_b2^2/J2) (J1, J2 the spin inertias of all pinion / gear bodies), shared
  among contacts in proportion to stiffness.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from . import kernel as K
from .excitation import random_fields, te_coeffs
from .friction import friction_params, law_code
from .geometry import Geometry, build_geometry
from .parameters import ParameterError
from .stiffness import fourier_coeffs, iso_c_gamma_alpha
from .topology import Structure, axial_offsets, parallel_group_vectors, parallel_structure

DRIVE_CODES = {"torque": 0, "speed_pi": 1, "torque_ramp": 2}
STIFF_CODES = {"iso": 0, "potential_energy": 1, "fourier": 2}
TE_CODES = {"none": 0, "sine": 1, "fourier": 2, "profile_random": 3}
STICK_CODES = {"constraint": 1, "pair_crossing": 2, "elastic": 3}


@dataclass
class Model:
    params: dict
    geo: Geometry
    structure: Structure
    ip: np.ndarray
    rp: np.ndarray
    cs: np.ndarray
    ci: np.ndarray
    fp: np.ndarray
    kco: np.ndarray
    pet: np.ndarray
    tec: np.ndarray
    fpin: np.ndarray
    fgear: np.ndarray
    evph: np.ndarray
    stag: np.ndarray
    minv: np.ndarray
    ratio: np.ndarray
    sij: np.ndarray
    skc: np.ndarray
    wdr: np.ndarray
    wld: np.ndarray
    gtab: np.ndarray
    ginfo: np.ndarray
    gsig: np.ndarray
    odof: np.ndarray
    k_mean: float = 0.0  # mean normal mesh stiffness [N/m]
    m_e: float = 0.0
    c_mesh: float = 0.0
    J_pinion: float = 0.0  # spin inertia of all pinion bodies
    J_gear: float = 0.0
    iso: dict = field(default_factory=dict)
    # runaway limits per DOF (limits.set_runaway_limits; None or 0 = none): |velocity|, |deviation|
    vlim: np.ndarray | None = None
    qlim: np.ndarray | None = None

    @property
    def n_contacts(self) -> int:
        return self.cs.shape[0]

    @property
    def n_dof(self) -> int:
        return int(self.ip[K.IP_NDOF])

    @property
    def dof_names(self) -> list[str]:
        return list(self.structure.dof_names)

    @property
    def ny(self) -> int:
        """State length: kernel.n_state, plus one bristle deflection per contact (stick_model elastic)."""
        return K.n_state(self.n_dof) + (self.n_contacts if self.ip[K.IP_STICK] == 3 else 0)

    @property
    def out_names(self) -> tuple[str, ...]:
        """Output columns: kernel.OUT_NAMES, then the position and velocity of every DOF."""
        return K.OUT_NAMES + tuple(f"q_{d}" for d in self.dof_names) + tuple(f"v_{d}" for d in self.dof_names)

    @property
    def M(self) -> tuple:
        """The model arrays in the kernel's order (kernel.MODEL_ARRAYS), as a tuple for Python
        callers: ``kernel.evaluate(t, y, dy, *model.M, mi, mf, ext, *model.W())``."""
        none = np.zeros_like(self.minv)
        dofv = np.ascontiguousarray(np.stack([self.minv, self.ratio, self.wdr, self.wld,
                                              none if self.vlim is None else self.vlim,
                                              none if self.qlim is None else self.qlim]))
        ktab = self.pet if self.ip[K.IP_STIFF] == 1 else self.kco  # the stiffness model's table
        return (self.ip, self.rp, self.cs, self.ci, self.fp, ktab, self.tec, self.fpin, self.fgear,
                self.evph, dofv, self.sij, self.skc, self.gtab, self.ginfo, self.gsig)

    def W(self) -> tuple:
        """Fresh work arrays for the kernel (kernel.WORK_ARRAYS)."""
        return K.work_arrays(self.ip, self.cs, self.gtab, self.ginfo)

    def r(self, name: str) -> float:
        return float(self.rp[K.RP_NAMES.index(name)])

    # state-vector positions (the layout of kernel.py)
    def iy_phi(self, dof: int) -> int:
        return 1 + dof

    def iy_v(self, dof: int) -> int:
        return 1 + self.n_dof + dof

    def iy_extra(self, k: int) -> int:
        return 1 + 2 * self.n_dof + k

    @property
    def iy_w_pinion(self) -> int:
        return self.iy_v(int(self.odof[K.OD_TH_P, 0]))

    @property
    def iy_w_gear(self) -> int:
        return self.iy_v(int(self.odof[K.OD_TH_G, 0]))

    def dof(self, name: str) -> int:
        return self.structure.dof_names.index(name)


def build_model(p: dict[str, Any]) -> Model:
    if p.get("friction_sign_width", 0.0) > 0.0 and p["stick_slip"] and p["friction_model"] != "none":
        raise ParameterError(f"parameter 'friction_sign_width' = {p['friction_sign_width']!r} is invalid with "
                             f"stick_slip = true: expected 0 (a regularised friction direction never sticks)")
    if p["gear_type"] == "hypoid":
        from .hypoid import build_hypoid_model
        return build_hypoid_model(p)
    if int(p["body_dofs"]) not in (4, 6):
        raise ParameterError(f"parameter 'body_dofs' = {p['body_dofs']!r} is invalid: expected 4 or 6")
    geo = build_geometry(p)
    st = parallel_structure(p, geo)
    n = st.n
    nh = geo.n_halves
    N = int(p["n_slices"])
    P = int(math.floor(geo.eps_gamma)) + 1
    nc = nh * P * N
    cb, sb = math.cos(geo.beta_b), math.sin(geo.beta_b)
    dl = (geo.b / N) / cb

    # contacts (half, slot, slice): one mesh group per half
    cs = np.zeros((nc, K.N_CS))
    ci = np.zeros((nc, K.N_CI), dtype=np.int64)
    hand = int(p["hand"]) or 1
    c = 0
    for h in range(nh):
        hs = hand * (1 if h == 0 else -1)
        Z = axial_offsets(geo, N, hs)
        for j in range(P):
            for k in range(N):
                w = (k + 0.5) * geo.b / N
                cs[c, K.CS_WSHIFT] = w * math.tan(geo.beta_b)
                cs[c, K.CS_H] = hs
                cs[c, K.CS_STAG] = 0.0 if h == 0 else p["stagger"]
                cs[c, K.CS_B] = Z[k]
                cs[c, K.CS_NU] = 1.0
                cs[c, K.CS_WK] = dl
                cs[c, K.CS_FRAC] = 1.0
                ci[c] = (h, j, k, h)
                c += 1
    gtab = np.zeros((nh, K.NVEC, n))
    for h, grp in enumerate(st.groups):
        gtab[h] = parallel_group_vectors(grp["P"], grp["G"], grp["hand"], geo, n)
    ginfo = np.zeros((nh, K.N_GI), dtype=np.int64)
    for h in range(nh):
        ginfo[h] = (h, 1, 0, h, h * P * N, (h + 1) * P * N)  # contacts are stored half by half
    gsig = np.zeros((nh, 2))
    gsig[:, 1] = 1.0

    # kinematic event phases (entry s = 0 and exit s = g_alpha of every slice), per half
    wsh = cs[:N, K.CS_WSHIFT]
    phases = [(wsh / geo.p_bt) % 1.0, ((geo.g_alpha + wsh) / geo.p_bt) % 1.0]
    if p["te_model"] == "profile_random":
        # the error field is linear between grid lines u_local = i / te_grid: land on them too
        # (its slope, hence the damper force, jumps there)
        phases.append(np.arange(int(p["te_grid"])) / int(p["te_grid"]))
    ev = np.sort(np.concatenate(phases))
    evph = np.tile(ev, (nh, 1))
    stag = np.array([0.0, p["stagger"]][:nh])

    # stiffness
    smodel = STIFF_CODES[p["stiffness_model"]]
    iso = {}
    pet = np.zeros(2)
    pe_s0, pe_ds = 0.0, 1.0
    k_u = 0.0
    if smodel == 0:
        iso = iso_c_gamma_alpha(geo, p)
        k_n_half = iso["c_gamma_alpha"] * geo.b / cb ** 2
        k_u = k_n_half / geo.L_mean
    elif smodel == 1:
        from .potential_energy import slice_stiffness_table
        s_grid, table = slice_stiffness_table(geo, p)
        pet = np.ascontiguousarray(table, dtype=float)
        pe_s0, pe_ds = float(s_grid[0]), float(s_grid[1] - s_grid[0])

    ip = np.zeros(K.N_IP, dtype=np.int64)
    ip[K.IP_NHALF] = nh
    ip[K.IP_P] = P
    ip[K.IP_N] = N
    ip[K.IP_LAW] = law_code(p["friction_model"])
    ip[K.IP_STIFF] = smodel
    ip[K.IP_TE] = TE_CODES[p["te_model"]]
    # 1: constraint model, 2: pair_crossing (counts the pairs' sliding-speed zero crossings only),
    # 3: elastic (a bristle per contact: nc more states, kernel.evaluate)
    ip[K.IP_STICK] = STICK_CODES[p.get("stick_model", "constraint")] \
        if (p["stick_slip"] and p["mu_static"] > 0 and p["friction_model"] != "none") else 0
    ip[K.IP_DRIVE] = DRIVE_CODES[p["drive_mode"]]
    ip[K.IP_LOAD] = 1
    # frozen sliding direction with located reversals where mu jumps at v_s = 0 (constant, mixed,
    # ehl: mu_bd x the asperity load share at v_s = 0); xu is continuous through v_s = 0
    # (mu ~ |SR|^b3), so its reversals are only located when a stick onset is plausible
    # (kernel.evaluate, event functions); a regularised direction, friction_sign_width > 0, is
    # continuous through v_s = 0 for every law
    ip[K.IP_FREEZE] = 1 if (p["friction_model"] in ("constant", "mixed", "ehl")
                            and p["friction_sign_width"] == 0.0) else 0
    ip[K.IP_TEGRID] = int(p["te_grid"])
    ip[K.IP_NDOF] = n
    ip[K.IP_IREF] = st.iref
    ip[K.IP_MESH] = K.MESH_PARALLEL
    ip[K.IP_SLICE_EV] = {"land": 0, "correct": 1, "step": 2}[p["slice_events"]]
    # mu_update "step" (kernel.IP_MU_STEP): for the xu law; the laws whose mu does not depend on
    # the state (none, constant) are the same either way
    if p["mu_update"] == "step" and p["friction_model"] in ("mixed", "ehl"):
        raise ParameterError(f"parameter 'mu_update' = 'step' is invalid with friction_model = {p['friction_model']!r}: "
                             f"expected friction_model 'xu' (the stages move mu along the law's load and sliding-speed "
                             f"exponents, known for xu), or mu_update 'stage'")
    ip[K.IP_MU_STEP] = 1 if (p["mu_update"] == "step" and p["friction_model"] == "xu") else 0

    rp = np.zeros(K.N_RP)

    def setr(name, v):
        rp[K.RP_NAMES.index(name)] = v

    for name, v in (("r_b1", geo.r_b1), ("r_b2", geo.r_b2), ("p_bt", geo.p_bt), ("g_alpha", geo.g_alpha),
                    ("T1A", geo.T1A), ("T1T2", geo.T1T2), ("cb", cb), ("sb", sb), ("tau0", p["mesh_phase"]),
                    ("k_u", k_u), ("dl", dl), ("dte_r1", geo.r_b1), ("dte_r2", geo.r_b2),
                    ("B2", p["backlash"]), ("k_fourier", p["k_mesh_fourier"]), ("mu_s", p["mu_static"]),
                    ("kappa", p["stick_stabilization"]), ("T_drive", p["T_drive"]),
                    ("T_drive_start", p["T_drive_start"]), ("w_start", p["w_start"]), ("w_end", p["w_end"]),
                    ("t0", p["t_ramp_start"]), ("t1", p["t_ramp_end"]), ("kp", p["kp"]), ("ki", p["ki"]),
                    ("tau_max", p["tau_max"]), ("w_base", p["w_base"]), ("load_tau0", p["load_tau0"]),
                    ("load_c1", p["load_c1"]), ("load_c2", p["load_c2"]), ("load_ramp", p["load_ramp_time"]),
                    ("k_scale", p["k_scale"]), ("pe_s0", pe_s0), ("pe_ds", pe_ds), ("v_tol", 1e-6),
                    ("ts_drive", p["drive_sample_time"]), ("tf_drive", p["speed_filter_time"]),
                    ("stribeck_v", p["stribeck_speed"])):
        setr(name, v)

    fpin, fgear = random_fields(p, nh, P, N)
    model = _pack(p, geo, st, ip, rp, cs, ci, friction_params(p, geo), fourier_coeffs(p), pet, te_coeffs(p), fpin,
                  fgear, evph, stag, gtab, ginfo, gsig)
    model.iso = iso
    _mesh_damping(model)
    if ip[K.IP_STICK] == 3:
        model.cs[:, K.CS_KT] = bristle_stiffness(model)
    return model


def bristle_stiffness(model: "Model") -> float:
    """Tangential (bristle) stiffness of one contact, stick_model elastic:
    k_t = stick_stiffness_ratio x k_mesh_mean / n_mean, n_mean = nc g_alpha / (P p_bt) the mean
    number of contacts in mesh -- the contact's share of the mean normal mesh stiffness.  The ratio's
    default 1 is an estimate (docs/physics.md): the Hertzian contact's tangential stiffness is
    2 (1 - nu) / (2 - nu) = 0.82 of its normal one, and the tooth, loaded along its profile, is in
    shear rather than in bending, so the tangential compliance of the pair is of the order of the
    normal one."""
    nc = model.n_contacts
    n_mean = nc * model.r("g_alpha") / (int(model.ip[K.IP_P]) * model.r("p_bt"))
    return model.params["stick_stiffness_ratio"] * model.k_mean / n_mean


def _pack(p, geo, st: Structure, ip, rp, cs, ci, fp, kco, pet, tec, fpin, fgear, evph, stag, gtab, ginfo,
          gsig) -> Model:
    """Assemble the Model from the structure and the mesh data (shared by every topology)."""
    n = st.n
    sij = np.array([(i, j) for i, j, _, _ in st.kc], dtype=np.int64).reshape(-1, 2)
    skc = np.array([(k, c) for _, _, k, c in st.kc], dtype=float).reshape(-1, 2)
    # the kernel's packing (kernel.MODEL_ARRAYS): output roles in the tail of ip, staggers in rp
    ip = np.concatenate([ip[:K.N_IP], -np.ones(2 * K.N_OD, dtype=np.int64)])
    odof = ip[K.IP_ODOF:].reshape(K.N_OD, 2)  # a view: filled below
    rp = np.array(rp, dtype=float)
    rp[K.RP_STAG0:K.RP_STAG0 + len(stag)] = stag
    for row, role in ((K.OD_TH_P, "theta_pinion"), (K.OD_TH_G, "theta_gear"), (K.OD_X_P, "x_pinion"),
                      (K.OD_Y_P, "y_pinion"), (K.OD_Z_P, "z_pinion"), (K.OD_X_G, "x_gear"),
                      (K.OD_Y_G, "y_gear"), (K.OD_Z_G, "z_gear")):
        idx = st.roles.get(role, [])[:2]
        odof[row, :len(idx)] = idx
    grp = ci[:, K.CI_GROUP]
    for g in range(ginfo.shape[0]):  # the kernel walks the contacts group by group
        if not np.all(grp[ginfo[g, K.GI_C0]:ginfo[g, K.GI_C1]] == g) or \
                np.count_nonzero(grp == g) != ginfo[g, K.GI_C1] - ginfo[g, K.GI_C0]:
            raise RuntimeError(f"mesh group {g}: its contacts must be stored contiguously (ginfo c0, c1)")
    if np.any(st.mass <= 0):
        bad = st.dof_names[int(np.argmin(st.mass))]
        raise ParameterError(f"the inertia of DOF {bad!r} is {st.mass.min()!r}: every mass and inertia must be > 0")
    model = Model(params=dict(p), geo=geo, structure=st, ip=ip, rp=rp, cs=cs, ci=ci, fp=fp, kco=kco, pet=pet,
                  tec=tec, fpin=fpin, fgear=fgear, evph=evph, stag=stag, minv=1.0 / st.mass, ratio=st.ratio,
                  sij=sij, skc=skc, wdr=st.wdrive, wld=st.wload, gtab=gtab, ginfo=ginfo, gsig=gsig, odof=odof)
    model.J_pinion = float(sum(b.J for b in st.bodies if b.side == "pinion"))
    model.J_gear = float(sum(b.J for b in st.bodies if b.side == "gear"))
    return model


def _mesh_damping(model: Model) -> None:
    """k_mean, m_e and the mesh damping c = 2 xi sqrt(k_mean m_n) (module docstring)."""
    geo = model.geo
    model.k_mean = mean_mesh_stiffness(model)
    cb = model.r("cb")
    m_e = 1.0 / (model.r("dte_r1") ** 2 / model.J_pinion + model.r("dte_r2") ** 2 / model.J_gear)
    m_n = m_e / cb ** 2
    # damping_convention 'xi' reads damping_ratio as c/(m_n omega_n) = 2 zeta (half the damping)
    factor = 1.0 if model.params.get("damping_convention", "two_xi") == "xi" else 2.0
    c_mesh = factor * model.params["damping_ratio"] * math.sqrt(model.k_mean * m_n)
    model.rp[K.RP_NAMES.index("c_per_k")] = c_mesh / model.k_mean
    model.m_e, model.c_mesh = m_e, c_mesh
    del geo


def contact_positions(model: Model, theta1) -> tuple[np.ndarray, np.ndarray]:
    """Positions s and mesh phases tau of every contact (vectorised form of kernel.contact_s) at
    the reference pinion angle(s) theta1: arrays (len(theta1), contacts)."""
    th = np.atleast_1d(np.asarray(theta1, dtype=float))[:, None]
    P = int(model.ip[K.IP_P])
    tau = model.r("r_b1") * th / model.r("p_bt") + model.r("tau0") + model.cs[None, :, K.CS_STAG]
    u = tau + model.ci[None, :, K.CI_SLOT]
    s = (u - np.floor(u / P) * P) * model.r("p_bt") - model.cs[None, :, K.CS_WSHIFT]
    return s, tau


def active_stiffness(model: Model, theta1) -> np.ndarray:
    """Stiffness of every contact in mesh at pinion angle(s) theta1 (0 where not in mesh):
    shape (contacts,) for a scalar angle, (angles, contacts) for an array."""
    from .stiffness import fourier_k, table_k
    scalar = np.ndim(theta1) == 0
    s, tau = contact_positions(model, theta1)
    act = (s >= 0.0) & (s <= model.r("g_alpha"))
    ksc = model.params["k_scale"]
    wk = model.cs[None, :, K.CS_WK]
    code = model.ip[K.IP_STIFF]
    if code == 0:
        ks = np.where(act, model.r("k_u") * wk * ksc, 0.0)
    elif code == 1:
        kt = np.vectorize(lambda x: table_k(x, model.r("pe_s0"), model.r("pe_ds"), model.pet)[0])(s)
        ks = np.where(act, kt * wk * ksc, 0.0)
    else:
        kf = np.vectorize(lambda x: fourier_k(x, model.r("k_fourier"), model.kco)[0])(tau)
        sw = np.maximum((act * wk).sum(axis=1, keepdims=True), 1e-300)
        ks = np.where(act, kf * ksc * wk / sw, 0.0)
    return ks[0] if scalar else ks


def mean_mesh_stiffness(model: Model, n: int = 400) -> float:
    """Mean over one mesh cycle of the summed contact stiffness (normal direction)."""
    th = (np.arange(n) + 0.5) / n * model.r("p_bt") / model.r("r_b1")
    return float(active_stiffness(model, th).sum(axis=1).mean())


def contact_vectors(model: Model, theta1: float) -> np.ndarray:
    """Mesh vectors h_c (contacts x DOFs) at the reference angle theta1 (the kernel's group form)."""
    s, _ = contact_positions(model, theta1)
    s = s[0]
    g = model.ci[:, K.CI_GROUP]
    par = model.ip[K.IP_MESH] == K.MESH_PARALLEL
    a = s if par else np.zeros_like(s)
    b = model.cs[:, K.CS_B]
    H = model.gtab[model.ginfo[g, K.GI_OFF]]
    if not par:  # tabulated groups: interpolate at the group coordinate
        H = np.array([_group_vectors_at(model, gi, float(theta1)) for gi in g])
    return H[:, K.GV_H0] + a[:, None] * H[:, K.GV_H1] + b[:, None] * H[:, K.GV_H2]


def _group_vectors_at(model: Model, g: int, theta1: float) -> np.ndarray:
    off, nt, slot, half = (int(x) for x in model.ginfo[g, :4])
    if nt == 1:
        return model.gtab[off]
    P = int(model.ip[K.IP_P])
    u = model.r("r_b1") * theta1 / model.r("p_bt") + model.r("tau0") + model.stag[half] + slot
    sig = (u - math.floor(u / P) * P) * model.r("p_bt")
    x = min(max((sig - model.gsig[g, 0]) / model.gsig[g, 1], 0.0), nt - 1.0)
    i = min(int(x), nt - 2)
    fr = x - i
    return model.gtab[off + i] + fr * (model.gtab[off + i + 1] - model.gtab[off + i])


def mean_mesh_vector(model: Model) -> np.ndarray:
    """The normal deflection per unit of each DOF, averaged over the mesh groups (helix halves)
    and, for tabulated groups, over their table: the direction of the mesh's mean deflection."""
    rows = [model.gtab[int(off):int(off) + int(nt), K.GV_H0].mean(axis=0) for off, nt in model.ginfo[:, :2]]
    return np.mean(rows, axis=0)


def mesh_stiffness_matrix(model: Model, n_samples: int = 400) -> np.ndarray:
    """Mean over one mesh cycle of sum_c k_c h_c h_c^T (the linearised mesh)."""
    pbt, rb1 = model.r("p_bt"), model.r("r_b1")
    nd = model.n_dof
    if model.ip[K.IP_MESH] == K.MESH_PARALLEL:
        # every sample at once: h_c = H0 + s_c H1 + b_c H2 with the group rows of contact c
        th = (np.arange(n_samples) + 0.5) / n_samples * pbt / rb1
        k = active_stiffness(model, th)  # (samples, contacts), 0 out of mesh
        s, _ = contact_positions(model, th)
        H = model.gtab[model.ginfo[model.ci[:, K.CI_GROUP], K.GI_OFF]]  # (contacts, rows, DOFs)
        h = (H[None, :, K.GV_H0] + s[:, :, None] * H[None, :, K.GV_H1]
             + model.cs[None, :, K.CS_B, None] * H[None, :, K.GV_H2])
        # einsum's own loop, not a matrix product: a product this size runs on OpenBLAS's threads,
        # which then spin for a while on the other core and slowed the kernel run after it by 15 %
        h = h.reshape(-1, nd)
        return np.einsum("n,nj,nk->jk", k.reshape(-1), h, h) / n_samples
    Km = np.zeros((nd, nd))
    for i in range(n_samples):
        th = (i + 0.5) / n_samples * pbt / rb1
        k = active_stiffness(model, th)
        act = k > 0
        if not act.any():
            continue
        H = contact_vectors(model, th)[act]
        Km += (H * k[act, None]).T @ H
    return Km / n_samples


def linear_matrices(model: Model, k_total: float | None = None, damping: bool = False):
    """Mass and stiffness (and, with damping, damping) matrices of the linearised system about the
    mean mesh stiffness, in the model's DOF order (``model.dof_names``).  ``k_total`` rescales the
    mesh part to that total stiffness."""
    Mm = np.diag(model.structure.mass)
    Km_mesh = mesh_stiffness_matrix(model)
    if k_total is not None:
        Km_mesh *= k_total / model.k_mean
    Kmat = model.structure.K() + Km_mesh
    if not damping:
        return Mm, Kmat
    Cmat = model.structure.C() + model.r("c_per_k") * Km_mesh
    return Mm, Kmat, Cmat


def _rigid_count(model: Model) -> int:
    return 1


def natural_frequencies(model: Model) -> np.ndarray:
    """Undamped natural angular frequencies [rad/s] of the linearised system (rigid mode dropped)."""
    from scipy.linalg import eigh
    Mm, Kmat = linear_matrices(model)
    w2 = np.sort(eigh(Kmat, Mm, eigvals_only=True))
    return np.sqrt(np.clip(w2[_rigid_count(model):], 0.0, None))


def modes(model: Model) -> dict:
    """{"n_dof", "dof_names", "frequencies_hz"} of the linearised structure (rigid mode removed)."""
    f = natural_frequencies(model) / (2 * math.pi)
    return {"n_dof": model.n_dof, "dof_names": model.dof_names, "frequencies_hz": [float(x) for x in f]}


def fastest_rate(model: Model) -> float:
    """Largest decay rate |lambda| of an overdamped mode (real eigenvalue) of the damped linearised
    system M q'' + C q' + K q = 0 [1/s], 0 if every mode oscillates.  An underdamped mode has
    |lambda| = omega_n, which the undamped frequencies already bound; an overdamped one decays
    faster than any natural frequency (|lambda| ~ 2 zeta omega_n) and the explicit step must
    resolve it too."""
    from scipy.linalg import eig
    Mm, Kmat, Cmat = linear_matrices(model, damping=True)
    n = model.n_dof
    Minv = np.diag(1.0 / np.diag(Mm))
    A = np.zeros((2 * n, 2 * n))
    A[:n, n:] = np.eye(n)
    A[n:, :n] = -Minv @ Kmat
    A[n:, n:] = -Minv @ Cmat
    lam = eig(A, right=False)
    real = np.abs(lam.imag) <= 1e-9 * np.abs(lam)
    return float(np.max(np.abs(lam[real]), initial=0.0))


def nominal_step(model: Model) -> float:
    """Accuracy control: h = 2 pi / (omega_max steps_per_period), at most h_max, omega_max the
    highest undamped natural frequency -- or the largest |lambda| of the damped system when strong
    damping makes that larger (docs/physics.md, "Integrator")."""
    wmax = float(natural_frequencies(model).max())
    lam = fastest_rate(model)
    p = model.params
    return min(p["h_max"], 2 * math.pi / (max(wmax, lam) * p["steps_per_period"]))
