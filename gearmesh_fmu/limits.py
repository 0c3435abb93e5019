"""Physical limits of a run: refusals known up front, and runaway detection while integrating.

Two kinds of checks (docs/robustness.md):

* **refusals** (:class:`~gearmesh_fmu.parameters.ParameterError`, naming the parameters) of
  combinations that no gear can be in, or that the explicit integrator cannot follow, found before
  integrating: a start or set-point speed that puts a tip beyond :data:`V_TIP_MAX`, a given mass or
  inertia far below that of the gear body, a transmission error, backlash or fourier stiffness
  variation no tooth can have, an xu fit that jumps at zero sliding, a nominal Hertzian contact
  pressure under the known torques beyond :data:`P_HERTZ_MAX`, an initial state beyond the runaway
  limits, a PI loop or stick stabilisation faster than the step, output arrays beyond memory;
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
#: work limit of one integrator call: steps per nominal step beyond the kinematic events and the
#: output rows (a plain run takes about one), plus this many per contact (state events: flank
#: changes, friction reversals, stick onsets and releases)
WORK_PER_STEP = 10.0
WORK_PER_CONTACT = 2.0
#: a given mass or inertia below this fraction of the solid disc's is refused
MIN_BODY_FRACTION = 1e-3
#: the fourier stiffness k(tau) / k_m must stay above this over the mesh cycle
FOURIER_K_MIN = 0.05
#: the xu law must be below XU_MU_SMALL mu_cap at |SR| = XU_SR_SMALL (continuity at zero sliding)
XU_SR_SMALL = 1e-6
XU_MU_SMALL = 0.01
#: largest number of output values (float64) a library run may allocate
MAX_OUTPUT_VALUES = 2.5e8
#: transmission-error amplitudes (sum of the harmonics) above this many modules are refused: three
#: times the profile and pitch deviations of the coarsest ISO 1328 accuracy grade
TE_MODULES = 0.05
#: RK4 is stable for real eigenvalues down to -2.78/h: the stick drift stabilisation rate times
#: the nominal step must stay below this
KAPPA_STEP_MAX = 2.0


def displacement_limit(model) -> float:
    """|displacement| limit [m] of the bearings and the mesh (normal direction)."""
    return DISPLACEMENT_MODULES * model.geo.m_n + model.params["backlash"]


def set_runaway_limits(model, h_nom: float) -> None:
    """Write the runaway limits into ``model.rp`` (0 = no limit, the default of build_model)."""
    g = model.geo
    d = displacement_limit(model)

    def setr(name, v):
        model.rp[K.RP_NAMES.index(name)] = v

    setr("w1_lim", V_TIP_MAX / g.r_a1)
    setr("w2_lim", V_TIP_MAX / g.r_a2)
    setr("d_lim", d)
    setr("work_lim", WORK_PER_STEP + WORK_PER_CONTACT * model.n_contacts)


def _tip_speed_check(model, name: str, w: float, what: str) -> None:
    g = model.geo
    v = abs(w) * g.r_a1
    if v > V_TIP_MAX:
        raise ParameterError(
            f"parameter {name!r} = {w!r} is invalid: {what} puts the pinion tip (r_a1 = {g.r_a1:.4g} m) "
            f"at {v:.4g} m/s, beyond {V_TIP_MAX:g} m/s (no gear survives that speed)")


def check_model(model) -> None:
    """Refusals that follow from the model parameters alone (the run's speeds and bodies)."""
    from .model import _disc  # the derived bodies (solid discs) of build_model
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
    if p["te_model"] != "none" and te + p["te_e2"] + p["te_e3"] > TE_MODULES * g.m_n:
        raise ParameterError(
            f"parameters te_amplitude = {p['te_amplitude']!r}, te_e2 = {p['te_e2']!r}, te_e3 = "
            f"{p['te_e3']!r} are invalid with m_n = {g.m_n!r}: a transmission error of "
            f"{te + p['te_e2'] + p['te_e3']:.4g} m (profile_random: 4 x RMS) exceeds {TE_MODULES:g} m_n")
    s_n = 0.5 * math.pi * g.m_n
    if p["backlash"] >= s_n:
        raise ParameterError(
            f"parameter 'backlash' = {p['backlash']!r} is invalid with m_n = {g.m_n!r}: it must be "
            f"below the tooth thickness pi m_n / 2 = {s_n:.4g} m (no tooth would be left)")
    for name, r in (("pinion", g.r1), ("gear", g.r2)):
        m, J = _disc(p, g, r, g.n_halves)
        for key, ref, unit in ((f"m_{name}", m, "kg"), (f"J_{name}", J, "kg.m2")):
            v = p[key]
            if 0.0 < v < MIN_BODY_FRACTION * ref:
                raise ParameterError(
                    f"parameter {key!r} = {v!r} is invalid: below {MIN_BODY_FRACTION:g} of the solid "
                    f"{name} disc's {ref:.4g} {unit} (no {name} of this size is that light); "
                    f"0 derives it from the geometry")


def check_rows(intervals: float, n_contacts: int, t_end: float, dt: float) -> None:
    """Refuse a run whose output rows would not fit in memory (MAX_OUTPUT_VALUES floats)."""
    values = (intervals + 1.0) * (K.N_OUT + n_contacts * K.N_COUT)
    if not values <= MAX_OUTPUT_VALUES:
        raise ParameterError(
            f"parameters t_end = {t_end!r} and dt_output = {dt!r} are invalid: {intervals + 1:.4g} output "
            f"rows{' with contact rows' if n_contacts else ''} would need {values * 8 / 1e9:.3g} GB "
            f"(at most {MAX_OUTPUT_VALUES * 8 / 1e9:g} GB); raise dt_output or shorten t_end")


def pi_loop_rate(model) -> float:
    """Largest |eigenvalue| [1/s] of the speed-PI loop on the pinion alone, J1 s^2 + kp s + ki = 0
    (the gear's inertia, coupled through the mesh, only slows it)."""
    p = model.params
    J1, kp, ki = model.r("J1"), p["kp"], p["ki"]
    disc = kp * kp - 4.0 * J1 * ki
    if disc >= 0.0:
        return (kp + math.sqrt(disc)) / (2.0 * J1)
    return math.sqrt(ki / J1)


def check_step(model, h: float) -> None:
    """Refusals that follow from the nominal step h of the explicit integrator, whose control
    (model.nominal_step) resolves the mechanical modes only."""
    p = model.params
    if p["drive_mode"] == "speed_pi":
        lam = pi_loop_rate(model)
        if lam * h > 2.0 * math.pi / p["steps_per_period"]:
            raise ParameterError(
                f"parameters kp = {p['kp']!r}, ki = {p['ki']!r} are invalid for this model: the speed-PI "
                f"loop on the pinion (J1 = {model.r('J1'):.4g} kg.m2) has a rate of {lam:.4g} 1/s, faster "
                f"than the fastest mechanical mode the step control resolves "
                f"({2.0 * math.pi / (h * p['steps_per_period']):.4g} rad/s); lower kp and ki")
        if p["w_base"] > 0.0:  # constant power above w_base: dtau/dw = -tau_max / w_base there
            rate = p["tau_max"] / (p["w_base"] * model.r("J1"))
            if rate * h > 2.0 * math.pi / p["steps_per_period"]:
                raise ParameterError(
                    f"parameters tau_max = {p['tau_max']!r}, w_base = {p['w_base']!r} are invalid for this "
                    f"model: above w_base the torque limit falls as tau_max w_base / |w|, a damper of rate "
                    f"{rate:.4g} 1/s on the pinion at w_base, faster than the step control resolves "
                    f"({2.0 * math.pi / (h * p['steps_per_period']):.4g} 1/s); raise w_base or lower tau_max")
    if model.ip[K.IP_STICK] and p["stick_stabilization"] * h > KAPPA_STEP_MAX:
        raise ParameterError(
            f"parameter 'stick_stabilization' = {p['stick_stabilization']!r} is invalid with the "
            f"nominal step {h:.3g} s (from steps_per_period = {p['steps_per_period']!r}, h_max = "
            f"{p['h_max']!r}): the drift stabilisation rate times the step must stay below "
            f"{KAPPA_STEP_MAX:g} for the explicit integrator; lower it to {KAPPA_STEP_MAX / h:.4g} 1/s "
            f"or less, or lower h_max")


def check_xu_continuity(model) -> None:
    """The xu law is integrated as continuous through v_s = 0 (mu ~ |SR|^b3; its reversals are not
    located unless a stick onset is plausible).  A fit that is still at a sizeable mu at
    |SR| = XU_SR_SMALL somewhere in the operating range (Ph 0.1-4 GPa at the pitch point, V_e from
    ve_floor to 50 m/s) jumps at zero sliding like Coulomb friction: refused."""
    from .friction import FP_E_RED, xu_mu_guarded
    p, g = model.params, model.geo
    if p["friction_model"] != "xu":
        return
    cb = math.cos(g.beta_b)
    r1 = g.r_b1 * math.tan(g.alpha_wt) / cb
    r2 = g.r_b2 * math.tan(g.alpha_wt) / cb
    R = r1 * r2 / (r1 + r2)
    E_red = model.fp[FP_E_RED]
    worst = 0.0
    for ph in (0.1, 0.5, 1.0, 2.0, 4.0):
        w = (ph * 1e9) ** 2 * 2.0 * math.pi * R / E_red  # line load giving Ph
        for ve in (p["ve_floor"], 0.5, 5.0, 50.0):
            worst = max(worst, xu_mu_guarded(w, R, XU_SR_SMALL * ve, ve, model.fp))
    if not worst <= XU_MU_SMALL * p["mu_cap"]:
        coeffs = ", ".join(f"xu_b{i} = {p[f'xu_b{i}']!r}" for i in range(1, 10))
        raise ParameterError(
            f"parameters {coeffs} (with mu_cap = {p['mu_cap']!r}, ve_floor = {p['ve_floor']!r}) are "
            f"invalid: the xu law reaches mu = {worst:.3g} already at |SR| = {XU_SR_SMALL:g}, a jump at "
            f"zero sliding that its continuous treatment cannot integrate; use friction_model = "
            f"'constant' for Coulomb friction, or a fit with mu -> 0 at zero sliding (b3 > 0)")


def nominal_hertz_pressure(model, torque: float, on_gear: bool = False) -> float:
    """Maximum Hertzian pressure [Pa] at the pitch point when ``torque`` [N.m] (on the pinion, or
    on the gear) is carried by the mean contact-line length of every helix."""
    g, p = model.geo, model.params
    cb = math.cos(g.beta_b)
    F_n = abs(torque) / ((g.r_b2 if on_gear else g.r_b1) * cb)
    L = g.n_halves * g.L_mean
    rho1 = g.r_b1 * math.tan(g.alpha_wt) / cb  # normal radii of curvature at the pitch point
    rho2 = g.r_b2 * math.tan(g.alpha_wt) / cb
    R = rho1 * rho2 / (rho1 + rho2)
    E_red = reduced_modulus(p["E_pinion"], p["nu_pinion"], p["E_gear"], p["nu_gear"])
    return hertz_pressure(F_n / L, E_red, R)


def check_torque(model, torque: float, on_gear: bool, names: str) -> None:
    """Refuse a known torque whose nominal contact pressure is beyond any gear material."""
    ph = nominal_hertz_pressure(model, torque, on_gear)
    if ph > P_HERTZ_MAX:
        g = model.geo
        raise ParameterError(
            f"{names} = {torque:.6g} N.m is invalid for this gear pair (m_n = {g.m_n:g} m, "
            f"face_width = {g.b:g} m, z_pinion = {g.z1}, z_gear = {g.z2}): its nominal contact pressure "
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


def state_beyond_limits(model, y) -> str | None:
    """Which quantity of the state y is beyond the runaway limits (the kernel's checks, in words)."""
    g, r = model.geo, model.r
    for i, (name, rad) in enumerate((("pinion", g.r_a1), ("gear", g.r_a2))):
        w = float(y[K.Y_W1 + i])
        lim = r("w1_lim" if i == 0 else "w2_lim")
        if 0.0 < lim < abs(w):
            return (f"the {name} speed {w:.6g} rad/s puts its tip at {abs(w) * rad:.6g} m/s, beyond "
                    f"{V_TIP_MAX:g} m/s")
    d = r("d_lim")
    if d <= 0.0:
        return None
    q = (abs((y[K.Y_Q] + y[K.Y_Y1] - y[K.Y_Y2]) * r("cb")) + abs((y[K.Y_Z1] - y[K.Y_Z2]) * r("sb")))
    if q > d:
        return (f"the mesh's normal deflection {q:.6g} m exceeds {d:.4g} m (one module "
                f"plus the backlash; mean mesh stiffness {model.k_mean:.4g} N/m from stiffness_model "
                f"= {model.params['stiffness_model']!r} and k_scale = {model.params['k_scale']!r}): the "
                f"teeth would have passed through each other")
    for j, name in enumerate(("x_pinion", "y_pinion", "z_pinion", "x_gear", "y_gear", "z_gear")):
        v = float(y[K.Y_X1 + j])
        if abs(v) > d:
            body = name.split("_")[1]
            k = f"k_{name[0]}_{body}"
            return (f"the bearing displacement {name} = {v:.6g} m exceeds {d:.4g} m (one module plus "
                    f"the backlash; {k} = {model.params[k]!r} N/m): the gear would have left the mesh")
    return None


def describe_runaway(sim, steps: float, kin: float, rows: float, elapsed: float) -> str:
    """The message of a runaway stop (status 3 of kernel.advance) at the simulator's state."""
    what = state_beyond_limits(sim.model, sim.y)
    if what is None:
        lim = sim.model.r("work_lim")
        what = (f"the integration stalled: {steps:.0f} steps ({kin:.0f} slice entries/exits, {rows:.0f} "
                f"output rows) for {elapsed:.6g} s, more than {lim:g} per nominal step of {sim.h:.3g} s "
                f"beyond the slice events and rows (chattering contact events)")
    return f"runaway at t = {sim.t:.9g} s: {what}"


def check_initial_state(sim, names: tuple[str, str]) -> None:
    """Refuse initial torques (``names``: how the drive and load torque were given) whose static
    contact pressure is beyond any material, and an initial state beyond the runaway limits (e.g. a
    static deflection beyond one module)."""
    _, _, aux = sim._evaluate()
    td, tl = float(aux[K.AX_TD]), float(aux[K.AX_TL])
    check_torque(sim.model, td, False, names[0])
    check_torque(sim.model, tl, True, names[1])
    what = state_beyond_limits(sim.model, sim.y)
    if what is not None:
        raise ParameterError(
            f"{names[0]} = {td:.6g} N.m with {names[1]} = {tl:.6g} N.m is invalid for this gear pair: "
            f"at the start {what}")
