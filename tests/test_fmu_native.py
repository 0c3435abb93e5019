"""The FMUs in a plain C host (dlopen + fmi2* calls, no Python in the host, empty environment).

``tests/c_host/fmi2_host.c`` is compiled with the system C compiler (the build helper of
build_fmu.py) and driven by small command scripts.  Every run gets an environment with PATH only,
as a tool started from a desktop would have: no PYTHONHOME, no PYTHONPATH, no LD_PRELOAD.
GearMesh -- the FMU whose Python state (numba, scipy) made pythonfmu's wrapper crash at exit --
runs 100 + 100 fresh processes here; the other FMUs 10 + 10 (all five get 100 + 100 in
``benchmarks/c_host_soak.py``).
"""
from __future__ import annotations

import os
import re
import subprocess
import sys
import zipfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

import fmpy  # noqa: E402,F401  (hard dependency)
from fmpy import read_model_description  # noqa: E402

#: fresh processes per FMU and exit path in the suite (the soak script runs 100 + 100 for each)
FRESH = {"GearMesh": 100}
FRESH_OTHERS = 10
ENV = {"PATH": os.environ.get("PATH", "/usr/bin:/bin")}


@pytest.fixture(scope="session")
def c_host(tmp_path_factory):
    import build_fmu
    out = tmp_path_factory.mktemp("c_host") / "fmi2_host"
    return str(build_fmu.compile_c(ROOT / "tests" / "c_host" / "fmi2_host.c", out, shared=False))


class Unpacked:
    """One FMU extracted to a folder, with its value references by name."""

    def __init__(self, fmu: Path, dest: Path):
        self.dir = dest
        with zipfile.ZipFile(fmu) as z:
            z.extractall(dest)
        md = read_model_description(str(fmu))
        self.id = md.coSimulation.modelIdentifier
        self.md = md
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.var = {v.name: v for v in md.modelVariables}

    def load(self) -> str:
        return f"load {self.dir} {self.id}"


@pytest.fixture(scope="session")
def unpacked(fmu_build, tmp_path_factory):
    base = tmp_path_factory.mktemp("unpacked")
    return {m: Unpacked(p, base / m) for m, p in fmu_build[1].items()}


def run_host(host, script: str, env=None, timeout=120):
    p = subprocess.run([host, "-"], input=script, capture_output=True, text=True, timeout=timeout,
                       env=ENV if env is None else env)
    return p


def statuses(out: str, cmd: str) -> list[int]:
    return [int(m) for m in re.findall(rf"^{cmd} \d+ -> (-?\d+)$", out, re.M)]


def values(out: str, cmd: str = "getr") -> list[list[float]]:
    rows = []
    for line in out.splitlines():
        if line.startswith(cmd + " ") and " -> " in line:
            body, st = line.rsplit(" -> ", 1)
            assert st == "0", line
            rows.append([float(x) for x in body.split()[2:]])
    return rows


def logs(out: str) -> list[tuple[int, str, str]]:
    return [(int(m[0]), m[1], m[2]) for m in re.findall(r"^LOG (\d) (\S+) \[[^\]]*\] (.*)$", out, re.M)]


def _minimal(u: Unpacked, dlclose: bool) -> str:
    """Instantiate, initialise, one step, free: the least a host does."""
    ins = [n for n, v in u.var.items() if v.causality == "input"]
    lines = [u.load(), "inst 0 a 0", "setup 0 0", "enter 0", "exit 0"]
    lines += [f"setr 0 {u.vr[n]} 1" for n in ins]
    lines += ["step 0 0 0.001", "term 0", "free 0"]
    if dlclose:
        lines.append("unload")
    return "\n".join(lines) + "\n"


