"""Robustness inside the declared parameter ranges (issue 14): no NaN, no hang, clear refusals.

The named cases of the issue are regression tests here; the property-based sweep over the
declared ranges is ``test_fuzz.py``, the FMU-level cases and the instantiate/free soak are in
``test_fmu_robustness.py``.
"""
from __future__ import annotations

import math
import time
import warnings

import numpy as np
import pytest

from gearmesh_fmu import kernel as K
from gearmesh_fmu.model import build_model
from gearmesh_fmu.parameters import ParameterError, resolve
from gearmesh_fmu.simulation import Simulator, simulate

pytestmark = pytest.mark.filterwarnings("ignore:profile shifts")

FRICTION_OUTPUTS = ("F_friction", "M_friction_pinion", "M_friction_gear", "mu_mean", "P_loss")


# ------------------------------------------------------------------------------------------------
# item 4: the stick solve with a singular stick matrix
# ------------------------------------------------------------------------------------------------
def _kernel_stick_solve(A, b):
    n = A.shape[0]
    nc = n + 3  # the work array is larger than the stuck set, as in the kernel
    Aw = np.zeros((nc + 1, 2 * nc + 3))  # kernel.work_arrays' layout: right-hand side in the last row
    Aw[:n, :n] = A
    Aw[nc, :n] = b
    rank = K.stick_solve(Aw, n)
    return Aw[nc, :n].copy(), rank


@pytest.mark.parametrize("n, rank, consistent", [(1, 1, True), (2, 2, True), (6, 6, True), (9, 3, True),
                                                 (9, 3, False), (30, 6, False), (5, 1, True)])
def test_stick_solve_is_the_minimum_norm_least_squares_solution(n, rank, consistent):
    """kernel.stick_solve against numpy's pseudo-inverse: A = G W G^T with n rows of rank r (the
    stuck contacts' friction vectors, W the inverse masses), a right-hand side in A's range or not
    (least squares)."""
    rng = np.random.default_rng(100 * n + rank)
    G = rng.standard_normal((n, rank)) @ rng.standard_normal((rank, 8))
    W = np.diag(rng.uniform(0.1, 10.0, 8))
    A = G @ W @ G.T
    b = G @ rng.standard_normal(8) if consistent else rng.standard_normal(n)
    f, r = _kernel_stick_solve(A, b)
    f_ref = np.linalg.pinv(A, rcond=1e-10) @ b
    assert r == rank
    assert np.all(np.isfinite(f))
    np.testing.assert_allclose(f, f_ref, rtol=0, atol=1e-10 * np.abs(f_ref).max())
    if consistent:
        np.testing.assert_allclose(A @ f, b, rtol=0, atol=1e-9 * np.abs(b).max())


def test_stick_matrix_of_a_herringbone_is_singular_and_solved():
    """The stick matrix of every contact of a herringbone in mesh, A_ab = g_a . M^-1 g_b assembled
    here from the model's group vectors, is singular (60 contacts, rank <= the DOFs); the kernel's
    solution is numpy's minimum-norm one, and a right-hand side of mirrored twins gives mirrored
    forces."""
    from gearmesh_fmu.model import build_model, contact_positions
    m = build_model(resolve(overrides=dict(gear_type="herringbone")))
    s, _ = contact_positions(m, 0.0)
    act = (s[0] >= 0) & (s[0] <= m.r("g_alpha"))
    V = m.gtab[m.ginfo[m.ci[:, K.CI_GROUP], K.GI_OFF]]
    a, bb = s[0], m.cs[:, K.CS_B]
    G = (V[:, K.GV_G0] + a[:, None] * V[:, K.GV_G1] + bb[:, None] * (V[:, K.GV_G2] + bb[:, None] * V[:, K.GV_G3]))
    G = G[act] * m.cs[act, K.CS_NU][:, None]
    A = G @ np.diag(m.minv) @ G.T
    assert act.sum() > m.n_dof and np.linalg.matrix_rank(A) < act.sum()
    rng = np.random.default_rng(3)
    b = G @ rng.standard_normal(m.n_dof)
    f, r = _kernel_stick_solve(A, b)
    f_ref = np.linalg.pinv(A, rcond=1e-10) @ b
    assert r == np.linalg.matrix_rank(A, tol=1e-10 * np.abs(A).max())
    np.testing.assert_allclose(f, f_ref, rtol=0, atol=1e-9 * np.abs(f_ref).max())
    np.testing.assert_allclose(A @ f, b, rtol=0, atol=1e-9 * np.abs(b).max())


