#!/usr/bin/env python
"""Build the gearmesh_fmu co-simulation FMUs: dist/Motor.fmu, dist/Load.fmu, dist/GearMesh.fmu,
dist/GearMeshCompliant.fmu, dist/Inertia.fmu.

Each FMU is built with pythonfmu's ``FmuBuilder.build_FMU`` (``needsExecutionTool=false``, FMU
state get/set and serialisation on) from its slave script in ``fmu_src/``, with

* the FMU-side helper ``fmu_src/_gmfmu_common.py`` bundled under a name unique to that FMU
  (``_gmfmu_common_motor.py`` ...), since pythonfmu imports all FMUs' resources into one
  ``sys.modules``;
* a copy of the ``gearmesh_fmu`` package, so that the FMU is self-contained.  All three FMUs of one
  build bundle the identical package, so whichever copy is imported first serves all three
  (harmless).  When a process has already imported ``gearmesh_fmu`` (e.g. the master
  ``gearmesh_fmu.cosim``), that copy is used; each FMU compares its source hash with the one of
  its bundle at initialisation and logs a warning if they differ.

Every FMU's Linux binary ``binaries/linux64/<id>.so`` is the project's own FMI 2.0 layer,
``fmu_src/native/gmfmu_fmi2.c``, compiled here with the system C compiler (setuptools' compiler
helper, configured from Python's sysconfig; ``$CC`` overrides), in place of pythonfmu's wrapper;
``resources/gmfmu_python.txt`` names the Python it runs in (this interpreter, its libpython and
home) and the slave module and class.  See docs/fmus.md, "Using the FMUs in Dymola, OpenModelica,
Simulink".

Then ``modelDescription.xml`` is post-processed: ``<UnitDefinitions>`` and ``unit=`` on every
Real, ``min``/``max`` from the parameter registry, ``<DefaultExperiment>``, and a complete
``<ModelStructure>`` (``<Outputs>`` with the true input dependencies and ``<InitialUnknowns>``,
which pythonfmu omits).  Finally every FMU is checked with ``fmpy.validation.validate_fmu``.

The kernel FMUs (GearMesh, GearMeshCompliant) carry the kernel compiled ahead of time
(``gearmesh_fmu/_kernel_aot*``, built here by ``gearmesh_fmu.aot`` when the sources changed; about
80 s), so that they start without numba (docs/performance.md, "First run"); each is then run once
in a fresh process (two 1 ms steps) as a check.  Without it (``--no-aot``, or no C compiler) that
run, and one of the repository's package for 2 ms, compile the kernel into numba's on-disk cache
(for the FMUs' content-addressed package folder and for this tree) at build time instead of in the
user's first process (``--no-warm`` skips the runs).
"""
from __future__ import annotations

import argparse
import importlib
import io
import math
import os
import shutil
import subprocess
import sys
import tempfile
import time
import zipfile
from pathlib import Path
from xml.dom.minidom import parseString
from xml.etree import ElementTree as ET

ROOT = Path(__file__).resolve().parent
SRC = ROOT / "fmu_src"
PKG = ROOT / "gearmesh_fmu"

#: model identifier -> (slave script, suffix of the unique helper module name)
FMUS = {
    "Motor": ("gearmesh_motor_fmu.py", "motor"),
    "Load": ("gearmesh_load_fmu.py", "load"),
    "GearMesh": ("gearmesh_mesh_fmu.py", "gearmesh"),
    "GearMeshCompliant": ("gearmesh_compliant_fmu.py", "compliant"),
    "Inertia": ("gearmesh_inertia_fmu.py", "inertia"),
}
#: model identifier -> slave scripts bundled too, as {script: unique module name}; their own
#: helper import ("_gmfmu_common_<suffix>") is renamed to this FMU's
EXTRA_MODULES = {"GearMeshCompliant": {"gearmesh_mesh_fmu.py": "_gmfmu_mesh_compliant"}}
#: the FMUs that run the numba kernel (warmed at build time, see warm_up)
KERNEL_FMUS = ("GearMesh", "GearMeshCompliant")

