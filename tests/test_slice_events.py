"""slice_events (issue 12): steps that go over slice entries/exits, with the misplaced force
impulse of the entering or leaving slice added ('correct'), against steps that land on them
('land', the default) at half the step, and against stepping over them uncorrected ('step')."""
from __future__ import annotations

import warnings

import numpy as np
import pytest

from gearmesh_fmu import kernel as K
from gearmesh_fmu.parameters import ParameterError, resolve
from gearmesh_fmu.simulation import Simulator

warnings.filterwarnings("ignore", message="profile shifts")


def _reference_run(**ov):
    p = resolve("reference_run", overrides=dict(dict(t_end=1.0), **ov))
    sim = Simulator(p)
    sim.initialize()
    r = sim.run()
    return sim, r


def test_reference_run_at_12_steps_per_period_matches_landing_at_half_the_step():
    """The accuracy target: RMS mesh force of the last 0.1 s within 0.05 % of the landing
    integrator at half its default step (steps_per_period 40), the same stick events, the energy
    balance within 1e-6 of the input work, in under half the steps of the default."""
    s_ref, ref = _reference_run(steps_per_period=40.0, slice_events="land", mu_update="stage")
    s_def, _ = _reference_run(slice_events="land", mu_update="stage")
    s_cor, cor = _reference_run(steps_per_period=12.0, slice_events="correct")
    win = ref["t"] >= 0.9
    rms = lambda r: float(np.sqrt(np.mean(r["F_mesh"][win] ** 2)))  # noqa: E731
    assert rms(cor) == pytest.approx(rms(ref), rel=5e-4)
    # and the vibration: its RMS within 0.5 %, pointwise within 1.5 % of it (measured 0.15 / 0.47 %)
    ac = float(np.std(ref["F_mesh"][win]))
    assert float(np.std(cor["F_mesh"][win])) == pytest.approx(ac, rel=5e-3)
    assert float(np.sqrt(np.mean((cor["F_mesh"][win] - ref["F_mesh"][win]) ** 2))) < 0.015 * ac
    assert cor["stick_events"][-1] == ref["stick_events"][-1]
    E = cor["E_kinetic"] + cor["E_elastic"]
    res = cor["W_in"] - cor["W_out"] - (E - E[0]) - (cor["W_friction"] + cor["W_damping"] + cor["W_switch"]
                                                      + cor["W_excitation"])
    assert np.abs(res).max() < 1e-6 * cor["W_in"][-1]
    # row by row: a row inside a step books the slices switching at the row by their own energies
    # (those leaving, in the step's mode, minus those entering): no jump of the residual beyond
    # 2e-3 of the largest change of W_switch between rows (measured 5.9e-4; a slice's energy ~0.04)
    assert np.abs(np.diff(res)).max() < 2e-3 * np.abs(np.diff(cor["W_switch"])).max()
    # the rows' friction (inside a step: mu as the step's stages took it, mu_update "step") against
    # the law at every stage and landing at 40 steps per period (measured 0.042 % and 0.11 %)
    rel = lambda n: float(np.sqrt(np.mean((cor[n][win] - ref[n][win]) ** 2) / np.mean(ref[n][win] ** 2)))  # noqa: E731
    assert rel("mu_mean") < 1e-3
    assert rel("F_friction") < 3e-3
    assert s_cor.st[K.ST_NSTEPS] < 0.5 * s_def.st[K.ST_NSTEPS]


def _steady(mode, spp):
    p = resolve("helical_stickslip", overrides=dict(t_end=0.02, steps_per_period=spp, slice_events=mode,
                                                    stick_slip=False, dt_output=2e-5, te_model="sine",
                                                    te_amplitude=5e-6))
    sim = Simulator(p)
    sim.initialize(p["T_drive"], 0.0)
    return sim.run()


def test_the_impulse_correction_is_what_makes_stepping_over_the_slices_accurate():
    """helical_stickslip at 100 rad/s, 20 ms, rows every 20 us: errors against landing at 4x
    steps.  Uncorrected, every missed or early slice force is a first-order error; the correction
    cuts the DTE error by more than 10x, and the rows (the slices in mesh at the row's time) cut
    the mesh-force error by more than 5x (the rows are interpolated within the steps)."""
    ref = _steady("land", 80.0)
    err = {m: {k: float(np.sqrt(np.mean((r[k] - ref[k]) ** 2))) for k in ("dte", "F_mesh", "w_pinion")}
           for m, r in (("correct", _steady("correct", 20.0)), ("step", _steady("step", 20.0)))}
    assert err["correct"]["dte"] < 0.1 * err["step"]["dte"], err
    assert err["correct"]["F_mesh"] < 0.2 * err["step"]["F_mesh"], err
    assert err["correct"]["w_pinion"] < 0.5 * err["step"]["w_pinion"], err
    F_ac = float(np.std(ref["F_mesh"]))
    assert err["correct"]["F_mesh"] < 0.05 * F_ac  # measured 2.6 % of the fluctuation (uncorrected 13 %)


def test_hypoid_refuses_the_correction():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with pytest.raises(ParameterError, match="'slice_events' = 'correct' is invalid for gear_type 'hypoid'"):
            Simulator(resolve("hypoid", overrides=dict(slice_events="correct")))
