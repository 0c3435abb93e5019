"""Physical limits of a run: refusals known up front, and runaway detection while integrating.

Two kinds of checks (docs/robustness.md):

* **refusals** (:class:`~gearmesh_fmu.parameters.ParameterError`, naming the parameters) of
  combinations that no gear can be in, or that the explicit integrator cannot follow, found before
  integrating: a start or set-point speed that puts a tip beyond :data:`V_TIP_MAX`, a given mass or
  inertia far below that of the gear body, a transmission error, backlash or fourier stiffness
  variation no tooth can have, an xu fit that jumps at zero sliding, a nominal Hertzian contact
  pressure under the known torques beyond :data:`P_HERTZ_MAX`, an initial state beyond the runaway
  limits, a PI loop, constant-power torque limit, load law or stick stabilisation faster than the
  step;
* **runaway** (:class:`~gearmesh_fmu.simulation.RunawayError`): the compiled integrator
  (``kernel.runaway``, once per step) stops when the state leaves the region in which the model
  means anything -- a tip speed beyond :data:`V_TIP_MAX`, a mesh or bearing displacement beyond
  one module plus the backlash -- or when the work of a call exceeds :data:`WORK_PER_STEP` steps
  (+ :data:`WORK_PER_CONTACT` per contact) per nominal step beyond its kinematic events and output
  rows (chattering events that would not let time advance).

The limits are far beyond any operating point, so that no meaningful run ever meets them, and
close enough that a runaway stops after a bounded amount of work: the work per simulated second
grows with the speed (slice entries and exits are located), so bounding the speed bounds it.
"""
from __future__ import annotations

import math

import numpy as np

from . import kernel as K
from .friction import hertz_pressure, reduced_modulus
from .parameters import ParameterError

#: tip speed [m/s] beyond which a run is refused or stopped: the hoop stress rho v^2 of a spinning
#: steel rim reaches 7.9 GPa at 1000 m/s, several times the strength of any gear material (the
#: fastest turbo gears run below 200 m/s)
V_TIP_MAX = 1000.0
#: nominal maximum Hertzian pressure [Pa] at the pitch point under the known torques beyond which
#: a parameter set is refused: twice the pressure at which the hardest gear steels yield
#: (about 5 GPa) and nearly seven times the contact-stress limit of case-hardened steel (1.5 GPa)
P_HERTZ_MAX = 10e9
#: displacement limit in modules (plus the backlash): a mesh deflection or bearing displacement of
#: one module means the teeth have passed through each other or the gear has left the mesh
DISPLACEMENT_MODULES = 1.0
#: work limit of one integrator call: steps (and event-location iterations, RK4 steps too) per
#: nominal step beyond the kinematic events and the output rows (a plain run takes about one),
#: plus this many per contact (state events: flank changes, friction reversals, stick onsets and
#: releases)
WORK_PER_STEP = 10.0
WORK_PER_CONTACT = 2.0
#: a given mass or inertia below this fraction of the solid disc's is refused
MIN_BODY_FRACTION = 1e-3
#: the fourier stiffness k(tau) / k_m must stay above this over the mesh cycle
FOURIER_K_MIN = 0.05
#: the xu law must be below XU_MU_SMALL mu_cap at |SR| = XU_SR_SMALL (continuity at zero sliding)
XU_SR_SMALL = 1e-6
XU_MU_SMALL = 0.01
#: ... and its slope d mu / d|SR| near zero sliding (secant at |SR| = XU_SR_SLOPE) at most
#: XU_SLOPE_MAX: the slope acts as a viscous damper F_n (d mu / d|SR|) / V_e on the sliding, which
#: at low speeds (V_e at ve_floor) outruns the step control (Xu's published fit: 0.45 over the range checked; a fit
#: 500 times steeper saturates at mu_cap within |SR| ~ 1e-4, i.e. is Coulomb friction)
XU_SR_SLOPE = 1e-4
XU_SLOPE_MAX = 10.0
#: transmission-error amplitudes (sum of the harmonics) above this many modules are refused: three
#: times the profile and pitch deviations of the coarsest ISO 1328 accuracy grade
TE_MODULES = 0.05
#: RK4 is stable for real eigenvalues down to -2.78/h: the stick drift stabilisation rate times
#: the nominal step must stay below this
KAPPA_STEP_MAX = 2.0


