"""A small fixed-step co-simulation master over fmpy's ``FMU2Slave`` API (FMI 2.0 co-simulation).

    from gearmesh_fmu.cosim import CoSimulation
    cs = CoSimulation(
        fmus={"Motor": "dist/Motor.fmu", "GearMesh": "dist/GearMesh.fmu", "Load": "dist/Load.fmu"},
        connections=[("GearMesh.w_pinion", "Motor.w"), ("Motor.tau", "GearMesh.tau_drive"),
                     ("GearMesh.w_gear", "Load.w"), ("Load.tau", "GearMesh.tau_load")],
        parameters={"GearMesh": {"case": "helical_stickslip"}, "Load": {"load_c2": 0.01}},
        record=["GearMesh.w_pinion", "Motor.tau"])
    res = cs.run(stop_time=1.0, step_size=1e-3)       # res["GearMesh.w_pinion"] -> numpy array

What it does
------------
* loads every FMU, instantiates it with a logger that keeps every message
  (``CoSimulation.messages``).  An FMU is extracted once per content into a folder kept in the
  system's temporary directory (``gearmesh_fmu-<user>/extracted/<sha256>``; 50 ms of the
  three FMUs' start-up): later runs of the same file reuse it (see :func:`extracted`);
  ``GEARMESH_FMU_EXTRACT_CACHE`` names another folder, or ``0`` for a fresh temporary folder per
  run, removed at the end;
* **initialisation**: ``setupExperiment`` and ``enterInitializationMode`` on all, parameters set by
  name (Real / Integer / Boolean / String from the modelDescription; a choice may be given by its
  name when the description lists the codes as "(0 a, 1 b, ...)"), then the connections are
  exchanged ``init_iterations`` times in initialisation mode (FMI 2.0 initial unknowns),
  ``exitInitializationMode`` on all, and one more exchange, so that the first recorded point and
  the first step start from consistent values;
* **stepping** at a fixed communication step: ``order="gauss-seidel"`` steps the FMUs one after
  the other, each with its inputs refreshed from the latest outputs (FMUs earlier in the order are
  already at t + h); ``order="jacobi"`` steps all FMUs from the values exchanged at t.  After every
  step all connections are exchanged, in an order computed from the FMUs' declared output
  dependencies (``ModelStructure/Outputs``) so that direct-feedthrough chains are resolved in one
  pass; an algebraic loop is iterated ``loop_iterations`` times instead;
* ``exchange="snapshot"`` (with ``order="jacobi"``) is the algorithm of OSP libcosim's
  ``fixed_step_algorithm``: every connected output is read right after the FMUs stepped, before
  any input is set (so a direct-feedthrough output is passed on as computed with the inputs of the
  step just taken, not re-evaluated with the new ones), then all inputs are set; in initialisation
  mode the snapshot exchange runs once per FMU (``init_iterations`` by default = number of FMUs,
  as libcosim does) and once more after exitInitializationMode;
* no redundant FMI calls: an input is set only when its value differs from the one last set, and
  the Gauss-Seidel refresh before an FMU's step transfers only outputs of FMUs that stepped or had
  an input set since the last full exchange (results bit-identical to transferring everything);
* records the chosen variables after initialisation and after every step into numpy arrays
  (one get call per FMU and type);
* the stepping loop runs in C (``cosim_loop.c``, built by build_fmu.py into ``_cosim_loop.so``):
  the same FMI calls as the Python loop below (the reference, used without the library or with
  ``GEARMESH_COSIM_LOOP=python``), without the Python between them;
* a tqdm progress bar (``progress=False`` to disable);
* clean shutdown: terminate and freeInstance in ``finally``, also after an FMU error, which is
  raised as :class:`FMUError` naming the FMU, the function, the time and the status, with the
  FMU's last logged error messages.
"""
from __future__ import annotations

import hashlib
import itertools
import math
import os
import re
import shutil
import tempfile
import time as _time
import weakref
from ctypes import byref
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

import numpy as np

_STATUS = ["ok", "warning", "discard", "error", "fatal", "pending"]

_LOG_KEYS = itertools.count(1)
_LOG_SINKS: dict[int, "weakref.WeakMethod"] = {}
_LOGGER = []  # the one ctypes logger callback, created on first use and never freed


def _dispatch_log(env, instance_name, status, category, message):
    ref = _LOG_SINKS.get(int(env or 0))
    fn = ref() if ref is not None else None
    if fn is not None:
        fn(instance_name, status, message)


def _permanent_logger():
    if not _LOGGER:
        from fmpy.fmi2 import fmi2CallbackLoggerTYPE
        _LOGGER.append(fmi2CallbackLoggerTYPE(_dispatch_log))
    return _LOGGER[0]


#: extraction cache: folders kept, and how long one must have gone unused before it may be removed
_EXTRACT_KEEP = 16
_EXTRACT_IDLE_S = 3600.0


def _extract_root() -> Path | None:
    v = os.environ.get("GEARMESH_FMU_EXTRACT_CACHE")
    if v is not None and v.strip().lower() in ("0", "off", "no", "false", ""):
        return None
    if v:
        return Path(v)
    try:
        user = str(os.getuid())
    except AttributeError:  # (Windows)
        user = os.environ.get("USERNAME", "user")
    return Path(tempfile.gettempdir()) / f"gearmesh_fmu-{user}" / "extracted"


