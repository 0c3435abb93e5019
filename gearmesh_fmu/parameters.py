"""The single declaration of every model parameter.

Each :class:`Parameter` carries its name, SI unit, default, valid range and a one-line
description.  The library's validation, the command line (``--set NAME=VALUE``), the docs table
and the FMU modelDescription (``fmu_src/``) are all generated from :data:`PARAMETERS`.

Layering (documented in README): package defaults -> named case (``cases/*.toml``) -> user
config file (TOML) -> explicit values.  Unknown keys are errors, never ignored.

Degrees appear only in names ending ``_deg``; everything else is SI.
"""
from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any, Mapping


class ParameterError(ValueError):
    """Invalid parameter: the message names the parameter, its value and what is allowed."""


@dataclass(frozen=True)
class Parameter:
    name: str
    kind: str  # "real" | "int" | "bool" | "choice" | "str"
    default: Any
    unit: str = "1"
    description: str = ""
    lo: float | None = None  # inclusive lower bound
    hi: float | None = None  # inclusive upper bound
    lo_open: bool = False  # lower bound exclusive
    choices: tuple[str, ...] = ()  # for kind == "choice": index = FMU Integer code
    group: str = "model"

    def allowed(self) -> str:
        if self.kind == "choice":
            return "one of " + ", ".join(f"{c!r} (code {i})" for i, c in enumerate(self.choices))
        if self.kind == "bool":
            return "true or false"
        if self.kind == "str":
            return "a string"
        lo = "-inf" if self.lo is None else f"{self.lo:g}"
        hi = "inf" if self.hi is None else f"{self.hi:g}"
        left = "(" if (self.lo_open or self.lo is None) else "["
        kind = "an integer" if self.kind == "int" else "a finite number"
        unit = "" if self.unit == "1" else f" {self.unit}"
        return f"{kind} in {left}{lo}, {hi}]{unit}"

    def fmu_description(self) -> str:
        d = self.description
        if self.kind == "choice":
            d += " (" + ", ".join(f"{i} {c}" for i, c in enumerate(self.choices)) + ")"
        return d

    def coerce(self, value: Any) -> Any:
        """Return ``value`` converted to this parameter's type, or raise ParameterError."""
        bad = ParameterError(
            f"parameter {self.name!r} = {value!r} is invalid: expected {self.allowed()}")
        if self.kind == "choice":
            if isinstance(value, str):
                if value not in self.choices:
                    raise bad
                return value
            if isinstance(value, (int, float)) and not isinstance(value, bool) \
                    and float(value).is_integer() and 0 <= int(value) < len(self.choices):
                return self.choices[int(value)]
            raise bad
        if self.kind == "bool":
            if isinstance(value, bool):
                return value
            if isinstance(value, (int, float)) and value in (0, 1):
                return bool(value)
            if isinstance(value, str) and value.lower() in ("true", "false", "1", "0", "yes", "no"):
                return value.lower() in ("true", "1", "yes")
            raise bad
        if self.kind == "str":
            if not isinstance(value, str):
                raise bad
            return value
        # numbers
        if isinstance(value, bool):
            raise bad
        if isinstance(value, str):
            try:
                value = float(value)
            except ValueError:
                raise bad from None
        try:
            x = float(value)
        except (TypeError, ValueError):
            raise bad from None
        if not math.isfinite(x):
            raise bad
        if self.kind == "int":
            if not x.is_integer():
                raise bad
            x = int(x)
        if self.lo is not None and (x < self.lo or (self.lo_open and x <= self.lo)):
            raise bad
        if self.hi is not None and x > self.hi:
            raise bad
        return x


def _r(name, default, unit, description, lo=None, hi=None, lo_open=False, group="model"):
    return Parameter(name, "real", default, unit, description, lo, hi, lo_open, (), group)


def _i(name, default, description, lo=None, hi=None, group="model"):
    return Parameter(name, "int", default, "1", description, lo, hi, False, (), group)


def _c(name, default, choices, description, group="model"):
    return Parameter(name, "choice", default, "1", description, choices=tuple(choices), group=group)


def _b(name, default, description, group="model"):
    return Parameter(name, "bool", default, "1", description, group=group)


_XU_B = (-8.916465, 1.03303, 1.036077, -0.354068, 2.812084, -0.100601, 0.752755, -0.390958, 0.620305)