# ------------------------------------------------------------------------------------------------
def test_fresh_c_host_processes_exit_cleanly(c_host, unpacked):
    """FRESH processes per FMU with dlclose after fmi2FreeInstance and FRESH without: all exit 0."""
    jobs = [(m, dl) for m in sorted(unpacked) for dl in (False, True) for _ in range(FRESH.get(m, FRESH_OTHERS))]

    def one(job):
        m, dl = job
        p = run_host(c_host, _minimal(unpacked[m], dl))
        return m, dl, p.returncode, p.stdout, p.stderr

    with ThreadPoolExecutor(max_workers=2) as pool:
        results = list(pool.map(one, jobs))
    bad = [(m, dl, rc, out[-800:], err[-800:]) for m, dl, rc, out, err in results
           if rc != 0 or "script done" not in out or "-> NULL" in out or "step 0 -> 0" not in out]
    assert not bad, bad[:3]
    counts = {}
    for m, dl, rc, _, _ in results:
        counts[(m, dl)] = counts.get((m, dl), 0) + (rc == 0)
    assert all(v == FRESH.get(m, FRESH_OTHERS) for (m, _), v in counts.items()), counts


def _gearmesh_script(u, params, steps, h=1e-3, inst=0, extra=()):
    vr = u.vr
    lines = [f"inst {inst} g{inst} 0", f"setup {inst} 0", f"enter {inst}"]
    for k, v in params.items():
        t = u.var[k].type
        lines.append(f"{ {'Real': 'setr', 'Integer': 'seti', 'Boolean': 'setb', 'String': 'sets'}[t]} "
                     f"{inst} {vr[k]} {v}")
    lines += [f"exit {inst}"]
    return lines


_OUTS = ("w_pinion", "w_gear", "phi_pinion", "F_mesh", "F_friction", "mu_mean", "dte", "P_loss",
         "W_in", "W_out", "W_friction", "E_kinetic", "E_elastic")
_GM = dict(case="helical_stickslip", n_slices=8, te_model=1, te_amplitude=2e-6, tau_drive=120.0,
           tau_load=250.0)


def _fmpy_gearmesh(path, params, steps, h=1e-3):
    from fmpy import extract
    from fmpy.fmi2 import FMU2Slave
    import shutil
    md = read_model_description(str(path))
    v = {x.name: x for x in md.modelVariables}
    d = extract(str(path))
    s = FMU2Slave(guid=md.guid, unzipDirectory=d, modelIdentifier="GearMesh", instanceName="f")
    s.instantiate()
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    for k, val in params.items():
        vr = [v[k].valueReference]
        {"Real": lambda: s.setReal(vr, [float(val)]), "Integer": lambda: s.setInteger(vr, [int(val)]),
         "String": lambda: s.setString(vr, [str(val)])}[v[k].type]()
    s.exitInitializationMode()
    rows = []
    for n in range(steps):
        s.doStep(n * h, h)
        rows.append(s.getReal([v[o].valueReference for o in _OUTS]))
    s.terminate()
    s.freeInstance()
    shutil.rmtree(d, ignore_errors=True)
    return rows


def test_gearmesh_in_c_host_agrees_bit_for_bit_with_fmpy(c_host, unpacked, fmu_build):
    u = unpacked["GearMesh"]
    steps = 15
    lines = [u.load()] + _gearmesh_script(u, _GM, steps)
    for n in range(steps):
        lines += [f"step 0 {n * 1e-3!r} 0.001", "getr 0 " + " ".join(str(u.vr[o]) for o in _OUTS)]
    lines += ["term 0", "free 0"]
    p = run_host(c_host, "\n".join(lines) + "\n")
    assert p.returncode == 0, p.stdout[-2000:] + p.stderr[-2000:]
    assert statuses(p.stdout, "step") == [0] * steps, p.stdout[-2000:]
    c_rows = values(p.stdout)
    py_rows = _fmpy_gearmesh(fmu_build[1]["GearMesh"], _GM, steps)
    assert len(c_rows) == steps
    assert c_rows[-1][0] > 0.0 and c_rows[-1][3] > 0.0  # turning, mesh loaded
    assert np.array_equal(np.array(c_rows), np.array(py_rows))  # %.17g round-trips: bit for bit