def extracted(path: str | Path) -> tuple[str, bool]:
    """(folder, cached) of FMU ``path`` extracted: a folder of the extraction cache named by the
    file's SHA-256, made once (extracted into a temporary folder beside it and renamed, so a
    folder there is always complete and several processes may share it), or -- with the cache
    off or not writable -- a fresh temporary folder the caller removes (cached False).  The
    cache keeps the 16 most recently used folders; older ones are removed once unused for an hour
    (a running process may still be loading files from a recent one)."""
    from fmpy import extract
    root = _extract_root()
    if root is None:
        return str(extract(str(path))), False
    try:
        h = hashlib.sha256()
        with open(path, "rb") as fh:
            for block in iter(lambda: fh.read(1 << 20), b""):
                h.update(block)
        target = root / f"{Path(path).stem}-{h.hexdigest()[:24]}"
        if not target.is_dir():
            root.mkdir(parents=True, exist_ok=True)
            tmp = tempfile.mkdtemp(dir=root, prefix=".tmp-")
            try:
                extract(str(path), unzipdir=tmp)
                os.rename(tmp, target)
            except OSError:
                shutil.rmtree(tmp, ignore_errors=True)
                if not target.is_dir():  # not another process's folder: no cache here
                    raise
        os.utime(target)  # most recently used
        _prune_extracted(root)
        return str(target), True
    except OSError:
        return str(extract(str(path))), False


def _prune_extracted(root: Path) -> None:
    try:
        entries = sorted((p for p in root.iterdir() if p.is_dir() and not p.name.startswith(".")),
                         key=lambda p: p.stat().st_mtime, reverse=True)
        now = _time.time()
        for p in entries[_EXTRACT_KEEP:]:
            if now - p.stat().st_mtime > _EXTRACT_IDLE_S:
                shutil.rmtree(p, ignore_errors=True)
    except OSError:
        pass


class FMUError(RuntimeError):
    """An FMI call failed: ``fmu``, ``function``, ``time`` and ``status`` say which and where."""

    def __init__(self, fmu: str, function: str, time: float | None, status: int | None,
                 messages: Sequence[str] = (), detail: str = ""):
        self.fmu, self.function, self.time, self.status = fmu, function, time, status
        self.messages = list(messages)
        label = _STATUS[status] if status is not None and 0 <= status < len(_STATUS) else "?"
        where = f" at t = {time:.9g} s" if time is not None else ""
        st = f" with status {status} ({label})" if status is not None else ""
        msg = f"FMU {fmu!r}: {function} failed{where}{st}"
        if detail:
            msg += f": {detail}"
        if self.messages:
            msg += "\n  FMU log: " + "\n  FMU log: ".join(self.messages[-5:])
        super().__init__(msg)


@dataclass
class CoSimResult:
    time: np.ndarray
    data: dict[str, np.ndarray]
    wall_time: float
    step_size: float
    order: str
    messages: list[tuple[str, int, str]] = field(default_factory=list)
    completed: bool = True
    exchange: str = "resolved"
    #: wall time of the stepping loop alone (wall_time also counts loading and initialisation)
    step_wall_time: float = math.nan
    #: wall time of the first step alone (part of step_wall_time; it includes any just-in-time
    #: compilation an FMU does on its first doStep)
    first_step_wall_time: float = math.nan
    #: the stepping loop that ran: "native" (cosim_loop.c) or "python" (see native_loop)
    loop: str = "python"

    def __getitem__(self, name: str) -> np.ndarray:
        if name in ("t", "time"):
            return self.time
        return self.data[name]

    def to_csv(self, path) -> None:
        names = list(self.data)
        arr = np.column_stack([self.time] + [self.data[n] for n in names])
        np.savetxt(path, arr, delimiter=",", header=",".join(["time"] + names), comments="",
                   fmt="%.10g")

    @property
    def real_time_factor(self) -> float:
        span = float(self.time[-1] - self.time[0]) if len(self.time) > 1 else 0.0
        return self.wall_time / span if span > 0 else math.nan


def _split(ref: str) -> tuple[str, str]:
    if "." not in ref:
        raise ValueError(f"{ref!r}: expected 'FMU.variable'")
    fmu, var = ref.split(".", 1)
    return fmu, var


