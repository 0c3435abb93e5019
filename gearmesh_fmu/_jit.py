"""``njit`` for the package's compiled functions: ahead-of-time code when it is there, else numba's
just-in-time compiler, else plain Python.

Every ``@njit`` function becomes a :class:`Compiled` wrapper.  Called from Python it runs

1. the ahead-of-time compiled version from ``gearmesh_fmu/_kernel_aot*.so`` (built by
   ``gearmesh_fmu.aot``; ``python build_fmu.py`` builds it and ships it inside the FMUs) when that
   module was compiled from exactly these sources and the arguments have the compiled types --
   then numba is never imported, which is most of a warm start's time (docs/performance.md,
   "First run");
2. otherwise numba's dispatcher, created (and numba imported) on first need.

Inside numba-compiled code a wrapper is typed as its dispatcher (and ``inline="always"`` is
honoured: the wrapper carries ``py_func`` and ``targetoptions``), so the functions call each other
as ordinary numba functions.  ``GEARMESH_NO_JIT=1`` forces the plain-Python path (used by the
reference tests and for debugging); ``GEARMESH_NO_AOT=1`` ignores the ahead-of-time module.  The
numba cache goes to a per-user folder (``NUMBA_CACHE_DIR`` if set, else
``~/.cache/gearmesh_fmu/numba``) so that FMUs extracted to fresh temporary folders still hit a warm
cache.
"""
from __future__ import annotations

import importlib.util
import os
from operator import itemgetter

_DISABLED = os.environ.get("GEARMESH_NO_JIT", "") not in ("", "0")
_NO_AOT = os.environ.get("GEARMESH_NO_AOT", "") not in ("", "0")

if not _DISABLED and "NUMBA_CACHE_DIR" not in os.environ:
    _cache = os.path.join(os.path.expanduser("~"), ".cache", "gearmesh_fmu", "numba")
    try:
        os.makedirs(_cache, exist_ok=True)
        os.environ["NUMBA_CACHE_DIR"] = _cache
    except OSError:
        pass

HAVE_NUMBA = not _DISABLED and importlib.util.find_spec("numba") is not None

PACKAGE_DIR = os.path.dirname(os.path.abspath(__file__))
#: every wrapper made by njit, in definition order (the ahead-of-time build walks them)
REGISTRY: list["Compiled"] = []
_numba_ready = False
_aot: dict | None = None  # key -> [(function, argument descriptors)], once loaded
_aot_module: str | None = None  # which module it came from (aot_module)


def package_hash(pkg_dir: str = PACKAGE_DIR) -> str:
    """Hash of the .py/.toml sources of a package folder (the FMU bundle check uses the same)."""
    import hashlib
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


#: the ahead-of-time module and its table (gearmesh_fmu.aot writes them next to the sources); the
#: module is for any x86-64 CPU, AOT_MODULE_V3 the same functions for x86-64-v3 (AVX2, FMA, BMI,
#: ...: most x86 CPUs since 2013-2015), used where the CPU has those features
AOT_MODULE = "_kernel_aot"
AOT_MODULE_V3 = "_kernel_aot_v3"
AOT_META = "_kernel_aot.json"
#: the CPU flags (as Linux names them in /proc/cpuinfo) that x86-64-v3 code needs
V3_FLAGS = frozenset({"avx", "avx2", "bmi1", "bmi2", "f16c", "fma", "abm", "movbe", "xsave"})


def host_has_v3() -> bool:
    """Does this CPU run x86-64-v3 code?  (Linux: its /proc/cpuinfo flags; elsewhere: no.)
    GEARMESH_AOT_GENERIC=1 answers no."""
    if os.environ.get("GEARMESH_AOT_GENERIC", "") not in ("", "0"):
        return False
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("flags"):
                    return V3_FLAGS <= set(line.split(":", 1)[1].split())
    except OSError:
        pass
    return False


def hash_int(h: str) -> int:
    """A source hash as the int64 the compiled module returns from its source_hash()."""
    return int(h[:15], 16)


