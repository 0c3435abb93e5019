"""The Motor -> GearMesh -> Load drivetrain as a co-simulation: energy bookkeeping, set-point,
libcosim against our master, fresh processes, and the GearMesh adapter's lazy outputs and
detail-file rollback.

The FMUs (and the .ssp made of them) are built once per session into a temporary folder.
"""
from __future__ import annotations

import json
import subprocess
import sys
import textwrap
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

import fmpy  # noqa: E402,F401  (hard dependencies: a missing one must fail, not skip)
import pythonfmu  # noqa: E402,F401


@pytest.fixture(scope="session")
def drivetrain(fmu_build):
    """{"Motor": path, "GearMesh": path, "Load": path, "ssp": path} built from the source tree."""
    dest, fmus, ssp = fmu_build
    paths = {k: str(v) for k, v in fmus.items()}
    paths["ssp"] = str(ssp)
    return paths


def _fmus(d):
    return {k: d[k] for k in ("Motor", "GearMesh", "Load")}


ENERGY = ["GearMesh.W_in", "GearMesh.W_out", "GearMesh.W_friction", "GearMesh.W_damping",
          "GearMesh.W_switch", "GearMesh.W_excitation", "GearMesh.E_kinetic", "GearMesh.E_elastic"]


# ------------------------------------------------------------------------------------------------
def test_acceleration_run_energy_bookkeeping(drivetrain):
    """Motor work = load work + losses + switching + excitation + change of stored energy (the
    motor rotor's kinetic energy and the coupling's elastic energy included: the drive torque acts
    on the rotor, J_input, whose speed the Motor measures)."""
    from drivetrain_examples.acceleration_run import run_acceleration
    rec = ["Motor.tau", "GearMesh.tau_drive", "GearMesh.w_input", "GearMesh.phi_input",
           "Load.tau", "GearMesh.tau_load", "GearMesh.w_gear", "GearMesh.phi_gear"] + ENERGY
    r = run_acceleration(None, Path(drivetrain["GearMesh"]).parent, stop_time=0.25, progress=False,
                         record=rec)
    t = r.time
    g = {n.split(".", 1)[1]: r[n] for n in ENERGY}
    # what the master exchanged: the recorded inputs are the connected outputs
    assert np.array_equal(r["Motor.tau"], r["GearMesh.tau_drive"])
    assert np.array_equal(r["Load.tau"], r["GearMesh.tau_load"])
    # motor and load work from the exchanged signals (trapezoid over the communication points)
    W_motor = np.trapezoid(r["Motor.tau"] * r["GearMesh.w_input"], t)
    W_load = np.trapezoid(r["Load.tau"] * r["GearMesh.w_gear"], t)
    # ... and with the torque held over each step as GearMesh holds it: exact up to rounding
    W_motor_zoh = np.sum(r["Motor.tau"][:-1] * np.diff(r["GearMesh.phi_input"]))
    W_load_zoh = np.sum(r["Load.tau"][:-1] * np.diff(r["GearMesh.phi_gear"]))
    W_in, W_out = g["W_in"][-1], g["W_out"][-1]
    assert W_in > 500.0  # a real acceleration (about 1.7 kJ at 0.25 s)
    assert W_motor == pytest.approx(W_in, rel=0.01)  # the master's motor work vs GearMesh's
    assert W_motor_zoh == pytest.approx(W_in, rel=1e-6)
    assert W_load_zoh == pytest.approx(W_out, rel=1e-6)
    stored = (g["E_kinetic"][-1] - g["E_kinetic"][0]) + (g["E_elastic"][-1] - g["E_elastic"][0])
    losses = g["W_friction"][-1] + g["W_damping"][-1] + g["W_switch"][-1] + g["W_excitation"][-1]
    assert g["W_friction"][-1] > 0 and g["W_damping"][-1] > 0
    # the balance with the master's works ...
    assert W_motor == pytest.approx(W_load + losses + stored, rel=0.01)
    # ... and GearMesh's own bookkeeping (closes to the integrator's accuracy)
    assert W_in == pytest.approx(W_out + losses + stored, rel=1e-6)


def test_acceleration_run_reaches_the_set_point(drivetrain):
    from drivetrain_examples.acceleration_run import run_acceleration
    w_end = 40.0
    r = run_acceleration(None, Path(drivetrain["GearMesh"]).parent, stop_time=0.3, progress=False,
                         overrides={"Motor": {"t_ramp_end": 0.1, "w_end": w_end}},
                         record=["GearMesh.w_pinion", "GearMesh.w_gear", "Motor.w_set"])
    assert r["Motor.w_set"][-1] == pytest.approx(w_end, rel=1e-12)
    assert r["GearMesh.w_pinion"][-1] == pytest.approx(w_end, rel=0.01)
    assert r["GearMesh.w_gear"][-1] == pytest.approx(w_end * 29 / 69, rel=0.01)


