"""Options that mirror the source studies' modelling choices (issue 10):

* ``damping_convention``: c = 2 xi sqrt(k m) (ours) or c = xi sqrt(k m) (seed 003 read as
  c/(m omega_n)); the mesh damping by hand, and the hysteresis band it opens in the marine sweep;
* ``friction_sign_width``: tanh(v_s / eps) instead of sgn(v_s) (seed 004 uses the ideal sign);
  hand values and the eps -> 0 limit (the kernel/oracle agreement is in test_reference_agreement);
* the seed-mirroring cases ``herringbone_marine_seed003`` and ``herringbone_accel_seed004``.
"""
from __future__ import annotations

import math
import subprocess
import sys
import warnings

import numpy as np
import pytest

from gearmesh_fmu.friction import friction_direction
from gearmesh_fmu.model import build_model
from gearmesh_fmu.parameters import ParameterError, resolve
from gearmesh_fmu.reference import ReferenceOracle
from gearmesh_fmu.simulation import Simulator
from gearmesh_fmu.studies import sweep

warnings.filterwarnings("ignore", message="profile shifts")


# ------------------------------------------------------------------ damping_convention
def _mesh_damping_by_hand(p, factor):
    """c = factor xi sqrt(k_m m_n), m_n = m_e / cos^2 beta_b, m_e = 1/(r_b1^2/J1 + r_b2^2/J2), from
    the textbook helical relations (fourier stiffness: k_mean = k_mesh_fourier)."""
    an, b = math.radians(p["alpha_n_deg"]), math.radians(p["beta_deg"])
    at = math.atan(math.tan(an) / math.cos(b))
    rb1 = p["z_pinion"] * p["m_n"] / (2 * math.cos(b)) * math.cos(at)
    rb2 = p["z_gear"] * p["m_n"] / (2 * math.cos(b)) * math.cos(at)
    bb = math.asin(math.sin(b) * math.cos(an))
    m_e = 1.0 / (rb1 ** 2 / p["J_pinion"] + rb2 ** 2 / p["J_gear"])
    return factor * p["damping_ratio"] * math.sqrt(p["k_mesh_fourier"] * m_e / math.cos(bb) ** 2)


@pytest.mark.parametrize("case,factor", [("herringbone_marine", 2.0), ("herringbone_marine_seed003", 1.0)])
def test_mesh_damping_by_hand(case, factor):
    p = resolve(case)
    m = build_model(p)
    c = _mesh_damping_by_hand(p, factor)
    assert m.c_mesh == pytest.approx(c, rel=1e-9)
    # the oracle and the kernel read the same damping per unit stiffness
    assert ReferenceOracle(m).c_per_k == pytest.approx(c / m.k_mean, rel=1e-12)
    assert m.rp[list(__import__("gearmesh_fmu.kernel", fromlist=["RP_NAMES"]).RP_NAMES).index("c_per_k")] \
        == pytest.approx(c / m.k_mean, rel=1e-12)


def test_damping_convention_bad_value():
    with pytest.raises(ParameterError, match="damping_convention.*two_xi.*xi"):
        resolve("herringbone_marine", overrides=dict(damping_convention="half"))
    p = subprocess.run([sys.executable, "-m", "gearmesh_fmu.cli", "simulate", "--case", "herringbone_marine",
                        "--set", "damping_convention=half", "--t-end", "1e-3"], capture_output=True, text=True)
    assert p.returncode == 2 and "damping_convention" in p.stderr and "Traceback" not in p.stderr