def current_table(pkg_dir: str = PACKAGE_DIR) -> dict | None:
    """The ahead-of-time table of pkg_dir when it was written for these sources, else None."""
    import json
    try:
        with open(os.path.join(pkg_dir, AOT_META)) as fh:
            meta = json.load(fh)
    except (OSError, ValueError):
        return None
    return meta if meta.get("source_hash") == package_hash(pkg_dir) else None


def _import_numba():
    """Import numba and teach it to type a wrapper as its dispatcher (once)."""
    global _numba_ready
    import numba
    if not _numba_ready:
        from numba.core import types
        from numba.extending import typeof_impl

        @typeof_impl.register(Compiled)
        def _typeof_compiled(val, c):
            return types.Dispatcher(val.dispatcher())

        _numba_ready = True
    return numba


def _load_aot() -> dict:
    """The ahead-of-time functions by key ('kernel.advance'), or {} when there is no module built
    from these sources (then everything goes through numba)."""
    global _aot
    if _aot is not None:
        return _aot
    _aot = {}
    if _NO_AOT or _DISABLED:
        return _aot
    try:
        meta = current_table()
        if meta is None:
            return _aot
        mod = None
        if host_has_v3():
            try:
                from . import _kernel_aot_v3 as mod  # noqa: PLC0415 - optional, built by gearmesh_fmu.aot
            except ImportError:
                mod = None
        if mod is None:
            from . import _kernel_aot as mod  # noqa: PLC0415 - optional, built by gearmesh_fmu.aot
        if mod.source_hash() != hash_int(meta["source_hash"]):
            return _aot
        global _aot_module
        _aot_module = mod.__name__.rsplit(".", 1)[-1]
        table = {}
        for key, variants in meta["exports"].items():
            table[key] = [(getattr(mod, name), [tuple(d) if isinstance(d, list) else d for d in desc])
                          for name, desc in variants]
        _aot = table
    except Exception:  # noqa: BLE001 - a missing or foreign module means: use numba
        _aot = {}
    return _aot


def aot_active() -> bool:
    """True when the ahead-of-time module of these sources is loaded."""
    return bool(_load_aot())


def aot_module() -> str | None:
    """The name of the ahead-of-time module in use (AOT_MODULE or AOT_MODULE_V3), or None."""
    return _aot_module if _load_aot() else None


def _matches(args, desc) -> bool:
    """Do the call's arguments have the compiled types?  (The compiled wrappers do not check
    array arguments: a wrong one would crash the process.)"""
    return _Checker(desc)(args)


class _Checker:
    """_matches for one compiled signature.  The arrays of the last call that passed are kept (and
    so alive) and recognised by identity: an FMU passes the same state and model arrays at every
    step (advance's 29 arguments: 15 us to check, 4.6 us when recognised)."""

    def __init__(self, desc):
        import numpy as np
        self._np = np
        self.n = len(desc)
        self.floats = [i for i, d in enumerate(desc) if d == "f"]
        self.ints = [i for i, d in enumerate(desc) if d == "i"]
        self.bools = [i for i, d in enumerate(desc) if d == "b"]
        self.arrays = [(i, d[1], d[2], d[3] == "C") for i, d in enumerate(desc) if not isinstance(d, str)]
        idx = [i for i, *_ in self.arrays]
        self._pick = (lambda a: ()) if not idx else (
            (lambda a, i=idx[0]: (a[i],)) if len(idx) == 1 else itemgetter(*idx))
        self._last = ()  # the arrays of the last call that passed
        self._last_ids = None

    def __call__(self, args) -> bool:
        np = self._np
        if len(args) != self.n:
            return False
        for i in self.floats:
            a = args[i]
            if type(a) is not float and (isinstance(a, (bool, np.bool_))
                                         or not isinstance(a, (float, int, np.floating, np.integer))):
                return False
        for i in self.ints:
            a = args[i]
            if type(a) is not int and (not isinstance(a, (int, np.integer)) or isinstance(a, np.bool_)):
                return False
        for i in self.bools:
            if not isinstance(args[i], (bool, np.bool_)):
                return False
        arrs = self._pick(args)
        ids = tuple(map(id, arrs))
        if ids == self._last_ids:  # the same objects (kept alive, so their ids are not reused)
            return True
        for (i, ch, nd, c), a in zip(self.arrays, arrs):
            if not isinstance(a, np.ndarray) or a.dtype.char != ch or a.ndim != nd \
                    or not a.flags.writeable or (c and not a.flags.c_contiguous):
                return False
        self._last, self._last_ids = arrs, ids
        return True