def test_fmu_state_get_set_serialize_from_c(c_host, unpacked):
    u = unpacked["GearMesh"]
    get = "getr 0 " + " ".join(str(u.vr[o]) for o in _OUTS)
    lines = [u.load()] + _gearmesh_script(u, _GM, 0)
    lines += ["steps 0 0 0.001 5", "getstate 0 0", "ser 0 0", "steps 0 0.005 0.001 5", get,  # A
              "setstate 0 0", "steps 0 0.005 0.001 5", get,  # B: in-memory rollback
              "freestate 0 0", "deser 0 0", "setstate 0 0", "steps 0 0.005 0.001 5", get,  # C
              "getstate 0 0", "getstate 0 0",  # overwriting an existing state
              "freestate 0 0", "term 0", "free 0"]
    p = run_host(c_host, "\n".join(lines) + "\n")
    assert p.returncode == 0, p.stdout[-2000:] + p.stderr[-2000:]
    for cmd in ("getstate", "setstate", "freestate", "ser", "deser", "steps"):
        st = statuses(p.stdout, cmd)
        assert st and all(s == 0 for s in st), (cmd, p.stdout[-2000:])
    size = int(re.search(r"^ser 0 0 size (\d+)$", p.stdout, re.M).group(1))
    assert size > 1000  # the state vector and the variables (JSON)
    a, b, c = values(p.stdout)
    assert a == b == c  # bit for bit
    assert a[0] != 0.0


def test_bad_parameter_and_bad_input_from_c(c_host, unpacked):
    """fmi2Error with the reason at category logStatusError, logging off; NaN/inf input ->
    fmi2Discard with a message; free and a new instance in the same process works."""
    m, ld, g = unpacked["Motor"], unpacked["Load"], unpacked["GearMesh"]
    script = "\n".join([
        m.load(), "inst 0 m 0", "setup 0 0", "enter 0", f"setr 0 {m.vr['kp']} -1", "exit 0",
        "free 0",
        "inst 1 m2 0", "setup 1 0", "enter 1", f"setr 1 {m.vr['w_end']} 0", "exit 1",
        f"setr 1 {m.vr['w']} nan", "step 1 0 0.001", f"setr 1 {m.vr['w']} inf", "step 1 0 0.001",
        f"setr 1 {m.vr['w']} 5", "step 1 0 0.001", f"getr 1 {m.vr['integ']}", "term 1", "free 1",
    ]) + "\n"
    p = run_host(c_host, script)
    assert p.returncode == 0, p.stdout + p.stderr
    assert statuses(p.stdout, "exit") == [3, 0]  # fmi2Error, then OK for the new instance
    assert statuses(p.stdout, "step") == [2, 2, 0]  # fmi2Discard twice, then OK again
    lg = logs(p.stdout)
    err = [msg for st, cat, msg in lg if st == 3 and cat == "logStatusError"]
    assert any("fmi2ExitInitializationMode" in e and "'kp' = -1.0 is invalid" in e and "expected" in e
               for e in err), lg
    assert any("'w' = nan" in e and "not a finite number" in e for e in err), lg
    assert any("'w' = inf" in e for e in err), lg
    assert not [x for x in lg if x[0] == 4], lg  # never fatal
    assert values(p.stdout)[0][0] == pytest.approx(0.0 - 5.0 * 1e-3)  # integ = (w_set - w) h, w_set = 0
    # Load and GearMesh: a bad range, an unknown case
    for u, (name, val) in ((ld, ("load_ramp_time", -2.0)), (g, ("case", "no_such_case"))):
        cmd = "sets" if u.var[name].type == "String" else "setr"
        script = "\n".join([u.load(), "inst 0 x 0", "setup 0 0", "enter 0",
                            f"{cmd} 0 {u.vr[name]} {val}", "exit 0", "free 0"]) + "\n"
        p = run_host(c_host, script)
        assert p.returncode == 0 and statuses(p.stdout, "exit") == [3], p.stdout + p.stderr
        assert any(st == 3 and name in msg or str(val) in msg for st, _, msg in logs(p.stdout)), p.stdout