def test_seed003_reading_opens_the_hysteresis_band():
    """With c = xi sqrt(k m) (half our damping) the marine sweep (no friction) becomes multivalued
    near the source study's jump (0.89): up and down sweeps on a 0.005 grid, 40 + 20 mesh periods
    per point (measured: up-jump 0.8825, down-jump 0.8325, band 0.05; the full study grid gives
    the same)."""
    cfg = {"case": "herringbone_marine_seed003", "overrides": {},
           "omegas": sweep.omega_grid(0.825, 0.895, 0.005, extra=()).tolist(),
           "transient_periods": 40, "record_periods": 20, "samples_per_period": 64, "friction": "xu"}
    om = cfg["omegas"]
    ru = sweep.run_chain({"friction": "none", "omegas": om}, cfg)
    rd = sweep.run_chain({"friction": "none", "omegas": om[::-1]}, cfg)
    up = dict(zip(np.round(ru["omega"], 6), ru["Delta_pp"]))
    dn = dict(zip(np.round(rd["omega"], 6), rd["Delta_pp"]))
    # independent of the detector: two responses at 0.85 and 0.875 (the lower branch < 0.4, the
    # resonant branch > 0.7), one at the ends of the grid
    for o in (0.85, 0.875):
        assert up[o] < 0.4 and dn[o] > 0.7, (o, up[o], dn[o])
    for o in (0.825, 0.895):
        assert abs(up[o] - dn[o]) < 0.02 * max(up.values()), (o, up[o], dn[o])
    h = sweep.hysteresis(ru["omega"], ru["Delta_pp"], rd["omega"], rd["Delta_pp"])
    assert h["hysteresis"] and not h["band_is_lower_bound"]
    assert 0.875 <= h["jump_up_sweep_omega"] <= 0.89
    assert 0.825 <= h["jump_down_sweep_omega"] <= 0.845
    assert 0.03 <= h["band"] <= 0.065


# ------------------------------------------------------------------ friction_sign_width
def test_friction_direction_hand_values():
    assert friction_direction(0.1, 0.2) == pytest.approx(math.tanh(0.5), rel=1e-15)
    assert friction_direction(-3.0, 1.0) == pytest.approx(-0.9950547536867305, rel=1e-14)
    assert friction_direction(0.0, 0.0) == 0.0 and friction_direction(1e-30, 0.0) == 1.0
    assert friction_direction(-1e-30, 0.0) == -1.0


def _run_constant(eps):
    p = resolve("helical_stickslip", overrides=dict(friction_model="constant", mu_const=0.1,
                                                    friction_sign_width=eps, stick_slip=False))
    s = Simulator(p)
    s.initialize(p["T_drive"], 0.0)
    return s.run(3e-3, 2e-5)


def test_regularised_sign_tends_to_the_ideal_sign():
    """eps -> 0: the run tends to the one with the ideal sign (located reversals).  The friction
    drives x_pinion directly, so its relative RMS difference is the sensitive measure (measured
    0.081, 0.062, 0.005 at eps = 0.1, 0.01, 0.001 m/s)."""
    r0 = _run_constant(0.0)

    def rel(r, k):
        return float(np.sqrt(np.mean((r[k] - r0[k]) ** 2)) / np.sqrt(np.mean(r0[k] ** 2)))

    d = [rel(_run_constant(e), "x_pinion") for e in (0.1, 0.01, 0.001)]
    assert d[0] > d[1] > d[2] and d[0] > 0.03 and d[2] < 0.01, d


def test_regularised_sign_with_stick_slip_is_an_error():
    p = resolve("helical_stickslip", overrides=dict(stick_slip=True, friction_sign_width=0.01))
    with pytest.raises(ParameterError, match="friction_sign_width.*stick_slip"):
        build_model(p)


# ------------------------------------------------------------------ the seed-004 run-up case
def test_seed004_case_has_no_damping_and_a_constant_torque():
    p = resolve("herringbone_accel_seed004", overrides=dict(te_model="none"))
    s = Simulator(p)
    s.initialize(p["T_drive"], 0.0)
    r = s.run(5e-3, 1e-4)
    assert np.all(r["W_damping"] == 0.0)
    assert np.all(r["tau_drive"] == p["T_drive"])
    # accelerating: mean d(w1)/dt from the rigid-body balance (T_d - T_l r1/r2) / J_eff, by hand
    m = s.model
    ratio = m.geo.r_b2 / m.geo.r_b1
    J_eff = m.J_pinion + m.J_gear / ratio ** 2
    w2 = p["w_pinion_start"] / ratio
    alpha = (p["T_drive"] - p["load_c2"] * w2 * w2 / ratio) / J_eff
    slope = np.polyfit(r["t"], r["w_pinion"], 1)[0]
    assert slope == pytest.approx(alpha, rel=0.05)
