"""The compiled kernel against the readable scipy oracle (gearmesh_fmu/reference.py).

Two kinds of check:

* ``test_rhs_equals_oracle_at_random_states``: ``kernel.evaluate`` and ``ReferenceOracle.rhs``
  at random states (angle, deflections, speeds, bearing motion, flank and sliding-direction modes)
  agree to 1e-10 relative (fast-math reassociation moves the last digits) -- the two implementations of the equations are the same function;
* ``test_run_agreement``: short runs of ``Simulator.run`` (fixed-step RK4 with events) against
  ``reference_run`` (DOP853, rtol 1e-10, every discontinuity located as an event).  The oracle's
  own error is ~1e-9 relative; the differences measured are the kernel's discretisation error.
  Tolerances (relative RMS difference, scale in ``_rel_rms``), set ~10-100x above the measured
  values so that they catch a wrong equation or event, not round-off:
    smooth cases (events only at slice entry/exit and friction reversal): measured 1e-8..3e-6,
      asserted 5e-5 (w_pinion, dte, F_mesh, x_pinion, mu_mean) and 2e-4 (work terms);
    profile_random TE: the kernel steps across the kinks of the piecewise-linear error field (jumps
      of de/dt in the damping force; the oracle locates them), so it converges at first order there:
      measured 8e-5 (F_mesh), asserted 1e-3;
    the digital speed controller with the motor rotor (reference_run, 2 ms): measured 6e-5, asserted
      3e-4;
    backlash with separation (herringbone_marine, 50 N.m, 600 rad/s, started undeflected in free
      flight -- the static start would load the teeth and separate them at once): measured 9e-4 at
      the default step, 3e-5 at 4x steps_per_period; asserted 3e-3 and 2e-4.
"""
from __future__ import annotations

import warnings
import zlib
from pathlib import Path

import numpy as np
import pytest

from gearmesh_fmu import kernel as K
from gearmesh_fmu.parameters import resolve
from gearmesh_fmu.reference import Mode, oracle_for, reference_run
from gearmesh_fmu.simulation import Simulator

warnings.filterwarnings("ignore", message="profile shifts")

HYPOID_TCA = Path(__file__).resolve().parent / "data" / "hypoid_tca_example.csv"


def _sim(case, **overrides):
    # unloaded unless a test says otherwise, as the cases were before they got a balanced load: the
    # drive torque spins the pinion up (that speed change is the scale of the w_pinion error), and
    # the separating-backlash runs (T_drive 50 N.m at 600 rad/s) stay free of a large load torque
    overrides.setdefault("load_tau0", 0.0)
    # the equations against the oracle: steps landing on the slice events (the reference run's
    # case steps over them with slice_events 'correct': tests/test_slice_events.py)
    overrides.setdefault("slice_events", "land")
    if "steps_per_period" not in overrides and case == "reference_run":
        overrides["steps_per_period"] = 20.0
    p = resolve(case, overrides=dict(overrides, stick_slip=False))
    sim = Simulator(p)
    sim.initialize(p["T_drive"] if p["drive_mode"] == "torque" else 0.0, 0.0)
    return sim


