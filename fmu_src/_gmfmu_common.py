"""Shared FMU-side machinery for the gearmesh_fmu slaves (Motor, Load, GearMesh).

This file is copied into every FMU under a name unique to that FMU
(``_gmfmu_common_motor.py``, ``_gmfmu_common_load.py``, ``_gmfmu_common_gearmesh.py``) by
``build_fmu.py``, because pythonfmu imports the resources of every FMU loaded in a process into one
shared ``sys.modules``: a helper called ``_gmfmu_common`` in two FMUs from different builds would
otherwise silently be the first one's.  The slave scripts import it by their unique name first and
fall back to ``_gmfmu_common`` (running from the source tree, e.g. in tests).

What it provides
----------------
* :func:`native_wrapper` -- whether the slave runs under the project's own FMI layer
  (``fmu_src/native/gmfmu_fmi2.c``, the Linux binary of every FMU) or under pythonfmu's wrapper
  (the win64 binary, untested).
* :class:`GuardedSlave` -- an ``Fmi2Slave`` base whose callbacks never let an exception escape
  into the C++ wrapper (which would turn it into ``fmi2Fatal`` and double-release the slave);
  variable registration generated from the parameter registry, with the unit/min/max/dependency
  metadata ``build_fmu.py`` writes into modelDescription.xml; JSON FMU-state handling.

Status mapping.  Under the native layer: ``do_step`` returning False -> ``fmi2Discard``; an
exception -> ``fmi2Error`` with its message logged at status error, so a configuration error in
``exit_initialization_mode`` is raised as :class:`FmuConfigError` (logged by its message alone).
Under pythonfmu 0.7.0's wrapper (win64): an escaping exception -> ``fmi2Fatal``, and the wrapper
then releases three objects twice, so the error is logged first and raised *protected* (extra
references taken to those objects); the other callbacks never let an exception escape.
"""
from __future__ import annotations

import ctypes
import functools
import hashlib
import math
import os
import sys
import traceback
import urllib.parse
import weakref
from typing import Any, Callable

from pythonfmu import Boolean, Fmi2Slave, Integer, Real, String
from pythonfmu.enums import Fmi2Causality, Fmi2Initial, Fmi2Status, Fmi2Variability

#: Replaced by build_fmu.py with the hash of the bundled gearmesh_fmu sources.
BUNDLE_HASH: str | None = None


def _resources_dir(resources: str | None) -> str | None:
    if not resources:
        return None
    r = resources
    if r.startswith("file://"):
        r = r[7:]
    return os.path.realpath(urllib.parse.unquote(r))


def native_wrapper(slave) -> bool:
    """True when the slave runs under the project's own FMI layer (fmu_src/native/gmfmu_fmi2.c),
    which marks every slave it creates; False under pythonfmu's wrapper (the win64 binary)."""
    return bool(getattr(slave, "_gmfmu_native", False))


# ----------------------------------------------------------------------------------------------
# plain-Python evaluation of the library's numba-compiled scalar laws
# ----------------------------------------------------------------------------------------------
def pure(fn: Callable) -> Callable:
    """The plain-Python version of a numba ``@njit`` function *from the same source*.

    numba dispatchers keep the original function as ``py_func``; its globals still refer to the
    other dispatchers (``ramp`` inside ``pi_drive``), so the function is rebuilt with a globals
    dict in which every dispatcher is replaced by its ``py_func``.  A per-step scalar law is
    cheaper in plain Python than the JIT start-up (0.3-1 s per process, the cache being cold in
    every fresh FMU extraction folder), and it stays the library's law, not a copy.
    """
    import types
    py = getattr(fn, "py_func", fn)
    g = dict(py.__globals__)
    for k, v in list(g.items()):
        if hasattr(v, "py_func") and callable(getattr(v, "py_func")):
            g[k] = v.py_func
    return types.FunctionType(py.__code__, g, py.__name__, py.__defaults__, py.__closure__)


