"""Shared fixtures: the FMUs (and the SSP made of them) are built once per test session."""
from __future__ import annotations

import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:  # build_fmu.py and drivetrain_examples/ live at the repo root
    sys.path.insert(0, str(ROOT))


def pytest_sessionstart(session):
    """Compile the kernel ahead of time before any test runs (build_fmu.build_aot, which skips a
    current module), so that this process and every process a test starts run the same code:
    the ahead-of-time code (for any x86-64) and the just-in-time code (for this CPU) agree to
    ~1e-13, not bit for bit, and some tests compare a subprocess's rows with the library's exactly.  (GEARMESH_NO_AOT=1 runs everything on the JIT.)"""
    import build_fmu
    build_fmu.build_aot(verbose=False)


@pytest.fixture(scope="session")
def fmu_build(tmp_path_factory):
    """(folder, {"Motor": path, "GearMesh": path, "Load": path}, ssp path) built from the tree."""
    import build_fmu
    from drivetrain_examples.acceleration_ssp import build_ssp
    dest = tmp_path_factory.mktemp("fmus")
    paths = build_fmu.build_all(dest, verbose=False)
    ssp = build_ssp(dest, dest / "acceleration_run.ssp")
    return dest, paths, ssp