_WARM_SCRIPT = """
import sys
import fmpy
fmpy.simulate_fmu(sys.argv[1], stop_time=2e-3, step_size=1e-3, output_interval=1e-3)
"""
#: the same for the repository's package (what `gearmesh` imports, and with it the FMUs it runs)
_WARM_LIBRARY = """
import warnings
warnings.simplefilter("ignore")
from gearmesh_fmu.parameters import resolve
from gearmesh_fmu.simulation import Simulator
sim = Simulator(resolve("reference_run", overrides=dict(t_end=2e-3)))
sim.initialize()
sim.run()
"""

_BASE = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")
#: SI unit strings used by the FMUs -> (base-unit exponents, factor)
UNITS: dict[str, tuple[dict[str, int], float]] = {
    "1": ({}, 1.0),
    "m": ({"m": 1}, 1.0),
    "s": ({"s": 1}, 1.0),
    "kg": ({"kg": 1}, 1.0),
    "rad": ({"rad": 1}, 1.0),
    "deg": ({"rad": 1}, math.pi / 180.0),
    "N": ({"kg": 1, "m": 1, "s": -2}, 1.0),
    "N.m": ({"kg": 1, "m": 2, "s": -2}, 1.0),
    "J": ({"kg": 1, "m": 2, "s": -2}, 1.0),
    "W": ({"kg": 1, "m": 2, "s": -3}, 1.0),
    "rad/s": ({"rad": 1, "s": -1}, 1.0),
    "rad/s2": ({"rad": 1, "s": -2}, 1.0),
    "m/s": ({"m": 1, "s": -1}, 1.0),
    "1/s": ({"s": -1}, 1.0),
    "kg.m2": ({"kg": 1, "m": 2}, 1.0),
    "kg/m3": ({"kg": 1, "m": -3}, 1.0),
    "Pa": ({"kg": 1, "m": -1, "s": -2}, 1.0),
    "Pa.s": ({"kg": 1, "m": -1, "s": -1}, 1.0),
    "1/Pa": ({"kg": -1, "m": 1, "s": 2}, 1.0),
    "N/m": ({"kg": 1, "s": -2}, 1.0),
    "N.m.s/rad": ({"kg": 1, "m": 2, "s": -1, "rad": -1}, 1.0),
    "N.m/rad": ({"kg": 1, "m": 2, "s": -2, "rad": -1}, 1.0),
    "N.m.s2/rad2": ({"kg": 1, "m": 2, "rad": -2}, 1.0),
}


if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))
import gearmesh_fmu.parameters  # noqa: E402,F401  (the repo's copy, before any staging folder)


class BuildError(RuntimeError):
    pass


def _num(x: float | int) -> str:
    return str(int(x)) if isinstance(x, int) else f"{float(x):.16g}"