@pytest.mark.parametrize("gear_type", ["helical", "herringbone"])
def test_start_from_rest_with_stick_slip_has_finite_friction_outputs(gear_type):
    """Issue 14 item 4: a herringbone with stick-slip gave NaN F_friction, M_friction_*, mu_mean and
    P_loss at t = 0 (every contact starts stuck, the stick matrix is singular)."""
    p = resolve(overrides=dict(gear_type=gear_type, stick_slip=True, t_end=2e-3, dt_output=2e-4))
    r = simulate(p)
    for k in FRICTION_OUTPUTS:
        assert np.all(np.isfinite(r[k])), (k, r[k][:3])
    sim = Simulator(p)
    sim.use_input_torques()
    sim.initialize(p["T_drive"], 0.0)
    out = sim.outputs()  # what the FMU reports right after initialisation
    assert all(math.isfinite(out[k]) for k in FRICTION_OUTPUTS), out


@pytest.mark.parametrize("gear_type", ["helical", "herringbone"])
def test_balanced_start_from_rest_stays_stuck_and_at_rest(gear_type):
    """Drive and load torques in static balance from rest: every loaded contact sticks, the needed
    friction is ~0 and the gears stay at rest (before the fix the herringbone's NaN stick forces
    released every contact and set it moving at 0.026 rad/s)."""
    p = resolve(overrides=dict(gear_type=gear_type, stick_slip=True, T_drive=1000.0,
                               load_tau0=1000.0 * 69 / 29, t_end=2e-3, dt_output=5e-4))
    r = simulate(p)
    n_loaded = r["n_contacts"][0]
    assert n_loaded > 2 and np.all(r["n_stuck"] == n_loaded)
    assert np.max(np.abs(r["w_pinion"])) < 1e-12
    assert np.max(np.abs(r["F_friction"])) < 1e-9 * r["F_mesh"][0]
    assert np.max(r["mu_mean"]) < 1e-12


# ------------------------------------------------------------------------------------------------
# item 5: every refusal is a ParameterError naming the parameter
# ------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("overrides, name", [
    (dict(face_width=5e-324), "face_width"),          # was ZeroDivisionError (c_mesh / k_mean)
    (dict(face_width=2.2e-313), "face_width"),        # was scipy LinAlgError in eigh
    (dict(k_scale=5e-324), "k_scale"),
    (dict(k_mesh_fourier=1e-300, stiffness_model="fourier"), "k_mesh_fourier"),
    (dict(m_n=1e-300), "m_n"),
    (dict(h_max=1e-300), "h_max"),
    (dict(alpha_n_deg=10.0), "alpha_n_deg"),          # its declared minimum: interference
    (dict(m_pinion=1e-300), "m_pinion"),              # was LinAlgError
    (dict(J_gear=1e-9), "J_gear"),
    (dict(w_pinion_start=1e5), "w_pinion_start"),     # tip at 1.15e4 m/s
    (dict(drive_mode="speed_pi", w_end=-2e4), "w_end"),
    (dict(te_model="sine", te_amplitude=1e-3), "te_amplitude"),
    (dict(backlash=0.01, m_n=0.005), "backlash"),
    (dict(drive_mode="speed_pi", ki=1e12), "ki"),     # a PI loop far faster than the mesh modes
    (dict(stick_slip=True, stick_stabilization=1e8), "stick_stabilization"),
    (dict(dt_output=1e-12, t_end=1.0), "dt_output"),  # 1e12 output rows
    (dict(x_pinion_shift=-1.5, ha_star=0.5, z_pinion=5, x_gear_shift=-1.5), "x_pinion_shift"),
    # found by the sweep in the hypoid's parameters: brentq sign error, ZeroDivisionError
    (dict(gear_type="hypoid", R_lengthwise=5e-324), "R_lengthwise"),
    (dict(gear_type="hypoid", k_tooth_pair=5e-324), "k_tooth_pair"),
    (dict(gear_type="hypoid", offset=5e-324), "offset"),
])
def test_refusals_name_the_parameter(overrides, name):
    with pytest.raises(ParameterError) as ei:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            simulate(resolve(overrides=dict(overrides, t_end=overrides.get("t_end", 1e-4))))
    assert name in str(ei.value), str(ei.value)


