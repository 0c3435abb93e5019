"""The ahead-of-time kernel (gearmesh_fmu.aot, gearmesh_fmu/_jit.py): the same numbers as numba's
JIT, used only when built from these sources and only for calls with the compiled types, shipped
in the kernel FMUs, and a process that runs on it does not import numba."""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

from gearmesh_fmu import _jit

ROOT = Path(__file__).resolve().parent.parent
PKG = ROOT / "gearmesh_fmu"

RUN = r"""
import sys, warnings
import numpy as np
warnings.simplefilter("ignore")
from gearmesh_fmu.parameters import resolve
from gearmesh_fmu.simulation import Simulator
from gearmesh_fmu import _jit
sim = Simulator(resolve("reference_run", overrides=dict(t_end=0.02)))
sim.initialize()
r = sim.run(contacts=True)
np.savez(sys.argv[1], **{k: r[k] for k in ("t", "F_mesh", "w_pinion", "mu_mean", "W_friction", "dte")},
         contacts=r.contacts)
print(_jit.aot_active(), "numba" in sys.modules)
"""


def _child(code, *args, env=None, cwd=None):
    r = subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True,
                       env=dict(os.environ, **(env or {})), cwd=cwd or str(ROOT), timeout=900)
    assert r.returncode == 0, r.stderr[-3000:]
    return r.stdout.split()


@pytest.fixture(scope="module")
def aot_built(fmu_build):
    """The session's FMU build compiles the tree's kernel ahead of time (build_fmu.build_aot)."""
    from gearmesh_fmu import aot
    assert aot.is_current(PKG), "build_fmu.build_all did not leave a current gearmesh_fmu/_kernel_aot*"
    return fmu_build


def test_argument_check_refuses_what_the_compiled_code_cannot_take():
    f8 = ("a", "d", 1, "C")
    m2 = ("a", "d", 2, "C")
    a = np.zeros(4)
    assert _jit._matches((1.0, 2, True, a), ("f", "i", "b", f8))
    assert _jit._matches((np.float64(1.0), np.int64(2), np.bool_(False), a), ("f", "i", "b", f8))
    assert _jit._matches((3,), ("f",))  # an int where a float goes (converted)
    refused = [
        ((1.5,), ("i",)),  # a float where an int goes
        ((True,), ("f",)),  # a bool where a float goes
        ((1.0,), ("b",)),
        ((1.0,), (f8,)),  # a scalar where an array goes (the compiled wrapper would crash)
        ((np.zeros(4, dtype=np.float32),), (f8,)),
        ((np.zeros(4, dtype=np.int64),), (f8,)),
        ((np.zeros((3, 4)),), (f8,)),
        ((np.zeros((3, 4), order="F"),), (m2,)),  # not C-contiguous
        ((np.zeros((3, 8))[:, ::2],), (m2,)),
        ((a, a), (f8,)),  # arity
    ]
    ro = np.zeros(4)
    ro.flags.writeable = False
    refused.append(((ro,), (f8,)))  # read-only: the kernel writes its arrays
    for args, desc in refused:
        assert not _jit._matches(args, desc), (args, desc)


def test_aot_run_equals_the_jit_run_and_does_not_import_numba(aot_built, tmp_path):
    aot_flag, numba_loaded = _child(RUN, str(tmp_path / "aot.npz"))
    assert (aot_flag, numba_loaded) == ("True", "False")
    jit_flag, numba_loaded = _child(RUN, str(tmp_path / "jit.npz"), env={"GEARMESH_NO_AOT": "1"})
    assert (jit_flag, numba_loaded) == ("False", "True")
    a, j = np.load(tmp_path / "aot.npz"), np.load(tmp_path / "jit.npz")
    assert len(a["t"]) == len(j["t"]) > 100
    for k in ("F_mesh", "w_pinion", "mu_mean", "W_friction", "dte"):
        scale = np.max(np.abs(j[k])) or 1.0
        assert np.max(np.abs(a[k] - j[k])) <= 1e-10 * scale, k
    # contact rows (NaN where a contact is out of mesh): the same NaNs, each column to 1e-10
    ca, cj = a["contacts"], j["contacts"]
    assert np.array_equal(np.isnan(ca), np.isnan(cj))
    for col in range(cj.shape[-1]):
        scale = np.nanmax(np.abs(cj[..., col])) or 1.0
        assert np.nanmax(np.abs(ca[..., col] - cj[..., col])) <= 1e-10 * scale, col


