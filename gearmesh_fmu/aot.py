"""Ahead-of-time compilation of the package's numba functions (numba.pycc) into
``gearmesh_fmu/_kernel_aot*.so`` plus ``_kernel_aot.json``, so that a process runs the kernel
without importing numba at all (docs/performance.md, "First run").

What is compiled: every ``@njit`` function that Python calls in the representative work of
:func:`_workloads` (the GearMesh and GearMeshCompliant FMUs' calls, a library run with rows and
contact rows), with exactly the argument types seen there (numba's own type inference gives the
return types).  Two modules of the same functions: ``_kernel_aot`` for a generic x86-64 CPU (SSE2),
so that an FMU carrying it runs on any x86-64 Linux machine with the same Python, and
``_kernel_aot_v3`` for x86-64-v3 (AVX2, FMA: 8 % faster on the reference run here), loaded where
the CPU has its features (``_jit.host_has_v3``).  The modules record the hash of the sources they were
compiled from; ``_jit`` uses it only when that hash is the package's, and only for calls whose
arguments have the compiled types -- anything else goes through numba's just-in-time compiler.

    python -m gearmesh_fmu.aot        # (re)build next to the package's sources

``python build_fmu.py`` runs this when the sources changed and ships the result inside the FMUs.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

from . import _jit

META = _jit.AOT_META
MODULE = _jit.AOT_MODULE
#: the modules built: (name, LLVM target CPU; '' = generic)
TARGETS = ((_jit.AOT_MODULE, ""), (_jit.AOT_MODULE_V3, "x86-64-v3"))


def _workloads() -> None:
    """The calls an FMU and a library run make (2 ms each; 0.5 ms of the larger topologies), so
    that every Python-called compiled function has its argument types recorded by numba."""
    import warnings

    from .compliant import CompliantSimulator
    from .parameters import resolve
    from .simulation import Simulator
    warnings.simplefilter("ignore")
    # GearMesh FMU: the default case driven by torque inputs, outputs read after each step
    sim = Simulator(resolve(None))
    sim.use_input_torques()
    sim.initialize(0.0, 0.0)
    for k in (1, 2):
        sim.advance(k * 1e-3, 100.0, 50.0)
        sim.outputs()
    # GearMeshCompliant FMU: flange angles and speeds
    cs = CompliantSimulator(resolve(None))
    cs.initialize_flanges(0.0, 0.0, 0.0, 0.0, 0.0)
    _, w_in = cs.drive_motion()
    _, w_out = cs.load_motion()
    for k in (1, 2):
        cs.advance_flanges(k * 1e-3, w_in * k * 1e-3, w_in, w_out * k * 1e-3, w_out)
        cs.outputs()
    # library: the reference run (sampled speed controller, stick-slip) with rows and contact rows
    ref = Simulator(resolve("reference_run", overrides=dict(t_end=2e-3)))
    ref.initialize()
    ref.run(contacts=True)
    # the other topologies and stiffness models (the set-up evaluates the tabulated and Fourier
    # stiffness from Python): the 24-DOF herringbone and the hypoid
    for case in ("herringbone_marine_24dof", "hypoid"):
        p = resolve(case, overrides=dict(t_end=5e-4))
        sim = Simulator(p)
        sim.initialize(p["T_drive"] if p["drive_mode"] == "torque" else 0.0, 0.0)
        sim.run()


def _descriptor(ty):
    """What _jit._matches checks for an argument of numba type ``ty`` (None: not exportable)."""
    import numpy as np
    from numba.core import types
    if ty == types.float64:
        return "f"
    if ty == types.int64:
        return "i"
    if ty == types.boolean:
        return "b"
    if isinstance(ty, types.Array) and ty.mutable and ty.layout in ("C", "A") \
            and isinstance(ty.dtype, (types.Float, types.Integer, types.Boolean)):
        return ["a", np.dtype(str(ty.dtype)).char, ty.ndim, ty.layout]
    return None


def _forwarder(disp, n: int):
    """A plain function of n arguments that calls ``disp`` (what pycc compiles: the exported
    symbol gets pycc's flags, the function itself keeps its own numba options)."""
    names = ", ".join(f"a{i}" for i in range(n))
    ns = {"_f": disp}
    exec(f"def forward({names}):\n    return _f({names})\n", ns)  # noqa: S102 - generated forwarder
    return ns["forward"]


def build(out_dir: str | Path = _jit.PACKAGE_DIR, verbose: bool = True) -> Path:
    """Run the workloads through numba, then compile what they called with pycc.  Must run in a
    process started with GEARMESH_NO_AOT=1 (so that numba, not an older module, sees the calls)."""
    if not _jit._NO_AOT:
        raise RuntimeError("gearmesh_fmu.aot.build needs GEARMESH_NO_AOT=1 (use build_in_subprocess)")
    from numba.core import types, typing
    from numba.pycc import CC

    t0 = time.perf_counter()
    _workloads()
    t1 = time.perf_counter()
    out_dir = Path(out_dir)
    src_hash = _jit.package_hash()
    exports: dict[str, list] = {}
    skipped = []
    to_export = []  # (name, signature, forwarder)
    for c in _jit.REGISTRY:
        if not c.python_calls or c._disp is None:
            continue
        # a constant passed from Python is typed as a literal (Literal[int](2)): compiled for its type
        sigs = []
        for sig in c._disp.nopython_signatures:
            sig = typing.signature(sig.return_type, *[types.unliteral(a) for a in sig.args])
            if sig not in sigs:
                sigs.append(sig)
        for i, sig in enumerate(sigs):
            desc = [_descriptor(a) for a in sig.args]
            if any(d is None for d in desc):
                skipped.append(f"{c.key}{sig}")
                continue
            name = f"{c.key.replace('.', '__')}__{i}"
            to_export.append((name, sig, _forwarder(c._disp, len(sig.args))))
            exports.setdefault(c.key, []).append([name, desc])
    ns: dict = {}
    exec(f"def source_hash():\n    return {_jit.hash_int(src_hash)}\n", ns)  # noqa: S102
    # the modules and their table replace the old ones only together: the table is written last
    meta = out_dir / META
    if meta.exists():
        meta.unlink()
    def compile_module(module, cpu):
        cc = CC(module)
        cc.target_cpu = cpu
        cc.output_dir = str(out_dir)
        cc.verbose = False
        for name, sig, fn in to_export:
            cc.export(name, sig)(fn)
        cc.export("source_hash", types.int64())(ns["source_hash"])
        cc.compile()

    # the targets compile independently (LLVM and the C compiler, ~11 s each here): with more than
    # one core, the first ones in forked children while this process compiles the last -- only
    # from a single-threaded process (a fork copies no other thread, nor releases what they hold;
    # build_in_subprocess keeps the BLAS libraries to one thread for this)
    children = []
    parallel = (hasattr(os, "fork") and (os.cpu_count() or 1) > 1 and _single_threaded()
                and os.environ.get("GEARMESH_AOT_SERIAL", "") in ("", "0"))
    try:
        for k, (module, cpu) in enumerate(TARGETS):
            if parallel and k < len(TARGETS) - 1:
                sys.stdout.flush()
                sys.stderr.flush()
                pid = os.fork()
                if pid == 0:  # the child: compile one module, exit without running the parent's cleanup
                    code = 1
                    try:
                        compile_module(module, cpu)
                        code = 0
                    except BaseException:  # noqa: BLE001 - reported through the exit status
                        import traceback
                        traceback.print_exc()
                    finally:
                        sys.stdout.flush()
                        sys.stderr.flush()
                        os._exit(code)
                children.append((pid, module))
            else:
                compile_module(module, cpu)
    finally:  # (also when this process's compile failed: no child outlives the build)
        failed = [module for pid, module in children if os.waitpid(pid, 0)[1] != 0]
    if failed:
        raise RuntimeError(f"the ahead-of-time build of {', '.join(failed)} failed (its error is above)")
    t2 = time.perf_counter()
    meta.write_text(json.dumps({"source_hash": src_hash, "exports": exports, "skipped": skipped,
                                "python": sys.version.split()[0],
                                "numba": __import__("numba").__version__}, indent=1))
    if verbose:
        print(f"compiled {sum(len(v) for v in exports.values())} functions ahead of time into "
              f"{out_dir / MODULE}* (workloads {t1 - t0:.1f} s, pycc {t2 - t1:.1f} s)"
              + (f"; not exportable: {', '.join(skipped)}" if skipped else ""))
    return out_dir


def _single_threaded() -> bool:
    """Does this process run one thread (Linux: /proc/self/status)?  False where unknown."""
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("Threads:"):
                    return int(line.split()[1]) == 1
    except (OSError, ValueError, IndexError):
        pass
    return False


def is_current(pkg_dir: str | Path = _jit.PACKAGE_DIR) -> bool:
    """Is there a module built from these exact sources in pkg_dir?"""
    pkg_dir = Path(pkg_dir)
    return _jit.current_table(str(pkg_dir)) is not None and any(pkg_dir.glob(f"{MODULE}.*.so"))


def build_in_subprocess(pkg_dir: str | Path = _jit.PACKAGE_DIR, verbose: bool = True,
                        timeout: float = 1800.0) -> bool:
    """Build the module for the package in pkg_dir in a fresh process (cwd = its parent, so that
    this package is the one imported).  Returns True on success; on failure (no C compiler, no
    numba) prints why and returns False -- the package then runs on numba's JIT as before."""
    pkg_dir = Path(pkg_dir).resolve()
    env = dict(os.environ, GEARMESH_NO_AOT="1")
    env.pop("GEARMESH_NO_JIT", None)
    for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):  # (see build: one thread)
        env.setdefault(var, "1")
    env["PYTHONPATH"] = os.pathsep.join([str(pkg_dir.parent)] + [p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p])
    r = subprocess.run([sys.executable, "-m", "gearmesh_fmu.aot"], cwd=str(pkg_dir.parent), env=env,
                       capture_output=True, text=True, timeout=timeout)
    if r.returncode != 0:
        tail = (r.stderr or r.stdout).strip().splitlines()[-3:]
        print("gearmesh_fmu.aot: the ahead-of-time build failed; the kernel will be compiled just in "
              "time instead:\n  " + "\n  ".join(tail), file=sys.stderr)
        return False
    if verbose and r.stdout.strip():
        print(r.stdout.strip())
    return is_current(pkg_dir)


def main(argv=None) -> int:
    if not _jit._NO_AOT:
        return 0 if build_in_subprocess() else 1
    build()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
