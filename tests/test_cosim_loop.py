"""The co-simulation master's stepping loop in C (gearmesh_fmu/cosim_loop.c): it makes the calls of
the Python loop of CoSimulation.run, so every recorded value is the same bit for bit -- in each
exchange order -- and an FMU that fails mid-run is reported the same way (FMU, function, time,
status, its messages).  The FMUs and the loop are built once per session (build_fmu.build_all)."""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from gearmesh_fmu import cosim  # noqa: E402


@pytest.fixture(scope="module")
def fmus(fmu_build):
    _, paths, _ = fmu_build
    assert cosim.native_loop() is not None, "build_fmu.build_all did not leave a current _cosim_loop.so"
    return {k: str(v) for k, v in paths.items()}


def _run(monkeypatch, loop, make, stop_time, **kw):
    monkeypatch.setenv("GEARMESH_COSIM_LOOP", loop)
    monkeypatch.setattr(cosim, "_loop_lib", [])
    return make().run(stop_time=stop_time, step_size=1e-3, **kw)


def _logging_calls(monkeypatch, sink):
    """Route the stepping loop's FMI functions (both loops take them from fmpy's table when they
    bind their calls) through ctypes callbacks that log each call: FMU, function, arguments and
    the values read, into the list ``sink[0]``."""
    import ctypes

    real_bind = cosim._Slave.bind_calls
    keep = []

    def bind_calls(slave):
        fns = slave.fmu._functions
        for name in cosim._LOOP_FUNCTIONS:
            fn = fns[name]

            def logged(*a, fn=fn, name=name):
                st = fn(*a)
                if name == "fmi2DoStep":
                    sink[0].append((slave.name, name, a[1], a[2], st))
                else:
                    n = a[2]
                    sink[0].append((slave.name, name, tuple(a[1][:n]), tuple(a[3][:n]), st))
                return st
            cb = ctypes.CFUNCTYPE(fn.restype, *fn.argtypes)(logged)
            keep.append(cb)
            fns[name] = cb
        real_bind(slave)
    monkeypatch.setattr(cosim._Slave, "bind_calls", bind_calls)
    return keep


@pytest.mark.parametrize("order, exchange", [("gauss-seidel", "resolved"), ("jacobi", "resolved"),
                                             ("jacobi", "snapshot")])
def test_the_compiled_loop_records_what_the_python_loop_records(fmus, monkeypatch, order, exchange):
    sys.path.insert(0, str(ROOT / "drivetrain_examples"))
    from acceleration_run import CONNECTIONS, RECORD, STEP_ORDER, reference_parameters

    def make():
        return cosim.CoSimulation({k: fmus[k] for k in ("Motor", "GearMesh", "Load")}, CONNECTIONS,
                                  parameters=reference_parameters(), record=RECORD + ["Motor.w", "Load.w"],
                                  order=order, exchange=exchange, step_order=STEP_ORDER, progress=False)

    py_calls, c_calls = [], []
    sink = [py_calls]
    keep = _logging_calls(monkeypatch, sink)  # noqa: F841 (the callbacks live as long as the runs)
    py = _run(monkeypatch, "python", make, 0.15)
    sink[0] = c_calls
    c = _run(monkeypatch, "native", make, 0.15)
    assert (py.loop, c.loop) == ("python", "native")
    # call for call: the same FMI calls in the same order, with the same arguments and answers
    # (initialisation included: both loops run the same Python code there)
    assert len(c_calls) > 7 * 150 and c_calls == py_calls
    assert list(py.data) == list(c.data)
    for k in py.data:
        assert np.array_equal(py.data[k], c.data[k]), k
    assert c["GearMesh.n_contacts"].dtype == np.float64 and np.all(c["GearMesh.n_contacts"][5:] > 0)
    assert py.messages == c.messages


def test_an_fmu_failing_mid_run_is_reported_as_by_the_python_loop(fmus, monkeypatch):
    # Motor.w_set -> Load1 -> ... -> Load6 -> Motor.w: each Load squares and scales its speed
    # (c2 = 1e7), so the set-point's 0.1 rad/s at 1 ms reaches Motor.w as inf, and the Motor's
    # next doStep refuses it (fmi2Discard)
    loads = [f"Load{i}" for i in range(1, 7)]
    chain = ["Motor.w_set"] + [x for name in loads for x in (f"{name}.w", f"{name}.tau")] + ["Motor.w"]

    def make():
        return cosim.CoSimulation({"Motor": fmus["Motor"], **{n: fmus["Load"] for n in loads}},
                                  connections=cosim.connect_chain(*chain),
                                  parameters={"Motor": {"w_end": 100.0},
                                              **{n: {"load_c2": 1e7} for n in loads}},
                                  record=["Motor.w_set", "Load6.tau"], progress=False)

    errors = {}
    for loop in ("python", "native"):
        with pytest.raises(cosim.FMUError) as e:
            _run(monkeypatch, loop, make, 0.01)
        errors[loop] = e.value
    py, c = errors["python"], errors["native"]
    assert (c.fmu, c.function, c.time, c.status) == ("Motor", "fmi2DoStep", pytest.approx(1e-3), 2)
    assert (py.fmu, py.function, py.time, py.status) == (c.fmu, c.function, c.time, c.status)
    assert py.messages == c.messages and "'w' = inf" in c.messages[-1]
    assert str(py) == str(c)


def test_a_library_built_from_other_sources_is_not_used(fmus, monkeypatch, tmp_path):
    """The compiled loop is used only when its stamp names the current cosim_loop.c: a library of
    another source (an older build) would read another Plan layout."""
    import shutil
    so = tmp_path / cosim.LOOP_LIBRARY.name
    shutil.copyfile(cosim.LOOP_LIBRARY, so)
    monkeypatch.setattr(cosim, "LOOP_LIBRARY", so)
    monkeypatch.setattr(cosim, "_loop_lib", [])
    so.with_suffix(".hash").write_text("0123456789abcdef\n")
    assert cosim.native_loop() is None
    monkeypatch.setattr(cosim, "_loop_lib", [])
    so.with_suffix(".hash").write_text(cosim.loop_source_hash() + "\n")
    assert cosim.native_loop() is not None