PARAMETERS_LIST: list[Parameter] = [
    # --- model choices (FMU Integer codes = index in choices) ---
    _c("gear_type", "helical", ("helical", "herringbone", "hypoid"), "Gear pair type"),
    _i("body_dofs", 4, "DOFs per gear body: 4 (x, y, z, theta) or 6 (adds the tilts theta_x, theta_y; "
       "a herringbone's halves then become separate bodies joined by the intermediate shaft: 24 DOF)", 4, 6),
    _c("stiffness_model", "iso", ("iso", "potential_energy", "fourier"), "Mesh stiffness model"),
    _c("friction_model", "xu", ("none", "constant", "xu", "mixed", "ehl"), "Friction law"),
    _b("stick_slip", False, "Enable per-contact stick-slip with static coefficient mu_static"),
    _c("stick_model", "constraint", ("constraint", "pair_crossing", "elastic"),
       "Stick-slip model: constraint (a reversing contact sticks while its stick force stays below "
       "mu_static |F|); pair_crossing (no sticking: every zero crossing of a tooth pair's sliding speed with "
       "|total friction| <= mu_static x total mesh force counts as a stick event); elastic (a reversing "
       "contact is held by a tangential spring, the bristle, until its force reaches mu_static |F|; it "
       "then slides with the sliding law, raised towards mu_static below stribeck_speed)"),
    _c("te_model", "none", ("none", "sine", "fourier", "profile_random"),
       "Transmission/profile error excitation"),
    # --- geometry (SPEC 2) ---
    _i("z_pinion", 29, "Number of teeth of the pinion (driving)", 5, 1000),
    _i("z_gear", 69, "Number of teeth of the gear", 5, 5000),
    # lower bounds of lengths and stiffnesses: the smallest standard module (0.05 mm), a 0.1 mm face,
    # mesh stiffness scales that keep every derived quantity far from floating-point underflow
    _r("m_n", 0.007, "m", "Normal module", 5e-5, 1.0),
    _r("alpha_n_deg", 20.0, "deg", "Normal pressure angle", 10.0, 35.0),
    _r("beta_deg", 20.0, "deg", "Reference helix angle (ignored if beta_b_deg > 0)", 0.0, 45.0,
       lo_open=True),
    _r("beta_b_deg", 0.0, "deg", "Base helix angle; 0 = derive from beta_deg", 0.0, 45.0),
    _r("face_width", 0.07, "m", "Face width (herringbone: width of each half)", 1e-4, 2.0),
    _r("herringbone_gap", 0.0, "m", "Axial gap between herringbone halves (mass only)", 0.0, 2.0),
    _r("x_pinion_shift", 0.0, "1", "Profile shift coefficient of the pinion", -1.5, 2.5),
    _r("x_gear_shift", 0.0, "1", "Profile shift coefficient of the gear", -1.5, 2.5),
    _r("center_distance_set", 0.0, "m",
       "Working centre distance; > 0 overrides the shifts (sum split by x_split)", 0.0, 100.0),
    _r("x_split", 0.5, "1", "Share of the shift sum given to the pinion when center_distance_set > 0",
       0.0, 1.0),
    _r("ha_star", 1.0, "1", "Addendum factor h_a*", 0.5, 1.5),
    _r("c_star", 0.25, "1", "Tip clearance factor c*", 0.0, 0.6),
    _i("hand", 1, "Hand of the pinion helix (hypoid: of its spiral): +1 right, -1 left (sign of axial forces)", -1, 1),
    _i("n_slices", 20, "Number of slices per (half) face width (hypoid: cells per contact ellipse)", 1, 400),
    _r("stagger", 0.0, "1", "Herringbone: phase shift of the second half, in base pitches", -1.0, 1.0),
    # --- hypoid (gear_type 'hypoid'; docs/hypoid.md) ---
    _r("offset", 0.0317, "m", "hypoid: offset E between the pinion and gear axes", 1e-5, 1.0),
    _r("pitch_angle_pinion_deg", 16.9, "deg", "hypoid: pinion pitch angle", 1.0, 60.0),
    _r("pitch_angle_gear_deg", 72.7, "deg", "hypoid: gear pitch angle", 30.0, 89.0),
    _r("spiral_angle_deg", 45.0, "deg", "hypoid: pinion mean spiral angle (the gear's follows from the offset "
       "angle); with the pitch angles and the offset it sets the size of the pair", 10.0, 70.0),
    _r("contact_ratio", 2.2, "1", "hypoid, built-in geometry: total contact ratio (tooth pairs in mesh on "
       "average)", 1.0, 6.0),
    _r("k_tooth_pair", 2.5e8, "N/m", "hypoid, built-in geometry: peak stiffness of one tooth pair along the "
       "normal (sine-shaped over its engagement)", 1e3, 1e13),
    _r("R_lengthwise", 1.0, "m", "hypoid, built-in geometry: relative radius of curvature of the flanks along "
       "the contact ellipse's major axis (lengthwise crowning)", 1e-3, 1000.0),
    Parameter("tca_file", "str", "", "1", "hypoid: tooth-contact-analysis table (CSV, docs/hypoid.md); '' = the "
              "built-in approximate geometry at the mean point"),
    # --- material and bodies ---
    _r("E_pinion", 206e9, "Pa", "Young's modulus of the pinion", 1e9, 1e13),
    _r("E_gear", 206e9, "Pa", "Young's modulus of the gear", 1e9, 1e13),
    _r("nu_pinion", 0.3, "1", "Poisson's ratio of the pinion", 0.0, 0.49),
    _r("nu_gear", 0.3, "1", "Poisson's ratio of the gear", 0.0, 0.49),
    _r("density", 7850.0, "kg/m3", "Density (for masses derived from geometry)", 100.0, 30000.0),
    _r("bore_ratio", 0.3, "1", "Bore radius / reference radius for derived masses", 0.0, 0.95),
    _r("m_pinion", 0.0, "kg", "Pinion mass; 0 = steel disc at the reference diameter", 0.0, 1e6),
    _r("m_gear", 0.0, "kg", "Gear mass; 0 = steel disc at the reference diameter", 0.0, 1e6),
    _r("J_pinion", 0.0, "kg.m2", "Pinion polar inertia; 0 = from the disc", 0.0, 1e6),
    _r("J_gear", 0.0, "kg.m2", "Gear polar inertia; 0 = from the disc", 0.0, 1e6),
    _r("J_pinion_extra", 0.0, "kg.m2", "Extra inertia on the pinion shaft (motor rotor)", 0.0, 1e6),
    _r("J_gear_extra", 0.0, "kg.m2", "Extra inertia on the gear shaft (load)", 0.0, 1e6),
    _r("I_tilt_pinion", 0.0, "kg.m2", "Pinion diametral (tilt) inertia; 0 = from the disc", 0.0, 1e6),
    _r("I_tilt_gear", 0.0, "kg.m2", "Gear diametral (tilt) inertia; 0 = from the disc", 0.0, 1e6),
    _r("J_input", 0.0, "kg.m2",
       "Input inertia (e.g. motor rotor) joined to the pinion by a torsional shaft; 0 = none (the drive "
       "torque acts on the pinion)", 0.0, 1e6),
    _r("k_input_shaft", 1e6, "N.m/rad", "Torsional stiffness of the input shaft (with J_input > 0)", 0.0, 1e12,
       lo_open=True),
    _r("J_output", 0.0, "kg.m2",
       "Output inertia (e.g. load) joined to the gear by a torsional shaft; 0 = none (the load torque acts "
       "on the gear)", 0.0, 1e6),
    _r("k_output_shaft", 1e6, "N.m/rad", "Torsional stiffness of the output shaft (with J_output > 0)", 0.0,
       1e12, lo_open=True),
    _r("k_shaft_pinion", 0.0, "N/m",
       "24-DOF herringbone: translational stiffness (x, y, z) of the pinion's intermediate shaft between "
       "its halves; 0 = solid steel shaft of the root diameter", 0.0, 1e14),
    _r("k_shaft_gear", 0.0, "N/m", "24-DOF herringbone: translational stiffness of the gear's intermediate "
       "shaft; 0 = solid steel shaft of the pinion root diameter", 0.0, 1e14),
    _r("kt_shaft_pinion", 0.0, "N.m/rad", "24-DOF herringbone: tilt stiffness of the pinion's intermediate "
       "shaft; 0 = from the solid shaft", 0.0, 1e14),
    _r("kt_shaft_gear", 0.0, "N.m/rad", "24-DOF herringbone: tilt stiffness of the gear's intermediate "
       "shaft; 0 = from the solid shaft", 0.0, 1e14),
    _r("kr_shaft_pinion", 0.0, "N.m/rad", "24-DOF herringbone: torsional stiffness of the pinion's "
       "intermediate shaft; 0 = from the solid shaft", 0.0, 1e14),
    _r("kr_shaft_gear", 0.0, "N.m/rad", "24-DOF herringbone: torsional stiffness of the gear's "
       "intermediate shaft; 0 = from the solid shaft", 0.0, 1e14),
    _r("shaft_damping_ratio", 0.02, "1", "Damping ratio of the shafts: c = 2 zeta sqrt(k m_red)", 0.0, 10.0),
    _r("torque_split", 0.5, "1",
       "24-DOF herringbone without input/output inertia: share of the drive and load torques on the left "
       "half (0.5: applied symmetrically)", 0.0, 1.0),
    # --- bearings ---
    _r("k_x_pinion", 5e8, "N/m", "Pinion bearing stiffness off the line of action (x; hypoid: along X)",
       0.0, 1e13, lo_open=True),
    _r("k_y_pinion", 5e8, "N/m", "Pinion bearing stiffness along the line of action (y; hypoid: along Y, axial)",
       0.0, 1e13, lo_open=True),
    _r("k_z_pinion", 5e8, "N/m", "Pinion bearing stiffness axial (z; hypoid: along Z)", 0.0, 1e13, lo_open=True),
    _r("k_x_gear", 5e8, "N/m", "Gear bearing stiffness (x; hypoid: along X)", 0.0, 1e13, lo_open=True),
    _r("k_y_gear", 5e8, "N/m", "Gear bearing stiffness (y; hypoid: along Y)", 0.0, 1e13, lo_open=True),
    _r("k_z_gear", 5e8, "N/m", "Gear bearing stiffness (z; hypoid: along Z, axial)", 0.0, 1e13, lo_open=True),
    _r("k_tilt_pinion", 5e7, "N.m/rad", "Pinion bearing tilt stiffness (theta_x, theta_y; 6-DOF bodies)",
       0.0, 1e14, lo_open=True),
    _r("k_tilt_gear", 5e7, "N.m/rad", "Gear bearing tilt stiffness (6-DOF bodies)", 0.0, 1e14, lo_open=True),
    _r("bearing_damping_ratio", 0.05, "1", "Bearing damping ratio: c = 2 zeta sqrt(k m) per direction",
       0.0, 10.0),
    # --- mesh stiffness and damping (SPEC 5) ---
    _r("C_R", 1.0, "1", "ISO 6336 gear blank factor C_R", 0.1, 1.0),
    _r("k_scale", 1.0, "1", "Multiplier on the mesh stiffness (1 = as modelled)", 1e-6, 1e6),
    _r("k_mesh_fourier", 1e9, "N/m", "fourier model: mean normal mesh stiffness k_m", 1e3, 1e13),
    _r("k_eps1", 0.0, "1", "fourier model: relative amplitude of harmonic 1", -0.99, 0.99),
    _r("k_phi1", 0.0, "rad", "fourier model: phase of harmonic 1", -10.0, 10.0),
    _r("k_eps2", 0.0, "1", "fourier model: relative amplitude of harmonic 2", -0.99, 0.99),
    _r("k_phi2", 0.0, "rad", "fourier model: phase of harmonic 2", -10.0, 10.0),
    _r("k_eps3", 0.0, "1", "fourier model: relative amplitude of harmonic 3", -0.99, 0.99),
    _r("k_phi3", 0.0, "rad", "fourier model: phase of harmonic 3", -10.0, 10.0),
    _r("damping_ratio", 0.07, "1", "Mesh damping ratio of the torsional mesh mode", 0.0, 10.0),
    _c("damping_convention", "two_xi", ("two_xi", "xi"),
       "How damping_ratio xi sets the mesh damping: two_xi c = 2 xi sqrt(k m) (xi is the damping ratio); "
       "xi c = xi sqrt(k m) (xi read as c/(m omega_n), half the damping)"),
    _r("backlash", 0.0, "m", "Total backlash 2B along the normal deflection (0 = no dead zone)", 0.0, 0.01),
    # --- friction (SPEC 6) ---
    _r("mu_const", 0.02, "1", "constant law: friction coefficient", 0.0, 1.0),
    _r("mu_static", 0.1, "1", "Static coefficient for stick-slip", 0.0, 2.0),
    _r("mu_boundary", 0.15, "1", "mixed/ehl laws: boundary friction coefficient", 0.0, 1.0),
    _r("mu_cap", 0.15, "1", "xu law: upper limit on mu", 0.0, 2.0, lo_open=True),
    _r("ve_floor", 0.05, "m/s", "xu/ehl laws: floor on the entrainment speed", 0.0, 10.0, lo_open=True),
    _r("viscosity", 0.01, "Pa.s", "Dynamic viscosity of the oil at inlet temperature", 0.0, 10.0, lo_open=True),
    _r("roughness", 0.3e-6, "m", "Composite RMS surface roughness", 1e-9, 1e-4),
    _r("pv_coeff", 2.2e-8, "1/Pa", "mixed/ehl laws: pressure-viscosity coefficient alpha", 0.0, 1e-6),
    _r("load_floor", 1.0, "N/m", "mixed/xu: floor on the line load w in Ph and W'", 0.0, 1e6, lo_open=True),
    _r("friction_sign_width", 0.0, "m/s",
       "Regularised friction direction tanh(v_s / width) instead of sgn(v_s); 0 = the ideal sign (needs "
       "stick_slip false)", 0.0, 100.0),
    # --- numerical line-contact EHL (docs/ehl.md); also uses viscosity, pv_coeff, roughness,
    #     mu_boundary, ve_floor and the elastic constants above
    _r("ehl_roelands_z", 0.0, "1",
       "ehl: Roelands pressure-viscosity index z; 0 = derived from pv_coeff (z = alpha p0/(ln eta0 + 9.67))",
       0.0, 3.0, group="ehl"),
    _r("ehl_tau0", 1.0e6, "Pa",
       "ehl: effective Eyring stress tau0 of the lubricant (isothermal shear thinning)", 0.0, 1e9,
       lo_open=True, group="ehl"),
    _r("ehl_lss", 0.0, "1", "ehl: limiting shear stress coefficient, tau <= ehl_lss p (0 = no limit)",
       0.0, 1.0, group="ehl"),
    _r("ehl_asperity_nbs", 0.04, "1",
       "ehl: Greenwood-Tripp roughness parameter n beta sigma (summit density x summit radius x sigma)",
       0.0, 1.0, lo_open=True, group="ehl"),
    _r("ehl_asperity_sigma_beta", 1e-3, "1", "ehl: Greenwood-Tripp ratio sigma / summit radius beta",
       0.0, 1.0, lo_open=True, group="ehl"),
    _i("ehl_grid_points", 161, "ehl: grid points of the line-contact solver along the rolling direction",
       41, 2049, group="ehl"),
    _r("ehl_x_inlet", 0.0, "1",
       "ehl: inlet of the solver domain in Hertz half-widths (< 0); 0 = automatic (fully flooded)",
       -100.0, 0.0, group="ehl"),
    _r("ehl_x_outlet", 0.0, "1", "ehl: outlet of the solver domain in Hertz half-widths; 0 = automatic",
       0.0, 50.0, group="ehl"),
    _r("ehl_table_w_max", 0.0, "N/m",
       "ehl law: largest line load of the mu table (down to 1/1000 of it); 0 = 4 x the nominal normal "
       "force over the shortest contact-line length", 0.0, 1e10, group="ehl"),
    _r("ehl_table_ue_min", 0.0, "m/s",
       "ehl law: smallest entrainment speed of the mu table; 0 = from the case's speed range", 0.0, 1e3,
       group="ehl"),
    _r("ehl_table_ue_max", 0.0, "m/s",
       "ehl law: largest entrainment speed of the mu table; 0 = from the case's speed range", 0.0, 1e3,
       group="ehl"),
    _r("ehl_table_per_decade", 4.0, "1",
       "ehl law: nodes per decade of the mu table in line load, entrainment speed and radius", 1.0, 20.0,
       group="ehl"),
] + [
    _r(f"xu_b{i + 1}", b, "1", f"Xu friction fit coefficient b{i + 1} (75W-90 by default)", -100.0, 100.0)
    for i, b in enumerate(_XU_B)
] + [
    _r("stick_stabilization", 2000.0, "1/s", "Stick constraint drift stabilisation rate", 0.0, 1e8),
    _r("stick_stiffness_ratio", 1.0, "1",
       "stick_model elastic: tangential (bristle) stiffness of a contact over its share of the mean mesh "
       "stiffness, k_t = ratio x k_mesh_mean / (mean number of contacts in mesh)", 0.0, 1e4, lo_open=True),
    _r("stribeck_speed", 0.01, "m/s",
       "stick_model elastic: sliding speed of the Stribeck transition, mu = mu_slide + (mu_static - "
       "mu_slide) exp(-(v_s / stribeck_speed)^2); 0 = no transition", 0.0, 10.0),
    # --- excitation (SPEC 8) ---
    _r("te_amplitude", 0.0, "m", "sine/fourier: amplitude of harmonic 1; profile_random: RMS", 0.0, 1e-3),
    _r("te_phase", 0.0, "rad", "sine/fourier: phase of harmonic 1", -10.0, 10.0),
    _r("te_e2", 0.0, "m", "fourier TE: amplitude of harmonic 2", 0.0, 1e-3),
    _r("te_phi2", 0.0, "rad", "fourier TE: phase of harmonic 2", -10.0, 10.0),
    _r("te_e3", 0.0, "m", "fourier TE: amplitude of harmonic 3", 0.0, 1e-3),
    _r("te_phi3", 0.0, "rad", "fourier TE: phase of harmonic 3", -10.0, 10.0),
    _i("te_seed", 1, "profile_random: random seed (first half)", 0, 2**31 - 1),
    _i("te_seed2", 2, "profile_random: random seed (second herringbone half)", 0, 2**31 - 1),
    _i("te_grid", 8, "profile_random: grid points per base pitch along theta1", 1, 64),
    _r("mesh_phase", 0.0, "1", "Initial mesh phase tau(0) in base pitches", -1.0, 1.0),
    # --- drives and loads for library runs (SPEC 9; the Motor/Load FMUs use the same laws) ---
    _c("drive_mode", "torque", ("torque", "speed_pi", "torque_ramp"), "Pinion drive law",
       group="drive"),
    _r("T_drive", 1000.0, "N.m", "torque mode: constant drive torque; torque_ramp: final torque",
       -1e7, 1e7, group="drive"),
    _r("T_drive_start", 0.0, "N.m", "torque_ramp mode: initial torque", -1e7, 1e7, group="drive"),
    _r("w_start", 0.0, "rad/s", "speed_pi: set-point at the start of the ramp", -1e5, 1e5, group="drive"),
    _r("w_end", 314.159, "rad/s", "speed_pi: set-point at the end of the ramp", -1e5, 1e5, group="drive"),
    _r("t_ramp_start", 0.0, "s", "Start of the set-point / torque ramp", 0.0, 1e6, group="drive"),
    _r("t_ramp_end", 1.0, "s", "End of the set-point / torque ramp", 0.0, 1e6, group="drive"),
    _r("kp", 50.0, "N.m.s/rad", "speed_pi: proportional gain", 0.0, 1e9, group="drive"),
    _r("ki", 2000.0, "N.m/rad", "speed_pi: integral gain", 0.0, 1e12, group="drive"),
    _r("tau_max", 5000.0, "N.m", "speed_pi: torque limit (magnitude)", 0.0, 1e8, lo_open=True, group="drive"),
    _r("w_base", 0.0, "rad/s", "speed_pi: base speed of the constant-power region (0 = none)", 0.0, 1e6,
       group="drive"),
    _r("drive_sample_time", 1e-3, "s",
       "speed_pi: sample time of the digital speed controller (measured speed sampled, torque held "
       "between samples; 0 = continuous PI)", 0.0, 1.0, group="drive"),
    _r("speed_filter_time", 1e-3, "s",
       "speed_pi: time constant of the first-order filter on the sampled speed (0 = none; used with "
       "drive_sample_time > 0)", 0.0, 10.0, group="drive"),
    _r("load_tau0", 0.0, "N.m", "Load torque constant term", -1e7, 1e7, group="drive"),
    _r("load_c1", 0.0, "N.m.s/rad", "Load torque linear coefficient", -1e7, 1e7, group="drive"),
    _r("load_c2", 0.0, "N.m.s2/rad2", "Load torque quadratic coefficient (w|w|)", -1e7, 1e7, group="drive"),
    _r("load_ramp_time", 0.0, "s", "Load torque ramps in linearly over this time (0 = none)", 0.0, 1e6,
       group="drive"),
    _r("w_pinion_start", 0.0, "rad/s",
       "Initial pinion speed; gear at the matching speed, mesh at its static deflection", -1e5, 1e5,
       group="drive"),
    _b("start_static", True, "Start from the static equilibrium deflection under the initial torques",
       group="drive"),
    _r("w_pinion_max", 0.0, "rad/s",
       "Pinion speed limit stated by a case: a 'gearmesh simulate' run warns when |w_pinion| exceeds it "
       "(0 = none)", 0.0, 1e6, group="drive"),
    # --- compliant flanges (GearMeshCompliant FMU, gearmesh_fmu.compliant) ---
    _r("k_shaft_in", 1e5, "N.m/rad", "Torsional stiffness of the shaft from the input flange to the pinion",
       0.0, 1e12, lo_open=True, group="compliant"),
    _r("c_shaft_in", 10.0, "N.m.s/rad", "Torsional damping of the input shaft", 0.0, 1e9, group="compliant"),
    _r("k_shaft_out", 1e5, "N.m/rad", "Torsional stiffness of the shaft from the gear to the output flange",
       0.0, 1e12, lo_open=True, group="compliant"),
    _r("c_shaft_out", 10.0, "N.m.s/rad", "Torsional damping of the output shaft", 0.0, 1e9,
       group="compliant"),
    # --- rigid inertia (Inertia FMU, drives.inertia_step) ---
    _r("J", 0.1, "kg.m2", "Moment of inertia of the body", 0.0, 1e9, lo_open=True, group="inertia"),
    _r("phi_start", 0.0, "rad", "Initial angle of the body", -1e9, 1e9, group="inertia"),
    _r("w_body_start", 0.0, "rad/s", "Initial speed of the body", -1e5, 1e5, group="inertia"),
    # --- integration and output ---
    _r("t_end", 0.1, "s", "Simulated time of a library run", 0.0, 1e6, lo_open=True, group="solver"),
    _r("dt_output", 1e-4, "s", "Output interval", 0.0, 1.0, lo_open=True, group="solver"),
    _r("steps_per_period", 20.0, "1",
       "Accuracy control: RK4 steps per period of the highest linearised mode", 12.0, 10000.0,
       group="solver"),
    _r("h_max", 1e-4, "s", "Upper limit on the integrator step", 1e-9, 1.0, group="solver"),
    _c("slice_events", "land", ("land", "correct", "step"),
       "Slice entries/exits: land (steps end on them: exact) or correct (steps go over them and the "
       "entering or leaving slice's force impulse over the misplaced part of the step is added)",
       group="solver"),
    _c("mu_update", "stage", ("stage", "step"),
       "Friction law evaluation: stage (at every RK4 stage: exact) or step (once per step; the "
       "stages inside a step take each contact's mu from the quadratic through its last three "
       "step-start values)", group="solver"),
]

