"""The main job's co-simulation at its default communication step (1 ms, fmpy master, Gauss-Seidel,
GearMesh first) against the monolithic library run of the same physics (``reference_run``: the
digital speed controller, the motor rotor on its coupling, the gear mesh and the load in one ODE),
both logged at 20 kHz, through the resonance passage near 0.45 s (issue 13's targets):

* the largest 5 ms peak-to-peak of F_mesh and of DTE in 0.3..0.6 s within 5 % and 2 ms;
* the same stick onsets (count, and times within 0.1 ms);
* W_friction within 0.5 %;
* the smoothed pinion speed (5 ms moving mean) within 0.05 rad/s everywhere.

Measured (docs/performance.md): +0.1 % / 0 ms (both peaks), 1 onset at 10.35 ms in both, W_friction
-0.12 %, speed 6.5e-4 rad/s.  Before issue 13 (continuous PI on the pinion speed, no rotor) the same
comparison gave +47 % / +3.5 ms (F_mesh), +58 % (DTE), 0 of 3 stick onsets.
"""
from __future__ import annotations

import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

T_END = 0.6  # through the resonance passage (its peak near 0.45 s)


@pytest.fixture(scope="module")
def runs(fmu_build):
    from drivetrain_examples.accuracy import compare, cosim_run, library_run
    ref = library_run(T_END)
    cs = cosim_run(1e-3, T_END, fmu_dir=fmu_build[0])
    return compare(cs, ref), cs, ref


def test_main_job_cosimulation_matches_the_monolithic_run(runs):
    from drivetrain_examples.accuracy import within_tolerances
    m, _, _ = runs
    # the reference has a resonance peak inside the window (not at its edge)
    for sig in ("F_mesh", "dte"):
        assert 0.35 < m[f"{sig}_peak_time_ref"] < 0.55, (sig, m[f"{sig}_peak_time_ref"])
        assert abs(m[f"{sig}_peak_err_rel"]) <= 0.05, (sig, m[f"{sig}_peak_err_rel"])
        assert abs(m[f"{sig}_peak_dt"]) <= 2e-3, (sig, m[f"{sig}_peak_dt"])
    assert len(m["stick_onsets_ref"]) >= 1
    assert m["stick_same"], (m["stick_onsets"], m["stick_onsets_ref"])
    assert abs(m["W_friction_err_rel"]) <= 0.005, m["W_friction_err_rel"]
    assert m["speed_err_max"] < 0.05, m["speed_err_max"]
    assert all(within_tolerances(m).values())


def test_main_job_cosimulation_energy_balance_includes_rotor_and_coupling(runs):
    """GearMesh's own bookkeeping closes with the rotor and the coupling inside it, and the drive
    work is done on the rotor: W_in = sum of the held torque times the rotor's rotation."""
    import numpy as np
    m, cs, _ = runs
    assert abs(m["balance_residual"]) < 1e-6
    d = cs["data"]
    W = np.trapezoid(d["tau_drive"] * d["v_theta_input"], d["t"])
    assert d["W_in"][-1] == pytest.approx(W, rel=1e-3)
    assert d["W_in"][-1] > 1e4


def test_a_step_that_does_not_divide_the_sample_time_is_warned_about():
    """The main job warns (one line) when samples of the Motor's controller would fall inside a
    communication step (2 ms against 1 ms: the 2 ms row of the accuracy table), not at 1 or 0.5 ms
    or without the sampled controller."""
    from drivetrain_examples.acceleration_run import _check_sample_time
    from gearmesh_fmu.log import capture
    motor = {"mode": "speed_pi", "drive_sample_time": 1e-3}
    for h, warned in ((2e-3, True), (3e-4, True), (1e-3, False), (5e-4, False), (1e-4, False)):
        with capture() as msgs:
            _check_sample_time(h, motor)
        assert bool([m for m in msgs if "does not divide the Motor's drive_sample_time" in m]) == warned, h
    for m in ({"mode": "speed_pi", "drive_sample_time": 0.0}, {"mode": "torque_ramp", "drive_sample_time": 1e-3}):
        with capture() as msgs:
            _check_sample_time(2e-3, m)
        assert not msgs