def _hypoid(model) -> bool:
    return int(model.ip[K.IP_MESH]) == K.MESH_HYPOID


def module(model) -> float:
    """Normal module [m]: m_n of a parallel-axis pair; of a hypoid, the mean normal module
    2 r1m cos(psi1) / z1 at the mean point."""
    g = model.geo
    if _hypoid(model):
        return 2.0 * g.r1m * math.cos(g.psi1) / g.z1
    return g.m_n


def face(model) -> float:
    """Face width [m] (herringbone: of one half)."""
    g = model.geo
    return g.face_width if _hypoid(model) else g.b


def displacement_limit(model) -> float:
    """|displacement| limit [m] of the bearings and the mesh (normal direction)."""
    return DISPLACEMENT_MODULES * module(model) + model.params["backlash"]


def _tip_radius(model, side: str) -> float:
    """Tip radius of the gear a body of this side carries (input/output shafts: their gear's); of a
    hypoid, the outer pitch radius (at the heel, half a face width beyond the mean point along the
    cone) plus one module."""
    g = model.geo
    pinion = side in ("pinion", "input")
    if _hypoid(model):
        r, A = (g.r1m, g.A1m) if pinion else (g.r2m, g.A2m)
        return r * (A + 0.5 * g.face_width) / A + module(model)
    return g.r_a1 if pinion else g.r_a2


def set_runaway_limits(model) -> None:
    """Write the runaway limits into the model (0 = no limit, the default of build_model): per DOF
    (rows of the kernel's dofv) the speed limit of every spin (tip speed V_TIP_MAX) and the
    displacement limit of every translation (one module plus the backlash) and tilt (that
    displacement at the edge of the face), the mesh-deflection limit and the work limit (rp)."""
    d = displacement_limit(model)
    n = model.n_dof
    vlim = np.zeros(n)
    qlim = np.zeros(n)
    for b in model.structure.bodies:
        for kind, j in b.index.items():
            if kind == "theta":
                vlim[j] = V_TIP_MAX / _tip_radius(model, b.side)
            elif kind in ("thx", "thy"):
                qlim[j] = d / (0.5 * face(model))
            else:
                qlim[j] = d
    model.vlim, model.qlim = vlim, qlim
    model.rp[K.RP_D_LIM] = d
    model.rp[K.RP_WORK_LIM] = WORK_PER_STEP + WORK_PER_CONTACT * model.n_contacts


def _tip_speed_check(model, name: str, w: float, what: str) -> None:
    r_a = _tip_radius(model, "pinion")
    v = abs(w) * r_a
    if v > V_TIP_MAX:
        raise ParameterError(
            f"parameter {name!r} = {w!r} is invalid: {what} puts the pinion tip (r_a = {r_a:.4g} m) "
            f"at {v:.4g} m/s, beyond {V_TIP_MAX:g} m/s (no gear survives that speed)")