# ------------------------------------------------------------------ RHS at random states
RHS_CONFIGS = [
    ("helical_stickslip", dict(friction_model="none")),
    ("helical_stickslip", dict(friction_model="constant", mu_const=0.1, te_model="sine", te_amplitude=5e-6)),
    ("helical_stickslip", dict(friction_model="xu", backlash=20e-6)),
    ("helical_stickslip", dict(friction_model="mixed", te_model="profile_random", te_amplitude=5e-6)),
    ("helical_hshl", dict()),  # potential_energy, xu, sine
    ("helical_hshl", dict(friction_model="ehl", backlash=10e-6)),  # the steady-EHL mu table
    ("herringbone_marine", dict()),  # fourier stiffness, fourier TE, backlash
    ("herringbone_accel", dict(backlash=10e-6)),  # speed PI drive, profile_random, xu
    # general topologies: tilting bodies (12 DOF), herringbone halves on their own bodies (24 DOF),
    # input and output inertias on torsional shafts
    ("helical_stickslip", dict(body_dofs=6, friction_model="xu", te_model="sine", te_amplitude=5e-6)),
    ("herringbone_marine", dict(body_dofs=6, torque_split=0.7)),
    ("helical_hshl", dict(J_input=0.05, k_input_shaft=2e5, J_output=0.4, k_output_shaft=5e5,
                          friction_model="constant", mu_const=0.05)),
    # regularised friction direction tanh(v_s / eps) (friction_sign_width)
    ("helical_stickslip", dict(friction_model="constant", mu_const=0.1, friction_sign_width=0.3)),
    ("herringbone_marine", dict(friction_sign_width=0.05)),
    # hypoid (14 DOF): built-in mean-point geometry; a tooth-contact table whose contact point,
    # major axis, radii, stiffness and unloaded error vary over the engagement
    ("hypoid", dict()),  # mixed friction
    ("hypoid", dict(friction_model="xu", backlash=20e-6)),
    ("hypoid", dict(tca_file=str(HYPOID_TCA), friction_model="constant", mu_const=0.1)),
    ("hypoid", dict(tca_file=str(HYPOID_TCA), friction_model="mixed", backlash=10e-6)),
    ("hypoid", dict(friction_model="constant", mu_const=0.1, friction_sign_width=0.2)),
    # the digital speed controller's held torque on the motor rotor (reference_run)
    ("reference_run", dict()),
]


def _random_state(sim, rng):
    """A random state near the static one: deviations, velocities about the rigid rotation."""
    m = sim.model
    n = m.n_dof
    y = sim.y.copy()
    y[0] = rng.uniform(-10.0, 10.0)
    w = rng.uniform(-50.0, 400.0)
    phi = y[1:1 + n]
    scale = np.where([d.startswith(("theta", "thx", "thy")) for d in m.dof_names], 1e-5 / m.r("r_b2"), 3e-6)
    phi[:] = phi * rng.uniform(0.3, 1.7, n) + rng.normal(0.0, 1.0, n) * scale
    phi[m.structure.iref] = 0.0
    v = y[1 + n:1 + 2 * n]
    v[:] = w * m.ratio * rng.uniform(0.98, 1.02, n) + rng.normal(0.0, 1.0, n) * scale * 300.0
    y[1 + 2 * n] = rng.normal(0.0, 0.1)
    return y