class _Slave:
    """One FMU instance: fmpy FMU2Slave + variable lookup + status tracking."""

    def __init__(self, name: str, path: str | Path, master: "CoSimulation"):
        from fmpy import read_model_description
        from fmpy.fmi2 import FMU2Slave

        self.name = name
        self.path = str(path)
        self.master = master
        self.unzipdir = None
        self.fmu = None
        self.instantiated = False
        self.initialized = False
        self.fatal = False
        self._raw = None  # the stepping loop's ctypes functions (bind_calls)
        self.md = read_model_description(self.path)
        if self.md.coSimulation is None:
            raise FMUError(name, "load", None, None, detail=f"{self.path} is not a co-simulation FMU")
        self.vars = {v.name: v for v in self.md.modelVariables}
        self.unzipdir, self._cached = extracted(self.path)
        self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=self.unzipdir,
                             modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=name)
        # declared output -> input dependencies (names), for the exchange order
        self.out_deps: dict[str, set[str] | None] = {}
        for u in self.md.outputs:
            deps = u.dependencies
            self.out_deps[u.variable.name] = None if deps is None else {d.name for d in deps}
        self.inputs = {v.name for v in self.md.modelVariables if v.causality == "input"}

    def var(self, name: str):
        try:
            return self.vars[name]
        except KeyError:
            import difflib
            close = difflib.get_close_matches(name, self.vars, n=3)
            hint = f"; did you mean {', '.join(close)}?" if close else ""
            raise KeyError(f"FMU {self.name!r} has no variable {name!r}{hint}") from None

    def call(self, function: str, *args, t: float | None = None):
        from fmpy.fmi1 import FMICallException
        try:
            return getattr(self.fmu, function)(*args)
        except FMICallException as e:
            if e.status >= 4:
                self.fatal = True
            raise FMUError(self.name, e.function, t, e.status, self.master.errors(self.name)) from None

    def set_value(self, name: str, value: Any, t: float | None = None) -> None:
        v = self.var(name)
        vr = [v.valueReference]
        if v.type == "Real":
            self.call("setReal", vr, [float(value)], t=t)
        elif v.type in ("Integer", "Enumeration"):
            if isinstance(value, str):
                value = self._code(v, value)
            if isinstance(value, bool) or not float(value).is_integer():
                raise ValueError(f"{self.name}.{name}: expected an integer, got {value!r}")
            self.call("setInteger", vr, [int(value)], t=t)
        elif v.type == "Boolean":
            if isinstance(value, str):
                value = value.strip().lower() in ("1", "true", "yes")
            self.call("setBoolean", vr, [bool(value)], t=t)
        elif v.type == "String":
            self.call("setString", vr, [str(value)], t=t)
        else:
            raise ValueError(f"{self.name}.{name}: unsupported type {v.type}")

    def _code(self, v, value: str) -> int:
        m = re.search(r"\(([^()]*)\)\s*$", v.description or "")
        if m:
            for item in m.group(1).split(","):
                parts = item.strip().split(None, 1)
                if len(parts) == 2 and parts[1] == value and parts[0].lstrip("-").isdigit():
                    return int(parts[0])
        raise ValueError(f"{self.name}.{v.name}: {value!r} is not one of the codes in "
                         f"{v.description!r}")

    # ---- the stepping loop's calls: fmpy's ctypes functions called directly, with buffers kept
    # per value-reference list (fmpy's getReal/setReal build both arrays and its _call wrapper
    # looks up and checks each call: about 1.5 us of the 2-3 us a call into a Python FMU costs
    # here); the status is checked as fmpy does.  fmpy's wrappers when FMI calls are logged.
    def bind_calls(self) -> None:
        from fmpy.fmi2 import fmi2Boolean, fmi2Integer, fmi2Real, fmi2ValueReference
        fns = getattr(self.fmu, "_functions", None)
        names = ("fmi2GetReal", "fmi2SetReal", "fmi2DoStep", "fmi2GetInteger", "fmi2GetBoolean")
        if self.fmu.fmiCallLogger is not None or not isinstance(fns, dict) or any(n not in fns for n in names):
            self._raw = None
            return
        self._raw = tuple(fns[n] for n in names)
        self._types = (fmi2ValueReference, fmi2Real)
        self._gbuf: dict[tuple, tuple] = {}  # (getter, value references) -> buffers and function
        self._sbuf: dict[int, tuple] = {}
        self._getters = {"getReal": (0, "fmi2GetReal", fmi2Real), "getInteger": (3, "fmi2GetInteger", fmi2Integer),
                         "getBoolean": (4, "fmi2GetBoolean", fmi2Boolean)}

    def _failed(self, function: str, status: int, t: float | None):
        if status >= 4:
            self.fatal = True
        raise FMUError(self.name, function, t, status, self.master.errors(self.name))

    def get_values(self, getter: str, vrs: list[int], t: float | None = None) -> list:
        """getReal / getInteger / getBoolean (fmpy's names) of a list of value references."""
        if self._raw is None:
            return self.call(getter, vrs, t=t)
        key = (getter, tuple(vrs))
        b = self._gbuf.get(key)
        if b is None:
            k, function, T = self._getters[getter]
            VR = self._types[0]
            b = self._gbuf[key] = ((VR * len(vrs))(*vrs), (T * len(vrs))(), len(vrs), self._raw[k], function)
        status = b[3](self.fmu.component, b[0], b[2], b[1])
        if status > 1:
            self._failed(b[4], status, t)
        return b[1][:]

    def get_reals(self, vrs: list[int], t: float | None = None) -> list[float]:
        return self.get_values("getReal", vrs, t)

    def set_real(self, vr: int, value: float, t: float | None = None) -> None:
        if self._raw is None:
            self.call("setReal", [vr], [value], t=t)
            return
        b = self._sbuf.get(vr)
        if b is None:
            VR, R = self._types
            b = self._sbuf[vr] = ((VR * 1)(vr), (R * 1)())
        b[1][0] = value
        status = self._raw[1](self.fmu.component, b[0], 1, b[1])
        if status > 1:
            self._failed("fmi2SetReal", status, t)

    def do_step(self, t: float, h: float) -> None:
        if self._raw is None:
            self.call("doStep", t, h, t=t)
            return
        status = self._raw[2](self.fmu.component, t, h, 1)  # noSetFMUStatePriorToCurrentPoint: true
        if status > 1:
            self._failed("fmi2DoStep", status, t)

    def shutdown(self) -> None:
        if self.fmu is not None and self.instantiated:
            if self.initialized and not self.fatal:
                try:
                    self.fmu.terminate()
                except Exception:  # noqa: BLE001
                    pass
            try:
                self.fmu.freeInstance()
            except Exception:  # noqa: BLE001
                pass
            self.instantiated = False
        if self.unzipdir is not None:
            if not self._cached:
                shutil.rmtree(self.unzipdir, ignore_errors=True)
            self.unzipdir = None