# ----------------------------------------------------------------------------------------------
# bundled-package check
# ----------------------------------------------------------------------------------------------
def package_hash(pkg_dir: str) -> str:
    """Hash of the .py/.toml sources of a package folder (the same function build_fmu.py uses)."""
    h = hashlib.sha256()
    for root, dirs, files in os.walk(pkg_dir):
        dirs[:] = sorted(d for d in dirs if d != "__pycache__")
        for name in sorted(files):
            if name.endswith((".py", ".toml")):
                p = os.path.join(root, name)
                h.update(os.path.relpath(p, pkg_dir).replace(os.sep, "/").encode())
                with open(p, "rb") as fh:
                    h.update(fh.read())
    return h.hexdigest()[:16]


def package_cache_root() -> str:
    return os.environ.get("GEARMESH_FMU_PKG_CACHE") or os.path.join(
        os.path.expanduser("~"), ".cache", "gearmesh_fmu", "fmu-packages")


def _add_aot_kernel(src: str, dst: str) -> None:
    """Copy the bundle's ahead-of-time kernel (gearmesh_fmu/_kernel_aot*) into a package folder of
    the same sources that lacks it (made by an FMU built without it); its table last, so that a
    half-copied module is never used (the package checks the table's source hash)."""
    import shutil
    meta = "_kernel_aot.json"
    if not os.path.isfile(os.path.join(src, meta)) or os.path.isfile(os.path.join(dst, meta)):
        return
    for name in os.listdir(src):
        if name.startswith(("_kernel_aot.", "_kernel_aot_v3.")) and name.endswith((".so", ".pyd")):
            tmp = os.path.join(dst, f".{name}.{os.getpid()}")
            shutil.copy2(os.path.join(src, name), tmp)
            os.replace(tmp, os.path.join(dst, name))
    tmp = os.path.join(dst, f".{meta}.{os.getpid()}")
    shutil.copy2(os.path.join(src, meta), tmp)
    os.replace(tmp, os.path.join(dst, meta))


def materialize_bundle() -> str | None:
    """Make the bundled gearmesh_fmu importable from a content-addressed, stable folder.

    numba's on-disk cache is keyed by the source file's path and time stamp, so a package imported
    from a fresh FMU extraction folder recompiles the kernel (~15 s) in every process.  The bundle
    is therefore copied once to ``~/.cache/gearmesh_fmu/fmu-packages/<BUNDLE_HASH>/`` (atomically;
    ``GEARMESH_FMU_PKG_CACHE`` overrides the root) and imported from there, which keeps the numba
    cache warm across processes and extraction folders.  Does nothing when gearmesh_fmu is already
    imported (that copy serves every FMU, see check_bundled_package) or on any failure (the copy
    in the FMU's resources is then used).  Returns the folder put on sys.path, if any.
    """
    if BUNDLE_HASH is None or "gearmesh_fmu" in sys.modules:
        return None
    try:
        import shutil
        import tempfile
        here = os.path.dirname(os.path.abspath(__file__))
        src = os.path.join(here, "gearmesh_fmu")
        if not os.path.isdir(src):
            return None
        base = package_cache_root()
        parent = os.path.join(base, BUNDLE_HASH)
        dst = os.path.join(parent, "gearmesh_fmu")
        if not os.path.isdir(dst):
            os.makedirs(base, exist_ok=True)
            tmp = tempfile.mkdtemp(dir=base, prefix=".tmp-")
            shutil.copytree(src, os.path.join(tmp, "gearmesh_fmu"),
                            ignore=shutil.ignore_patterns("__pycache__"))
            try:
                os.rename(tmp, parent)
            except OSError:  # another process was first
                shutil.rmtree(tmp, ignore_errors=True)
        if package_hash(dst) != BUNDLE_HASH:
            return None
        _add_aot_kernel(src, dst)
        if parent not in sys.path:
            sys.path.insert(0, parent)
        return parent
    except Exception:  # noqa: BLE001 - fall back to the bundle in resources
        return None


_LOADED_HASH: dict[str, str] = {}  # folder of the imported gearmesh_fmu -> its source hash


