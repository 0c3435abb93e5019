"""The Motor, Load and GearMesh FMUs: validation, laws, error handling, state, resources, exit.

The FMUs are built once per session into a temporary folder.  Everything runs through fmpy's
FMU2Slave API (the way the co-simulation master uses them).
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

import fmpy  # noqa: E402  (hard dependencies: a missing one must fail, not skip)
import pythonfmu  # noqa: E402,F401

from fmpy import extract, read_model_description  # noqa: E402
from fmpy.fmi1 import FMICallException  # noqa: E402
from fmpy.fmi2 import FMU2Slave  # noqa: E402


@pytest.fixture(scope="session")
def fmus(fmu_build):
    return fmu_build[1]


_KEEP_CALLBACKS = []


class Inst:
    """A small fmpy harness: instance + logged messages + set/get by name."""

    def __init__(self, path, name="inst"):
        from fmpy.fmi2 import (fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                               fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)
        from fmpy import calloc, free
        from fmpy.logging import addLoggerProxy
        from ctypes import byref
        self.md = read_model_description(str(path))
        self.dir = extract(str(path))
        self.v = {v.name: v for v in self.md.modelVariables}
        self.log = []

        def logger(c, inst, status, cat, msg):
            self.log.append((status, msg.decode()))

        cb = fmi2CallbackFunctions()
        cb.logger = fmi2CallbackLoggerTYPE(logger)
        cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        addLoggerProxy(byref(cb))
        self.cb = cb
        # fmpy's logger proxy keeps one process-wide target (the last registered callback): keep
        # every callback alive so that it never points to freed memory in later tests
        _KEEP_CALLBACKS.append(cb)
        self.s = FMU2Slave(guid=self.md.guid, unzipDirectory=self.dir,
                           modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=name)
        self.s.instantiate(callbacks=cb, loggingOn=True)
        self.s.setupExperiment(startTime=0.0)
        self.s.enterInitializationMode()

    def set(self, **kw):
        for k, val in kw.items():
            var = self.v[k]
            vr = [var.valueReference]
            if var.type == "Real":
                self.s.setReal(vr, [float(val)])
            elif var.type == "Integer":
                self.s.setInteger(vr, [int(val)])
            elif var.type == "Boolean":
                self.s.setBoolean(vr, [bool(val)])
            else:
                self.s.setString(vr, [str(val)])

    def get(self, *names):
        out = []
        for n in names:
            var = self.v[n]
            if var.type == "Real":
                out.append(self.s.getReal([var.valueReference])[0])
            else:
                out.append(self.s.getInteger([var.valueReference])[0])
        return out if len(out) > 1 else out[0]

    def close(self, terminate=True):
        if terminate:
            self.s.terminate()
        self.s.freeInstance()
        import shutil
        shutil.rmtree(self.dir, ignore_errors=True)


# ------------------------------------------------------------------------------------------------
def test_fmpy_validate_reports_no_problem(fmus):
    from fmpy.validation import validate_fmu
    assert set(fmus) == {"Motor", "Load", "GearMesh", "GearMeshCompliant", "Inertia"}
    for name, path in fmus.items():
        assert validate_fmu(str(path)) == [], name
        md = read_model_description(str(path))
        assert md.defaultExperiment is not None
        assert md.coSimulation.canGetAndSetFMUstate and md.coSimulation.canSerializeFMUstate
        assert not md.coSimulation.needsExecutionTool
        for v in md.modelVariables:
            assert v.description, (name, v.name)
            if v.type == "Real":
                assert v.unit, (name, v.name)
            if v.type in ("Integer", "Boolean"):
                assert v.variability in ("fixed", "discrete", "tunable"), (name, v.name)
        assert {u.variable.name for u in md.initialUnknowns} >= {
            v.name for v in md.modelVariables if v.causality == "calculatedParameter"}


def test_model_structure_dependencies(fmus):
    md = read_model_description(str(fmus["Motor"]))
    deps = {u.variable.name: [d.name for d in u.dependencies] for u in md.outputs}
    assert deps["tau"] == ["w"] and deps["w_set"] == []
    md = read_model_description(str(fmus["GearMesh"]))
    deps = {u.variable.name: [d.name for d in u.dependencies] for u in md.outputs}
    assert all(d == [] for d in deps.values())  # no direct feedthrough in step mode
    init = {u.variable.name: sorted(d.name for d in u.dependencies) for u in md.initialUnknowns}
    assert init["F_mesh"] == ["tau_drive", "tau_load"] and init["w_pinion"] == []
    names = {v.name for v in md.modelVariables}
    for n in ("gear_type", "stiffness_model", "friction_model", "stick_slip", "te_model", "z_pinion",
              "m_n", "alpha_n_deg", "beta_deg", "face_width", "n_slices", "mu_static", "viscosity",
              "backlash", "damping_ratio", "J_pinion_extra", "w_pinion_start", "case",
              "config_file", "detail_file", "detail_dt", "eps_alpha", "k_mesh_mean",
              "center_distance", "tau_drive", "tau_load", "F_mesh", "n_stuck", "W_switch"):
        assert n in names, n
    fm = next(v for v in md.modelVariables if v.name == "friction_model")
    assert "0 none, 1 constant, 2 xu, 3 mixed" in fm.description


def test_simulate_fmu_with_validate(fmus):
    r = fmpy.simulate_fmu(str(fmus["Load"]), validate=True, stop_time=0.01, step_size=1e-3,
                          start_values={"load_tau0": 2.0})
    assert np.allclose(r["tau"], 2.0)
    r = fmpy.simulate_fmu(str(fmus["Motor"]), validate=True, stop_time=0.01, step_size=1e-3)
    assert r["tau"][-1] > 0


def test_load_law_against_hand_values(fmus):
    i = Inst(fmus["Load"])
    i.set(load_tau0=3.0, load_c1=0.5, load_c2=0.02, load_ramp_time=0.1)
    i.s.exitInitializationMode()
    t, h = 0.0, 0.01
    for w in (10.0, -20.0, 35.0, 40.0, 0.0):
        i.set(w=w)
        ramp = min(t / 0.1, 1.0)
        expected = (3.0 + 0.5 * w + 0.02 * w * abs(w)) * ramp
        assert i.get("tau") == pytest.approx(expected, rel=1e-14, abs=1e-14)
        assert i.get("P") == pytest.approx(expected * w, rel=1e-14, abs=1e-14)
        i.s.doStep(t, h)
        t += h
    i.close()


def test_motor_pi_law_against_hand_values(fmus):
    kp, ki, w = 2.0, 30.0, 10.0
    i = Inst(fmus["Motor"])
    i.set(mode=0, w_start=0.0, w_end=100.0, t_ramp_start=0.0, t_ramp_end=1.0, kp=kp, ki=ki,
          tau_max=1e6, w_base=0.0, drive_sample_time=0.0)  # the continuous PI
    i.s.exitInitializationMode()
    i.set(w=w)
    h = 1e-3
    for n in range(60):
        t = n * h
        # e(t) = 100 t - w, integral of e from 0: 50 t^2 - w t (midpoint rule is exact here)
        integ = 50.0 * t * t - w * t
        assert i.get("integ") == pytest.approx(integ, rel=1e-12, abs=1e-15)
        assert i.get("tau") == pytest.approx(kp * (100.0 * t - w) + ki * integ, rel=1e-12, abs=1e-12)
        assert i.get("w_set") == pytest.approx(100.0 * t, abs=1e-12)
        i.s.doStep(t, h)
    i.close()


def test_motor_sampled_controller_against_hand_values(fmus):
    """The digital speed controller (Ts 1 ms, filter Tf 2 ms, kp 2, ki 30, set-point 100 rad/s)
    stepped at 0.5 ms: sample 0 from w = 0 gives 203 N.m (e 100, integral 0.1), held at 0.5 ms
    although w is 10 rad/s by then; sample 1 at 1 ms: w_f = 10 (1 - e^-0.5) = 3.934693, e =
    96.065307, integral 0.1960653, tau = 198.0125724 N.m; the outputs are those of the sample taken
    at the current time (the one the master reads and passes on).  A 2 ms step (a sample inside it)
    logs a warning."""
    i = Inst(fmus["Motor"])
    i.set(mode=0, w_start=100.0, w_end=100.0, t_ramp_start=0.0, t_ramp_end=0.0, kp=2.0, ki=30.0,
          tau_max=1e6, w_base=0.0, drive_sample_time=1e-3, speed_filter_time=2e-3)
    i.s.exitInitializationMode()
    i.set(w=0.0)
    assert i.get("tau", "integ", "w_filtered") == pytest.approx([203.0, 0.1, 0.0], rel=1e-12)
    i.s.doStep(0.0, 5e-4)
    i.set(w=10.0)
    assert i.get("tau") == pytest.approx(203.0, rel=1e-12)  # held between the samples
    i.s.doStep(5e-4, 5e-4)
    i.set(w=10.0)
    assert i.get("w_filtered") == pytest.approx(3.934693403, rel=1e-9)
    assert i.get("integ") == pytest.approx(0.1960653066, rel=1e-9)
    assert i.get("tau") == pytest.approx(198.0125724, rel=1e-9)
    # a new input at the sample instant before doStep: the sample follows the input last set,
    # w_f = 20 (1 - e^-0.5) = 7.869387
    i.set(w=20.0)
    assert i.get("w_filtered") == pytest.approx(7.869386806, rel=1e-9)
    assert i.get("tau") < 198.0125724
    i.s.doStep(1e-3, 1e-3)  # 1 ms step: the next sample (2 ms) lies on its end
    i.set(w=20.0)
    # two samples of 20 after the first of 0: w_f = 20 (1 - e^-1) = 12.642411
    assert i.get("w_filtered") == pytest.approx(12.64241118, rel=1e-9)
    assert not any("contains a sample instant" in m for s, m in i.log)
    i.s.doStep(2e-3, 2e-3)  # a sample (3 ms) strictly inside: the warning
    assert any(s == 1 and "contains a sample instant" in m for s, m in i.log), i.log[-3:]
    i.close()


def test_motor_torque_limit_and_torque_ramp(fmus):
    i = Inst(fmus["Motor"])
    i.set(mode=0, w_start=100.0, w_end=100.0, kp=50.0, ki=0.0, tau_max=10.0, w_base=5.0)
    i.s.exitInitializationMode()
    i.set(w=20.0)  # e = 80 -> saturated; constant power above w_base: 10 * 5 / 20
    assert i.get("tau") == pytest.approx(2.5)
    i.close()
    i = Inst(fmus["Motor"])
    i.set(mode=1, T_drive_start=100.0, T_drive=300.0, t_ramp_start=0.0, t_ramp_end=0.1)
    i.s.exitInitializationMode()
    for n in range(5):
        i.set(w=123.0 * n)
        assert i.get("tau") == pytest.approx(100.0 + 200.0 * min(n * 0.02 / 0.1, 1.0))
        i.s.doStep(n * 0.02, 0.02)
    i.close()


@pytest.mark.parametrize("model,bad", [("Motor", {"kp": -1.0}), ("Load", {"load_ramp_time": -2.0}),
                                       ("Motor", {"mode": 7})])
def test_bad_parameter_fails_exit_initialization_and_process_goes_on(fmus, model, bad):
    i = Inst(fmus[model])
    i.set(**bad)
    with pytest.raises(FMICallException) as e:
        i.s.exitInitializationMode()
    assert e.value.function == "fmi2ExitInitializationMode"
    assert e.value.status == 3  # fmi2Error (the native layer; pythonfmu's wrapper said fmi2Fatal)
    name, value = next(iter(bad.items()))
    errors = [m for s, m in i.log if s >= 3]
    assert any(name in m and "invalid" in m and "expected" in m for m in errors), i.log
    i.close(terminate=False)
    ok = Inst(fmus[model])  # the process and a new instance are fine
    ok.s.exitInitializationMode()
    ok.s.doStep(0.0, 1e-3)
    ok.close()


def test_nan_input_fails_the_step_and_process_goes_on(fmus):
    for model in ("Motor", "Load"):
        i = Inst(fmus[model])
        i.s.exitInitializationMode()
        i.s.doStep(0.0, 1e-3)
        i.set(w=float("nan"))
        with pytest.raises(FMICallException) as e:
            i.s.doStep(1e-3, 1e-3)
        assert e.value.status == 2  # do_step False -> fmi2Discard
        assert any("'w'" in m and "finite" in m for s, m in i.log if s >= 3)
        i.set(w=1.0)  # finite again: the instance steps again
        i.s.doStep(1e-3, 1e-3)
        i.close()


def test_two_instances_are_independent_and_state_roundtrip(fmus):
    a, b = Inst(fmus["Motor"], "a"), Inst(fmus["Motor"], "b")
    a.set(kp=1.0)
    b.set(kp=100.0)
    for i in (a, b):
        i.s.exitInitializationMode()
        i.set(w=0.0)
    for n in range(10):
        a.s.doStep(n * 1e-3, 1e-3)
        b.s.doStep(n * 1e-3, 1e-3)
    ta, tb = a.get("tau"), b.get("tau")
    assert ta != tb
    st = a.s.getFMUstate()
    ser = a.s.serializeFMUstate(st)
    for n in range(10, 20):
        a.s.doStep(n * 1e-3, 1e-3)
    after = a.get("tau", "integ")
    a.s.setFMUstate(a.s.deSerializeFMUstate(ser))
    assert a.get("tau") == ta
    for n in range(10, 20):
        a.s.doStep(n * 1e-3, 1e-3)
    assert a.get("tau", "integ") == after  # bit for bit
    a.s.freeFMUstate(st)
    a.close()
    b.close()


def test_gearmesh_adapter_state_and_errors(fmus):
    g = Inst(fmus["GearMesh"])
    g.set(case="helical_stickslip", te_model=1, te_amplitude=2e-6, n_slices=8, tau_drive=100.0,
          tau_load=238.0)
    g.s.exitInitializationMode()
    assert g.get("eps_alpha") == pytest.approx(1.4106, abs=1e-4)
    assert g.get("center_distance") == pytest.approx(0.363)
    assert g.get("z_pinion") == 29 and g.get("alpha_n_deg") == 26.0  # case values shown
    assert g.get("F_mesh") > 0
    for n in range(5):
        g.s.doStep(n * 1e-3, 1e-3)
    names = ("w_pinion", "F_mesh", "dte", "W_friction", "E_kinetic")
    ser = g.s.serializeFMUstate(g.s.getFMUstate())
    for n in range(5, 10):
        g.s.doStep(n * 1e-3, 1e-3)
    ref = g.get(*names)
    g.s.setFMUstate(g.s.deSerializeFMUstate(ser))
    for n in range(5, 10):
        g.s.doStep(n * 1e-3, 1e-3)
    assert g.get(*names) == ref  # bit for bit after a rollback
    g.set(tau_drive=float("nan"))
    with pytest.raises(FMICallException):
        g.s.doStep(10e-3, 1e-3)
    assert any("tau_drive" in m for s, m in g.log if s >= 3)
    g.close()
    bad = Inst(fmus["GearMesh"])
    bad.set(case="no_such_case")
    with pytest.raises(FMICallException):
        bad.s.exitInitializationMode()
    assert any("no_such_case" in m for s, m in bad.log if s >= 3)
    bad.close(terminate=False)


def test_gearmesh_ehl_law_code_4_is_the_library_run(fmus):
    """friction_model = 4 (ehl, the steady-EHL mu table) in the GearMesh FMU: the run is the
    library's with the same input torques (the table is built or read from the cache at
    initialization)."""
    import warnings
    from gearmesh_fmu.parameters import resolve
    from gearmesh_fmu.simulation import Simulator
    g = Inst(fmus["GearMesh"])
    g.set(case="helical_hshl", friction_model=4, n_slices=8, tau_drive=5000.0, tau_load=8809.5238095)
    g.s.exitInitializationMode()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        p = resolve("helical_hshl", overrides=dict(friction_model="ehl", n_slices=8))
    sim = Simulator(p)
    sim.use_input_torques()
    sim.initialize(5000.0, 8809.5238095)
    for n in range(5):
        g.s.doStep(n * 1e-4, 1e-4)
        sim.advance((n + 1) * 1e-4, 5000.0, 8809.5238095)
    got = g.get("F_mesh", "F_friction", "mu_mean", "W_friction")
    want = tuple(sim.outputs()[k] for k in ("F_mesh", "F_friction", "mu_mean", "W_friction"))
    assert got == pytest.approx(want, rel=1e-9)
    assert 0.005 < got[2] < 0.03  # the EHL friction level of this oil
    g.close()


def test_gearmesh_elastic_stick_model_is_the_library_run_and_rolls_back(fmus):
    """stick_model = 2 (elastic: one bristle state per contact, carried in the FMU state) in the
    GearMesh FMU: the library's run with the same input torques, bit for bit after a rollback."""
    import warnings
    from gearmesh_fmu.parameters import resolve
    from gearmesh_fmu.simulation import Simulator
    g = Inst(fmus["GearMesh"])
    g.set(case="helical_stickslip", stick_model=2, n_slices=8, tau_drive=1000.0, tau_load=2379.3103448)
    g.s.exitInitializationMode()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        p = resolve("helical_stickslip", overrides=dict(stick_model="elastic", n_slices=8))
    sim = Simulator(p)
    sim.use_input_torques()
    sim.initialize(1000.0, 2379.3103448)
    names = ("F_mesh", "F_friction", "n_stuck", "stick_events", "W_switch")
    for n in range(10):
        g.s.doStep(n * 1e-3, 1e-3)
        sim.advance((n + 1) * 1e-3, 1000.0, 2379.3103448)
        if n == 4:
            ser = g.s.serializeFMUstate(g.s.getFMUstate())
    got = g.get(*names)
    assert got == pytest.approx(tuple(sim.outputs()[k] for k in names), rel=1e-9)
    assert got[3] > 0  # micro-sticks at 100 rad/s, above the constraint model's barrier
    g.s.setFMUstate(g.s.deSerializeFMUstate(ser))
    for n in range(5, 10):
        g.s.doStep(n * 1e-3, 1e-3)
    assert g.get(*names) == got
    g.close()