PARAMETERS: dict[str, Parameter] = {p.name: p for p in PARAMETERS_LIST}


def defaults() -> dict[str, Any]:
    return {p.name: p.default for p in PARAMETERS_LIST}


def _check_keys(values: Mapping[str, Any], origin: str) -> None:
    for k in values:
        if k not in PARAMETERS:
            import difflib
            close = difflib.get_close_matches(k, PARAMETERS, n=3)
            hint = f"; did you mean {', '.join(close)}?" if close else ""
            raise ParameterError(f"unknown parameter {k!r} in {origin}{hint}")


def case_names() -> list[str]:
    files = resources.files("gearmesh_fmu").joinpath("cases")
    return sorted(p.name[:-5] for p in files.iterdir() if p.name.endswith(".toml"))


def load_toml(path: str | Path) -> dict[str, Any]:
    path = Path(path)
    if not path.is_file():
        raise ParameterError(f"parameter 'config_file' = {str(path)!r} is invalid: no such file")
    try:
        data = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as e:
        raise ParameterError(f"parameter 'config_file' = {str(path)!r} is not valid TOML: {e}") from None
    data.pop("description", None)
    data.pop("source", None)
    return data


def case_values(name: str) -> dict[str, Any]:
    names = case_names()
    if name not in names:
        raise ParameterError(f"parameter 'case' = {name!r} is invalid: expected one of {', '.join(names)}")
    text = resources.files("gearmesh_fmu").joinpath("cases", name + ".toml").read_text()
    data = tomllib.loads(text)
    data.pop("description", None)
    data.pop("source", None)
    data.pop("case", None)
    return data