def check_bundled_package(slave: "GuardedSlave") -> None:
    """Log which gearmesh_fmu copy is in use and warn when it differs from the bundled one."""
    try:
        import gearmesh_fmu
    except Exception as e:  # noqa: BLE001
        slave.log_error(f"cannot import gearmesh_fmu: {e!r}")
        return
    loaded = os.path.realpath(os.path.dirname(gearmesh_fmu.__file__))
    res = _resources_dir(slave.resources)
    bundled = os.path.join(res, "gearmesh_fmu") if res else None
    if bundled and loaded == os.path.realpath(bundled):
        return
    if BUNDLE_HASH is None:
        return
    h = _LOADED_HASH.get(loaded)
    if h is None:
        try:
            h = package_hash(loaded)
        except OSError:
            h = "?"
        _LOADED_HASH[loaded] = h
    if h != BUNDLE_HASH:
        slave.log(f"gearmesh_fmu already imported in this process from {loaded} (sources {h}) "
                  f"differs from the copy bundled in this FMU ({BUNDLE_HASH}); the loaded one is used",
                  Fmi2Status.warning)


# ----------------------------------------------------------------------------------------------
# errors and the callback guard
# ----------------------------------------------------------------------------------------------
class FmuConfigError(Exception):
    """A configuration error that must make fmi2ExitInitializationMode fail."""

    #: the native FMI layer reports exceptions of classes with this mark by their message alone
    #: (a user mistake, not a bug: no traceback) and answers fmi2Error
    _gmfmu_user_error = True


def _protect_refs(slave: "GuardedSlave") -> None:
    """Take one extra reference to the objects pythonfmu 0.7.0 releases twice after an exception.

    The wrapper's exception path drops its references to the slave class, the instance and the log
    queue without clearing them, and fmi2FreeInstance drops them again.  One extra reference each
    makes the second release harmless (measured clean with valgrind in compiled-kernels.md).
    """
    for obj in (type(slave), slave, slave.log_queue):
        ctypes.pythonapi.Py_IncRef(ctypes.py_object(obj))


def guarded(default: Any = None, *, signal_config_errors: bool = False):
    """Decorator for slave callbacks: never let an exception reach the C++ wrapper.

    Any exception is logged (status error, with traceback at the end of the message) and
    ``default`` is returned.  With ``signal_config_errors``, an :class:`FmuConfigError` (bad
    parameter) is logged and then re-raised *protected*, so that the host sees the call fail.
    """
    def deco(fn: Callable) -> Callable:
        name = fn.__name__

        @functools.wraps(fn)
        def wrapper(self, *args, **kwargs):
            try:
                return fn(self, *args, **kwargs)
            except FmuConfigError as e:
                self._failed = str(e)
                if signal_config_errors and native_wrapper(self):
                    # the native layer logs the message (status error) and answers fmi2Error
                    raise FmuConfigError(str(e)) from None
                self.log_error(f"{name}: {e}")
                if signal_config_errors:  # pythonfmu's wrapper: fmi2Fatal is its only failure
                    _protect_refs(self)
                    raise FmuConfigError(str(e)) from None
                return default
            except Exception as e:  # noqa: BLE001 - the FMU boundary
                self._failed = f"{type(e).__name__}: {e}"
                tb = "".join(traceback.format_exception(type(e), e, e.__traceback__, limit=6))
                self.log_error(f"{name} failed: {type(e).__name__}: {e}\n{tb}")
                return default
        return wrapper
    return deco


# ----------------------------------------------------------------------------------------------
# registry-driven variables
# ----------------------------------------------------------------------------------------------
_P, _CP, _IN, _OUT = (Fmi2Causality.parameter, Fmi2Causality.calculatedParameter,
                      Fmi2Causality.input, Fmi2Causality.output)


def fmu_start(p) -> Any:
    """FMU start value of a registry Parameter (choice -> Integer code)."""
    if p.kind == "choice":
        return p.choices.index(p.default)
    if p.kind == "bool":
        return bool(p.default)
    if p.kind == "int":
        return int(p.default)
    if p.kind == "str":
        return str(p.default)
    return float(p.default)


def _dedupe_sys_path(resources: str | None) -> None:
    """pythonfmu's wrapper inserts the resources folder into sys.path at *every* instantiation;
    keep one entry so that sys.path does not grow with instantiate/free cycles."""
    if not resources:
        return
    seen = False
    i = 0
    while i < len(sys.path):
        if sys.path[i] == resources:
            if seen:
                del sys.path[i]
                continue
            seen = True
        i += 1


