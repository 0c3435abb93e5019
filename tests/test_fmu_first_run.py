"""Without the ahead-of-time kernel (no C compiler, `--no-aot`; here: GEARMESH_NO_AOT=1) the build's
warm-up compiles the kernel into numba's cache for the FMUs' own package folder, so that a user's
first process after `python build_fmu.py` loads the compiled kernel instead of compiling it (the
time it takes is a benchmark: benchmarks/fmu_first_step.py; the ahead-of-time kernel:
tests/test_aot.py)."""
from __future__ import annotations

import os
import subprocess
import sys
import tempfile

CHILD = """
import sys, fmpy
fmpy.simulate_fmu(sys.argv[1], stop_time=2e-3, step_size=1e-3, output_interval=1e-3)
"""


def _cache_log(fmu, env) -> list[str]:
    r = subprocess.run([sys.executable, "-c", CHILD, str(fmu)], env=dict(env, NUMBA_DEBUG_CACHE="1"),
                       capture_output=True, text=True, cwd=tempfile.gettempdir(), timeout=900)
    assert r.returncode == 0, r.stderr[-2000:]
    return [ln for ln in (r.stdout + r.stderr).splitlines() if "[cache]" in ln and "kernel.advance" in ln]


def test_warm_up_at_build_time_leaves_a_cache_the_first_user_process_loads(fmu_build, tmp_path):
    import build_fmu
    _, paths, _ = fmu_build
    # a cache of our own, empty: the warm-up must fill it (not an earlier test's run)
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "numba"), GEARMESH_FMU_PKG_CACHE=str(tmp_path / "pkg"),
               GEARMESH_NO_AOT="1")
    assert not (tmp_path / "numba").exists()
    build_fmu.warm_up(paths["GearMesh"], verbose=False, env=env)
    assert list((tmp_path / "numba").rglob("kernel.advance-*.nbi")), "the warm-up compiled nothing"
    for name in ("GearMesh", "GearMeshCompliant"):
        log = _cache_log(paths[name], env)
        assert any("data loaded" in ln for ln in log), (name, log)
        assert not any("data saved" in ln for ln in log), (name, log)  # nothing left to compile


def test_library_warm_up_leaves_a_cache_the_main_job_loads(tmp_path):
    """`gearmesh drivetrain` runs its FMUs on the package it imported itself (this tree), whose
    numba cache is another one than the FMUs' bundled copy: the build warms it too."""
    import build_fmu
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "numba"), GEARMESH_NO_AOT="1")
    build_fmu.warm_up_library(verbose=False, env=env)
    assert list((tmp_path / "numba").rglob("kernel.advance-*.nbi")), "the warm-up compiled nothing"
    code = build_fmu._WARM_LIBRARY
    r = subprocess.run([sys.executable, "-c", code], env=dict(env, NUMBA_DEBUG_CACHE="1"), capture_output=True,
                       text=True, cwd=str(build_fmu.ROOT), timeout=900)
    assert r.returncode == 0, r.stderr[-2000:]
    log = [ln for ln in (r.stdout + r.stderr).splitlines() if "[cache]" in ln and "kernel.advance" in ln]
    assert any("data loaded" in ln for ln in log), log
    assert not any("data saved" in ln for ln in log), log


def test_fmus_built_from_other_sources_are_recognised(fmu_build, tmp_path):
    """`gearmesh drivetrain` rebuilds dist/*.fmu whose bundled package is not this tree's (their
    variables may differ from the master's); the check reads the FMU's BUNDLE_HASH."""
    import re
    import zipfile
    import build_fmu
    _, paths, _ = fmu_build
    assert build_fmu.bundled_hash(paths["GearMesh"]) == build_fmu.source_hash()
    other = tmp_path / "GearMesh.fmu"
    with zipfile.ZipFile(paths["GearMesh"]) as zin, zipfile.ZipFile(other, "w") as zout:
        for item in zin.infolist():
            data = zin.read(item.filename)
            if item.filename.startswith("resources/_gmfmu_common") and item.filename.endswith(".py"):
                data = re.sub(rb"BUNDLE_HASH: str \| None = '[0-9a-f]+'", b"BUNDLE_HASH: str | None = '0123456789abcdef'",
                              data)
            zout.writestr(item, data)
    assert build_fmu.bundled_hash(other) == "0123456789abcdef" != build_fmu.source_hash()