# ----------------------------------------------------------------------------------------------
# the stepping loop in C (cosim_loop.c, built by build_fmu.py into _cosim_loop.so)
# ----------------------------------------------------------------------------------------------
LOOP_SOURCE = Path(__file__).with_name("cosim_loop.c")
LOOP_LIBRARY = Path(__file__).with_name("_cosim_loop.so")
_LOOP_FUNCTIONS = ("fmi2GetReal", "fmi2SetReal", "fmi2DoStep", "fmi2GetInteger", "fmi2GetBoolean")
_loop_lib: list = []  # [the loaded library, or None when it cannot be used]


def loop_source_hash() -> str:
    return hashlib.sha256(LOOP_SOURCE.read_bytes()).hexdigest()[:16]


def native_loop():
    """The compiled stepping loop, or None: not built from this source (build_fmu.py builds it),
    not loadable, or ``GEARMESH_COSIM_LOOP=python`` (the Python loop of CoSimulation.run, which the
    compiled one reproduces call for call)."""
    if os.environ.get("GEARMESH_COSIM_LOOP", "").lower() == "python":
        return None
    if not _loop_lib:
        lib = None
        try:
            stamp = LOOP_LIBRARY.with_suffix(".hash")
            if stamp.read_text().strip() == loop_source_hash():
                import ctypes
                lib = ctypes.CDLL(str(LOOP_LIBRARY))  # (CDLL: the GIL is released while it runs)
                lib.gm_cosim_steps.restype = ctypes.c_int
                lib.gm_cosim_steps.argtypes = [ctypes.c_void_p, ctypes.c_int, ctypes.c_int,
                                               ctypes.c_void_p, ctypes.c_double, ctypes.c_void_p]
        except OSError:
            lib = None
        _loop_lib.append(lib)
    return _loop_lib[0]