class Compiled:
    """A compiled function: ahead-of-time code, else numba's dispatcher (see the module doc)."""

    def __init__(self, py_func, targetoptions):
        self.py_func = py_func
        self.targetoptions = targetoptions
        self.__name__ = py_func.__name__
        self.__qualname__ = py_func.__qualname__
        self.__module__ = py_func.__module__
        self.__doc__ = py_func.__doc__
        self.__wrapped__ = py_func
        self._disp = None
        self.python_calls = 0  # calls from Python that reached numba (the ahead-of-time build uses them)
        self._variants = None  # [(ahead-of-time function, its _Checker)], see _checked
        self._call = self._first_call

    @property
    def key(self) -> str:
        return f"{self.__module__.rsplit('.', 1)[-1]}.{self.__name__}"

    def __repr__(self):
        return f"<compiled function {self.__module__}.{self.__name__}>"

    def __reduce__(self):  # pickled by name, like a function
        return _by_name, (self.__module__, self.__qualname__)

    def __call__(self, *args, **kwargs):
        if kwargs:  # the compiled module takes positional arguments only
            return self._jit_call(*args, **kwargs)
        return self._call(*args)

    def dispatcher(self):
        """numba's dispatcher of this function (created, and numba imported, on first use)."""
        if self._disp is None:
            numba = _import_numba()
            self._disp = numba.njit(**self.targetoptions)(self.py_func)
        return self._disp

    def _jit_call(self, *args, **kwargs):
        self.python_calls += 1
        return self.dispatcher()(*args, **kwargs)

    def _checked(self):
        """The ahead-of-time variants with their argument checks (loaded on first use)."""
        if self._variants is None:
            self._variants = [(fn, _Checker(desc)) for fn, desc in _load_aot().get(self.key) or ()]
        return self._variants

    def _first_call(self, *args):
        checked = self._checked()
        if not checked:
            self._call = self._jit_call
        else:
            def call(*a):
                for fn, check in checked:
                    if check(a):
                        return fn(*a)
                return self._jit_call(*a)
            self._call = call
        return self._call(*args)

    def resolve(self, *args):
        """The function a call with these arguments runs: the ahead-of-time code whose signature
        takes them, else numba (through ``_jit_call``).  For a caller that passes arguments of the
        same types at every call -- a Simulator its own arrays -- and calls it directly: the
        per-call check of every argument (2.4 us of advance's 3.8 us overhead) is then done once;
        the caller must make sure the objects are still the ones resolved with."""
        for fn, check in self._checked():
            if check(args):
                return fn
        return self._jit_call


def _by_name(module: str, qualname: str):
    import importlib
    obj = importlib.import_module(module)
    for part in qualname.split("."):
        obj = getattr(obj, part)
    return obj


def njit(*args, **kwargs):
    if _DISABLED or not HAVE_NUMBA:
        if args and callable(args[0]) and len(args) == 1 and not kwargs:
            return args[0]
        return lambda f: f
    # numpy error model: no ZeroDivisionError branches in the compiled loops (the kernel guards its
    # divisions itself and checks the state for non-finite values)
    kwargs.setdefault("error_model", "numpy")

    def wrap(f):
        c = Compiled(f, kwargs)
        REGISTRY.append(c)
        return c
    if args and callable(args[0]) and len(args) == 1:
        return wrap(args[0])
    return wrap