def finish_model_description(xml: bytes, meta: dict) -> bytes:
    """Add units, ranges, default experiment and the complete ModelStructure."""
    root = ET.fromstring(xml)
    mv = root.find("ModelVariables")
    svs = list(mv)
    index = {sv.get("name"): i + 1 for i, sv in enumerate(svs)}
    vmeta = meta["variables"]
    used_units: set[str] = set()

    for sv in svs:
        name = sv.get("name")
        m = vmeta.get(name)
        if m is None:
            raise BuildError(f"variable {name!r} has no metadata")
        if not sv.get("description"):
            raise BuildError(f"variable {name!r} has no description")
        typ = sv[0]
        if typ.tag == "Real":
            unit = m.get("unit")
            if not unit:
                raise BuildError(f"Real variable {name!r} has no unit")
            if unit not in UNITS:
                raise BuildError(f"unit {unit!r} of {name!r} is not in build_fmu.UNITS")
            used_units.add(unit)
            typ.set("unit", unit)
        if typ.tag in ("Real", "Integer"):
            for key in ("min", "max"):
                v = m.get(key)
                if v is not None:
                    typ.set(key, _num(int(v) if typ.tag == "Integer" else float(v)))
        if typ.tag in ("Integer", "Boolean", "String") and sv.get("variability") == "continuous":
            raise BuildError(f"{typ.tag} variable {name!r} cannot be continuous")

    # <UnitDefinitions> right after <CoSimulation>
    for old in root.findall("UnitDefinitions"):
        root.remove(old)
    ud = ET.Element("UnitDefinitions")
    for u in sorted(used_units):
        exps, factor = UNITS[u]
        ue = ET.SubElement(ud, "Unit", name=u)
        attrs = {k: str(exps[k]) for k in _BASE if exps.get(k)}
        if factor != 1.0:
            attrs["factor"] = f"{factor:.17g}"
        ET.SubElement(ue, "BaseUnit", attrs)
    children = list(root)
    pos = [c.tag for c in children].index("CoSimulation") + 1
    root.insert(pos, ud)

    # <DefaultExperiment> right before <ModelVariables> (after LogCategories)
    for old in root.findall("DefaultExperiment"):
        root.remove(old)
    start, stop, step = meta["default_experiment"]
    de = ET.Element("DefaultExperiment", startTime=_num(float(start)), stopTime=_num(float(stop)),
                    stepSize=_num(float(step)))
    root.insert([c.tag for c in root].index("ModelVariables"), de)

    # <ModelStructure>
    for old in root.findall("ModelStructure"):
        root.remove(old)
    ms = ET.SubElement(root, "ModelStructure")
    outs = [sv for sv in svs if sv.get("causality") == "output"]
    if outs:
        oe = ET.SubElement(ms, "Outputs")
        for sv in outs:
            deps = [index[d] for d in vmeta[sv.get("name")].get("depends_on", ())]
            ET.SubElement(oe, "Unknown", index=str(index[sv.get("name")]),
                          dependencies=" ".join(map(str, sorted(deps))))
    inits = [sv for sv in svs
             if (sv.get("causality") == "output" and sv.get("initial", "calculated") != "exact")
             or sv.get("causality") == "calculatedParameter"]
    if inits:
        ie = ET.SubElement(ms, "InitialUnknowns")
        for sv in inits:
            deps = [index[d] for d in vmeta[sv.get("name")].get("initial_depends_on", ())]
            ET.SubElement(ie, "Unknown", index=str(index[sv.get("name")]),
                          dependencies=" ".join(map(str, sorted(deps))))
    for el in root.iter():
        if el.text is not None and not el.text.strip():
            el.text = None
        el.tail = None
    return parseString(ET.tostring(root, "utf-8")).toprettyxml(indent="  ", encoding="UTF-8")


# ----------------------------------------------------------------------------------------------
# the native FMI layer
# ----------------------------------------------------------------------------------------------
NATIVE_SRC = SRC / "native" / "gmfmu_fmi2.c"
_NATIVE_CACHE: dict[str, bytes] = {}


def _c_compiler():
    """setuptools' C compiler object, configured like the one that built this Python."""
    try:
        from setuptools._distutils import ccompiler, sysconfig as dsysconfig
    except ImportError as e:  # pragma: no cover - setuptools is a dependency
        raise BuildError(f"cannot import setuptools' compiler helper ({e}); pip install setuptools") from None
    cc = ccompiler.new_compiler()
    dsysconfig.customize_compiler(cc)
    exe = (getattr(cc, "compiler_so", None) or ["cc"])[0]
    if shutil.which(exe) is None:
        raise BuildError(
            f"no C compiler: {exe!r} (from $CC or Python's sysconfig) is not on PATH. The FMUs' native "
            f"FMI layer {NATIVE_SRC.relative_to(ROOT)} must be compiled: install a C compiler "
            "(e.g. `apt-get install gcc`) or set CC to one")
    return cc


def compile_c(source: Path, out: Path, shared: bool, libraries=("dl", "pthread")) -> Path:
    """Compile one C file into a shared library or an executable with the system compiler."""
    from setuptools._distutils.errors import CCompilerError, DistutilsExecError
    cc = _c_compiler()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="gmfmu_cc_") as td:
        try:
            objs = cc.compile([str(source)], output_dir=td,
                              extra_preargs=["-O2", "-fPIC", "-fvisibility=hidden", "-std=gnu11",
                                             "-Wall", "-Wno-format-truncation"])
            if shared:
                cc.link_shared_object(objs, str(out), libraries=list(libraries),
                                      extra_preargs=["-Wl,-z,defs"])
            else:
                cc.link_executable(objs, str(out), libraries=list(libraries))
        except (CCompilerError, DistutilsExecError) as e:
            raise BuildError(f"compiling {source} failed: {e}") from None
    return out


