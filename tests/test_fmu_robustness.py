"""FMU-level robustness (issue 14): runaway inputs, NaN-free outputs, instances freed on free.

* ``tau_drive = -1e30`` or ``tau_load = +-1e30`` make the doStep return within a bounded time with
  fmi2Discard and a logged message (before: a doStep that never returned);
* a herringbone with stick-slip reports finite friction outputs right after initialisation;
* an instance is freed by fmi2FreeInstance itself (no reference cycle, no class per
  instantiation), and a soak of instantiate / 3 doSteps / free cycles keeps RSS flat.
"""
from __future__ import annotations

import gc
import json
import math
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave

from test_fmu_fmus import Inst

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def fmus(fmu_build):
    return fmu_build[1]


@pytest.fixture(scope="module")
def warm_gearmesh(fmus):
    """One GearMesh run first, so that no timed call below includes loading the compiled kernel."""
    i = Inst(fmus["GearMesh"], "warm")
    i.set(n_slices=4)
    i.s.exitInitializationMode()
    i.s.doStep(0.0, 1e-3)
    i.close()


@pytest.mark.parametrize("name, value", [("tau_drive", -1e30), ("tau_drive", 1e30), ("tau_load", 1e30),
                                         ("tau_load", -1e30)])
def test_huge_input_torque_discards_the_step_in_bounded_time(fmus, warm_gearmesh, name, value):
    i = Inst(fmus["GearMesh"], f"huge_{name}")
    i.set(n_slices=4)
    i.s.exitInitializationMode()
    i.set(tau_drive=1000.0, tau_load=2379.31)
    i.s.doStep(0.0, 1e-3)
    state = i.s.getFMUState()
    i.set(**{name: value})
    t0 = time.perf_counter()
    with pytest.raises(FMICallException, match="discard"):
        i.s.doStep(1e-3, 1e-3)
    assert time.perf_counter() - t0 < 10.0
    errors = [m for s, m in i.log if s == 3]  # fmi2Error
    assert errors and "runaway" in errors[-1] and "speed" in errors[-1], errors[-1:]
    # a retry is refused too; a rollback with finite torques runs on
    with pytest.raises(FMICallException, match="discard"):
        i.s.doStep(1e-3, 1e-3)
    i.s.setFMUState(state)
    i.set(tau_drive=1000.0, tau_load=2379.31)
    i.s.doStep(1e-3, 1e-3)
    assert math.isfinite(i.get("w_pinion")) and abs(i.get("w_pinion")) < 1e3
    i.s.freeFMUState(state)
    i.close()


def test_huge_initial_torque_fails_initialisation_with_a_message(fmus, warm_gearmesh):
    i = Inst(fmus["GearMesh"], "huge_init")
    i.set(n_slices=4, tau_drive=-1e30)
    with pytest.raises(FMICallException):
        i.s.exitInitializationMode()
    errors = [m for s, m in i.log if s == 3]
    assert any("tau_drive" in m and "GPa" in m for m in errors), errors
    i.close()


def test_herringbone_stick_slip_outputs_finite_after_initialisation(fmus, warm_gearmesh):
    """Issue 14 item 4 through the FMU: every contact starts stuck (start from rest)."""
    i = Inst(fmus["GearMesh"], "hb_stick")
    i.set(gear_type=1, stick_slip=True, n_slices=6, tau_drive=1000.0)
    i.s.exitInitializationMode()
    names = ("F_friction", "mu_mean", "P_loss", "F_mesh")
    vals = i.get(*names)
    assert all(math.isfinite(v) for v in vals), dict(zip(names, vals))
    i.s.doStep(0.0, 1e-3)
    assert all(math.isfinite(v) for v in i.get(*names))
    i.close()


# ------------------------------------------------------------------------------------------------
# item 1: instances are freed by fmi2FreeInstance
# ------------------------------------------------------------------------------------------------
def _cycle(md, d, name):
    s = FMU2Slave(guid=md.guid, unzipDirectory=d, modelIdentifier=md.coSimulation.modelIdentifier,
                  instanceName=name)
    s.instantiate()
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.exitInitializationMode()
    for k in range(3):
        s.doStep(k * 1e-3, 1e-3)
    s.terminate()
    s.freeInstance()


