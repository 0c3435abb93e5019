"""Outputs at a communication point are the kernel's output row at that time.

``Simulator.advance(..., end_row=True)`` returns the row the step itself writes at t_stop (from the
step's end evaluation, with the slices in mesh at t_stop); ``Simulator.outputs()`` makes the same
row from the state afterwards; the GearMesh FMU gives one or the other, whichever is cheaper for
the way it is read.  Checked here: the state does not depend on asking for the row, the two rows
agree bit for bit at every step -- also at the steps whose slices change in their second half,
where an evaluation in the step's own mode (the previous definition of the outputs) differs --
and the FMU's values do not depend on which variables were read at the steps before.
"""
from __future__ import annotations

import warnings

import numpy as np
import pytest

from gearmesh_fmu import kernel as K
from gearmesh_fmu.parameters import resolve
from gearmesh_fmu.simulation import Simulator


@pytest.fixture(scope="module")
def fmus(fmu_build):
    return fmu_build[1]


def _sim(case, t0_torques=False):
    """The case driven by input torques, from rest (or from the static state under the first
    step's torques, as the GearMesh FMU starts when they are its inputs at the first step)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        p = resolve(case, overrides=dict(t_end=0.2))
    s = Simulator(p)
    s.use_input_torques()
    s.initialize(*(_torques(1) if t0_torques else (0.0, 0.0)))
    return s


def _torques(k):
    return 300.0 * min(1.0, k / 40.0), 100.0


def _step_mode_row(sim):
    """The outputs as an evaluation in the mode the last step kept (its middle's)."""
    dy, W = sim._evaluate_in_place()
    row = np.zeros(sim.n_out)
    K.write_output(row, sim.t, sim.y, *sim.M, *W, sim.st)
    return row


@pytest.mark.parametrize("case", ["reference_run", "herringbone_marine", "hypoid"])
def test_end_row_leaves_the_state_alone_and_is_the_outputs_at_t_stop(case):
    a, b = _sim(case), _sim(case)
    names = list(a.model.out_names)
    n_switched = 0
    for k in range(1, 121):
        t_stop = k * 1e-3
        row = a.advance(t_stop, *_torques(k), end_row=True).copy()
        b.advance(t_stop, *_torques(k))
        for x, y in ((a.y, b.y), (a.mi, b.mi), (a.mf, b.mf), (a.st, b.st)):
            assert np.array_equal(x, y), (case, k)
        assert row[0] == t_stop
        old = _step_mode_row(b)
        out = b.outputs()
        assert [out[n] for n in names] == row.tolist(), (case, k)
        n_switched += int(out["n_contacts"] != old[names.index("n_contacts")])
    if a.model.ip[K.IP_SLICE_EV] != 0:  # steps over slice events keep the mode of their middle
        assert n_switched > 0, case  # the step's mode is not the mode at t_stop at some steps


def test_outputs_after_initialisation_are_the_first_row_of_a_run():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        p = resolve("reference_run", overrides=dict(t_end=2e-3))
    s = Simulator(p)
    s.initialize()
    out = s.outputs()
    res = s.run(dt_output=1e-3)
    first = {n: res[n][0] for n in ("t", "F_mesh", "F_friction", "mu_mean", "E_elastic", "W_switch")}
    assert first == {n: out[n] for n in first}


def test_gearmesh_fmu_values_do_not_depend_on_what_was_read_before(fmus):
    """One instance read every step (its later steps make their row inside the step; every Real
    output in one getReal, all from that row, the drive DOF's angle and speed included), one read
    every fourth step (its rows are made from the state afterwards): the same values where both
    are read, equal to the library's rows (and its drive_motion for phi_input, w_input)."""
    from test_fmu_fmus import Inst
    names = ("F_mesh", "F_friction", "mu_mean", "n_contacts", "W_switch", "E_elastic", "w_pinion",
             "phi_input", "w_input")
    lib_name = {"z_pinion_axial": "z_pinion", "z_gear_axial": "z_gear"}  # the FMU's renamed outputs
    insts = []
    for _ in range(2):
        g = Inst(fmus["GearMesh"])
        g.set(case="reference_run", tau_drive=_torques(1)[0], tau_load=_torques(1)[1])
        g.s.exitInitializationMode()
        insts.append(g)
    sim = _sim("reference_run", t0_torques=True)
    every, fourth = insts
    n_switched = 0
    for k in range(1, 151):
        td, tl = _torques(k)
        for g in insts:
            g.set(tau_drive=td, tau_load=tl)
            g.s.doStep((k - 1) * 1e-3, 1e-3)
        row = sim.advance((k - 1) * 1e-3 + 1e-3, td, tl, end_row=True)  # the FMU's t + h
        lib = sim.row_outputs(row)
        reals = [n for n, v in every.v.items() if v.causality == "output" and v.type == "Real"]
        every_real = every.s.getReal([every.v[n].valueReference for n in reals])
        assert every_real == [float(lib[lib_name.get(n, n)]) for n in reals], k
        got = every.get(*names)
        assert list(got) == [lib[n] for n in names], k
        if k % 4 == 0:
            assert fourth.get(*names) == got, k
            n_switched += int(_step_mode_row(sim)[sim.model.out_names.index("n_contacts")] != lib["n_contacts"])
    assert n_switched > 0  # some of the compared steps change their slices in their second half
    for g in insts:
        g.close()


def test_a_run_continued_from_its_end_gives_the_rows_of_one_run():
    """Rows taken from the step's interpolant (slice_events = "correct") do not make the steps
    depend on how the rows are buffered: a run to 0.15 s continued to 0.3 s (other buffer sizes,
    one extra step end at 0.15 s) gives the rows of one run to 0.3 s to 1e-5 of the mesh force's
    RMS (measured 3e-6).  (When a buffer's last rows made the steps land on them: 3e-3.)"""
    def mk():
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            s = Simulator(resolve("reference_run", overrides=dict(t_end=0.3)))
        s.initialize()
        return s
    a = mk()
    one = a.run()["F_mesh"]
    b = mk()
    first = b.run(t_end=0.15)["F_mesh"]
    two = np.concatenate([first, b.run(t_end=0.3)["F_mesh"][1:]])  # (0.15 s is in both)
    assert len(one) == len(two) == 3001
    rms = np.sqrt(np.mean(one ** 2))
    assert np.max(np.abs(one - two)) < 1e-5 * rms
    assert a.st[K.ST_NSTEPS] == b.st[K.ST_NSTEPS]