def check_model(model) -> None:
    """Refusals that follow from the model parameters alone (the run's speeds and bodies)."""
    from .topology import _disc  # the derived bodies (solid discs) of build_model
    p, g = model.params, model.geo
    _tip_speed_check(model, "w_pinion_start", p["w_pinion_start"], "the initial speed")
    if p["drive_mode"] == "speed_pi":
        for name in ("w_start", "w_end"):
            _tip_speed_check(model, name, p[name], "the speed set-point")
    check_xu_continuity(model)
    if p["stiffness_model"] == "fourier":
        tau = np.linspace(0.0, 1.0, 4001)
        k = 1.0 + sum(p[f"k_eps{i}"] * np.cos(2 * math.pi * i * tau + p[f"k_phi{i}"]) for i in (1, 2, 3))
        if not k.min() >= FOURIER_K_MIN:
            raise ParameterError(
                f"parameters k_eps1 = {p['k_eps1']!r}, k_eps2 = {p['k_eps2']!r}, k_eps3 = {p['k_eps3']!r} "
                f"(phases k_phi1..3 = {p['k_phi1']!r}, {p['k_phi2']!r}, {p['k_phi3']!r}) are invalid: the "
                f"fourier mesh stiffness falls to {k.min():.3g} k_m over a mesh cycle (allowed >= "
                f"{FOURIER_K_MIN:g} k_m; below 0 it would pull the teeth together)")
    te = p["te_amplitude"] * (4.0 if p["te_model"] == "profile_random" else 1.0)  # RMS -> peak
    mn = module(model)
    mname = f"the mean normal module {mn:.4g} m" if _hypoid(model) else f"m_n = {mn!r}"
    if p["te_model"] != "none" and te + p["te_e2"] + p["te_e3"] > TE_MODULES * mn:
        raise ParameterError(
            f"parameters te_amplitude = {p['te_amplitude']!r}, te_e2 = {p['te_e2']!r}, te_e3 = "
            f"{p['te_e3']!r} are invalid with {mname}: a transmission error of "
            f"{te + p['te_e2'] + p['te_e3']:.4g} m (profile_random: 4 x RMS) exceeds {TE_MODULES:g} m_n")
    s_n = 0.5 * math.pi * mn
    if p["backlash"] >= s_n:
        raise ParameterError(
            f"parameter 'backlash' = {p['backlash']!r} is invalid with {mname}: it must be "
            f"below the tooth thickness pi m_n / 2 = {s_n:.4g} m (no tooth would be left)")
    if _hypoid(model):  # the bodies of hypoid._inertias: discs at the mean pitch radii
        width, radii = g.face_width, (("pinion", g.r1m), ("gear", g.r2m))
    else:
        width = g.n_halves * g.b + (p["herringbone_gap"] if g.n_halves == 2 else 0.0)
        radii = (("pinion", g.r1), ("gear", g.r2))
    for name, r in radii:
        m, J, _ = _disc(p["density"], r, p["bore_ratio"] * r, width)
        for key, ref, unit in ((f"m_{name}", m, "kg"), (f"J_{name}", J, "kg.m2")):
            v = p[key]
            if 0.0 < v < MIN_BODY_FRACTION * ref:
                raise ParameterError(
                    f"parameter {key!r} = {v!r} is invalid: below {MIN_BODY_FRACTION:g} of the solid "
                    f"{name} disc's {ref:.4g} {unit} (no {name} of this size is that light); "
                    f"0 derives it from the geometry")


def _weighted_inertia(model, w) -> float:
    """Inertia seen by a torque with DOF weights w (the drive or the load): 1 / (w . M^-1 w)."""
    inv = float(np.sum(w * w * model.minv))
    return 1.0 / inv if inv > 0.0 else math.inf


def pi_loop_rate(model) -> float:
    """Largest |eigenvalue| [1/s] of the speed-PI loop on the drive's inertia alone,
    J s^2 + kp s + ki = 0 (the rest of the train, coupled through shafts and mesh, only slows it)."""
    p = model.params
    J, kp, ki = _weighted_inertia(model, model.wdr), p["kp"], p["ki"]
    disc = kp * kp - 4.0 * J * ki
    if disc >= 0.0:
        return (kp + math.sqrt(disc)) / (2.0 * J)
    return math.sqrt(ki / J)


def reference_speed(model) -> float:
    """Largest pinion speed [rad/s] the parameters name (the start speed, the PI set-points)."""
    p = model.params
    w = abs(p["w_pinion_start"])
    if p["drive_mode"] == "speed_pi":
        w = max(w, abs(p["w_start"]), abs(p["w_end"]))
    return w


def load_rate(model, w_load: float) -> float:
    """Decay rate [1/s] of the load law's own damping d tau_load / dw = c1 + 2 c2 |w| at the load
    speed w_load, acting on the load's inertia."""
    p = model.params
    return abs(p["load_c1"] + 2.0 * p["load_c2"] * abs(w_load)) / _weighted_inertia(model, model.wld)