def test_calls_with_other_types_go_to_numba(aot_built, monkeypatch):
    from gearmesh_fmu import friction
    monkeypatch.setattr(_jit, "_aot", None)  # (re)load the table: the session built the module just now
    assert _jit.aot_active()
    c = _jit.Compiled(friction.reduced_modulus.py_func, {})  # same key: friction.reduced_modulus
    args = (2.06e11, 0.3, 2.06e11, 0.3)
    seen = []
    monkeypatch.setattr(c, "_jit_call", lambda *a: seen.append(a) or -1.0)
    assert c(*args) == pytest.approx(friction.reduced_modulus.py_func(*args), rel=1e-15)
    assert not seen  # the compiled module served it
    assert c(np.array([2.06e11]), 0.3, 2.06e11, 0.3) == -1.0  # an array where a float goes
    assert len(seen) == 1


def test_module_of_other_sources_is_not_used(aot_built, tmp_path):
    check = "from gearmesh_fmu import _jit; print(_jit.aot_active())"
    for edit in (False, True):
        dst = tmp_path / ("edited" if edit else "same") / "gearmesh_fmu"
        shutil.copytree(PKG, dst, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
        if edit:
            with open(dst / "kernel.py", "a") as fh:
                fh.write("\n# edited\n")
        out = _child(check, env={"PYTHONPATH": str(dst.parent)}, cwd=str(dst.parent))
        assert out == [str(not edit)], (edit, out)


def test_the_x86_64_v3_module_runs_where_the_cpu_has_its_features(aot_built, tmp_path):
    """Two modules of the same functions: the generic one and the x86-64-v3 one (AVX2, FMA), loaded
    where /proc/cpuinfo lists the features (else, and with GEARMESH_AOT_GENERIC=1, the generic one);
    the same run to 1e-10 of each signal's largest value (FMA contracts a*b+c: the last digits)."""
    code = RUN.replace("print(_jit.aot_active(), \"numba\" in sys.modules)", "print(_jit.aot_module())")
    assert any(PKG.glob(f"{_jit.AOT_MODULE_V3}.*.so")) and any(PKG.glob(f"{_jit.AOT_MODULE}.*.so"))
    (chosen,) = _child(code, str(tmp_path / "host.npz"))
    assert chosen == (_jit.AOT_MODULE_V3 if _jit.host_has_v3() else _jit.AOT_MODULE)
    (generic,) = _child(code, str(tmp_path / "generic.npz"), env={"GEARMESH_AOT_GENERIC": "1"})
    assert generic == _jit.AOT_MODULE
    a, g = np.load(tmp_path / "host.npz"), np.load(tmp_path / "generic.npz")
    for k in ("F_mesh", "w_pinion", "mu_mean", "W_friction", "dte"):
        assert np.max(np.abs(a[k] - g[k])) <= 1e-10 * (np.max(np.abs(g[k])) or 1.0), k


def test_kernel_fmus_carry_the_module_and_run_without_numba(aot_built):
    _, paths, _ = aot_built
    with zipfile.ZipFile(paths["GearMesh"]) as z:
        names = z.namelist()
        meta = json.loads(z.read("resources/gearmesh_fmu/_kernel_aot.json"))
    assert any(n.startswith("resources/gearmesh_fmu/_kernel_aot.") and n.endswith(".so") for n in names)
    assert any(n.startswith("resources/gearmesh_fmu/_kernel_aot_v3.") and n.endswith(".so") for n in names)
    assert meta["source_hash"] == _jit.package_hash(str(PKG))
    # what GearMesh calls: advance (steps, and its output rows), evaluate (initialisation)
    assert {"kernel.advance", "kernel.evaluate"} <= set(meta["exports"])
    with zipfile.ZipFile(paths["Motor"]) as z:  # no kernel there
        assert not [n for n in z.namelist() if "_kernel_aot" in n]
    code = r"""
import sys, fmpy
sv = {"tau_drive": 200.0, "tau_load": 100.0} if "GearMesh.fmu" in sys.argv[1] else {}
r = fmpy.simulate_fmu(sys.argv[1], stop_time=2e-3, step_size=1e-3, output_interval=1e-3,
                      start_values=sv, output=["F_mesh", "w_pinion"])
print("numba" in sys.modules, bool(abs(float(r["F_mesh"][-1])) < 1e9))
"""
    for model in ("GearMesh", "GearMeshCompliant"):
        out = _child(code, str(paths[model]), cwd=str(Path(paths[model]).parent))
        assert out == ["False", "True"], model


def test_compiled_functions_pickle_by_name():
    import pickle
    from gearmesh_fmu import kernel
    assert pickle.loads(pickle.dumps(kernel.advance)) is kernel.advance


def test_every_topology_and_law_runs_on_the_compiled_module(aot_built, tmp_path):
    """The module covers what the FMUs and studies run, not only the workloads' default case.

    The ``ehl`` law's table is built once per parameter set by the numerical EHL solver (numba,
    then cached on disk): it is built first, in its own process with its own cache folder, so the
    check does not depend on what an earlier run left in ~/.cache."""
    env = dict(os.environ, GEARMESH_EHL_CACHE=str(tmp_path / "ehl"))
    build = r"""
import warnings
warnings.simplefilter("ignore")
from gearmesh_fmu.parameters import resolve
from gearmesh_fmu.simulation import Simulator
Simulator(resolve("helical_stickslip", overrides=dict(t_end=5e-4, friction_model="ehl"))).initialize(0.0, 0.0)
"""
    r = subprocess.run([sys.executable, "-c", build], capture_output=True, text=True, cwd=str(ROOT),
                       timeout=900, env=env)
    assert r.returncode == 0, r.stderr[-3000:]
    assert list((tmp_path / "ehl").glob("ehl_table_*.npz")), "the EHL table was not cached"
    code = r"""
import sys, warnings
warnings.simplefilter("ignore")
from gearmesh_fmu.parameters import resolve
from gearmesh_fmu.simulation import Simulator
from gearmesh_fmu import _jit
for case, ov in (("hypoid", {}), ("herringbone_marine_24dof", {}), ("herringbone_marine", {}),
                 ("helical_stickslip", dict(friction_model="ehl")), ("helical_stickslip", dict(te_model="profile_random")),
                 ("helical_stickslip", dict(stick_model="elastic", friction_model="mixed"))):
    p = resolve(case, overrides=dict(t_end=5e-4, **ov))
    s = Simulator(p)
    s.initialize(p["T_drive"] if p["drive_mode"] == "torque" else 0.0, 0.0)
    s.run()
print("numba" in sys.modules, [c.key for c in _jit.REGISTRY if c.python_calls])
"""
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=str(ROOT), timeout=900,
                       env=env)
    assert r.returncode == 0, r.stderr[-3000:]
    assert r.stdout.split()[0] == "False", r.stdout  # nothing reached numba