def test_all_three_in_one_process_via_cosim(fmus):
    from gearmesh_fmu.cosim import CoSimulation
    from drivetrain_examples.acceleration_run import CONNECTIONS, REFERENCE_PARAMETERS
    params = {k: dict(v) for k, v in REFERENCE_PARAMETERS.items()}
    params["GearMesh"]["n_slices"] = 8
    cs = CoSimulation(fmus, connections=CONNECTIONS, parameters=params, progress=False,
                      record=["GearMesh.w_pinion", "Motor.tau", "GearMesh.tau_drive", "Load.tau",
                              "GearMesh.w_gear", "Load.w", "GearMesh.n_contacts"])
    r = cs.run(stop_time=0.02, step_size=1e-3)
    assert r["GearMesh.w_pinion"][-1] > 0
    # consistent exchange: recorded inputs equal the connected outputs at every point
    assert np.array_equal(r["Motor.tau"], r["GearMesh.tau_drive"])
    assert np.array_equal(r["GearMesh.w_gear"], r["Load.w"])
    assert np.all(r["GearMesh.n_contacts"][1:] > 0)  # 0 at rest with no torque


def test_cosim_master_motor_load_numbers_and_error(fmus):
    from gearmesh_fmu.cosim import CoSimulation, FMUError
    cs = CoSimulation({"Motor": fmus["Motor"], "Load": fmus["Load"]},
                      connections=[("Motor.w_set", "Load.w")],
                      parameters={"Motor": {"mode": "speed_pi", "w_end": 100.0},
                                  "Load": {"load_c2": 0.01}},
                      record=["Motor.w_set", "Load.tau"], progress=False, order="jacobi")
    r = cs.run(stop_time=0.01, step_size=1e-3)
    w = 100.0 * r.time
    assert np.allclose(r["Motor.w_set"], w, atol=1e-12)
    assert np.allclose(r["Load.tau"], 0.01 * w * w, rtol=1e-12, atol=1e-15)
    bad = CoSimulation({"Motor": fmus["Motor"]}, parameters={"Motor": {"tau_max": -5.0}},
                       progress=False)
    with pytest.raises(FMUError) as e:
        bad.run(stop_time=0.01, step_size=1e-3)
    assert e.value.fmu == "Motor" and e.value.function == "fmi2ExitInitializationMode"
    assert "tau_max" in str(e.value)