def test_declared_minimum_of_alpha_n_runs_with_enough_shift():
    """alpha_n_deg = 10 is a usable value: with a positive pinion shift the pair meshes and runs."""
    r = simulate(resolve(overrides=dict(alpha_n_deg=10.0, x_pinion_shift=0.5, w_pinion_start=100.0,
                                        t_end=2e-3, dt_output=1e-3)))
    assert np.all(np.isfinite(r["F_mesh"])) and r["F_mesh"][-1] > 0


# ------------------------------------------------------------------------------------------------
# item 2: runs that never ended
# ------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("overrides, name", [
    # herringbone with m_n 1 mm and T_drive -1e7 N.m: 165 GPa nominal contact pressure
    (dict(gear_type="herringbone", m_n=0.001, T_drive=-1e7), "T_drive"),
    # T_drive 1.7e6 with load_tau0 -6.1e6: 13.8 GPa under T_drive alone
    (dict(T_drive=1.7e6, load_tau0=-6.1e6), "T_drive"),
    (dict(T_drive=1000.0, load_tau0=-6.1e6), "load_tau0"),
    (dict(drive_mode="torque_ramp", T_drive_start=0.0, T_drive=5e6), "T_drive"),
])
def test_meaningless_torques_are_refused_up_front(overrides, name):
    t0 = time.perf_counter()
    with pytest.raises(ParameterError, match="GPa") as ei:
        simulate(resolve(overrides=dict(overrides, w_pinion_start=100.0, t_end=5 * 2 * math.pi / (29 * 100))))
    assert name in str(ei.value), str(ei.value)
    assert time.perf_counter() - t0 < 5.0


def test_nominal_hertz_pressure_against_hand_value():
    """The refusal's pressure, by hand for the default pair: F_n = T / (r_b1 cos beta_b) on the mean
    contact-line length eps_alpha b / cos beta_b, pitch-point radii r_b tan(alpha_wt) / cos beta_b."""
    from gearmesh_fmu.limits import nominal_hertz_pressure
    from gearmesh_fmu.model import build_model
    m = build_model(resolve())
    g = m.geo
    cb = math.cos(g.beta_b)
    w = 1000.0 / (g.r_b1 * cb) / (g.eps_alpha * g.b / cb)
    r1, r2 = g.r_b1 * math.tan(g.alpha_wt) / cb, g.r_b2 * math.tan(g.alpha_wt) / cb
    E_star = 1.0 / (2 * (1 - 0.3 ** 2) / 206e9)
    ph = math.sqrt(w * E_star / (math.pi * r1 * r2 / (r1 + r2)))
    assert nominal_hertz_pressure(m, 1000.0) == pytest.approx(ph, rel=1e-12)
    assert 0.2e9 < ph < 0.6e9  # a plausible nominal stress for 1 kN.m on this pair


def _residual(r):
    E = r["E_kinetic"] + r["E_elastic"]
    res = r["W_in"] - r["W_out"] - (E - E[0]) - (r["W_friction"] + r["W_damping"] + r["W_switch"]
                                                 + r["W_excitation"])
    big = max(float(np.abs(r[k]).max()) for k in ("W_in", "W_out", "W_friction", "W_damping", "E_kinetic",
                                                   "E_elastic"))
    return float(np.abs(res).max()) / big