def load_step_constant(model) -> float:
    """The kernel's per-step bound of the load law (rp load_hk): h <= load_hk / |c1 + 2 c2 |w||, the
    step that resolves the law's damping on the load inertia as the nominal step resolves a mode
    (2 pi / (rate steps_per_period)); 0 (off) without a load law."""
    J = _weighted_inertia(model, model.wld)
    if not math.isfinite(J) or (model.params["load_c1"] == 0.0 and model.params["load_c2"] == 0.0):
        return 0.0
    return 2.0 * math.pi * J / model.params["steps_per_period"]


def check_step(model, h: float) -> None:
    """Refusals that follow from the nominal step h of the explicit integrator (model.nominal_step
    resolves the modes of the damped linearised structure): rates of the drive and load laws known
    up front that are faster than the fastest rate that step resolves, 2 pi / (h steps_per_period).
    (The load law's damping grows with the speed: beyond the speeds named by the parameters the
    kernel shortens the step instead, kernel.advance.)"""
    p = model.params
    w_step = 2.0 * math.pi / (h * p["steps_per_period"])
    if p["drive_mode"] == "speed_pi":
        lam = pi_loop_rate(model)
        J = _weighted_inertia(model, model.wdr)
        if lam > w_step:
            raise ParameterError(
                f"parameters kp = {p['kp']!r}, ki = {p['ki']!r} are invalid for this model: the speed-PI "
                f"loop on the drive inertia ({J:.4g} kg.m2) has a rate of {lam:.4g} 1/s, faster "
                f"than the fastest mode the step control resolves ({w_step:.4g} 1/s); lower kp and ki")
        if p["w_base"] > 0.0:  # constant power above w_base: dtau/dw = -tau_max / w_base there
            rate = p["tau_max"] / (p["w_base"] * J)
            if rate > w_step:
                raise ParameterError(
                    f"parameters tau_max = {p['tau_max']!r}, w_base = {p['w_base']!r} are invalid for this "
                    f"model: above w_base the torque limit falls as tau_max w_base / |w|, a damper of rate "
                    f"{rate:.4g} 1/s on the drive inertia at w_base, faster than the step control resolves "
                    f"({w_step:.4g} 1/s); raise w_base or lower tau_max")
    if model.ip[K.IP_LOAD] != 0:
        w_l = reference_speed(model) * abs(float(model.wld @ model.ratio))
        rate = max(load_rate(model, 0.0), load_rate(model, w_l))
        if rate > w_step:
            raise ParameterError(
                f"parameters load_c1 = {p['load_c1']!r}, load_c2 = {p['load_c2']!r} are invalid for this "
                f"model: the load law's damping c1 + 2 c2 |w| (at load speeds up to {w_l:.4g} rad/s, from "
                f"w_pinion_start{' and the PI set-points' if p['drive_mode'] == 'speed_pi' else ''}) acts on "
                f"the load inertia ({_weighted_inertia(model, model.wld):.4g} kg.m2) at a rate of "
                f"{rate:.4g} 1/s, faster than the fastest mode the step control resolves ({w_step:.4g} 1/s): "
                f"such a load holds the gear at its speed; lower |load_c1| and |load_c2|")
    if model.ip[K.IP_STICK] == 3:
        rate = bristle_rate(model)
        if rate * h > BRISTLE_STEP_MAX:
            raise ParameterError(
                f"parameter 'stick_stiffness_ratio' = {p['stick_stiffness_ratio']!r} is invalid with the "
                f"nominal step {h:.3g} s: a stuck contact's bristle (k_t = {model.cs[0, K.CS_KT]:.4g} N/m on its "
                f"tangential effective mass, with its damper) has a rate of {rate:.4g} 1/s, and rate x step must stay below "
                f"{BRISTLE_STEP_MAX:g} for the explicit integrator; lower it to {_bristle_ratio_max(model, h):.4g} "
                f"or less, or lower h_max")
    if model.ip[K.IP_STICK] in (1, 2) and p["stick_stabilization"] * h > KAPPA_STEP_MAX:
        raise ParameterError(
            f"parameter 'stick_stabilization' = {p['stick_stabilization']!r} is invalid with the "
            f"nominal step {h:.3g} s (from steps_per_period = {p['steps_per_period']!r}, h_max = "
            f"{p['h_max']!r}): the drift stabilisation rate times the step must stay below "
            f"{KAPPA_STEP_MAX:g} for the explicit integrator; lower it to {KAPPA_STEP_MAX / h:.4g} 1/s "
            f"or less, or lower h_max")