ALL_FMUS = ["Motor", "Load", "GearMesh", "GearMeshCompliant", "Inertia"]


@pytest.mark.parametrize("model", ALL_FMUS)
def test_free_instance_frees_the_slave_without_the_garbage_collector(fmus, warm_gearmesh, model):
    """pythonfmu 0.7.0 re-executes the slave script at every instantiation and keeps a reference to
    the class each re-execution made; and an instance whose getters closed over it was a reference
    cycle that only a full collection freed.  Here, with the collector off, no slave instance and no
    second slave class survive 30 cycles, and the module dict (which the wrapper releases once per
    instantiation) keeps its reference count."""
    md = read_model_description(str(fmus[model]))
    d = extract(str(fmus[model]))
    _cycle(md, d, "first")
    module = sys.modules[(Path(d) / "resources" / "slavemodule.txt").read_text().strip()]
    gc.collect()
    refs = sys.getrefcount(module.__dict__)
    gc.disable()
    try:
        for k in range(30):
            _cycle(md, d, f"c{k}")
        counts = [sys.getrefcount(module.__dict__)]
        objects = gc.get_objects()
        alive = sum(type(o).__name__ == model and type(o).__module__ == module.__name__ for o in objects)
        classes = sum(isinstance(o, type) and o.__name__ == model and o.__module__ == module.__name__
                      for o in objects)
        del objects
    finally:
        gc.enable()
    assert alive == 0
    assert classes == 1
    assert counts == [refs]


_SOAK = textwrap.dedent("""
    import json, os, sys
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave
    path, warm, n = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
    md = read_model_description(path)
    d = extract(path)

    def rss_mb():
        with open("/proc/self/statm") as f:
            return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 1e6

    def cycle(i):
        s = FMU2Slave(guid=md.guid, unzipDirectory=d, modelIdentifier=md.coSimulation.modelIdentifier,
                      instanceName=f"soak{{i}}")
        s.instantiate()
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        s.exitInitializationMode()
        for k in range(3):
            s.doStep(k * 1e-3, 1e-3)
        s.terminate()
        s.freeInstance()

    for i in range(warm):
        cycle(i)
    r0 = rss_mb()
    for i in range(n):
        cycle(i)
    print(json.dumps({{"growth_mb_per_1000": (rss_mb() - r0) / n * 1000.0, "rss_mb": rss_mb()}}))
""")

SOAK_WARM = 200
SOAK_CYCLES = 2000
SOAK_MAX_MB_PER_1000 = 2.0


def test_soak_instantiate_free_cycles_keep_rss_flat(fmus, warm_gearmesh, tmp_path):
    """>= 2000 instantiate / 3 doSteps / free cycles per FMU, each of the five FMUs in a fresh
    process (all at once): RSS grows by <= 2 MB per 1000 cycles after a warm-up.  (The issue
    measured GearMesh +46.5 MB and Motor +20 MB per 1000 cycles; measured here alone, one process
    at a time: GearMesh 0.0, GearMeshCompliant 0.01, Motor, Load and Inertia 0.5 MB per 1000 cycles.
    A GearMesh cycle takes ~0.13 s, so this test takes ~5 minutes on two busy cores.)"""
    script = tmp_path / "soak.py"
    script.write_text(_SOAK.format())
    procs = {m: subprocess.Popen([sys.executable, str(script), str(fmus[m]), str(SOAK_WARM), str(SOAK_CYCLES)],
                                 stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for m in ALL_FMUS}
    growth = {}
    for m, p in procs.items():
        out, err = p.communicate(timeout=1800)
        assert p.returncode == 0, err[-2000:]
        growth[m] = json.loads(out.strip().splitlines()[-1])["growth_mb_per_1000"]
    print(f"\nsoak RSS growth per 1000 cycles [MB]: {growth}")
    assert all(g <= SOAK_MAX_MB_PER_1000 for g in growth.values()), growth
