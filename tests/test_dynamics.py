"""Dynamics of the compiled model (SPEC 9, 11): equilibrium, rigid limit, energy, free vibration,
step convergence, stick-slip off == sliding, state save/restore.

Independent references:
* statics: T_drive = F_n cos(beta_b) r_b1 (SPEC 9 theta-equation at rest), herringbone symmetry;
* kinematics: w2/w1 = z1/z2 of rigid gears;
* energy: the SPEC 11 balance; W_in, W_out recomputed as T * (angle travelled) for constant torques;
* free vibration: eigenvalues of an 8-DOF M, K built here from SPEC 9's equations (and compared
  with model.natural_frequencies), against FFT peaks of the simulated free response;
* convergence: the same run at step h and h/2.
"""
from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from scipy.linalg import eigh
from scipy.signal import find_peaks

import _layout as L
from gearmesh_fmu import kernel as K
from gearmesh_fmu.geometry import build_geometry
from gearmesh_fmu.model import natural_frequencies
from gearmesh_fmu.parameters import resolve
from gearmesh_fmu.simulation import Simulator

pytestmark = pytest.mark.filterwarnings("ignore:profile shifts")

T_DRIVE = 1000.0


def make(case="helical_stickslip", T=T_DRIVE, TL=None, init=True, **ov):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        g = build_geometry(resolve(case, overrides=ov))
        TL = T * g.r_b2 / g.r_b1 if TL is None else TL
        p = resolve(case, overrides=dict(load_tau0=TL, **ov))
        sim = Simulator(p)
    if init:
        sim.initialize(T, TL)
    return sim


# ------------------------------------------------------------------ static equilibrium
@pytest.fixture(scope="module")
def steady_nofriction():
    sim = make(friction_model="none", te_model="none", w_pinion_start=100.0)
    return sim, sim.run(0.05, 1e-5)


def test_static_equilibrium_mesh_force(steady_nofriction):
    sim, r = steady_nofriction
    g = sim.model.geo
    # 0.05 s at 100 rad/s: ~23 mesh cycles
    Fm = r["F_mesh"].mean()
    assert Fm * math.cos(g.beta_b) * g.r_b1 == pytest.approx(T_DRIVE, rel=5e-3)
    # the gear side too: T_load = F cos(beta_b) r_b2
    assert Fm * math.cos(g.beta_b) * g.r_b2 == pytest.approx(T_DRIVE * g.r_b2 / g.r_b1, rel=5e-3)


def test_static_equilibrium_at_rest():
    """At rest the static start must be an exact equilibrium: nothing moves, F cos(beta_b) r_b1 = T."""
    sim = make(friction_model="none", te_model="none", w_pinion_start=0.0)
    g = sim.model.geo
    r = sim.run(0.005, 1e-4)
    assert r["F_mesh"] * math.cos(g.beta_b) * g.r_b1 == pytest.approx(np.full(r["t"].size, T_DRIVE), rel=1e-6)
    assert np.abs(r["w_pinion"]).max() < 1e-6


def test_no_friction_no_x_motion_exactly(steady_nofriction):
    """SPEC 11 / seed 004: without friction nothing acts along x, so x_j must stay exactly 0."""
    sim, r = steady_nofriction
    assert np.all(r["F_friction"] == 0.0)
    assert np.all(r["x_pinion"] == 0.0), f"max |x_pinion| = {np.abs(r['x_pinion']).max():.3g} m"
    assert np.all(r["x_gear"] == 0.0), f"max |x_gear| = {np.abs(r['x_gear']).max():.3g} m"


def test_no_friction_no_x_motion_without_static_start():
    sim = make(friction_model="none", te_model="none", w_pinion_start=100.0, start_static=False)
    r = sim.run(0.01, 1e-5)
    assert np.all(r["x_pinion"] == 0.0) and np.all(r["x_gear"] == 0.0)


def test_herringbone_net_axial_force_zero():
    sim = make("herringbone_marine", T=1400.0, friction_model="none", te_model="none", backlash=0.0,
               w_pinion_start=100.0)
    r = sim.run(0.02, 1e-5)
    Fm = np.abs(r["F_mesh"])
    assert Fm.min() > 0
    assert np.all(np.abs(r["F_axial_net"]) <= 1e-9 * Fm)
    # and no axial motion of either body beyond rounding
    assert np.abs(r["z_pinion"]).max() < 1e-15 and np.abs(r["z_gear"]).max() < 1e-15
    g = sim.model.geo
    assert r["F_mesh"].mean() * math.cos(g.beta_b) * g.r_b1 == pytest.approx(1400.0, rel=5e-3)