#: largest |eigenvalue| x step of a stuck contact's bristle mode (RK4 is stable to 2.8 on the
#: imaginary axis and 2.78 on the real one)
BRISTLE_STEP_MAX = 2.0


def bristle_rate(model) -> float:
    """Fastest rate of a stuck contact's bristle (stick_model elastic): the spring k_t on the
    tangential effective mass 1/A (A = g . M^-1 g of the contact's friction vector, largest at the
    ends of the path and of the face) rings at sqrt(k_t A); its damper c_per_k k_t relaxes at
    c_per_k k_t A (the larger of the two)."""
    kt = float(model.cs[0, K.CS_KT])
    A = _bristle_inverse_mass(model)
    return max(math.sqrt(kt * A), model.r("c_per_k") * kt * A)


def _bristle_ratio_max(model, h: float) -> float:
    """The largest stick_stiffness_ratio whose bristle_rate x h stays at BRISTLE_STEP_MAX."""
    kt1 = float(model.cs[0, K.CS_KT]) / model.params["stick_stiffness_ratio"]
    A = _bristle_inverse_mass(model)
    w = BRISTLE_STEP_MAX / h
    return min(w * w / (kt1 * A), w / (model.r("c_per_k") * kt1 * A))


def _bristle_inverse_mass(model) -> float:
    A = 0.0
    for c in range(model.n_contacts):
        g = int(model.ci[c, K.CI_GROUP])
        G = model.gtab[int(model.ginfo[g, K.GI_OFF])]
        b = model.cs[c, K.CS_B]
        for a in (0.0, model.r("g_alpha")):
            v = model.cs[c, K.CS_NU] * (G[K.GV_G0] + a * G[K.GV_G1] + b * (G[K.GV_G2] + b * G[K.GV_G3]))
            A = max(A, float(np.sum(v * v * model.minv)))
    return A


def check_xu_continuity(model) -> None:
    """The xu law is integrated as continuous through v_s = 0 (mu ~ |SR|^b3; its reversals are not
    located unless a stick onset is plausible).  A fit that is still at a sizeable mu at
    |SR| = XU_SR_SMALL somewhere in the operating range (Ph 0.1-4 GPa at the pitch point, V_e from
    ve_floor to 50 m/s) jumps at zero sliding like Coulomb friction, and one steeper than
    XU_SLOPE_MAX near zero sliding is a damper faster than the step: both refused."""
    from .friction import FP_E_RED, xu_mu_guarded
    p, g = model.params, model.geo
    if p["friction_model"] != "xu":
        return
    R = _pitch_radius_of_curvature(model)
    E_red = model.fp[FP_E_RED]
    worst = slope = 0.0
    for ph in (0.1, 0.5, 1.0, 2.0, 4.0):
        w = (ph * 1e9) ** 2 * 2.0 * math.pi * R / E_red  # line load giving Ph
        for ve in (p["ve_floor"], 0.5, 5.0, 50.0):
            worst = max(worst, xu_mu_guarded(w, R, XU_SR_SMALL * ve, ve, model.fp))
            slope = max(slope, xu_mu_guarded(w, R, XU_SR_SLOPE * ve, ve, model.fp) / XU_SR_SLOPE)
    if not worst <= XU_MU_SMALL * p["mu_cap"]:
        coeffs = ", ".join(f"xu_b{i} = {p[f'xu_b{i}']!r}" for i in range(1, 10))
        raise ParameterError(
            f"parameters {coeffs} (with mu_cap = {p['mu_cap']!r}, ve_floor = {p['ve_floor']!r}) are "
            f"invalid: the xu law reaches mu = {worst:.3g} already at |SR| = {XU_SR_SMALL:g}, a jump at "
            f"zero sliding that its continuous treatment cannot integrate; use friction_model = "
            f"'constant' for Coulomb friction, or a fit with mu -> 0 at zero sliding (b3 > 0)")
    if not slope <= XU_SLOPE_MAX:
        coeffs = ", ".join(f"xu_b{i} = {p[f'xu_b{i}']!r}" for i in range(1, 10))
        raise ParameterError(
            f"parameters {coeffs} (with mu_cap = {p['mu_cap']!r}, ve_floor = {p['ve_floor']!r}) are "
            f"invalid: the xu law rises with a slope d mu / d|SR| = {slope:.3g} near zero sliding (at "
            f"|SR| = {XU_SR_SLOPE:g}; allowed <= {XU_SLOPE_MAX:g}; the published fit: 0.45): a viscous "
            f"damper on the sliding that the explicit step cannot follow at low speeds; use "
            f"friction_model = 'constant' for Coulomb friction, or a flatter fit (e.g. lower xu_b1)")