# ------------------------------------------------------------------------------------------------
# item 3: the energy balance at high damping (the step resolves the damped system's eigenvalues)
# ------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("case, overrides", [
    (None, dict(damping_ratio=5.0)),                            # was 4.1 %
    (None, dict(damping_ratio=10.0)),                           # was 6.4 %
    (None, dict(bearing_damping_ratio=10.0, face_width=0.005)),  # was ~100 %
    ("herringbone_marine", dict(damping_ratio=10.0, bearing_damping_ratio=10.0)),
    ("hypoid", dict(damping_ratio=10.0, bearing_damping_ratio=10.0)),
])
def test_energy_balance_closes_at_high_damping(case, overrides):
    """Five mesh periods at 100 rad/s: the balance closes to 1e-7 of the largest energy term (the
    issue measured 4-100 % with a step from the undamped frequencies only)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        p = resolve(case, overrides=dict(overrides, w_pinion_start=100.0))
        sim = Simulator(p)
        t_end = 5 * 2 * math.pi / (p["z_pinion"] * 100.0)
        sim.initialize(p["T_drive"] if p["drive_mode"] == "torque" else 0.0, 0.0)
        r = sim.run(t_end, t_end / 50)
    assert np.all(np.isfinite(r["F_mesh"]))
    assert _residual(r) <= 1e-7


def test_load_law_faster_than_the_step_is_refused():
    """load_c2 = 8e6 with damping_ratio 6.5 (the issue: residual 111 %): the load law's damping
    2 c2 |w| on the load inertia is a rate the step cannot follow -- refused naming load_c2."""
    with pytest.raises(ParameterError, match="load_c2 = 8000000.0"):
        Simulator(resolve(overrides=dict(load_c2=8e6, damping_ratio=6.5, w_pinion_start=100.0)))


def test_steep_xu_fit_is_refused_and_a_flatter_one_balances():
    """Found by the sweep: helical_hshl made helical with xu_b1 = -1 (mu x 2700: the fit saturates
    at mu_cap within |SR| ~ 1e-4) started at -1 rad/s ran with an energy residual of 2.1 % -- the
    friction slope at the sliding's zero is a damper the step does not resolve.  Refused, naming
    the xu coefficients; xu_b1 = -6 (slope 8, below the limit 10) closes the balance to 1e-6."""
    from gearmesh_fmu.limits import XU_SLOPE_MAX
    ov = dict(gear_type="helical", w_pinion_start=-1.0, t_end=0.05, dt_output=0.01)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with pytest.raises(ParameterError, match="xu_b1 = -1.0.*slope") as ei:
            Simulator(resolve("helical_hshl", overrides=dict(ov, xu_b1=-1.0)))
        assert f"allowed <= {XU_SLOPE_MAX:g}" in str(ei.value)
        p = resolve("helical_hshl", overrides=dict(ov, xu_b1=-6.0))
        sim = Simulator(p)
        sim.initialize(p["T_drive"], 0.0)
        r = sim.run()
    assert _residual(r) <= 1e-6


def test_hypoid_limits_and_hertz_pressure_by_hand():
    """Hypoid: the mean normal module 2 r1m cos(psi1) / z1 sets the displacement limit, the outer
    pitch radius plus one module the tip-speed limit, and the nominal pressure is that of
    contact_ratio Hertzian point contacts, p0 = (6 F E*^2 / (pi^3 Rx Ry))^(1/3)."""
    from gearmesh_fmu.limits import V_TIP_MAX, nominal_hertz_pressure, set_runaway_limits
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        m = build_model(resolve("hypoid"))
    g = m.geo
    set_runaway_limits(m)
    mn = 2 * g.r1m * math.cos(g.psi1) / g.z1
    d = mn + m.params["backlash"]
    assert m.r("d_lim") == pytest.approx(d, rel=1e-12)
    ra1 = g.r1m * (g.A1m + g.face_width / 2) / g.A1m + mn
    assert m.vlim[m.dof("theta_pinion")] == pytest.approx(V_TIP_MAX / ra1, rel=1e-12)
    p = m.params
    E_star = 1.0 / ((1 - p["nu_pinion"] ** 2) / p["E_pinion"] + (1 - p["nu_gear"] ** 2) / p["E_gear"])
    F = 500.0 / g.r_b1 / g.eps_alpha
    p0 = (6 * F * E_star ** 2 / (math.pi ** 3 * g.Rx * g.Ry)) ** (1 / 3)
    assert nominal_hertz_pressure(m, 500.0) == pytest.approx(p0, rel=1e-12)
    assert 0.3e9 < p0 < 3e9


def test_speed_runaway_stops_with_the_speed_named_and_keeps_the_rows():
    """Drive and (negative) load torque both accelerate the pair: it stops at the first step beyond
    the tip-speed limit, within a bounded time, with the rows up to the stop."""
    from gearmesh_fmu.limits import V_TIP_MAX
    from gearmesh_fmu.simulation import RunawayError
    p = resolve(overrides=dict(T_drive=1e5, load_tau0=-1e5, t_end=1.0, dt_output=1e-3))
    sim = Simulator(p)
    sim.initialize(p["T_drive"], 0.0)
    t0 = time.perf_counter()
    with pytest.raises(RunawayError, match="speed of theta_pinion") as ei:
        sim.run()
    assert time.perf_counter() - t0 < 20.0
    w_lim = V_TIP_MAX / sim.model.geo.r_a1
    assert abs(sim.y[sim.model.iy_w_pinion]) > w_lim  # stopped beyond the limit ...
    rows = ei.value.result
    assert 0 < len(rows["t"]) < 1000 and np.all(np.abs(rows["w_pinion"]) <= w_lim)  # ... not before
    assert np.all(np.isfinite(rows["F_mesh"]))
    assert rows["t"][-1] <= sim.t


def test_displacement_runaway_names_the_bearing():
    """A bearing far too soft for the mesh force: the pinion leaves the mesh (start undeflected)."""
    from gearmesh_fmu.simulation import RunawayError
    p = resolve(overrides=dict(start_static=False, k_y_pinion=1e3, t_end=0.5, dt_output=1e-3))
    with pytest.raises(RunawayError, match="y_pinion.*k_y_pinion"):
        simulate(p)
    # with the static start the same set is refused before integrating
    with pytest.raises(ParameterError, match="y_pinion"):
        simulate(resolve(overrides=dict(k_y_pinion=1e3, t_end=0.5)))


def test_work_limit_stops_a_stalled_integration():
    """The work limit (steps per nominal step beyond slice events and rows): with it set to almost
    nothing, the state events of a rattling backlash run exceed it and the run stops naming it."""
    from gearmesh_fmu.simulation import RunawayError
    sim = Simulator(resolve("herringbone_marine", overrides=dict(w_pinion_start=150.0, t_end=0.02)))
    sim.model.rp[K.RP_NAMES.index("work_lim")] = 1e-6
    sim.initialize(sim.p["T_drive"], 0.0)
    with pytest.raises(RunawayError, match="stalled"):
        sim.run(0.02, 1e-4)


def test_chattering_reversals_stop_on_the_work_limit_in_bounded_time():
    """Found by the sweep: a hypoid from rest with a 1e13 N/m gear bearing (step 0.3 us) and a
    distorted xu fit (xu_b8 = -100) locates ~20 friction reversals per nominal step with ~4
    event-location iterations each; the iterations were not counted as work and the 3 ms request
    ran for 30 s.  Now it stops naming the stall, with the iterations in the count."""
    from gearmesh_fmu.simulation import RunawayError
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        p = resolve("hypoid", overrides=dict(k_x_gear=1e13, xu_b8=-100.0, w_pinion_start=0.0))
        sim = Simulator(p)
        sim.initialize(p["T_drive"], 0.0)
        sim.run(2e-5, 1e-5)  # compiled code loaded before the timing
        t0 = time.perf_counter()
        with pytest.raises(RunawayError, match="stalled: .* steps and event-location iterations"):
            sim.run(3e-3, 1.5e-4)
    assert time.perf_counter() - t0 < 8.0
    assert sim.stats()["retries"] > sim.stats()["state_events"]


def test_runaway_check_kernel_codes():
    """kernel.runaway: 0 inside the limits, 1 a DOF speed, 2 a DOF displacement or a contact's mesh
    deflection, 3 the work; a 0 limit is off."""
    m = build_model(resolve())
    n = m.n_dof
    y = np.zeros(m.ny)
    cw = np.zeros((m.n_contacts, K.N_CW))
    mi = np.zeros((m.n_contacts, 3), dtype=np.int64)
    rp = m.rp.copy()
    dofv = np.zeros((K.N_DV, n))
    assert K.runaway(y, m.ip, rp, dofv, cw, mi, 1e12, 1.0) == 0  # every limit off
    jw, jy = m.dof("theta_pinion"), m.dof("y_gear")
    dofv[K.DV_VLIM, jw] = 10.0
    dofv[K.DV_QLIM, jy] = 1e-3
    rp[K.RP_D_LIM] = 2e-3
    rp[K.RP_WORK_LIM] = 12.0
    assert K.runaway(y, m.ip, rp, dofv, cw, mi, 0.0, 1.0) == 0
    y[m.iy_v(jw)] = -10.1
    assert K.runaway(y, m.ip, rp, dofv, cw, mi, 0.0, 1.0) == 1
    y[m.iy_v(jw)] = 0.0
    y[m.iy_v(jy)] = 1e9  # no speed limit on a translation
    y[m.iy_phi(jw)] = 1e9  # nor a displacement limit on a spin deviation
    assert K.runaway(y, m.ip, rp, dofv, cw, mi, 0.0, 1.0) == 0
    y[m.iy_phi(jy)] = 1.1e-3
    assert K.runaway(y, m.ip, rp, dofv, cw, mi, 0.0, 1.0) == 2
    y[m.iy_phi(jy)] = 0.0
    cw[3, K.CW_DEL] = -2.1e-3  # a contact deflected beyond d_lim: counts only while in mesh
    assert K.runaway(y, m.ip, rp, dofv, cw, mi, 0.0, 1.0) == 0
    mi[3, K.MI_ACTIVE] = 1
    assert K.runaway(y, m.ip, rp, dofv, cw, mi, 0.0, 1.0) == 2
    mi[3, K.MI_ACTIVE] = 0
    assert K.runaway(y, m.ip, rp, dofv, cw, mi, 12.0 * (K.WORK_BURST + 1e6) + 1, 1e6) == 3
    assert K.runaway(y, m.ip, rp, dofv, cw, mi, 12.0 * (K.WORK_BURST + 1e6) - 1, 1e6) == 0
    assert K.runaway(y, m.ip, rp, dofv, cw, mi, 12.0 * (K.WORK_BURST + 1.0) - 1, 1.0) == 0  # a burst


def test_runaway_limits_per_dof():
    """limits.set_runaway_limits: tip-speed limits on the spins (r_a1 on the pinion side, r_a2 on
    the gear side), one module plus the backlash on every translation, none on spin deviations."""
    from gearmesh_fmu.limits import V_TIP_MAX, set_runaway_limits
    m = build_model(resolve(overrides=dict(backlash=1e-4, J_input=0.2)))
    set_runaway_limits(m)
    g = m.geo
    d = g.m_n + 1e-4
    for j, name in enumerate(m.dof_names):
        if name in ("theta_pinion", "theta_input"):
            assert m.vlim[j] == pytest.approx(V_TIP_MAX / g.r_a1) and m.qlim[j] == 0
        elif name == "theta_gear":
            assert m.vlim[j] == pytest.approx(V_TIP_MAX / g.r_a2) and m.qlim[j] == 0
        else:
            assert m.vlim[j] == 0 and m.qlim[j] == pytest.approx(d)
    assert m.r("d_lim") == pytest.approx(d)