def _rss_kib():
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") // 1024


def test_instantiate_free_cycles_keep_sys_path_and_rss_flat(fmus):
    md = read_model_description(str(fmus["Load"]))
    d = extract(str(fmus["Load"]))

    def cycle():
        s = FMU2Slave(guid=md.guid, unzipDirectory=d, modelIdentifier="Load", instanceName="c")
        s.instantiate()
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        s.exitInitializationMode()
        s.doStep(0.0, 1e-3)
        s.terminate()
        s.freeInstance()

    for _ in range(20):
        cycle()
    n_path, rss = len(sys.path), _rss_kib()
    for _ in range(200):
        cycle()
    assert len(sys.path) == n_path
    assert _rss_kib() - rss < 8 * 1024, "RSS grew by more than 8 MiB over 200 cycles"


_CHILD = textwrap.dedent("""
    import sys
    sys.path.insert(0, {root!r})
    from gearmesh_fmu.cosim import CoSimulation
    from drivetrain_examples.acceleration_run import CONNECTIONS, REFERENCE_PARAMETERS
    fmus = {fmus!r}
    if sys.argv[1] == "all":
        p = {{k: dict(v) for k, v in REFERENCE_PARAMETERS.items()}}
        p["GearMesh"]["n_slices"] = 8
        r = CoSimulation(fmus, CONNECTIONS, p, record=["GearMesh.w_pinion"], progress=False).run(0.005, 1e-3)
    elif sys.argv[1] == "simulate":
        import fmpy
        fmpy.simulate_fmu(fmus["Motor"], stop_time=0.01)
        fmpy.simulate_fmu(fmus["Load"], stop_time=0.01)
    else:
        r = CoSimulation({{"Motor": fmus["Motor"], "Load": fmus["Load"]}}, [("Motor.w_set", "Load.w")],
                         record=["Load.tau"], progress=False).run(0.01, 1e-3)
    print("child ok")
""")