def _pitch_radius_of_curvature(model) -> float:
    """Relative (profile) radius of curvature [m] at the pitch point (hypoid: Rx at the mean point)."""
    g = model.geo
    if _hypoid(model):
        return g.Rx
    cb = math.cos(g.beta_b)
    rho1 = g.r_b1 * math.tan(g.alpha_wt) / cb  # normal radii of curvature at the pitch point
    rho2 = g.r_b2 * math.tan(g.alpha_wt) / cb
    return rho1 * rho2 / (rho1 + rho2)


def nominal_hertz_pressure(model, torque: float, on_gear: bool = False) -> float:
    """Maximum Hertzian pressure [Pa] at the pitch point when ``torque`` [N.m] (on the pinion, or
    on the gear) is carried by the mean contact-line length of every helix; of a hypoid, by
    contact_ratio point contacts at the mean point, p0 = (6 F E*^2 / (pi^3 Rx Ry))^(1/3), E* = E'/2."""
    g, p = model.geo, model.params
    E_red = reduced_modulus(p["E_pinion"], p["nu_pinion"], p["E_gear"], p["nu_gear"])
    if _hypoid(model):
        F = abs(torque) / (g.r_b2 if on_gear else g.r_b1) / max(g.eps_alpha, 1.0)
        return (6.0 * F * (0.5 * E_red) ** 2 / (math.pi ** 3 * g.Rx * g.Ry)) ** (1.0 / 3.0)
    cb = math.cos(g.beta_b)
    F_n = abs(torque) / ((g.r_b2 if on_gear else g.r_b1) * cb)
    L = g.n_halves * g.L_mean
    return hertz_pressure(F_n / L, E_red, _pitch_radius_of_curvature(model))


def check_torque(model, torque: float, on_gear: bool, names: str) -> None:
    """Refuse a known torque whose nominal contact pressure is beyond any gear material."""
    ph = nominal_hertz_pressure(model, torque, on_gear)
    if ph > P_HERTZ_MAX:
        g = model.geo
        raise ParameterError(
            f"{names} = {torque:.6g} N.m is invalid for this gear pair (module {module(model):.4g} m, "
            f"face_width = {face(model):g} m, z_pinion = {g.z1}, z_gear = {g.z2}): its nominal contact pressure "
            f"at the pitch point is {ph / 1e9:.3g} GPa, beyond {P_HERTZ_MAX / 1e9:g} GPa (no gear material "
            f"carries that)")


def check_law_torques(model) -> None:
    """Refusals for the torques the library's drive and load laws are known to apply (the speed-PI
    drive's torque follows from the run; tau_max is only its limit)."""
    p = model.params
    mode = p["drive_mode"]
    if mode == "torque":
        check_torque(model, p["T_drive"], False, "parameter 'T_drive'")
    elif mode == "torque_ramp":
        for name in ("T_drive_start", "T_drive"):
            check_torque(model, p[name], False, f"parameter {name!r}")
    check_torque(model, p["load_tau0"], True, "parameter 'load_tau0'")


