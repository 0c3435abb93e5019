"""Other masters and checkers on the FMUs: fmu-manipulation-toolbox's checker and its FMU
container, and ecos (ecospy) running the SSP.  Each runs in a subprocess."""
from __future__ import annotations

import json
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

import importlib.util  # noqa: E402

import fmu_manipulation_toolbox  # noqa: E402,F401  (test dependencies: a missing one must fail, not skip)

# ecospy cannot be imported before libtbb.so.12 is loaded (done in the subprocess); it must exist
assert importlib.util.find_spec("ecospy") is not None, "pip install ecospy tbb (the test extra)"

STOP = 0.1  # the container initialises without the loop values: 3 % apart at 0.05 s, 0.1 % at 0.1 s
# (with the continuous PI of before).  The sampled speed controller makes the exchange scheme matter:
# its sample at t sees the rotor speed of t (Gauss-Seidel) or of t - h (outputs read after doStep),
# a one-sample delay in the speed loop; the containers and ecos read after doStep, so they are
# compared with our master's snapshot exchange.  Measured at 0.1 s: ecos 0.3 %, the container
# 0.8 % (w_input) and 1.6 % (w_gear) from it (the coupling mode rings at 127 Hz in these speeds).
TOL = 0.02  # the container (ecos: 1 %)


def _py(code: str, cwd=None, timeout=600):
    p = subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True, text=True,
                       timeout=timeout, cwd=cwd)
    assert p.returncode == 0, (p.stdout[-2000:], p.stderr[-3000:])
    return p


def _result(p):
    return json.loads(next(ln for ln in p.stdout.splitlines() if ln.startswith("RESULT "))[7:])


@pytest.fixture(scope="module")
def ours(fmu_build):
    """Our master on the acceleration SSP's system, Jacobi (the containers' and ecos' scheme)."""
    from drivetrain_examples.acceleration_run import CONNECTIONS
    from drivetrain_examples.acceleration_ssp import cosim_parameters
    from gearmesh_fmu.cosim import CoSimulation
    fmus = {k: fmu_build[1][k] for k in ("Motor", "GearMesh", "Load")}
    return CoSimulation(fmus, CONNECTIONS, cosim_parameters(), order="jacobi", exchange="snapshot",
                        progress=False, record=["GearMesh.w_pinion", "GearMesh.w_input",
                                                "GearMesh.w_gear"]).run(STOP, 1e-3)


def test_fmu_manipulation_toolbox_checker_is_clean(fmu_build):
    for name, path in fmu_build[1].items():
        p = subprocess.run([sys.executable, "-c", "import sys; from fmu_manipulation_toolbox.cli.fmutool "
                            "import fmutool; sys.argv = ['fmutool'] + sys.argv[1:]; fmutool()",
                            "-input", str(path), "-check"], capture_output=True, text=True, timeout=300)
        out = p.stdout + p.stderr
        assert p.returncode == 0, out
        assert "This FMU seems to be compliant with FMI-2.0" in out, (name, out)
        assert "No semantic error against the FMI-2 standard" in out, (name, out)
        assert not [ln for ln in out.splitlines() if ln.startswith(("ERROR", "WARNING"))], (name, out)


def test_fmu_container_of_the_three_agrees_with_our_master(fmu_build, ours, tmp_path):
    from drivetrain_examples.acceleration_ssp import build_ssp
    ssp = build_ssp(fmu_build[0], tmp_path / "acceleration_run.ssp")
    p = subprocess.run([sys.executable, "-c", "import sys; from fmu_manipulation_toolbox.cli.fmucontainer "
                        "import fmucontainer; sys.argv = ['fmucontainer'] + sys.argv[1:]; fmucontainer()",
                        "-container", f"{ssp.name}:0.001", "-fmu-directory", str(tmp_path)],
                       capture_output=True, text=True, timeout=600, cwd=tmp_path)
    container = tmp_path / "acceleration_run.fmu"
    assert p.returncode == 0 and container.is_file(), p.stdout[-2000:] + p.stderr[-2000:]
    r = _result(_py(f"""
        import json
        from fmpy import simulate_fmu
        r = simulate_fmu({str(container)!r}, stop_time={STOP!r}, step_size=1e-3, output_interval=1e-3,
                         logger=lambda *a: None)
        # (the container exposes the connected ports: the rotor speed w_input, not w_pinion)
        print("RESULT " + json.dumps({{"w_input": r["gearmesh.w_input"][-1], "w_gear": r["gearmesh.w_gear"][-1],
                                       "t": r["time"][-1]}}))
    """))
    assert r["t"] == pytest.approx(STOP)
    assert r["w_input"] > 5.0  # the reference run accelerating (about 32 rad/s at 0.1 s)
    assert r["w_input"] == pytest.approx(ours["GearMesh.w_input"][-1], rel=TOL)
    assert r["w_gear"] == pytest.approx(ours["GearMesh.w_gear"][-1], rel=TOL)


def test_ecos_runs_the_ssp_and_agrees_with_our_master(fmu_build, ours, tmp_path):
    from drivetrain_examples.acceleration_ssp import build_ssp
    ssp = build_ssp(fmu_build[0], tmp_path / "acceleration_run.ssp")
    r = _result(_py(f"""
        import ctypes, json, sys
        from pathlib import Path
        # ecospy's native library needs libtbb.so.12 (pip package tbb) loaded globally first
        libs = sorted(Path(sys.prefix, "lib").glob("libtbb.so.12*"))
        ctypes.CDLL(str(libs[0]), mode=ctypes.RTLD_GLOBAL)
        from ecospy import EcosSimulation
        sim = EcosSimulation(step_size=1e-3, ssp_path={str(ssp)!r})
        sim.init()
        sim.step_until({STOP!r} + 5e-4)
        out = {{"t": sim.get_time(), "w_pinion": sim.get_real("GearMesh::w_pinion"),
                "w_gear": sim.get_real("GearMesh::w_gear")}}
        sim.terminate()
        sim.free()
        print("RESULT " + json.dumps(out))
    """))
    assert r["t"] == pytest.approx(STOP, abs=1e-9)
    assert r["w_pinion"] > 5.0
    assert r["w_pinion"] == pytest.approx(ours["GearMesh.w_pinion"][-1], rel=0.01)
    assert r["w_gear"] == pytest.approx(ours["GearMesh.w_gear"][-1], rel=0.01)