@pytest.mark.parametrize("case,ov", RHS_CONFIGS)
def test_rhs_equals_oracle_at_random_states(case, ov):
    sim = _sim(case, w_pinion_start=100.0, **ov)
    m = sim.model
    oracle = oracle_for(m)
    oracle.ext[:] = sim.ext
    nc = m.n_contacts
    # deterministic seed (str hash() is salted per process)
    key = {k: (Path(v).name if k == "tca_file" else v) for k, v in ov.items()}
    rng = np.random.default_rng(zlib.crc32((case + str(sorted(key.items()))).encode()))
    for _ in range(8):  # 14 configurations x 8 states = 112 random states
        y = _random_state(sim, rng)
        t = rng.uniform(0.0, 0.5)
        active = oracle.in_mesh(y[0])
        mi = np.zeros((nc, 3), dtype=np.int64)
        mi[:, K.MI_ACTIVE] = active
        mi[:, K.MI_FLANK] = np.where(active, rng.choice([1, 1, 0, -1], nc), 0)
        mf = np.zeros((nc, K.N_MF))
        mf[:, K.MF_SDIR] = rng.choice([-1.0, 1.0], nc)
        dy = np.zeros(m.ny)
        W = m.W()
        K.evaluate(t, y, dy, *sim.M, mi, mf, sim.ext, *W)
        K.output_aggregates(y, *sim.M, *W)
        cw, aux = W[0], W[1]
        mode = Mode(active=active, flank=mi[:, K.MI_FLANK].copy(), sdir=mf[:, K.MF_SDIR].copy())
        dy_ref, c, agg = oracle.rhs(t, y, mode, detail=True)
        # 1e-10, not 1e-12: the kernel is compiled with fast-math reassociation, and some rates are
        # differences of large terms (the deviation rates v_j - ratio_j w_ref, the mesh-damping
        # power), where reordering the sum moves the last digits; rates that vanish in exact
        # arithmetic (the reference deviation) are compared against the size of their terms
        atol = np.zeros(m.ny)
        atol[1:1 + m.n_dof] = 1e-13 * np.abs(y[1 + m.n_dof:1 + 2 * m.n_dof]).max()
        bad = np.abs(dy - dy_ref) > atol + 1e-10 * np.abs(dy_ref)
        assert not bad.any(), (np.flatnonzero(bad), dy[bad], dy_ref[bad])
        idx = c["idx"]
        np.testing.assert_allclose(cw[idx, K.CW_F], c["F"], rtol=1e-10, atol=1e-12 * np.abs(c["F"]).max())
        np.testing.assert_allclose(cw[idx, K.CW_MU], c["mu"], rtol=1e-10, atol=0.0)
        # sums of signed terms (forces) to 1e-10 of the sum of the magnitudes; positive sums rel.
        # (1e-10 rather than 1e-12 throughout: the kernel is compiled with fast-math reassociation)
        force_scale = 1e-10 * np.abs(c["F"]).sum()
        arm = max(m.r("T1T2"), m.r("r_b2"))  # a moment arm of the pair (hypoid: T1T2 = 0)
        for ax, name, atol in ((K.AX_S, "F_mesh", force_scale), (K.AX_SF, "F_friction", force_scale),
                               (K.AX_MUM, "mu_mean", 0.0), (K.AX_PLOSS, "P_loss", 0.0),
                               (K.AX_EMESH, "E_mesh", 0.0), (K.AX_FMX, "F_mesh_x", force_scale),
                               (K.AX_FMY, "F_mesh_y", force_scale), (K.AX_FMZ, "F_mesh_z", force_scale),
                               (K.AX_M1, "M_friction_pinion", force_scale * arm),
                               (K.AX_M2, "M_friction_gear", force_scale * arm)):
            np.testing.assert_allclose(aux[ax], agg[name], rtol=1e-10, atol=atol, err_msg=name)


# ------------------------------------------------------------------ runs
def _rel_rms(a, b, name):
    """RMS(a - b) / scale: RMS of the oracle signal, or of its variation for w_pinion."""
    if name == "w_pinion":
        scale = np.sqrt(np.mean((b - b[0]) ** 2))
    else:
        scale = np.sqrt(np.mean(b ** 2))
    d = np.sqrt(np.mean((a - b) ** 2))
    if scale == 0.0:
        return 0.0 if d == 0.0 else np.inf
    return d / scale


STATE = ("w_pinion", "dte", "F_mesh", "x_pinion", "mu_mean")
WORK = ("W_friction", "W_damping", "E_elastic")

RUNS = [
    # id, case, overrides, t_end, tol (state), tol (work)
    ("friction_none", "helical_stickslip", dict(friction_model="none"), 3e-3, 5e-5, 2e-4),
    ("friction_constant", "helical_stickslip", dict(friction_model="constant", mu_const=0.1), 3e-3, 5e-5, 2e-4),
    ("friction_xu_iso", "helical_stickslip", dict(friction_model="xu"), 3e-3, 5e-5, 2e-4),
    ("friction_mixed", "helical_stickslip", dict(friction_model="mixed"), 3e-3, 5e-5, 2e-4),
    ("te_sine", "helical_stickslip", dict(te_model="sine", te_amplitude=5e-6), 3e-3, 5e-5, 2e-4),
    ("te_profile_random", "helical_stickslip", dict(te_model="profile_random", te_amplitude=3e-6), 3e-3,
     1e-3, 3e-3),
    ("stiffness_potential_energy", "helical_hshl", dict(), 1e-3, 5e-5, 2e-4),
    ("friction_sign_regularised", "helical_stickslip", dict(friction_model="constant", mu_const=0.1,
                                                            friction_sign_width=0.2), 3e-3, 5e-5, 2e-4),
    # the table is linear in its SR coordinate between nodes: mu has kinks along SR that RK4 steps
    # over (not located); x_pinion, moved by friction only, agrees to 1.7e-4 of its rms
    ("friction_ehl", "helical_hshl", dict(friction_model="ehl"), 1e-3, 3e-4, 2e-4),
    ("stiffness_fourier_herringbone", "herringbone_marine", dict(), 3e-3, 5e-5, 2e-4),
    # at 40 steps per period: the speed-PI drive starts saturated here (set-point 0, speed 100 rad/s)
    # and the kink of its torque limit is not located, so this case converges at first order
    ("herringbone_accel_pi_drive", "herringbone_accel", dict(steps_per_period=40.0), 3e-3, 1e-3, 3e-3),
    # the digital speed controller (samples every 1 ms, torque held; both stop at the samples) on the
    # motor rotor and its coupling: measured 5.9e-5 (F_mesh), the same case with the continuous PI
    # 4.9e-5 (the kernel's error on this 9-DOF case, not the sampling)
    # (the exact law at every stage: mu_update "step", the reference run's setting, in test_mu_update.py)
    ("sampled_drive_rotor", "reference_run", dict(w_start=100.0, w_end=105.0, t_ramp_end=2e-3, mu_update="stage"),
     2e-3, 3e-4, 3e-4),
    ("backlash_separation", "herringbone_marine", dict(T_drive=50.0, w_pinion_start=600.0, start_static=False), 2e-3, 3e-3,
     1e-2),
]