def test_helical_axial_force_is_the_helix_component(steady_nofriction):
    """Single helix: F_axial_net = F_n sin(beta_b) (hand +1)."""
    sim, r = steady_nofriction
    g = sim.model.geo
    np.testing.assert_allclose(np.abs(r["F_axial_net"]), np.abs(r["F_mesh"]) * math.sin(g.beta_b), rtol=1e-12)


# ------------------------------------------------------------------ rigid kinematics
def test_rigid_kinematics_limit():
    errs = {}
    for ks in (1.0, 10.0, 100.0):
        sim = make(friction_model="none", te_model="none", w_pinion_start=100.0, k_scale=ks)
        r = sim.run(0.01, 1e-5)
        errs[ks] = float(np.abs(r["w_gear"] / r["w_pinion"] - 29 / 69).max())
    assert errs[10.0] < errs[1.0] and errs[100.0] < errs[10.0]
    assert errs[100.0] < errs[1.0] / 5
    assert errs[100.0] / (29 / 69) < 1e-4


# ------------------------------------------------------------------ energy balance
ENERGY_CASES = {
    "none": dict(friction_model="none"),
    "constant": dict(friction_model="constant"),
    "xu": dict(friction_model="xu"),
    "mixed": dict(friction_model="mixed"),
    "xu_stick_slow": dict(friction_model="xu", stick_slip=True, w_pinion_start=2.0),
    "mixed_stick_slow": dict(friction_model="mixed", stick_slip=True, w_pinion_start=2.0),
    "xu_stick_fast": dict(friction_model="xu", stick_slip=True, te_amplitude=10e-6),
    # options that mirror the source studies' choices (issue 10)
    "constant_sign_width": dict(friction_model="constant", friction_sign_width=0.05, stick_slip=False),
    "xu_pair_crossing_slow": dict(friction_model="xu", stick_slip=True, stick_model="pair_crossing",
                                  w_pinion_start=2.0),
    "xu_damping_convention_xi": dict(friction_model="xu", damping_convention="xi"),
}


@pytest.mark.parametrize("name", list(ENERGY_CASES))
def test_energy_balance(name):
    ov = dict(w_pinion_start=100.0, te_model="sine", te_amplitude=5e-6)
    ov.update(ENERGY_CASES[name])
    sim = make(**ov)
    g = sim.model.geo
    r = sim.run(0.02, 1e-5)
    E = r["E_kinetic"] + r["E_elastic"]
    lhs = r["W_in"] - r["W_out"] - (E - E[0])
    rhs = r["W_friction"] + r["W_damping"] + r["W_switch"] + r["W_excitation"]
    Win = r["W_in"][-1]
    assert Win > 0
    assert np.abs(lhs - rhs).max() <= 1e-4 * Win
    # independent: constant torques -> W = T * angle travelled
    TL = T_DRIVE * g.r_b2 / g.r_b1
    assert r["W_in"][-1] - r["W_in"][0] == pytest.approx(T_DRIVE * (r["phi_pinion"][-1] - r["phi_pinion"][0]),
                                                         rel=1e-9)
    assert r["W_out"][-1] - r["W_out"][0] == pytest.approx(TL * (r["phi_gear"][-1] - r["phi_gear"][0]), rel=1e-6)
    # dissipation terms are dissipative
    assert r["W_damping"][-1] >= 0 and r["W_friction"][-1] >= 0
    if "stick" in name and "slow" in name:
        assert r["stick_events"][-1] >= 1


def test_energy_balance_herringbone_backlash():
    """Herringbone with backlash, time-varying fourier stiffness and fourier TE (W_excitation, flank events)."""
    sim = make("herringbone_marine", T=1400.0, w_pinion_start=50.0)
    r = sim.run(0.02, 1e-5)
    E = r["E_kinetic"] + r["E_elastic"]
    lhs = r["W_in"] - r["W_out"] - (E - E[0])
    rhs = r["W_friction"] + r["W_damping"] + r["W_switch"] + r["W_excitation"]
    assert np.abs(lhs - rhs).max() <= 1e-4 * r["W_in"][-1]