def native_library() -> bytes:
    """The compiled native layer (built once per process)."""
    if sys.platform != "linux":
        raise BuildError(f"the native FMI layer is built for Linux only (this is {sys.platform})")
    key = NATIVE_SRC.read_text()
    if key not in _NATIVE_CACHE:
        with tempfile.TemporaryDirectory(prefix="gmfmu_native_") as td:
            so = compile_c(NATIVE_SRC, Path(td) / "gmfmu_fmi2.so", shared=True)
            _NATIVE_CACHE[key] = so.read_bytes()
    return _NATIVE_CACHE[key]


def find_libpython() -> str:
    """Path of the shared libpython of this interpreter ('' if it is statically linked)."""
    import sysconfig
    names = [sysconfig.get_config_var(k) for k in ("INSTSONAME", "LDLIBRARY")]
    dirs = [sysconfig.get_config_var(k) for k in ("LIBDIR", "LIBPL")]
    multiarch = sysconfig.get_config_var("MULTIARCH")
    if multiarch:
        dirs += [f"/usr/lib/{multiarch}", f"/lib/{multiarch}"]
    for d in dirs:
        for n in names:
            if d and n and ".so" in n:
                p = Path(d) / n
                if p.is_file():
                    return str(p.resolve())
    return ""


def python_env_text(module: str, klass: str) -> str:
    """resources/gmfmu_python.txt: the Python the native layer starts when the host has none."""
    import platform
    lib = find_libpython()
    home = sys.base_prefix if sys.prefix == sys.base_prefix else ""
    lines = [
        "# The Python this FMU runs in when the host process has none (written by build_fmu.py).",
        "# The host's PYTHONHOME / PYTHONPATH take precedence; GEARMESH_FMU_PYTHON and",
        "# GEARMESH_FMU_LIBPYTHON override 'executable' and 'libpython'.  'path = DIR' lines put",
        "# DIR in front of the module path.  See docs/fmus.md.",
        f"version = {platform.python_version()}",
        f"libpython = {lib}",
        f"executable = {sys.executable}",
        f"home = {home}",
        f"module = {module}",
        f"class = {klass}",
    ]
    return "\n".join(lines) + "\n"


def _finish_fmu(fmu: Path, meta: dict, model: str, module: str, native_layer: bool = True) -> None:
    """Final modelDescription.xml, the native binary and resources/gmfmu_python.txt.

    ``native_layer=False`` keeps pythonfmu's own wrapper as the Linux binary: for comparisons only
    (it needs libpython preloaded and PYTHONHOME in a C host, crashes at exit and answers
    fmi2Fatal for a bad parameter; see docs/fmus.md).
    """
    native = native_library() if native_layer else None
    so_name = f"binaries/linux64/{model}.so"
    with zipfile.ZipFile(fmu) as z:
        members = [(i, z.read(i.filename)) for i in z.infolist()]
    if so_name not in [i.filename for i, _ in members]:
        raise BuildError(f"{fmu}: pythonfmu wrote no {so_name}")
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as z:
        for info, data in members:
            if info.filename == "modelDescription.xml":
                data = finish_model_description(data, meta)
            elif info.filename == so_name and native is not None:
                data = native
            z.writestr(info, data, compress_type=zipfile.ZIP_DEFLATED)
        z.writestr("resources/gmfmu_python.txt", python_env_text(module, model))
    fmu.write_bytes(buf.getvalue())