class _NativeLoop:
    """The tables of cosim_loop.c's Plan, made from the structures of CoSimulation.run's Python loop
    (the same caches, last values set and changed set, so either loop can go on from the other)."""

    def __init__(self, lib, slaves, step_order, jacobi, snapshot, n_pass, link, linked, wanted,
                 dropped_by, undeclared, cache, last_set, changed, rec_real, rec_calls):
        import ctypes as C
        self.lib, self.C = lib, C
        names = list(slaves)
        fi = {n: i for i, n in enumerate(names)}
        self.names = names
        VR, I, D, U8 = C.c_uint, C.c_int, C.c_double, C.c_ubyte
        keep = self._keep = []

        def arr(T, values):
            a = (T * max(len(values), 1))(*values)
            keep.append(a)
            return a

        class Fmu(C.Structure):
            _fields_ = [("component", C.c_void_p)] + [(n, C.c_void_p) for n in
                                                      ("get_real", "set_real", "do_step", "get_integer", "get_boolean")]
        fmus = (Fmu * len(names))()
        for i, n in enumerate(names):
            sl = slaves[n]
            fns = sl.fmu._functions
            fmus[i].component = sl.fmu.component
            for field_, fn in zip(("get_real", "set_real", "do_step", "get_integer", "get_boolean"), _LOOP_FUNCTIONS):
                setattr(fmus[i], field_, C.cast(fns[fn], C.c_void_p).value)
        keep.append(fmus)
        # output slots: every wanted value of every FMU, per FMU in wanted order
        slots = [(n, vr) for n in names for vr in wanted[n]]
        si = {k: i for i, k in enumerate(slots)}
        lo, li = self._csr([[si[(n, vr)] for vr in linked[n]] for n in names])
        # input slots: every connected input
        ins = []
        for _, _, dst, dvr in link:
            if (dst.name, dvr) not in ins:
                ins.append((dst.name, dvr))
        ii = {k: i for i, k in enumerate(ins)}
        do, di = self._csr([[si[(n, vr)] for vr in dropped_by[n].get(dvr, undeclared[n])] for n, dvr in ins])
        io, ix = self._csr([[k for k, c in enumerate(link) if c[2].name == n] for n in names])
        rg_rows = [g[2] for g in rec_real]
        cg_rows = [g[3] for g in rec_calls]
        for r in rg_rows + cg_rows:
            assert r.dtype == np.float64 and r.flags.c_contiguous
        ro, ri = self._csr([[si[(g[0].name, vr)] for vr in g[1]] for g in rec_real])
        co, cv = self._csr([list(g[2]) for g in rec_calls])
        PD = C.POINTER(D)

        class Plan(C.Structure):
            _fields_ = [("n_fmu", I), ("fmu", C.c_void_p), ("step_order", C.c_void_p), ("jacobi", I),
                        ("snapshot", I), ("n_pass", I), ("n_slot", I), ("slot_fmu", C.c_void_p),
                        ("slot_vr", C.c_void_p), ("slot_val", C.c_void_p), ("slot_ok", C.c_void_p),
                        ("linked_off", C.c_void_p), ("linked_idx", C.c_void_p), ("n_in", I),
                        ("in_fmu", C.c_void_p), ("in_vr", C.c_void_p), ("in_last", C.c_void_p),
                        ("in_has", C.c_void_p), ("drop_off", C.c_void_p), ("drop_idx", C.c_void_p),
                        ("n_link", I), ("link_src", C.c_void_p), ("link_in", C.c_void_p),
                        ("into_off", C.c_void_p), ("into_idx", C.c_void_p), ("n_rgroup", I),
                        ("rg_fmu", C.c_void_p), ("rg_off", C.c_void_p), ("rg_idx", C.c_void_p),
                        ("rg_rows", C.c_void_p), ("n_cgroup", I), ("cg_fmu", C.c_void_p),
                        ("cg_kind", C.c_void_p), ("cg_off", C.c_void_p), ("cg_vr", C.c_void_p),
                        ("cg_rows", C.c_void_p), ("w_vr", C.c_void_p), ("w_val", C.c_void_p),
                        ("w_idx", C.c_void_p), ("w_int", C.c_void_p), ("changed", C.c_uint64)]

        class Err(C.Structure):
            _fields_ = [("fmu", I), ("function", I), ("status", I), ("t", D)]

        n_call = max([len(g[2]) for g in rec_calls] or [1])
        p = self.plan = Plan()
        p.n_fmu, p.fmu = len(names), C.addressof(fmus)
        p.step_order = C.addressof(arr(I, [fi[n] for n in step_order]))
        p.jacobi, p.snapshot, p.n_pass = int(jacobi), int(snapshot), int(n_pass)
        p.n_slot = len(slots)
        p.slot_fmu = C.addressof(arr(I, [fi[n] for n, _ in slots]))
        p.slot_vr = C.addressof(arr(VR, [vr for _, vr in slots]))
        p.slot_val = C.addressof(arr(D, [cache[n].get(vr, 0.0) for n, vr in slots]))
        p.slot_ok = C.addressof(arr(U8, [vr in cache[n] for n, vr in slots]))
        p.linked_off, p.linked_idx = C.addressof(arr(I, lo)), C.addressof(arr(I, li))
        p.n_in = len(ins)
        p.in_fmu = C.addressof(arr(I, [fi[n] for n, _ in ins]))
        p.in_vr = C.addressof(arr(VR, [vr for _, vr in ins]))
        p.in_last = C.addressof(arr(D, [last_set.get(k, 0.0) for k in ins]))
        p.in_has = C.addressof(arr(U8, [k in last_set for k in ins]))
        p.drop_off, p.drop_idx = C.addressof(arr(I, do)), C.addressof(arr(I, di))
        p.n_link = len(link)
        p.link_src = C.addressof(arr(I, [si[(src.name, svr)] for src, svr, _, _ in link]))
        p.link_in = C.addressof(arr(I, [ii[(dst.name, dvr)] for _, _, dst, dvr in link]))
        p.into_off, p.into_idx = C.addressof(arr(I, io)), C.addressof(arr(I, ix))
        p.n_rgroup = len(rec_real)
        p.rg_fmu = C.addressof(arr(I, [fi[g[0].name] for g in rec_real]))
        p.rg_off, p.rg_idx = C.addressof(arr(I, ro)), C.addressof(arr(I, ri))
        p.rg_rows = C.addressof(arr(PD, [r.ctypes.data_as(PD) for r in rg_rows]))
        p.n_cgroup = len(rec_calls)
        p.cg_fmu = C.addressof(arr(I, [fi[g[0].name] for g in rec_calls]))
        p.cg_kind = C.addressof(arr(I, [3 if g[1] == "getInteger" else 4 for g in rec_calls]))
        p.cg_off, p.cg_vr = C.addressof(arr(I, co)), C.addressof(arr(VR, cv))
        p.cg_rows = C.addressof(arr(PD, [r.ctypes.data_as(PD) for r in cg_rows]))
        p.w_vr = C.addressof(arr(VR, [0] * len(slots)))
        p.w_val = C.addressof(arr(D, [0.0] * (len(slots) + len(link))))
        p.w_idx = C.addressof(arr(I, [0] * len(slots)))
        p.w_int = C.addressof(arr(I, [0] * n_call))
        p.changed = sum(1 << fi[n] for n in changed)
        self._rows = rg_rows + cg_rows  # (kept alive with the pointers to them)
        self.err = Err()
        self.slaves = slaves

    @staticmethod
    def _csr(rows):
        off, idx = [0], []
        for r in rows:
            idx.extend(r)
            off.append(len(idx))
        return off, idx

    def steps(self, j0: int, j1: int, times: np.ndarray, h: float) -> None:
        """Steps j0 .. j1 - 1; an FMU call worse than fmi2Warning raises FMUError as the Python
        loop does (the same function, time and status)."""
        C = self.C
        if self.lib.gm_cosim_steps(C.byref(self.plan), j0, j1, times.ctypes.data, h, C.byref(self.err)):
            e = self.err
            self.slaves[self.names[e.fmu]]._failed(_LOOP_FUNCTIONS[e.function], e.status, e.t)