# ------------------------------------------------------------------ free vibration
def independent_matrices(model):
    """8-DOF (theta1, theta2, x1, y1, z1, x2, y2, z2) M and K from SPEC 9 with a constant mesh stiffness."""
    p = model.params
    g = model.geo
    cb, sb = math.cos(g.beta_b), math.sin(g.beta_b)
    km = model.params["k_mesh_fourier"]
    a = np.array([g.r_b1 * cb, -g.r_b2 * cb, 0.0, cb, sb, 0.0, -cb, -sb])  # d delta / d q, hand +1
    Km = np.diag([0.0, 0.0] + [p[f"k_{d}_{b}"] for b in ("pinion", "gear") for d in "xyz"]) + km * np.outer(a, a)
    m1, m2 = L.mass(model, "x_pinion"), L.mass(model, "x_gear")
    M = np.diag([model.J_pinion, model.J_gear, m1, m1, m1, m2, m2, m2])
    return M, Km


@pytest.fixture(scope="module")
def free_vibration():
    sim = make(stiffness_model="fourier", k_mesh_fourier=1.5e9, k_eps1=0.0, k_eps2=0.0, k_eps3=0.0,
               friction_model="none", damping_ratio=0.0, bearing_damping_ratio=0.0, te_model="none",
               stick_slip=False, start_static=False, T=0.0, TL=0.0, init=False, steps_per_period=40.0)
    sim.initialize(0.0, 0.0)
    sim.y[L.q(sim.model, "y_pinion")] += 1e-6
    dt = 2e-5  # longer than the step, so that output instants do not shorten the steps
    r = sim.run(0.2, dt)
    return sim, r, dt


def test_free_vibration_eigen_reference(free_vibration):
    sim, r, dt = free_vibration
    M, Km = independent_matrices(sim.model)
    w2 = np.sort(eigh(Km, M, eigvals_only=True))
    assert abs(w2[0]) < 1e-6 * w2[-1]  # the rigid mode
    np.testing.assert_allclose(natural_frequencies(sim.model), np.sqrt(w2[1:]), rtol=1e-9)
    assert sim.model.k_mean == pytest.approx(1.5e9, rel=1e-12)


def test_free_vibration_frequencies(free_vibration):
    sim, r, dt = free_vibration
    M, Km = independent_matrices(sim.model)
    w2, V = eigh(Km, M)
    f_modes = np.sqrt(np.clip(w2, 0, None)) / (2 * np.pi)
    # modal content of the initial y1 displacement, seen in y1 and in the dte
    e = np.zeros(8); e[3] = 1e-6
    q0 = V.T @ M @ e
    g = sim.model.geo
    n = r["t"].size
    df = 1.0 / (n * dt)
    freqs = np.fft.rfftfreq(n, dt)
    for name, shape in (("y_pinion", V[3]), ("dte", g.r_b1 * V[0] - g.r_b2 * V[1])):
        x = r[name] - r[name].mean()
        X = np.abs(np.fft.rfft(x * np.hanning(n)))
        pk, _ = find_peaks(X, height=X.max() * 1e-3)
        f_pk = freqs[pk]
        contrib = np.abs(q0 * shape)
        contrib[0] = 0.0  # rigid mode
        expected = f_modes[contrib > 1e-2 * contrib.max()]
        assert len(expected) >= 2
        for f0 in expected:  # every strongly excited mode shows up as a peak
            assert np.min(np.abs(f_pk - f0)) <= df, (name, f0, f_pk)
        for fp in f_pk:  # and every peak is a mode
            assert np.min(np.abs(f_modes[1:] - fp)) <= df, (name, fp, f_modes)
    assert df <= 5.0


def test_free_vibration_conserves_energy(free_vibration):
    """No damping, friction or torque, constant total stiffness: E is constant up to the
    integrator's own dissipation. Classical RK4 damps an undamped mode by |R(i h w)| ~ 1 - (h w)^6/144
    per step, so the energy drift is bounded by that for the highest mode and falls like h^5 when
    the step is halved."""
    sim, r, dt = free_vibration
    E = r["E_kinetic"] + r["E_elastic"]
    h = sim.h
    w_max = float(natural_frequencies(sim.model).max())
    n_steps = r["t"][-1] / h
    bound = 2 * n_steps * (h * w_max) ** 6 / 144  # energy ~ amplitude^2
    drift = abs(E[-1] - E[0]) / E[0]
    assert drift <= bound
    assert np.all(np.diff(E) <= 1e-6 * E[0])  # never gains energy beyond rounding/event noise
    # the same at h/2: drift falls by ~2^5
    sim2 = make(stiffness_model="fourier", k_mesh_fourier=1.5e9, friction_model="none", damping_ratio=0.0,
                bearing_damping_ratio=0.0, te_model="none", stick_slip=False, start_static=False, T=0.0,
                TL=0.0, init=False, steps_per_period=2 * sim.p["steps_per_period"])
    sim2.initialize(0.0, 0.0)
    sim2.y[L.q(sim2.model, "y_pinion")] += 1e-6
    assert sim2.h == pytest.approx(h / 2, rel=1e-12)
    r2 = sim2.run(r["t"][-1], dt)
    E2 = r2["E_kinetic"] + r2["E_elastic"]
    drift2 = abs(E2[-1] - E2[0]) / E2[0]
    assert drift2 < drift / 16