def _stage(model: str, staging: Path, with_aot: bool = False) -> tuple[Path, list[Path], str]:
    script, suffix = FMUS[model]
    bundle_hash = source_hash()
    helper_name = f"_gmfmu_common_{suffix}"
    text = (SRC / "_gmfmu_common.py").read_text()
    marker = "BUNDLE_HASH: str | None = None"
    if marker not in text:
        raise BuildError(f"{marker!r} not found in fmu_src/_gmfmu_common.py")
    helper = staging / f"{helper_name}.py"
    helper.write_text(text.replace(marker, f"BUNDLE_HASH: str | None = {bundle_hash!r}"))
    pkg = staging / "gearmesh_fmu"
    # the ahead-of-time kernel (gearmesh_fmu.aot) goes into the FMUs that run the kernel, when it
    # was built from these sources
    # (the co-simulation master's compiled loop is the library's, not an FMU's)
    skip = ("__pycache__", "*.pyc", "_cosim_loop.*", "cosim_loop.c") + (() if with_aot else ("_kernel_aot*",))
    shutil.copytree(PKG, pkg, ignore=shutil.ignore_patterns(*skip))
    shutil.copy2(SRC / script, staging / script)
    extra = []
    for src, name in EXTRA_MODULES.get(model, {}).items():
        text = (SRC / src).read_text()
        other = f"_gmfmu_common_{FMUS[next(m for m, v in FMUS.items() if v[0] == src)][1]}"
        if f'"{other}"' not in text:
            raise BuildError(f"fmu_src/{src} does not import {other!r}")
        dst = staging / f"{name}.py"
        dst.write_text(text.replace(f'"{other}"', f'"{helper_name}"'))
        extra.append(dst)
    return staging / script, [helper, pkg] + extra, helper_name


def build_one(model: str, dest: Path, validate: bool = True, verbose: bool = True,
              native_layer: bool = True, aot: bool = True) -> Path:
    """Build dist/<model>.fmu; with ``aot`` a kernel FMU carries the ahead-of-time compiled kernel
    when the tree has one built from its sources (build_all builds it first)."""
    from pythonfmu.builder import FmuBuilder

    script, _ = FMUS[model]
    if not (SRC / script).is_file():
        raise BuildError(f"fmu_src/{script} does not exist")
    dest.mkdir(parents=True, exist_ok=True)
    out = dest / f"{model}.fmu"
    with tempfile.TemporaryDirectory(prefix=f"gmfmu_{model}_") as td:
        staging = Path(td)
        with_aot = aot and model in KERNEL_FMUS and aot_current()
        script_path, project_files, helper_name = _stage(model, staging, with_aot)
        module = script_path.stem
        names = (module, helper_name, *EXTRA_MODULES.get(model, {}).values())
        for name in names:
            sys.modules.pop(name, None)
        sys.path.insert(0, str(staging))
        try:
            fmu = FmuBuilder.build_FMU(
                script_path, dest=out, project_files=project_files,
                needsExecutionTool=False, canGetAndSetFMUstate=True, canSerializeFMUstate=True,
                canHandleVariableCommunicationStepSize=True, canInterpolateInputs=False,
                canBeInstantiatedOnlyOncePerProcess=False)
            mod = importlib.import_module(module)
            cls = getattr(mod, model)
            inst = cls(instance_name="build_fmu", resources=str(staging))
            meta = inst.fmu_metadata()
        finally:
            while str(staging) in sys.path:
                sys.path.remove(str(staging))
            for name in names:
                sys.modules.pop(name, None)
        _finish_fmu(Path(fmu), meta, model, module, native_layer)
    if validate:
        from fmpy.validation import validate_fmu
        problems = validate_fmu(str(out))
        if problems:
            raise BuildError(f"{out}: fmpy validate reports:\n  " + "\n  ".join(problems))
    if verbose:
        print(f"built {out} ({out.stat().st_size / 1024:.0f} KiB)" + (", fmpy validate: no problem" if validate else ""))
    return out


def source_hash() -> str:
    """Hash of this tree's package sources (what a build bundles as BUNDLE_HASH)."""
    sys.path.insert(0, str(SRC))
    try:
        common = importlib.import_module("_gmfmu_common")
    finally:
        sys.path.remove(str(SRC))
    return common.package_hash(str(PKG))