def test_fresh_processes_exit_cleanly(fmus, tmp_path):
    script = tmp_path / "child.py"
    script.write_text(_CHILD.format(root=str(ROOT), fmus={k: str(v) for k, v in fmus.items()}))
    kinds = ["all", "motor_load", "simulate", "motor_load", "all", "simulate", "motor_load", "all"]
    procs = [subprocess.run([sys.executable, str(script), k], capture_output=True, text=True,
                            timeout=300) for k in kinds]
    codes = [p.returncode for p in procs]
    assert codes == [0] * len(kinds), [(k, p.returncode, p.stderr[-2000:])
                                       for k, p in zip(kinds, procs) if p.returncode]
    assert all("child ok" in p.stdout for p in procs)


def test_ssp_runs_in_libcosim_and_fmpy(fmus, tmp_path):
    import libcosimpy  # noqa: F401  (a dependency: missing must fail, not skip)
    code = textwrap.dedent(f"""
        import sys
        sys.path.insert(0, {str(ROOT)!r})
        from drivetrain_examples import acceleration_ssp as A
        p = A.build_ssp({str(next(iter(fmus.values())).parent)!r}, {str(tmp_path / 'a.ssp')!r})
        lc = A.run_libcosim(p, stop_time=0.01)
        fm = A.run_fmpy(p, stop_time=0.01)
        assert lc["GearMesh.w_pinion"] > 0 and fm["GearMesh.w_pinion"][-1] > 0, (lc, fm[-1])
        print("ssp ok", lc["GearMesh.w_pinion"], fm["GearMesh.w_pinion"][-1])
    """)
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr[-3000:]
    assert "ssp ok" in p.stdout