_MATERIALIZED = materialize_bundle()


# ----------------------------------------------------------------------------------------------
# one slave class per process (the wrapper re-executes the slave script at every instantiation)
# ----------------------------------------------------------------------------------------------
class _SlaveOnce(type(Fmi2Slave)):
    """Metaclass of :class:`GuardedSlave`: the class statement of a slave runs once per process.

    pythonfmu 0.7.0's ``fmi2Instantiate`` (``findClass`` in PySlaveInstance.cpp) imports the slave
    module and then *re-executes its whole source* with the module's dict as globals and a fresh
    dict as locals, to find the slave class among the classes defined there; the instance is made
    from the module's attribute of that name, i.e. the class of the first import.  Two defects of
    that routine made every instantiate/free cycle leak (issue 14: GearMesh +46.5 MB, Motor +20 MB
    per 1000 cycles):

    * it keeps a strong reference to the ``__mro__`` list of every class it inspects
      (``PySequence_List`` never released), so the class object created by each re-execution --
      with its methods, closures and ABC caches -- lived for ever;
    * it releases the module dict once (``Py_DECREF`` of the *borrowed* ``PyModule_GetDict``), which
      only the leaked classes' methods (each holding the dict as ``__globals__``) kept from
      reaching zero: stopping the first leak alone frees the module dict after a few dozen cycles.

    So when a class statement runs at the top level of a re-execution (a module frame whose locals
    are not its globals) and the module already holds the class of that name, this metaclass
    returns that class instead of making a new one, and takes the one reference to the module dict
    that the wrapper will drop (once per re-execution).  What the wrapper still leaks per
    instantiation is its MRO list and two short strings per MRO entry of each class bound at the
    top level of the script (~1 KB: the scripts therefore bind no class but their slave).
    """

    def __new__(mcls, name, bases, namespace, **kwargs):
        frame = sys._getframe(1)
        try:
            glb = frame.f_globals
            reexec = frame.f_code.co_name == "<module>" and frame.f_locals is not glb
            old = glb.get(name) if reexec else None
            if (isinstance(old, mcls) and old.__qualname__ == namespace.get("__qualname__")
                    and old.__module__ == namespace.get("__module__")):
                cell = namespace.get("__classcell__")  # zero-argument super() in the body
                if cell is not None:
                    cell.cell_contents = old
                loc = frame.f_locals
                if not loc.get("_gmfmu_reexec_ref"):
                    ctypes.pythonapi.Py_IncRef(ctypes.py_object(glb))
                    loc["_gmfmu_reexec_ref"] = True
                return old
        finally:
            del frame
        return super().__new__(mcls, name, bases, namespace, **kwargs)