@pytest.mark.parametrize("label,case,ov,t_end,tol,tol_w", RUNS, ids=[r[0] for r in RUNS])
def test_run_agreement(label, case, ov, t_end, tol, tol_w):
    ov = dict(ov)
    ov.setdefault("w_pinion_start", 100.0)
    sim = _sim(case, **ov)
    ref = reference_run(sim, t_end, 2e-5)
    res = sim.run(t_end, 2e-5)
    assert res["t"].shape == ref["t"].shape
    np.testing.assert_allclose(res["t"], ref["t"], rtol=0, atol=1e-12)
    errs = {n: _rel_rms(res[n], ref[n], n) for n in STATE + WORK}
    for n in STATE:
        assert errs[n] < tol, (label, n, errs)
    for n in WORK:
        assert errs[n] < tol_w, (label, n, errs)
    # the switching energy: relative to the damping loss (it is ~0 for the fourier model)
    scale = max(abs(ref["W_damping"][-1]), 1e-12)
    assert abs(res["W_switch"][-1] - ref["W_switch"][-1]) < tol_w * scale, (label, errs)
    if label == "backlash_separation":
        assert ref["n_contacts"].min() == 0 and ref["_stats"]["flank"] >= 2  # the mesh separates


def test_backlash_separation_converges_to_oracle():
    """With 4x the steps the kernel's separating-backlash run moves onto the oracle."""
    sim = _sim("herringbone_marine", T_drive=50.0, w_pinion_start=600.0, start_static=False, steps_per_period=160.0)
    ref = reference_run(sim, 2e-3, 2e-5)
    res = sim.run(2e-3, 2e-5)
    for n in STATE:
        assert _rel_rms(res[n], ref[n], n) < 2e-4, n


def test_oracle_energy_balance():
    """The oracle's own energy balance closes (SPEC 11):
    W_in - W_out - d(E_kinetic + E_elastic) = W_friction + W_damping + W_switch + W_excitation
    (W_excitation = int sum F_c e_c' - 1/2 k_c' g_c^2 dt: work taken out by the error motion and the
    varying stiffness)."""
    for case, ov in (("helical_hshl", {}), ("herringbone_marine", dict(T_drive=50.0, w_pinion_start=600.0, start_static=False))):
        ov.setdefault("w_pinion_start", 100.0)
        r = reference_run(_sim(case, **ov), 1e-3, 5e-5)
        dE = r["E_kinetic"] - r["E_kinetic"][0] + r["E_elastic"] - r["E_elastic"][0]
        resid = (r["W_in"] - r["W_out"] - dE - r["W_friction"] - r["W_damping"] - r["W_switch"]
                 - r["W_excitation"])
        scale = max(np.abs(r["W_in"]).max(), np.abs(r["W_damping"]).max())
        print(case, "energy residual", np.abs(resid).max(), "J of W_in", scale)
        assert np.abs(resid).max() < 1e-8 * scale, (case, np.abs(resid).max(), scale)
        assert np.all(r["P_loss"] >= 0.0)