class CoSimulation:
    """Fixed-step co-simulation of several FMI 2.0 co-simulation FMUs (see the module docs)."""

    def __init__(self, fmus: Mapping[str, str | Path], connections: Iterable[tuple[str, str]] = (),
                 parameters: Mapping[str, Mapping[str, Any]] | None = None,
                 record: Iterable[str] = (), order: str = "gauss-seidel",
                 step_order: Sequence[str] | None = None, init_iterations: int | None = None,
                 loop_iterations: int = 3, progress: bool = True, logging_on: bool = True,
                 echo_log: bool = False, exchange: str = "resolved"):
        order = order.lower().replace("_", "-")
        if order not in ("gauss-seidel", "jacobi"):
            raise ValueError(f"order = {order!r}: expected 'gauss-seidel' or 'jacobi'")
        exchange = exchange.lower()
        if exchange not in ("resolved", "snapshot"):
            raise ValueError(f"exchange = {exchange!r}: expected 'resolved' or 'snapshot'")
        if exchange == "snapshot" and order != "jacobi":
            raise ValueError("exchange='snapshot' (libcosim's fixed-step algorithm) needs order='jacobi'")
        self.exchange = exchange
        self.fmu_paths = dict(fmus)
        self.connections = [(_split(a), _split(b)) for a, b in connections]
        self.parameters = {k: dict(v) for k, v in (parameters or {}).items()}
        self.record = list(record)
        self.order = order
        self.step_order = list(step_order) if step_order else list(self.fmu_paths)
        if init_iterations is None:  # libcosim: one initial iteration per simulator
            init_iterations = len(self.fmu_paths) if exchange == "snapshot" else 2
        self.init_iterations = int(init_iterations)
        self.loop_iterations = int(loop_iterations)
        self.progress = progress
        self.logging_on = logging_on
        self.echo_log = echo_log
        self.messages: list[tuple[str, int, str]] = []
        for (sf, _), (df, _) in self.connections:
            for f in (sf, df):
                if f not in self.fmu_paths:
                    raise ValueError(f"connection names unknown FMU {f!r}")
        for f in self.parameters:
            if f not in self.fmu_paths:
                raise ValueError(f"parameters given for unknown FMU {f!r}")
        if sorted(self.step_order) != sorted(self.fmu_paths):
            raise ValueError("step_order must list every FMU once")

    # ---------------------------------------------------------------- logging
    def _log(self, instance_name, status, message):
        name = instance_name.decode("utf-8", "replace") if instance_name else "?"
        text = message.decode("utf-8", "replace") if message else ""
        self.messages.append((name, int(status), text))
        if self.echo_log:
            print(f"[{name}] [{_STATUS[status] if 0 <= status < 6 else status}] {text}")

    def _make_callbacks(self):
        from fmpy.fmi2 import (fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                               fmi2CallbackFunctions)
        from fmpy import calloc, free

        # fmpy's logger proxy (which formats the variadic message) keeps ONE process-wide target:
        # the last callback registered.  A callback freed after its run would leave it dangling
        # (a crash at the next message of any FMU), so every master shares one permanent callback
        # that dispatches by componentEnvironment to the live CoSimulation.
        key = next(_LOG_KEYS)
        _LOG_SINKS[key] = weakref.WeakMethod(self._log)
        cb = fmi2CallbackFunctions()
        cb.componentEnvironment = key
        cb.logger = _permanent_logger()
        cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        try:
            from fmpy.logging import addLoggerProxy
            addLoggerProxy(byref(cb))
        except Exception:  # noqa: BLE001
            pass
        return cb

    def errors(self, fmu: str) -> list[str]:
        return [m for n, s, m in self.messages if n == fmu and s >= 2]

    # ---------------------------------------------------------------- exchange order
    def _exchange_order(self, slaves: dict[str, _Slave]):
        """Connections sorted so that an output is read after the inputs it depends on were set.

        Returns (ordered connections, has_algebraic_loop)."""
        conns = list(self.connections)
        feeding = {}  # (fmu, input) -> connection index
        for i, (_, (df, dv)) in enumerate(conns):
            feeding[(df, dv)] = i
        deps = []
        for (sf, sv), _ in conns:
            d = slaves[sf].out_deps.get(sv, set())
            if d is None:  # undeclared: depends on every input
                d = slaves[sf].inputs
            deps.append({feeding[(sf, i)] for i in d if (sf, i) in feeding})
        order, done, loop = [], set(), False
        pending = list(range(len(conns)))
        while pending:
            ready = [i for i in pending if deps[i] <= done]
            if not ready:
                loop = True
                ready = pending[:]
            for i in ready:
                order.append(i)
                done.add(i)
            pending = [i for i in pending if i not in done]
        return [conns[i] for i in order], loop

    # ---------------------------------------------------------------- run
    def run(self, stop_time: float, step_size: float, start_time: float = 0.0) -> CoSimResult:
        if not (step_size > 0 and math.isfinite(step_size)):
            raise ValueError(f"step_size = {step_size!r}: expected a positive number")
        n_steps = int(round((stop_time - start_time) / step_size))
        if n_steps < 1:
            raise ValueError("stop_time must be at least one step after start_time")
        slaves: dict[str, _Slave] = {}
        callbacks = self._make_callbacks()
        self.messages.clear()
        t = start_time
        t0_wall = _time.perf_counter()
        try:
            for name, path in self.fmu_paths.items():
                slaves[name] = _Slave(name, path, self)
            conns, loop = self._exchange_order(slaves)
            n_pass = self.loop_iterations if loop else 1
            # resolve variable references once
            for (sf, sv), (df, dv) in conns:
                if slaves[sf].var(sv).type != "Real" or slaves[df].var(dv).type != "Real":
                    raise ValueError(f"connection {sf}.{sv} -> {df}.{dv}: only Real connections "
                                     "are supported")
            link = [(slaves[sf], slaves[sf].var(sv).valueReference, slaves[df],
                     slaves[df].var(dv).valueReference) for (sf, sv), (df, dv) in conns]
            into = {name: [c for c in link if c[2].name == name] for name in slaves}
            rec_groups: dict[str, tuple[list[int], list[int]]] = {}
            for k, ref in enumerate(self.record):
                f, v = _split(ref)
                if f not in slaves:
                    raise ValueError(f"record names unknown FMU {f!r}")
                var = slaves[f].var(v)
                if var.type not in ("Real", "Integer", "Boolean"):
                    raise ValueError(f"cannot record {ref} of type {var.type}")
                rec_groups.setdefault(f, ([], [], []))
                rec_groups[f][0].append(var.valueReference)
                rec_groups[f][1].append(k)
                rec_groups[f][2].append(var.type)
            times = start_time + step_size * np.arange(n_steps + 1)
            t_list = times.tolist()  # (Python floats: cheaper in the loop's calls than numpy's)

            snapshot = self.exchange == "snapshot"
            last_set: dict[tuple[str, int], float] = {}  # input -> value last set by us
            changed: set[str] = set()  # FMUs whose outputs may differ from the last exchange

            # Outputs are read in one getReal per FMU and kept until they can change (FMI: an output
            # changes only in doStep, or when an input it depends on is set -- the declared
            # dependencies, every input when undeclared): the connected outputs of an FMU together
            # when one is needed, its recorded Reals together at the sample, each value reused.
            # (The recorded ones are not read with the connected ones: an input set in between
            # would make an FMU such as GearMesh evaluate its outputs twice.)
            linked: dict[str, list[int]] = {name: [] for name in slaves}
            for src, svr, _, _ in link:
                if svr not in linked[src.name]:
                    linked[src.name].append(svr)
            wanted: dict[str, list[int]] = {name: list(v) for name, v in linked.items()}
            for f, (vrs, _, types) in rec_groups.items():
                for vr, ty in zip(vrs, types):
                    if ty == "Real" and vr not in wanted[f]:
                        wanted[f].append(vr)
            # FMU -> output value reference -> value references of the inputs it depends on (None: all)
            depends: dict[str, dict[int, set[int] | None]] = {}
            for name, sl in slaves.items():
                ins = {sl.vars[i].valueReference for i in sl.inputs}
                real_name = {v.valueReference: v.name for v in sl.md.modelVariables if v.type == "Real"}
                deps = {vr: sl.out_deps.get(real_name[vr]) for vr in wanted[name]}
                depends[name] = {vr: None if d is None else {sl.vars[i].valueReference for i in d} & ins
                                 for vr, d in deps.items()}
            cache: dict[str, dict[int, float]] = {name: {} for name in slaves}
            # declared dependencies hold from the end of initialisation on; before, every set input
            # drops all of its FMU's values
            use_deps = [False]

            def read(src, vr, tt):
                c = cache[src.name]
                if vr not in c:
                    vrs = [v for v in linked[src.name] if v not in c] or [vr]
                    c.update(zip(vrs, src.get_reals(vrs, t=tt)))
                return c[vr]

            def read_all(src, vrs, tt):
                c = cache[src.name]
                missing = [v for v in vrs if v not in c]
                if missing:
                    c.update(zip(missing, src.get_reals(missing, t=tt)))
                return [c[v] for v in vrs]

            # FMU -> input value reference -> the wanted outputs that depend on it
            dropped_by: dict[str, dict[int, tuple[int, ...]]] = {
                name: {i: tuple(vr for vr, d in depends[name].items() if d is None or i in d)
                       for i in {sl.vars[n].valueReference for n in sl.inputs}}
                for name, sl in slaves.items()}
            undeclared = {name: tuple(vr for vr, d in depends[name].items() if d is None) for name in slaves}

            def forget(name, input_vr=None):
                """Drop the outputs of FMU name that may have changed (all, or those that depend
                on the input just set)."""
                c = cache[name]
                if input_vr is None:
                    c.clear()
                    return
                for vr in dropped_by[name].get(input_vr, undeclared[name]):
                    c.pop(vr, None)

            def put(dst, dvr, val, tt):
                key = (dst.name, dvr)
                if last_set.get(key) == val:  # setting an input to its value is a no-op (FMI)
                    return
                dst.set_real(dvr, val, tt)
                last_set[key] = val
                changed.add(dst.name)  # a direct-feedthrough output of dst may change
                forget(dst.name, dvr if use_deps[0] else None)

            def exchange(tt, links=link, passes=1):
                for _ in range(passes):
                    if snapshot:  # read every output first, then set every input
                        vals = [read(src, svr, tt) for src, svr, _, _ in links]
                        for (_, _, dst, dvr), val in zip(links, vals):
                            put(dst, dvr, val, tt)
                        continue
                    for src, svr, dst, dvr in links:
                        put(dst, dvr, read(src, svr, tt), tt)

            # recorded Reals from the same reads; Integers and Booleans one get call per FMU and type
            rec_real = []  # (slave, value references, samples x variables, indices into record)
            rec_calls = []  # (slave, fmpy getter name, value references, samples x variables, indices)
            for f, (vrs, ks, types) in rec_groups.items():
                sel = [i for i, x in enumerate(types) if x == "Real"]
                if sel:
                    rec_real.append((slaves[f], [vrs[i] for i in sel], np.full((n_steps + 1, len(sel)), np.nan),
                                     [ks[i] for i in sel]))
                for ty, getter in (("Integer", "getInteger"), ("Boolean", "getBoolean")):
                    sel = [i for i, x in enumerate(types) if x == ty]
                    if sel:
                        rec_calls.append((slaves[f], getter, [vrs[i] for i in sel],
                                          np.full((n_steps + 1, len(sel)), np.nan), [ks[i] for i in sel]))

            def sample(j, tt):
                # one array per FMU and type, a row per sample (a row from a list costs 0.5 us,
                # a fancy-indexed column of one table 3.4 us); the result takes their columns
                for s, vrs, rows, _ in rec_real:
                    rows[j] = read_all(s, vrs, tt)
                for s, getter, vrs, rows, _ in rec_calls:
                    rows[j] = s.get_values(getter, vrs, tt)

            # ---- initialisation
            for s in slaves.values():
                try:
                    s.fmu.instantiate(False, callbacks, self.logging_on)
                except Exception as e:  # noqa: BLE001 - fmpy raises a plain Exception here
                    raise FMUError(s.name, "fmi2Instantiate", start_time, None, self.errors(s.name),
                                   detail=str(e)) from None
                s.instantiated = True
                s.bind_calls()
            for s in slaves.values():
                s.call("setupExperiment", None, start_time, stop_time, t=start_time)
            for s in slaves.values():
                s.call("enterInitializationMode", t=start_time)
            for name, values in self.parameters.items():
                for k, v in values.items():
                    slaves[name].set_value(k, v, t=start_time)
            exchange(start_time, passes=max(self.init_iterations, 0) * (1 if snapshot else n_pass))
            for s in slaves.values():
                s.call("exitInitializationMode", t=start_time)
                s.initialized = True
                forget(s.name)
            use_deps[0] = True
            n_pass = 1 if snapshot else n_pass
            exchange(start_time, passes=n_pass)
            changed.clear()
            sample(0, start_time)

            # ---- stepping
            from tqdm import tqdm
            bar = tqdm(total=n_steps, disable=not self.progress, unit="step", mininterval=0.5,
                       desc="co-simulation")
            t_step_wall = _time.perf_counter()
            t_first = math.nan
            try:
                jacobi = self.order == "jacobi"
                lib = native_loop() if len(slaves) <= 64 and all(s._raw is not None for s in slaves.values()) else None
                if lib is not None:
                    # the same loop in C (cosim_loop.c), in chunks: the progress bar and Ctrl-C
                    # between them
                    loop = _NativeLoop(lib, slaves, self.step_order, jacobi, snapshot, n_pass, link, linked,
                                       wanted, dropped_by, undeclared, cache, last_set, changed, rec_real,
                                       rec_calls)
                    loop_kind = "native"
                    j = 1
                    while j <= n_steps:
                        j1 = min(n_steps + 1, j + (1 if j == 1 else 100))
                        loop.steps(j, j1, times, step_size)
                        bar.update(j1 - j)
                        if j == 1:
                            t_first = _time.perf_counter() - t_step_wall
                        j = j1
                    n_steps_python = 0
                else:
                    loop_kind = "python"
                    n_steps_python = n_steps
                stepped = [(name, slaves[name], into[name]) for name in self.step_order]
                for j in range(1, n_steps_python + 1):
                    t = t_list[j - 1]
                    if jacobi:
                        for name, sl, _ in stepped:
                            sl.do_step(t, step_size)
                            forget(name)
                    else:
                        # each FMU with its inputs refreshed from the outputs that changed since
                        # the last full exchange (FMUs stepped before it, or whose inputs were set)
                        for name, sl, links in stepped:
                            if changed:
                                exchange(t, [c for c in links if c[0].name in changed])
                            sl.do_step(t, step_size)
                            forget(name)
                            changed.add(name)
                    t = t_list[j]
                    exchange(t, passes=n_pass)
                    changed.clear()
                    sample(j, t)
                    bar.update(1)
                    if j == 1:
                        t_first = _time.perf_counter() - t_step_wall
            finally:
                bar.close()
            now = _time.perf_counter()
            data: dict[str, np.ndarray] = {}
            groups = [(g[-2], g[-1]) for g in rec_real + rec_calls]
            rec_real.clear()
            rec_calls.clear()
            while groups:  # each group's table freed once its columns are copied
                rows, ks = groups.pop()
                for i, k in enumerate(ks):
                    data[self.record[k]] = np.ascontiguousarray(rows[:, i])
                del rows
            return CoSimResult(times, {ref: data[ref] for ref in self.record}, now - t0_wall,
                               step_size, self.order, list(self.messages), exchange=self.exchange,
                               step_wall_time=now - t_step_wall, first_step_wall_time=t_first,
                               loop=loop_kind)
        finally:
            for s in slaves.values():
                s.shutdown()


def connect_chain(*refs: str) -> list[tuple[str, str]]:
    """Convenience: connect_chain("A.y", "B.u") -> [("A.y", "B.u")] (pairs)."""
    if len(refs) % 2:
        raise ValueError("connect_chain needs pairs of references")
    return [(refs[i], refs[i + 1]) for i in range(0, len(refs), 2)]