def bundled_hash(fmu: Path) -> str | None:
    """BUNDLE_HASH of a built FMU (None if it has none or cannot be read)."""
    import re
    try:
        with zipfile.ZipFile(fmu) as z:
            for name in z.namelist():
                if name.startswith("resources/_gmfmu_common") and name.endswith(".py"):
                    m = re.search(r"BUNDLE_HASH: str \| None = '([0-9a-f]+)'", z.read(name).decode())
                    return m.group(1) if m else None
    except (OSError, zipfile.BadZipFile):
        return None
    return None


def warm_up(fmu: Path, verbose: bool = True, env: dict | None = None) -> float:
    """Run the built FMU for two 1 ms steps in a fresh process (the user's path: fmpy loads it,
    the FMU materialises its bundled package in ~/.cache/gearmesh_fmu/fmu-packages/<hash>/ and
    imports it from there), so that numba compiles the kernel into its on-disk cache now; a user's
    first process then loads the compiled kernel instead of compiling it (docs/performance.md,
    "First run").  Returns the seconds it took; raises BuildError if the FMU fails to run."""
    t0 = time.perf_counter()
    r = subprocess.run([sys.executable, "-c", _WARM_SCRIPT, str(fmu)], capture_output=True, text=True,
                       cwd=tempfile.gettempdir(), env=env)  # (not the repo: the FMU must import its own bundle)
    dt = time.perf_counter() - t0
    if r.returncode != 0:
        tail = (r.stderr or r.stdout).strip().splitlines()[-5:]
        raise BuildError(f"{fmu}: the warm-up run failed (exit {r.returncode}):\n  " + "\n  ".join(tail))
    if verbose:
        print(f"warmed the kernel cache with {fmu.name} ({dt:.1f} s)")
    return dt


def warm_up_library(verbose: bool = True, env: dict | None = None) -> float:
    """Run the repository's package for 2 ms in a fresh process (cwd = the repository, so that
    ``gearmesh_fmu`` is this tree's): numba's cache is keyed by the source path, and `gearmesh
    drivetrain` runs its FMUs on the package it has imported itself, not on their bundled copies."""
    t0 = time.perf_counter()
    r = subprocess.run([sys.executable, "-c", _WARM_LIBRARY], capture_output=True, text=True, cwd=str(ROOT),
                       env=env)
    dt = time.perf_counter() - t0
    if r.returncode != 0:
        tail = (r.stderr or r.stdout).strip().splitlines()[-5:]
        raise BuildError("the warm-up run of the library failed:\n  " + "\n  ".join(tail))
    if verbose:
        print(f"warmed the kernel cache of {PKG} ({dt:.1f} s)")
    return dt


def aot_current() -> bool:
    """Does the tree hold the ahead-of-time kernel of its current sources?"""
    from gearmesh_fmu import aot as A
    return A.is_current(PKG)


def build_aot(verbose: bool = True) -> bool:
    """Compile the kernel ahead of time into gearmesh_fmu/_kernel_aot* unless it is current
    (gearmesh_fmu.aot; a fresh process; its workloads also fill numba's cache for this tree).
    False when it cannot be built here -- the FMUs then compile just in time, as without it."""
    from gearmesh_fmu import aot as A
    if A.is_current(PKG):
        return True
    t0 = time.perf_counter()
    ok = A.build_in_subprocess(PKG, verbose=False)
    if verbose and ok:
        print(f"compiled the kernel ahead of time into {PKG.name}/_kernel_aot* ({time.perf_counter() - t0:.1f} s)")
    return ok