def state_beyond_limits(sim) -> str | None:
    """Which quantity of the simulator's state is beyond the runaway limits (kernel.runaway's
    checks, in words), or None."""
    m = sim.model
    y = sim.y
    n = m.n_dof
    names = m.dof_names
    for j in range(n):
        lim = 0.0 if m.vlim is None else m.vlim[j]
        w = float(y[m.iy_v(j)])
        if 0.0 < lim < abs(w):
            body = next(b for b in m.structure.bodies if j in b.index.values())
            return (f"the speed of {names[j]} {w:.6g} rad/s puts its tip (r_a = "
                    f"{_tip_radius(m, body.side):.4g} m) at {abs(w) * _tip_radius(m, body.side):.6g} m/s, "
                    f"beyond {V_TIP_MAX:g} m/s")
    d = float(m.rp[K.RP_D_LIM])
    for j in range(n):
        lim = 0.0 if m.qlim is None else m.qlim[j]
        v = float(y[m.iy_phi(j)])
        if 0.0 < lim < abs(v):
            body = next(b for b in m.structure.bodies if j in b.index.values())
            kind = names[j].split("_", 1)[0]
            side = body.side
            knames = {"x": f"k_x_{side}", "y": f"k_y_{side}", "z": f"k_z_{side}", "thx": f"k_tilt_{side}",
                      "thy": f"k_tilt_{side}"}
            k = knames.get(kind)
            what = f"{k} = {m.params[k]!r}" if k in m.params else "its bearing stiffness"
            unit = "rad" if kind in ("thx", "thy") else "m"
            return (f"the displacement {names[j]} = {v:.6g} {unit} exceeds {lim:.4g} {unit} (one module plus "
                    f"the backlash{', at the edge of the face' if unit == 'rad' else ''}; {what}): the gear "
                    f"would have left the mesh")
    if d > 0.0:
        _, cw, _ = sim._evaluate()
        act = sim.mi[:, K.MI_ACTIVE] != 0
        dl = np.where(act, np.abs(cw[:, K.CW_DEL]), 0.0)
        if dl.size and dl.max() > d:
            return (f"the mesh's normal deflection {float(cw[int(np.argmax(dl)), K.CW_DEL]):.6g} m exceeds "
                    f"{d:.4g} m (one module plus the backlash; mean mesh stiffness {m.k_mean:.4g} N/m from "
                    f"stiffness_model = {m.params['stiffness_model']!r} and k_scale = "
                    f"{m.params['k_scale']!r}): the teeth would have passed through each other")
    return None


def describe_runaway(sim, steps: float, kin: float, rows: float, elapsed: float) -> str:
    """The message of a runaway stop (status 3 of kernel.advance) at the simulator's state."""
    what = state_beyond_limits(sim)
    if what is None:
        lim = sim.model.r("work_lim")
        what = (f"the integration stalled: {steps:.0f} steps and event-location iterations ({kin:.0f} "
                f"slice entries/exits, {rows:.0f} "
                f"output rows) for {elapsed:.6g} s, more than {lim:g} per nominal step of {sim.h:.3g} s "
                f"(and a burst of {lim * K.WORK_BURST:g}) beyond the slice events and rows (chattering contact events)")
    return f"runaway at t = {sim.t:.9g} s: {what}"


def check_initial_state(sim, names: tuple[str, str]) -> None:
    """Refuse initial torques (``names``: how the drive and load torque were given) whose static
    contact pressure is beyond any material, and an initial state beyond the runaway limits (e.g. a
    static deflection beyond one module)."""
    _, _, aux = sim._evaluate()
    td, tl = float(aux[K.AX_TD]), float(aux[K.AX_TL])
    check_torque(sim.model, td, False, names[0])
    check_torque(sim.model, tl, True, names[1])
    what = state_beyond_limits(sim)
    if what is not None:
        raise ParameterError(
            f"{names[0]} = {td:.6g} N.m with {names[1]} = {tl:.6g} N.m is invalid for this gear pair: "
            f"at the start {what}")