def case_description(name: str) -> str:
    text = resources.files("gearmesh_fmu").joinpath("cases", name + ".toml").read_text()
    return tomllib.loads(text).get("description", "")


def resolve(case: str | None = None, config_file: str | Path | None = None,
            overrides: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """Layer defaults -> case -> config file -> overrides, validate every value, return a dict."""
    values = defaults()
    layers = []
    if case:
        layers.append((case_values(case), f"case {case!r}"))
    if config_file:
        cfg = load_toml(config_file)
        sub_case = cfg.pop("case", None)
        if sub_case:
            layers.insert(0, (case_values(sub_case), f"case {sub_case!r}"))
        layers.append((cfg, f"config file {str(config_file)!r}"))
    if overrides:
        layers.append((dict(overrides), "the explicit values"))
    for data, origin in layers:
        _check_keys(data, origin)
        for k, v in data.items():
            values[k] = PARAMETERS[k].coerce(v)
    for k, v in values.items():  # defaults too (cheap; catches a bad table entry)
        values[k] = PARAMETERS[k].coerce(v)
    return values


# ------------------------------------------------------------------ values that have no effect
# Where one parameter takes precedence over another, or a model choice leaves a parameter unused,
# a value the user sets for the losing parameter is silently without effect.  Each rule:
# (parameters, test on the resolved values that is true when they have no effect, reason).  The
# reason is formatted with the resolved values.
_MASSES = ("m_pinion", "m_gear", "J_pinion", "J_gear")
_XU = ("xu_b1", "xu_b2", "xu_b3", "xu_b4", "xu_b5", "xu_b6", "xu_b7", "xu_b8", "xu_b9")
_HYPOID = ("offset", "pitch_angle_pinion_deg", "pitch_angle_gear_deg", "spiral_angle_deg", "contact_ratio",
           "k_tooth_pair", "R_lengthwise", "tca_file")
_PARALLEL_ONLY = ("m_n", "beta_deg", "beta_b_deg", "x_pinion_shift", "x_gear_shift", "center_distance_set", "x_split",
                  "ha_star", "c_star", "body_dofs", "stiffness_model", "C_R", "torque_split", "k_shaft_pinion",
                  "k_shaft_gear", "kt_shaft_pinion", "kt_shaft_gear", "kr_shaft_pinion", "kr_shaft_gear")
PRECEDENCE: list[tuple[tuple[str, ...], Any, str]] = [
    # one parameter takes precedence over another
    (("beta_deg",), lambda v: v["beta_b_deg"] > 0,
     "beta_b_deg = {beta_b_deg:g} > 0 takes precedence (it sets the helix angle); set beta_b_deg=0 to use "
     "beta_deg"),
    (("x_pinion_shift", "x_gear_shift"), lambda v: v["center_distance_set"] > 0,
     "center_distance_set = {center_distance_set:g} m > 0 takes precedence (it sets the shift sum, split by "
     "x_split); set center_distance_set=0 to give the shifts"),
    (("x_split",), lambda v: v["center_distance_set"] <= 0,
     "it splits the shift sum only when center_distance_set > 0; the shifts x_pinion_shift and x_gear_shift "
     "apply"),
    (("density",), lambda v: all(v[n] > 0 for n in _MASSES),
     "m_pinion, m_gear, J_pinion and J_gear are all given and take precedence over the steel-disc masses"),
    (("bore_ratio",), lambda v: all(v[n] > 0 for n in _MASSES) and v["stiffness_model"] != "potential_energy",
     "m_pinion, m_gear, J_pinion and J_gear are all given and take precedence over the steel-disc masses "
     "(bore_ratio also sets the clamping radius of stiffness_model 'potential_energy', not used here)"),
    (("herringbone_gap",), lambda v: v["gear_type"] != "herringbone" or all(v[n] > 0 for n in _MASSES),
     "it only adds to the disc masses of a herringbone (gear_type = {gear_type!r}; m_pinion, m_gear, "
     "J_pinion, J_gear take precedence when all given)"),
    # a model choice leaves the parameter unused
    (("k_mesh_fourier", "k_eps1", "k_phi1", "k_eps2", "k_phi2", "k_eps3", "k_phi3"),
     lambda v: v["stiffness_model"] != "fourier", "stiffness_model = {stiffness_model!r} (used by 'fourier')"),
    (("C_R",), lambda v: v["stiffness_model"] != "iso", "stiffness_model = {stiffness_model!r} (used by 'iso')"),
    (("mu_const",), lambda v: v["friction_model"] != "constant",
     "friction_model = {friction_model!r} (used by 'constant')"),
    (("mu_boundary", "pv_coeff"), lambda v: v["friction_model"] not in ("mixed", "ehl"),
     "friction_model = {friction_model!r} (used by 'mixed' and 'ehl')"),
    (("mu_cap", "load_floor") + _XU,
     lambda v: v["friction_model"] not in ("xu", "mixed"),
     "friction_model = {friction_model!r} (used by 'xu' and 'mixed')"),
    (("friction_sign_width",), lambda v: v["friction_model"] == "none",
     "friction_model = 'none'"),
    (("stick_model",), lambda v: not v["stick_slip"] or v["friction_model"] == "none",
     "stick-slip is off (stick_slip = {stick_slip}, friction_model = {friction_model!r})"),
    (("stick_stabilization",), lambda v: v["stick_model"] in ("pair_crossing", "elastic"),
     "stick_model = {stick_model!r} (used by 'constraint')"),
    (("stick_stiffness_ratio", "stribeck_speed"), lambda v: v["stick_model"] != "elastic",
     "stick_model = {stick_model!r} (used by 'elastic')"),
    (("ve_floor", "viscosity", "roughness"),
     lambda v: v["friction_model"] not in ("xu", "mixed", "ehl"),
     "friction_model = {friction_model!r} (used by 'xu', 'mixed' and 'ehl')"),
    (("ehl_roelands_z", "ehl_tau0", "ehl_lss", "ehl_asperity_nbs", "ehl_asperity_sigma_beta", "ehl_grid_points",
      "ehl_x_inlet", "ehl_x_outlet", "ehl_table_w_max", "ehl_table_ue_min", "ehl_table_ue_max",
      "ehl_table_per_decade"),
     lambda v: v["friction_model"] != "ehl",
     "friction_model = {friction_model!r} (used by 'ehl' and by 'gearmesh ehl')"),
    (("mu_static", "stick_stabilization", "stick_stiffness_ratio", "stribeck_speed"), lambda v: not v["stick_slip"] or v["friction_model"] == "none",
     "stick-slip is off (stick_slip = {stick_slip}, friction_model = {friction_model!r})"),
    (("te_amplitude",), lambda v: v["te_model"] == "none", "te_model = 'none'"),
    (("te_phase",), lambda v: v["te_model"] not in ("sine", "fourier"),
     "te_model = {te_model!r} (used by 'sine' and 'fourier')"),
    (("te_e2", "te_phi2", "te_e3", "te_phi3"), lambda v: v["te_model"] != "fourier",
     "te_model = {te_model!r} (used by 'fourier')"),
    (("te_seed", "te_grid"), lambda v: v["te_model"] != "profile_random",
     "te_model = {te_model!r} (used by 'profile_random')"),
    (("te_seed2",), lambda v: v["te_model"] != "profile_random" or v["gear_type"] != "herringbone",
     "it seeds the second half of a herringbone with te_model 'profile_random' (here {gear_type!r}, "
     "{te_model!r})"),
    (("stagger",), lambda v: v["gear_type"] != "herringbone", "gear_type = {gear_type!r} (used by 'herringbone')"),
    (_HYPOID, lambda v: v["gear_type"] != "hypoid", "gear_type = {gear_type!r} (used by 'hypoid')"),
    (_PARALLEL_ONLY, lambda v: v["gear_type"] == "hypoid",
     "gear_type = 'hypoid': its geometry comes from the hypoid blank data or the tca_file, its mesh stiffness from "
     "k_tooth_pair or the table, and it has 6-DOF bodies"),
    (("contact_ratio", "k_tooth_pair", "R_lengthwise"), lambda v: v["gear_type"] == "hypoid" and v["tca_file"] != "",
     "tca_file = {tca_file!r} is given: the table sets the contact ratio, the tooth-pair stiffness and the radii"),
    (("T_drive",), lambda v: v["drive_mode"] == "speed_pi", "drive_mode = 'speed_pi' (the PI sets the torque)"),
    (("T_drive_start",), lambda v: v["drive_mode"] != "torque_ramp",
     "drive_mode = {drive_mode!r} (used by 'torque_ramp')"),
    (("w_start", "w_end", "kp", "ki", "tau_max", "w_base", "drive_sample_time", "speed_filter_time"),
     lambda v: v["drive_mode"] != "speed_pi", "drive_mode = {drive_mode!r} (used by 'speed_pi')"),
    (("speed_filter_time",), lambda v: v["drive_mode"] == "speed_pi" and v["drive_sample_time"] == 0,
     "drive_sample_time = 0 (the continuous PI acts on the unfiltered speed; the filter belongs to the "
     "sampled controller)"),
    (("t_ramp_start", "t_ramp_end"), lambda v: v["drive_mode"] == "torque",
     "drive_mode = 'torque' (used by 'speed_pi' and 'torque_ramp')"),
]


def without_effect(values: Mapping[str, Any], names) -> list[tuple[str, str]]:
    """(name, reason) for each of ``names`` (parameters the user set) whose value has no effect with
    the resolved ``values``: another parameter takes precedence, or a model choice leaves it unused."""
    names = set(names)
    out = []
    seen = set()
    for params, test, reason in PRECEDENCE:
        hit = [n for n in params if n in names and n not in seen]
        if hit and test(values):
            text = reason.format(**values)
            out.extend((n, text) for n in hit)
            seen.update(hit)
    order = {p.name: i for i, p in enumerate(PARAMETERS_LIST)}
    return sorted(out, key=lambda x: order[x[0]])


def docs_table() -> str:
    """Markdown table of every parameter (used for docs/parameters.md)."""
    rows = ["| name | unit | default | allowed | description |", "|---|---|---|---|---|"]
    for p in PARAMETERS_LIST:
        rows.append(f"| `{p.name}` | {p.unit} | {p.default!r} | {p.allowed()} | {p.fmu_description()} |")
    return "\n".join(rows)