_LIBCOSIM = textwrap.dedent("""
    import json, sys
    sys.path.insert(0, {root!r})
    from drivetrain_examples.acceleration_ssp import run_libcosim
    print("RESULT " + json.dumps(run_libcosim({ssp!r}, stop_time={stop!r}, step_size=1e-3)))
""")


def test_libcosim_and_our_master_agree(drivetrain):
    """The .ssp in libcosim vs the same system in gearmesh_fmu.cosim with libcosim's algorithm.

    libcosim's fixed_step_algorithm steps all FMUs from the values transferred at t (Jacobi) and
    transfers the outputs as read right after each doStep: CoSimulation(order="jacobi",
    exchange="snapshot").
    """
    import libcosimpy  # noqa: F401  (required: SPEC 12 names libcosim; no skip)
    from drivetrain_examples.acceleration_run import CONNECTIONS
    from drivetrain_examples.acceleration_ssp import cosim_parameters
    from gearmesh_fmu.cosim import CoSimulation
    stop = 0.1
    p = subprocess.run([sys.executable, "-c", _LIBCOSIM.format(root=str(ROOT), ssp=drivetrain["ssp"],
                                                                stop=stop)],
                       capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr[-3000:]
    lc = json.loads(next(ln for ln in p.stdout.splitlines() if ln.startswith("RESULT "))[7:])
    r = CoSimulation(_fmus(drivetrain), CONNECTIONS, cosim_parameters(),
                     record=["GearMesh.w_pinion", "GearMesh.w_gear"], order="jacobi",
                     exchange="snapshot", progress=False).run(stop, 1e-3)
    assert lc["GearMesh.w_pinion"] > 20.0  # accelerating (about 31.8 rad/s at 0.1 s)
    for n in ("GearMesh.w_pinion", "GearMesh.w_gear"):
        assert r[n][-1] == pytest.approx(lc[n], rel=0.01), (n, r[n][-1], lc[n])


def _run(cmd):
    try:
        p = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
        return p.returncode, p.stdout[-500:], p.stderr[-2000:]
    except subprocess.TimeoutExpired as e:
        return "timeout", "", str(e)


def test_fresh_processes_run_the_drivetrain_and_exit_cleanly(drivetrain, tmp_path):
    """20 fresh processes with our fmpy master and 20 with libcosimpy (SSP) all exit with status 0."""
    import libcosimpy  # noqa: F401  (required: SPEC 12 names libcosim; no skip)
    fmu_dir = str(Path(drivetrain["GearMesh"]).parent)
    fmpy_cmd = [sys.executable, str(ROOT / "drivetrain_examples" / "acceleration_run.py"),
                "--fmu-dir", fmu_dir, "--stop-time", "0.02", "--no-progress", "--no-plot"]
    lc_cmd = [sys.executable, str(ROOT / "drivetrain_examples" / "acceleration_ssp.py"),
              "--ssp", drivetrain["ssp"], "--run", "libcosim", "--stop-time", "0.02"]
    # one libcosim run first: the FMU's package cache (and its numba cache) is made on first use
    assert _run(lc_cmd)[0] == 0
    cmds = [fmpy_cmd + ["--out", str(tmp_path / f"run{i}")] for i in range(20)] + [lc_cmd] * 20
    with ThreadPoolExecutor(max_workers=2) as pool:
        results = list(pool.map(_run, cmds))
    bad = [(i, rc, err) for i, (rc, _, err) in enumerate(results) if rc != 0]
    assert not bad, bad[:3]
    assert all("final pinion speed" in out for _, out, _ in results[:20])
    assert all("GearMesh.w_pinion" in out for _, out, _ in results[20:])
    for i in range(20):
        assert (tmp_path / f"run{i}" / "acceleration_run.csv").is_file()


# ------------------------------------------------------------------------------------------------
class _Inst:
    """GearMesh through fmpy's FMU2Slave, with set/get by name."""

    def __init__(self, path, **params):
        from fmpy import extract, read_model_description
        from fmpy.fmi2 import FMU2Slave
        self.md = read_model_description(path)
        self.dir = extract(path)
        self.v = {v.name: v for v in self.md.modelVariables}
        self.s = FMU2Slave(guid=self.md.guid, unzipDirectory=self.dir,
                           modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName="g")
        self.s.instantiate()
        self.s.setupExperiment(startTime=0.0)
        self.s.enterInitializationMode()
        self.set(**params)
        self.s.exitInitializationMode()

    def set(self, **kw):
        for k, val in kw.items():
            var = self.v[k]
            vr = [var.valueReference]
            {"Real": lambda: self.s.setReal(vr, [float(val)]),
             "Integer": lambda: self.s.setInteger(vr, [int(val)]),
             "Boolean": lambda: self.s.setBoolean(vr, [bool(val)]),
             "String": lambda: self.s.setString(vr, [str(val)])}[var.type]()

    def get(self, *names):
        return [self.s.getReal([self.v[n].valueReference])[0] if self.v[n].type == "Real"
                else self.s.getInteger([self.v[n].valueReference])[0] for n in names]

    def close(self):
        import shutil
        self.s.terminate()
        self.s.freeInstance()
        shutil.rmtree(self.dir, ignore_errors=True)


_SMALL = dict(case="reference_run", n_slices=6, w_pinion_start=150.0, tau_drive=300.0,
              tau_load=300.0 * 69 / 29)


def test_gearmesh_lazy_outputs_and_rollback_while_unevaluated(drivetrain):
    names = ("w_pinion", "w_gear", "F_mesh", "phi_pinion", "W_in", "W_out", "W_excitation",
             "E_kinetic", "n_contacts")
    g = _Inst(drivetrain["GearMesh"], **_SMALL)
    h = 1e-3
    for n in range(3):
        g.s.doStep(n * h, h)
        w_fast = g.get("w_pinion", "w_gear")  # read before anything else: from the state vector
        full = g.get(*names)  # evaluates the outputs
        assert w_fast == full[:2] == g.get("w_pinion", "w_gear")
    assert full[names.index("W_in")] > 0 and full[names.index("W_out")] > 0
    st = g.s.serializeFMUstate(g.s.getFMUstate())  # taken while the outputs are evaluated
    g.s.doStep(3 * h, h)
    st_dirty = g.s.serializeFMUstate(g.s.getFMUstate())  # taken before any output was read
    g.s.doStep(4 * h, h)
    ref = g.get(*names)
    g.s.setFMUstate(g.s.deSerializeFMUstate(st_dirty))
    g.s.doStep(4 * h, h)
    assert g.get(*names) == ref
    g.s.setFMUstate(g.s.deSerializeFMUstate(st))
    g.s.doStep(3 * h, h)
    g.s.doStep(4 * h, h)
    assert g.get(*names) == ref  # bit for bit
    g.close()


def test_gearmesh_detail_file_is_rewound_by_set_fmu_state(drivetrain, tmp_path):
    detail = tmp_path / "detail.csv"
    g = _Inst(drivetrain["GearMesh"], detail_file=str(detail), detail_dt=2e-4, **_SMALL)
    h = 1e-3
    for n in range(3):
        g.s.doStep(n * h, h)
    st = g.s.getFMUstate()
    for n in range(3, 6):
        g.s.doStep(n * h, h)
    g.s.freeFMUstate(g.s.getFMUstate())  # taking a state flushes the detail file
    full = detail.read_text()
    g.s.setFMUstate(st)
    rewound = detail.read_text()
    assert full.startswith(rewound) and len(rewound) < len(full)
    t_rows = [float(ln.split(",")[0]) for ln in rewound.splitlines()[1:]]
    assert t_rows and max(t_rows) <= 3 * h + 1e-12  # nothing after the restored time
    for n in range(3, 6):
        g.s.doStep(n * h, h)
    g.s.setFMUstate(st)  # flushes
    g.s.freeFMUstate(st)
    g.close()  # terminate closes the file
    again = detail.read_text()
    # replaying the same steps writes the same rows as the first time
    assert again == rewound
    g2 = _Inst(drivetrain["GearMesh"], detail_file=str(tmp_path / "d2.csv"), detail_dt=2e-4,
               **_SMALL)
    for n in range(6):
        g2.s.doStep(n * h, h)
    g2.close()
    assert (tmp_path / "d2.csv").read_text() == _replayed(drivetrain, tmp_path, h)


def _replayed(drivetrain, tmp_path, h):
    """Detail CSV of 6 steps with a rollback to t = 3 h and a replay."""
    path = tmp_path / "d3.csv"
    g = _Inst(drivetrain["GearMesh"], detail_file=str(path), detail_dt=2e-4, **_SMALL)
    for n in range(3):
        g.s.doStep(n * h, h)
    st = g.s.getFMUstate()
    for n in range(3, 5):
        g.s.doStep(n * h, h)
    g.s.setFMUstate(st)
    for n in range(3, 6):
        g.s.doStep(n * h, h)
    g.s.freeFMUstate(st)
    g.close()
    return path.read_text()