def test_ssp_bindings_are_applied_by_ecos_libcosim_and_fmpy(fmus, tmp_path):
    """One SSD that all three hosts apply (issue 14 item 6): ecos applies the bindings as the named
    parameter set 'initialValues' (before, one set name per component: alpha_n_deg read back 20, not
    26), libcosim as each component's first set, fmpy from the explicit parameter set; and ecos ends
    near libcosim (within 5 %, see below)."""
    code = textwrap.dedent(f"""
        import json, sys
        sys.path.insert(0, {str(ROOT)!r})
        from drivetrain_examples import acceleration_ssp as A
        p = A.build_ssp({str(next(iter(fmus.values())).parent)!r}, {str(tmp_path / 'b.ssp')!r})
        read = ("GearMesh.alpha_n_deg", "Load.load_c2", "Motor.w_end")
        ec = A.run_ecos(p, stop_time=0.01, read=read)
        lc = A.run_libcosim(p, stop_time=0.01)
        print(json.dumps({{"ecos": ec, "libcosim": lc, "params": A.cosim_parameters()}}))
    """)
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    r = json.loads(proc.stdout.strip().splitlines()[-1])
    ec, lc, par = r["ecos"], r["libcosim"], r["params"]
    assert ec["GearMesh.alpha_n_deg"] == 26.0 == par["GearMesh"]["alpha_n_deg"]
    assert ec["Load.load_c2"] == par["Load"]["load_c2"] != 0.0
    assert ec["Motor.w_end"] == par["Motor"]["w_end"]
    # the two masters end together up to their exchange at the first sample: the Motor's sampled
    # speed controller holds the torque computed from the speed it receives at t = 0 for a whole
    # sample, and the hosts hand over the initial outputs differently (measured: 0.8 % on Motor.w
    # and 3.2 % on Load.w after 0.01 s, from rest; bit-identical before the drive was sampled)
    for k in ("Motor.w", "Load.w", "GearMesh.tau_drive"):
        assert ec[k] == pytest.approx(lc[k], rel=5e-2, abs=1e-15), k