class GuardedSlave(Fmi2Slave, metaclass=_SlaveOnce):
    """Base class of the gearmesh FMU slaves (abstract: ``do_step`` is defined by subclasses).

    pythonfmu's C++ loader takes, among the classes bound at the top level of the slave script,
    the one with ``pythonfmu.Fmi2Slave`` deepest in its MRO.  Instances hold no reference cycle
    (getters and setters refer to the slave weakly, see :meth:`weak`), so fmi2FreeInstance frees
    them at once.
    """

    #: (start, stop, step) of the DefaultExperiment written by build_fmu.py
    default_experiment_values = (0.0, 1.0, 1e-3)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        _dedupe_sys_path(self.resources)
        self._meta: dict[str, dict[str, Any]] = {}
        self._params: dict[str, Any] = {}  # name -> registry Parameter
        self._explicit: set[str] = set()  # parameters set by the master
        self._failed: str | None = None  # reason the instance cannot step any more
        self._initialized = False
        self._t = 0.0
        self._t_start = 0.0
        self._real_inputs: dict[int, str] = {}  # value reference -> attribute of each Real input
        self._real_getters: dict[int, Callable] = {}  # value reference -> getter of each Real input/output

    # ---------------- logging ----------------
    def log_error(self, msg: str) -> None:
        self.log(f"[{self.instance_name}] {msg}", Fmi2Status.error)

    def log_warning(self, msg: str) -> None:
        self.log(f"[{self.instance_name}] {msg}", Fmi2Status.warning)

    # ---------------- registration ----------------
    def weak(self, fn: Callable) -> Callable:
        """``fn(slave, *args)`` as a callable of ``*args`` that holds this slave only weakly.

        The variables' getters and setters live in the slave (``self.vars``).  If they held the
        slave, every instance would be a reference cycle, which the wrapper's release in
        fmi2FreeInstance does not free: the instance -- with its Simulator's arrays -- would wait
        for the next full garbage collection, and RSS would climb with instantiate/free cycles
        (issue 14).  Getters and setters registered here refer to the slave weakly, so it is freed
        in fmi2FreeInstance.
        """
        ref = weakref.ref(self)
        return lambda *args: fn(ref(), *args)

    def _add(self, var, meta: dict[str, Any]) -> None:
        given_setter = var.setter is not None
        self.register_variable(var)
        if var.setter is not None and not given_setter:
            # pythonfmu adds a setter (holding the slave) when an attribute has the variable's name
            raise TypeError(f"variable {var.name!r}: the attribute of that name must not exist")
        self._meta[var.name] = meta

    def add_parameter(self, p, tunable: bool = False) -> None:
        """Register registry Parameter ``p`` (attribute of the same name holds the FMU value)."""
        name = p.name
        setattr(self, name, fmu_start(p))
        self._params[name] = p

        def setter(slave, v, name=name):
            setattr(slave, name, v)
            slave._explicit.add(name)

        ref = weakref.ref(self)  # see weak()
        var_kw = dict(causality=_P, description=p.fmu_description() or name,
                      variability=Fmi2Variability.tunable if tunable else Fmi2Variability.fixed,
                      initial=Fmi2Initial.exact, getter=lambda name=name: getattr(ref(), name),
                      setter=self.weak(setter))
        meta: dict[str, Any] = {}
        if p.kind == "real":
            var = Real(name, **var_kw)
            meta.update(unit=p.unit or "1", min=p.lo, max=p.hi)
        elif p.kind in ("int", "choice"):
            var = Integer(name, **var_kw)
            if p.kind == "choice":
                meta.update(min=0, max=len(p.choices) - 1)
            else:
                meta.update(min=p.lo, max=p.hi)
        elif p.kind == "bool":
            var = Boolean(name, **var_kw)
        else:
            var = String(name, **var_kw)
        self._add(var, meta)

    def add_input(self, name: str, unit: str, description: str, start: float = 0.0) -> None:
        setattr(self, name, float(start))
        ref = weakref.ref(self)  # see weak()
        var = Real(name, causality=_IN, variability=Fmi2Variability.continuous, description=description,
                   getter=lambda: getattr(ref(), name), setter=lambda v: setattr(ref(), name, v))
        self._add(var, dict(unit=unit))
        self._real_inputs[var.value_reference] = name  # (set_real)
        self._real_getters[var.value_reference] = var.getter  # (get_real)

    def add_output(self, name: str, unit: str, description: str, getter: Callable,
                   depends_on: tuple[str, ...] = (), initial_depends_on: tuple[str, ...] | None = None,
                   kind: str = "real") -> None:
        """Output with its true dependencies on inputs (step mode / initialisation mode).

        ``getter(slave)`` returns the value; it is called with the slave (held weakly, see
        :meth:`weak`), so it must not hold the slave itself (no bound methods, no closures over
        ``self``).
        """
        getter = self.weak(getter)
        if initial_depends_on is None:
            initial_depends_on = depends_on
        if kind == "real":
            var = Real(name, causality=_OUT, variability=Fmi2Variability.continuous,
                       description=description, getter=getter)
            meta = dict(unit=unit)
        else:
            var = Integer(name, causality=_OUT, variability=Fmi2Variability.discrete,
                          description=description, getter=getter)
            meta = {}
        meta.update(depends_on=tuple(depends_on), initial_depends_on=tuple(initial_depends_on))
        self._add(var, meta)
        if kind == "real":
            self._real_getters[var.value_reference] = getter  # (get_real)

    def add_calculated(self, name: str, unit: str, description: str, getter: Callable) -> None:
        """Calculated parameter; ``getter(slave)`` as for :meth:`add_output`."""
        getter = self.weak(getter)
        self._add(Real(name, causality=_CP, variability=Fmi2Variability.fixed,
                       initial=Fmi2Initial.calculated, description=description, getter=getter),
                  dict(unit=unit, initial_depends_on=()))

    def fmu_metadata(self) -> dict[str, Any]:
        """What build_fmu.py needs beyond pythonfmu's own XML: units, ranges, dependencies."""
        return {"variables": {k: dict(v) for k, v in self._meta.items()},
                "default_experiment": self.default_experiment_values}

    def get_real(self, vrs):
        """Real inputs and outputs through their getters in one pass (what pythonfmu's loop calls,
        without its per-variable lookups and type checks) -- the exchange's read at every step;
        any other variable through pythonfmu."""
        getters = self._real_getters
        try:
            fns = [getters[vr] for vr in vrs]
        except KeyError:
            return super().get_real(vrs)
        return [float(g()) for g in fns]

    def set_real(self, vrs, values):
        """Real inputs straight into their attributes (what their setters do) in one pass -- the
        exchange's call at every step; any other variable through pythonfmu's setters."""
        names = self._real_inputs
        try:
            targets = [names[vr] for vr in vrs]
        except KeyError:
            return super().set_real(vrs, values)
        for name, v in zip(targets, values):
            setattr(self, name, v)

    # ---------------- parameters ----------------
    def coerced_parameters(self) -> dict[str, Any]:
        """Registry-validated values of all registered parameters (raises FmuConfigError)."""
        from gearmesh_fmu.parameters import ParameterError
        out = {}
        for name, p in self._params.items():
            v = getattr(self, name)
            try:
                out[name] = p.coerce(v)
            except ParameterError as e:
                raise FmuConfigError(str(e)) from None
        return out

    def check_finite_inputs(self, names: tuple[str, ...]) -> str | None:
        for n in names:
            v = getattr(self, n)
            if type(v) is float and math.isfinite(v):  # (every step: what a host sets)
                continue
            try:
                ok = math.isfinite(float(v))
            except (TypeError, ValueError):
                ok = False
            if not ok:
                return f"input {n!r} = {v!r} at t = {self._t:.9g} s is not a finite number"
        return None

    # ---------------- FMI callbacks common to all slaves ----------------
    @guarded()
    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        self._t_start = float(start_time)
        self._t = float(start_time)

    @guarded()
    def enter_initialization_mode(self):
        pass

    @guarded()
    def terminate(self):
        self.on_terminate()

    def on_terminate(self) -> None:
        pass

    # ---------------- FMU state ----------------
    def extra_state(self) -> dict[str, Any]:
        """Internals beyond the FMI variables (override)."""
        return {}

    def set_extra_state(self, state: dict[str, Any]) -> None:
        pass

    def _get_fmu_state(self) -> dict[str, Any]:
        try:
            values = {}
            for var in self.vars.values():
                if var.causality in (_P, _IN):
                    values[var.name] = getattr(self, var.name)
            return {"vars": values, "explicit": sorted(self._explicit), "t": self._t,
                    "t_start": self._t_start, "initialized": self._initialized,
                    "failed": self._failed, "extra": self.extra_state()}
        except Exception as e:  # noqa: BLE001
            self.log_error(f"getFMUstate failed: {type(e).__name__}: {e}")
            return {"error": f"{type(e).__name__}: {e}"}

    def _set_fmu_state(self, state: dict[str, Any]) -> None:
        try:
            if "error" in state:
                raise ValueError(f"the FMU state is invalid: {state['error']}")
            for name, v in state["vars"].items():
                setattr(self, name, v)
            self._explicit = set(state["explicit"])
            self._t = float(state["t"])
            self._t_start = float(state["t_start"])
            self._initialized = bool(state["initialized"])
            self._failed = state["failed"]
            self.set_extra_state(state["extra"])
        except Exception as e:  # noqa: BLE001
            self._failed = f"setFMUstate failed: {type(e).__name__}: {e}"
            self.log_error(self._failed)