def test_the_fmu_helper_hashes_the_package_as_the_library_does():
    """The FMU bootstrap (fmu_src/_gmfmu_common.py) cannot import the package it is about to place
    on sys.path, so it has its own copy of the source hash; the two must agree."""
    import importlib.util
    spec = importlib.util.spec_from_file_location("_gmfmu_common_hashcheck", ROOT / "fmu_src" / "_gmfmu_common.py")
    common = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(common)
    assert common.package_hash(str(PKG)) == _jit.package_hash(str(PKG))


BUILD = r"""
import os, sys
from numba.pycc import CC
from gearmesh_fmu import aot
parent = os.getpid()
fail_in_child = sys.argv[2] == "fail"
compile_ = CC.compile
def compile_once(self):
    if fail_in_child and os.getpid() != parent:
        raise RuntimeError("a compiler that fails in the forked process")
    return compile_(self)
CC.compile = compile_once
try:
    aot.build(sys.argv[1], verbose=False)
except RuntimeError as e:
    print("FAILED", e)
"""


@pytest.mark.skipif(not hasattr(os, "fork") or (os.cpu_count() or 1) < 2, reason="the parallel build needs fork and two cores")
def test_the_modules_compile_in_parallel_and_a_failed_one_fails_the_build(aot_built, tmp_path):
    """aot.build compiles the generic module in a forked process while it compiles the v3 one:
    both land with the table; a failure in the child fails the build (naming the module) and
    leaves no table, so _jit never loads a half-built pair.  (One BLAS thread, as
    build_in_subprocess runs it: the build forks only from a single-threaded process.)"""
    env = dict(os.environ, GEARMESH_NO_AOT="1", OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1", MKL_NUM_THREADS="1")
    ok, bad = tmp_path / "ok", tmp_path / "bad"
    ok.mkdir()
    bad.mkdir()
    r = subprocess.run([sys.executable, "-c", BUILD, str(ok), "ok"], capture_output=True, text=True,
                       cwd=str(ROOT), env=env, timeout=900)
    assert r.returncode == 0 and "FAILED" not in r.stdout, r.stderr[-3000:] + r.stdout
    assert {p.name.split(".")[0] for p in ok.glob("*.so")} == {_jit.AOT_MODULE, _jit.AOT_MODULE_V3}
    assert json.loads((ok / _jit.AOT_META).read_text())["source_hash"] == _jit.package_hash()
    r = subprocess.run([sys.executable, "-c", BUILD, str(bad), "fail"], capture_output=True, text=True,
                       cwd=str(ROOT), env=env, timeout=900)
    assert r.returncode == 0, r.stderr[-3000:]
    assert f"FAILED the ahead-of-time build of {_jit.AOT_MODULE} failed" in r.stdout, r.stdout
    assert "a compiler that fails in the forked process" in r.stderr
    assert not (bad / _jit.AOT_META).exists()


@pytest.mark.skipif(not os.path.exists("/proc/self/status"), reason="Linux /proc")
def test_the_build_forks_only_from_a_single_threaded_process():
    """aot._single_threaded gates the fork: a bare interpreter is single-threaded, a thread
    started makes it not."""
    code = ("import threading, time; from gearmesh_fmu import aot; a = aot._single_threaded(); "
            "t = threading.Thread(target=time.sleep, args=(0.5,)); t.start(); "
            "print(a, aot._single_threaded()); t.join()")
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1", MKL_NUM_THREADS="1")
    assert _child(code, env=env) == ["True", "False"]


def test_a_simulator_resolves_advance_once_and_again_for_a_replaced_array(aot_built, monkeypatch):
    """Simulator._call checks advance's 29 arguments once (Compiled.resolve) and then calls the
    compiled code directly while its arrays are the same objects; a replaced array is checked again:
    one the compiled signature cannot take goes to numba (passed to the compiled code it would be
    read as float64 memory), a new float64 one runs compiled again with its values."""
    import math

    from gearmesh_fmu import kernel as K
    from gearmesh_fmu.parameters import resolve
    from gearmesh_fmu.simulation import Simulator

    monkeypatch.setattr(_jit, "_aot", None)  # (re)load the table: the session built the module just now
    adv = K.advance
    monkeypatch.setattr(adv, "_variants", None)
    resolved, to_numba = [], []
    real_resolve = adv.resolve
    monkeypatch.setattr(adv, "resolve", lambda *a: resolved.append(a) or real_resolve(*a))

    class ToNumba(Exception):
        pass

    def jit_call(*a):
        to_numba.append(a)
        raise ToNumba

    monkeypatch.setattr(adv, "_jit_call", jit_call)
    p = resolve("reference_run", overrides={"w_pinion_start": 200.0})

    def fresh():
        s = Simulator(p)
        s.use_input_torques()
        s.initialize(500.0, 400.0)
        return s

    sim, ref = fresh(), fresh()
    for k in range(3):
        sim.advance((k + 1) * 1e-3, 500.0, 400.0)
        # the reference: the checked call of every argument, every step
        ref.ext[:] = (500.0, 400.0)
        t, _, _, status = adv(ref.t, (k + 1) * 1e-3, ref.h, ref.y, *ref.M, ref.mi, ref.mf, ref.st, ref.ext,
                              *ref._no_rows, math.inf, 0.0, False)
        ref.t = t
        assert status == 0
        assert np.array_equal(sim.y, ref.y) and sim.t == ref.t
    assert len(resolved) == 1 and not to_numba  # checked once, then run by the compiled code

    sim.ext = np.array([500.0, 400.0], dtype=np.float32)  # a type the compiled code cannot take
    with pytest.raises(ToNumba):
        sim.advance(4e-3)
    assert len(resolved) == 2 and len(to_numba) == 1

    sim.ext = np.array([600.0, 400.0])  # a new float64 array: compiled again, with its values
    ref.ext[:] = (600.0, 400.0)
    sim.advance(4e-3)
    t, _, _, _ = adv(ref.t, 4e-3, ref.h, ref.y, *ref.M, ref.mi, ref.mf, ref.st, ref.ext, *ref._no_rows,
                     math.inf, 0.0, False)
    assert len(resolved) == 3 and len(to_numba) == 1
    assert np.array_equal(sim.y, ref.y) and sim.t == t