def test_two_gearmesh_instances_in_one_c_process_are_independent(c_host, unpacked):
    u = unpacked["GearMesh"]
    get = lambda i: f"getr {i} " + " ".join(str(u.vr[o]) for o in _OUTS)  # noqa: E731
    other = dict(_GM, tau_drive=60.0, n_slices=6, case="reference_run")

    def solo(params):
        lines = [u.load()] + _gearmesh_script(u, params, 0) + ["steps 0 0 0.001 6", get(0), "free 0"]
        p = run_host(c_host, "\n".join(lines) + "\n")
        assert p.returncode == 0, p.stdout[-2000:]
        return values(p.stdout)[0]

    lines = [u.load()] + _gearmesh_script(u, _GM, 0, inst=0) + _gearmesh_script(u, other, 0, inst=1)
    for n in range(6):  # interleaved
        lines += [f"step 0 {n * 1e-3!r} 0.001", f"step 1 {n * 1e-3!r} 0.001"]
    lines += [get(0), get(1), "free 1", get(0), "free 0"]
    p = run_host(c_host, "\n".join(lines) + "\n")
    assert p.returncode == 0, p.stdout[-2000:] + p.stderr[-2000:]
    a, b, a_after = values(p.stdout)
    assert a != b
    assert a == solo(_GM) and b == solo(other)  # bit for bit as if alone
    assert a_after == a  # freeing one leaves the other intact


def test_missing_python_environment_is_a_clear_instantiate_error(c_host, unpacked):
    u = unpacked["Load"]
    env = dict(ENV, GEARMESH_FMU_LIBPYTHON="/nonexistent/libpython3.11.so.1.0")
    p = run_host(c_host, f"{u.load()}\ninst 0 x 0\n", env=env)
    assert p.returncode == 0 and "inst 0 -> NULL" in p.stdout, p.stdout + p.stderr
    msg = [m for st, _, m in logs(p.stdout) if st == 3]
    assert msg and "/nonexistent/libpython3.11.so.1.0" in msg[0] and "GEARMESH_FMU_LIBPYTHON" in msg[0]


def test_gearmesh_compliant_state_and_flange_torques_from_c(c_host, unpacked):
    u = unpacked["GearMeshCompliant"]
    vr = u.vr
    ratio = 29 / 69
    get = "getr 0 " + " ".join(str(vr[o]) for o in ("tau_in", "tau_out", "w_pinion", "W_in", "E_shafts"))
    lines = [u.load(), "inst 0 c 0", "setup 0 0", "enter 0", f"sets 0 {vr['case']} helical_stickslip",
             f"seti 0 {vr['n_slices']} 6", f"setr 0 {vr['w_pinion_start']} 40", f"setr 0 {vr['w_in']} 40",
             f"setr 0 {vr['w_out']} {40 * ratio!r}", "exit 0"]

    def steps(n0, n1):
        out = []
        for n in range(n0, n1):
            t = n * 1e-3
            lag = 2e-3 * min(t / 5e-3, 1.0)  # the output flange held back: the shafts and mesh load up
            out += [f"setr 0 {vr['phi_in']} {40 * t!r}", f"setr 0 {vr['phi_out']} {40 * ratio * t - lag!r}",
                    f"step 0 {t!r} 0.001"]
        return out

    lines += steps(0, 5) + ["getstate 0 0", "ser 0 0"] + steps(5, 10) + [get]
    lines += ["freestate 0 0", "deser 0 0", "setstate 0 0"] + steps(5, 10) + [get, "free 0"]
    p = run_host(c_host, "\n".join(lines) + "\n")
    assert p.returncode == 0, p.stdout[-2000:] + p.stderr[-2000:]
    assert set(statuses(p.stdout, "step")) == {0}
    a, b = values(p.stdout)
    assert a == b  # bit for bit after a serialised rollback
    assert a[1] > 0 > a[0] and a[3] > 0 and a[4] > 0  # loaded: power in at the pinion, out at the gear