# ------------------------------------------------------------------ step convergence
CONV = dict(w_pinion_start=100.0, friction_model="xu", stick_slip=True, te_model="sine", te_amplitude=10e-6)


@pytest.fixture(scope="module")
def convergence_runs():
    out = {}
    for s in (40.0, 80.0):
        sim = make(steps_per_period=s, **CONV)
        out[s] = (sim, sim.run(0.02, 1e-5))
    return out


def test_step_halving_rms_mesh_force(convergence_runs):
    (s1, r1), (s2, r2) = convergence_runs[40.0], convergence_runs[80.0]
    assert s2.h == pytest.approx(s1.h / 2, rel=1e-12)
    F1, F2 = r1["F_mesh"], r2["F_mesh"]
    rms = lambda x: float(np.sqrt(np.mean(x**2)))
    assert abs(rms(F2) / rms(F1) - 1) < 0.01
    # the dynamic part too (much stricter than the total)
    assert abs(np.std(F2) / np.std(F1) - 1) < 0.01
    assert np.std(F1) > 0.01 * np.mean(F1)  # there is a dynamic part
    assert r1["stick_events"][-1] == r2["stick_events"][-1]


# ------------------------------------------------------------------ stick-slip off == sliding
@pytest.mark.parametrize("w0", [2.0, 100.0])
def test_mu_static_zero_equals_sliding(w0):
    ov = dict(CONV, w_pinion_start=w0)
    ra = make(**dict(ov, stick_slip=False)).run(0.02, 1e-5, contacts=True)
    rb = make(**dict(ov, mu_static=0.0)).run(0.02, 1e-5, contacts=True)
    for k in K.OUT_NAMES:
        assert np.array_equal(ra[k], rb[k]), k
    assert np.array_equal(ra.contacts, rb.contacts, equal_nan=True)
    if w0 == 2.0:
        # the comparison is not vacuous: with mu_s = 0.1 the slow run does stick
        rc = make(**ov).run(0.02, 1e-5)
        assert rc["stick_events"][-1] >= 1
        assert not np.array_equal(ra["F_friction"], rc["F_friction"])


# ------------------------------------------------------------------ state save/restore
def test_state_restore_bit_for_bit():
    sim = make(**dict(CONV, w_pinion_start=3.0))
    sim.run(0.002, 1e-5)
    s0 = sim.get_state().copy()
    A = sim.run(0.004, 1e-5, contacts=True)
    sA = sim.get_state().copy()
    # disturb, then restore
    sim.run(0.005, 1e-5)
    sim.set_state(s0)
    assert np.array_equal(sim.get_state(), s0)
    B = sim.run(0.004, 1e-5, contacts=True)
    for k in K.OUT_NAMES:
        assert np.array_equal(A[k], B[k]), k
    assert np.array_equal(A.contacts, B.contacts, equal_nan=True)
    assert np.array_equal(sA, sim.get_state())
    assert A["t"][0] == pytest.approx(0.002) and A["t"][-1] == pytest.approx(0.004)


def test_state_restore_into_fresh_simulator():
    sim = make(**dict(CONV, w_pinion_start=3.0))
    sim.run(0.002, 1e-5)
    s0 = sim.get_state().copy()
    A = sim.run(0.004, 1e-5)
    sim2 = make(init=False, **dict(CONV, w_pinion_start=3.0))
    sim2.set_state(s0)
    B = sim2.run(0.004, 1e-5)
    for k in K.OUT_NAMES:
        assert np.array_equal(A[k], B[k]), k
    with pytest.raises(ValueError):
        sim2.set_state(s0[:-1])


# ------------------------------------------------------------------ run() reaches t_end
def test_run_reaches_t_end_off_the_output_grid():
    """Simulator.run(t_end, dt_output) must integrate to t_end even when t_end - t is not a
    multiple of dt_output (or shorter than it)."""
    sim = make(friction_model="none", w_pinion_start=10.0)
    sim.run(0.0015, 1e-3)
    assert sim.t == pytest.approx(0.0015, abs=1e-12)
    sim.run(0.00151, 1e-3)
    assert sim.t == pytest.approx(0.00151, abs=1e-12)