def build_cosim_loop(verbose: bool = True) -> bool:
    """Compile the co-simulation master's stepping loop (gearmesh_fmu/cosim_loop.c) into
    gearmesh_fmu/_cosim_loop.so unless it is current (its .hash names the source it was built
    from).  False when it cannot be built here -- gearmesh_fmu.cosim then steps in Python, the
    same calls."""
    from gearmesh_fmu import cosim
    stamp = cosim.LOOP_LIBRARY.with_suffix(".hash")
    want = cosim.loop_source_hash()
    if cosim.LOOP_LIBRARY.is_file() and stamp.is_file() and stamp.read_text().strip() == want:
        return True
    try:
        with tempfile.TemporaryDirectory(prefix="gmfmu_loop_") as td:
            so = compile_c(cosim.LOOP_SOURCE, Path(td) / cosim.LOOP_LIBRARY.name, shared=True, libraries=())
            tmp = cosim.LOOP_LIBRARY.with_name(f".{cosim.LOOP_LIBRARY.name}.{os.getpid()}")
            shutil.copyfile(so, tmp)
            os.replace(tmp, cosim.LOOP_LIBRARY)
        stamp.write_text(want + "\n")
    except BuildError as e:
        print(f"warning: the co-simulation loop was not compiled ({e}); co-simulations step in Python",
              file=sys.stderr)
        return False
    if verbose:
        print(f"compiled the co-simulation loop into {PKG.name}/{cosim.LOOP_LIBRARY.name}")
    return True


def build_all(dest: str | Path = ROOT / "dist", models=None, validate: bool = True,
              verbose: bool = True, native_layer: bool = True, warm: bool = True,
              aot: bool = True) -> dict[str, Path]:
    dest = Path(dest)
    models = models or list(FMUS)
    have_aot = aot and any(m in KERNEL_FMUS for m in models) and build_aot(verbose)
    build_cosim_loop(verbose)
    built = {m: build_one(m, dest, validate, verbose, native_layer, aot) for m in models}
    if warm:
        # with the ahead-of-time kernel this run only checks that the FMU runs; without it, it
        # compiles the kernel into numba's cache (the ahead-of-time build did that for the tree)
        for m in KERNEL_FMUS:
            if m in built:
                warm_up(built[m], verbose)
        if any(m in built for m in KERNEL_FMUS) and not have_aot:
            warm_up_library(verbose)
    return built


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(
        description="Build dist/Motor.fmu, Load.fmu, GearMesh.fmu, GearMeshCompliant.fmu and "
                    "Inertia.fmu (FMI 2.0 co-simulation) and check them with fmpy validate.")
    ap.add_argument("-d", "--dest", default=str(ROOT / "dist"), help="output folder (default: dist/)")
    ap.add_argument("models", nargs="*", metavar="MODEL",
                    help=f"which FMUs to build (default: all of {', '.join(FMUS)})")
    ap.add_argument("--no-validate", action="store_true", help="skip the fmpy validate check")
    ap.add_argument("--no-ssp", action="store_true",
                    help="do not write drivetrain_examples/acceleration_run.ssp and two_stage_gearbox.ssp "
                         "from the built FMUs")
    ap.add_argument("-q", "--quiet", action="store_true", help="print nothing on success")
    ap.add_argument("--no-warm", action="store_true",
                    help="do not run GearMesh/GearMeshCompliant once after building (that run compiles "
                         "the kernel into numba's cache, so that a user's first run does not)")
    ap.add_argument("--no-aot", action="store_true",
                    help="do not compile the kernel ahead of time into the kernel FMUs (they then compile "
                         "it just in time, once per machine)")
    ap.add_argument("--pythonfmu-wrapper", action="store_true",
                    help="keep pythonfmu's own C++ wrapper as the Linux binary instead of the project's "
                         "native layer (for comparisons only: it does not run in plain C hosts)")
    args = ap.parse_args(argv)
    bad = [m for m in args.models if m not in FMUS]
    if bad:
        ap.error(f"unknown model(s) {', '.join(bad)}: choose from {', '.join(FMUS)}")
    try:
        built = build_all(args.dest, args.models or None, not args.no_validate, not args.quiet,
                          native_layer=not args.pythonfmu_wrapper, warm=not args.no_warm,
                          aot=not args.no_aot)
        if not args.no_ssp and set(built) == set(FMUS):
            from drivetrain_examples.acceleration_ssp import build_ssp
            from drivetrain_examples.two_stage_gearbox import build_ssp as build_two_stage
            for ssp in (build_ssp(args.dest), build_two_stage(args.dest)):
                if not args.quiet:
                    print(f"wrote {ssp}")
    except BuildError as e:
        print(f"build_fmu: error: {e}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
