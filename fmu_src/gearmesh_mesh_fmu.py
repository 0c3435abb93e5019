"""GearMesh FMU: thin adapter over ``gearmesh_fmu.simulation.Simulator`` (SPEC 12).

Inertia-type ports: torques in (``tau_drive`` on the pinion, ``tau_load`` on the gear, opposing),
motion and mesh quantities out.  The stiff mesh is integrated inside every doStep by the library
(sub-stepping, events located inside the step), with the input torques held constant over the step.

Parameters: every registry parameter of group "model" plus ``w_pinion_start``, ``start_static``,
``steps_per_period`` and ``h_max`` (choices as Integer codes listed in the description), and the
Strings ``case`` (a named parameter set), ``config_file`` (a TOML parameter file, relative paths from
the host's working directory), ``detail_file`` (contact-level CSV, "" = none) with the Real
``detail_dt`` and the Boolean ``detail_contacts`` (false: the outputs only).  Layering: registry
defaults -> case -> config file -> the parameters the master set explicitly (any fmi2Set* call
before fmi2ExitInitializationMode counts, even to the start value).

Outputs are those of SPEC 12, except that the axial displacements are ``z_pinion_axial`` and
``z_gear_axial``: ``z_pinion``/``z_gear`` are the (fixed) tooth-number parameters.  Outputs are
functions of the mesh state only (no direct feedthrough in step mode); at initialisation the static
deflection depends on the initial input torques.  They are evaluated lazily: doStep only advances
the simulator, the first read of an output after a step evaluates them all once, except
``w_pinion``/``w_gear``, which are read straight from the state vector.

FMU state: the simulator's state vector, the cached outputs (or "not evaluated yet") and, with a
``detail_file`` open, the file's length and next output time; setFMUstate truncates the file back
to that length, so a rollback and replay writes the same rows as a straight run.
"""
import base64
import importlib
import math

try:  # unique per FMU inside the FMU (pythonfmu shares sys.modules between FMUs)
    _common = importlib.import_module("_gmfmu_common_gearmesh")
except ImportError:  # running from the source tree
    _common = importlib.import_module("_gmfmu_common")

guarded = _common.guarded

EXTRA_REGISTRY = ("w_pinion_start", "start_static", "steps_per_period", "h_max")

#: (library output name, FMU name, unit, description, kind)
OUTPUTS = (
    ("w_pinion", "w_pinion", "rad/s", "Pinion angular speed", "real"),
    ("w_gear", "w_gear", "rad/s", "Gear angular speed", "real"),
    ("w_input", "w_input", "rad/s", "Speed of the body tau_drive acts on: the input inertia (motor "
     "rotor, J_input > 0), else the pinion; the speed a drive controller measures", "real"),
    ("phi_pinion", "phi_pinion", "rad", "Pinion rotation angle", "real"),
    ("phi_input", "phi_input", "rad", "Rotation angle of the body tau_drive acts on (input inertia if "
     "J_input > 0, else the pinion)", "real"),
    ("phi_gear", "phi_gear", "rad", "Gear rotation angle", "real"),
    ("F_mesh", "F_mesh", "N", "Total normal mesh force", "real"),
    ("F_friction", "F_friction", "N", "Total friction force on the pinion (along x)", "real"),
    ("F_mesh_x", "F_mesh_x", "N", "Mesh force (normal and friction) on the gear, x component (fixed frame)",
     "real"),
    ("F_mesh_y", "F_mesh_y", "N", "Mesh force on the gear, y component (along the line of action)", "real"),
    ("F_mesh_z", "F_mesh_z", "N", "Mesh force on the gear, z component (axial)", "real"),
    ("mu_mean", "mu_mean", "1", "Load-weighted mean |mu| over the contacts in mesh", "real"),
    ("dte", "dte", "m", "Dynamic transmission error, transverse: r_b1 theta1 - r_b2 theta2", "real"),
    ("P_loss", "P_loss", "W", "Friction power loss sum |f v_s| (>= 0)", "real"),
    ("x_pinion", "x_pinion", "m", "Pinion displacement off the line of action (x)", "real"),
    ("y_pinion", "y_pinion", "m", "Pinion displacement along the line of action (y)", "real"),
    ("z_pinion", "z_pinion_axial", "m", "Pinion axial displacement (z); named _axial because z_pinion is the tooth number", "real"),
    ("x_gear", "x_gear", "m", "Gear displacement off the line of action (x)", "real"),
    ("y_gear", "y_gear", "m", "Gear displacement along the line of action (y)", "real"),
    ("z_gear", "z_gear_axial", "m", "Gear axial displacement (z); named _axial because z_gear is the tooth number", "real"),
    ("n_contacts", "n_contacts", "", "Number of contacts (slices) in mesh", "int"),
    ("n_stuck", "n_stuck", "", "Number of contacts in the stick state", "int"),
    ("stick_events", "stick_events", "", "Cumulative number of stick onsets", "int"),
    ("W_in", "W_in", "J", "Cumulative work of tau_drive (integral of tau_drive w_input)", "real"),
    ("W_out", "W_out", "J", "Cumulative work delivered against tau_load (integral of tau_load w_gear)",
     "real"),
    ("W_friction", "W_friction", "J", "Cumulative friction loss", "real"),
    ("W_damping", "W_damping", "J", "Cumulative mesh and bearing damping loss", "real"),
    ("W_switch", "W_switch", "J",
     "Cumulative elastic energy carried by slices entering and leaving mesh", "real"),
    ("W_excitation", "W_excitation", "J",
     "Cumulative work taken out by the transmission-error excitation (sum F_c e_c' - k_c' g_c^2 / 2)",
     "real"),
    ("E_kinetic", "E_kinetic", "J", "Kinetic energy of the mesh model's bodies", "real"),
    ("E_elastic", "E_elastic", "J", "Elastic energy of the mesh model's springs", "real"),
)
#: outputs that do not depend on the initial input torques (speeds are parameters at t = 0)
_SPEED_OUTPUTS = ("w_pinion", "w_gear", "w_input")

CALCULATED = (
    ("eps_alpha", "1", "Transverse contact ratio"),
    ("eps_beta", "1", "Overlap ratio"),
    ("center_distance", "m", "Working centre distance"),
    ("k_mesh_mean", "N/m", "Mean mesh stiffness (normal direction)"),
)


def _fmu_parameters():
    from gearmesh_fmu.parameters import PARAMETERS_LIST, PARAMETERS, Parameter, case_names
    reg = [p for p in PARAMETERS_LIST if p.group == "model"] + [PARAMETERS[n] for n in EXTRA_REGISTRY]
    try:
        cases = ", ".join(case_names())
    except Exception:  # noqa: BLE001
        cases = "see gearmesh_fmu/cases"
    local = [
        Parameter("case", "str", "", description=f"Named parameter set, '' = none; one of: {cases}",
                  group="fmu"),
        Parameter("config_file", "str", "",
                  description="TOML parameter file ('' = none; relative to the host's working directory)",
                  group="fmu"),
        Parameter("detail_file", "str", "",
                  description="Contact-level CSV written during the run ('' = none)", group="fmu"),
        Parameter("detail_dt", "real", 1e-4, "s", "Output interval of detail_file", 0.0, 1.0,
                  lo_open=True, group="fmu"),
        Parameter("detail_contacts", "bool", True,
                  description="Write the contact-level columns to detail_file (false: the outputs only)",
                  group="fmu"),
    ]
    return reg, local


def _jsonable(v):
    """Exact JSON value of an output: int for integer kinds, float (repr round-trips) otherwise."""
    if isinstance(v, bool):
        return int(v)
    if isinstance(v, int) or type(v).__name__.startswith(("int", "uint")):
        return int(v)
    return float(v)


# the slave is the only class bound at the top level of this script (see _gmfmu_common._SlaveOnce)
class GearMesh(_common.GuardedSlave):
    author = "gearmesh_fmu"
    description = ("Tribo-dynamic helical/herringbone gear mesh: time-varying mesh stiffness, EHL "
                   "friction, stick-slip, backlash and transmission-error excitation")

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        reg, local = _fmu_parameters()
        self._registry_names = tuple(p.name for p in reg)
        for p in reg + local:
            self.add_parameter(p)
        self._out = {}
        self._register_ports()
        self._calc = {}
        init_deps = () if self.compliant else self._TORQUE_INPUTS
        for lib, name, unit, desc, kind in OUTPUTS:
            self.add_output(name, unit, desc, getter=self._getter(lib, kind), depends_on=(),
                            initial_depends_on=(() if lib in _SPEED_OUTPUTS else init_deps),
                            kind=kind)
        for name, unit, desc in CALCULATED:
            self.add_calculated(name, unit, desc, getter=self._calc_getter(name))
        # value reference -> library name of the Real outputs, for get_real's one-pass read
        lib_of = {name: lib for lib, name, _, _, kind in OUTPUTS if kind == "real"}
        self._real_out = {vr: lib_of[v.name] for vr, v in self.vars.items() if v.name in lib_of}
        lib_of = {name: lib for lib, name, _, _, kind in OUTPUTS if kind == "int"}
        self._int_out = {vr: lib_of[v.name] for vr, v in self.vars.items() if v.name in lib_of}
        self._row_at = {}  # library output name -> index into the step's row (see _build)
        self._sim = None
        self._resolved = None
        self._init_inputs = None
        self._steps = 0
        self._dirty = False  # outputs not yet evaluated for the current state (lazy, see do_step)
        self._row = None  # the last step's output row (a list), if the model gave one
        self._want_row = False  # ask the next step for its output row
        self._fast = {}  # output name -> index into the simulator's state vector y
        self._plans = {}  # value references read together -> where from (get_real; per _fast, _row_at)
        self._detail_open = False

    # ---------------- ports (GearMeshCompliant overrides these four) ----------------
    compliant = False
    _TORQUE_INPUTS = ("tau_drive", "tau_load")

    def _register_ports(self):
        self.add_input("tau_drive", "N.m", "Drive torque (forward positive) on the input inertia (motor "
                       "rotor) if J_input > 0, else on the pinion")
        self.add_input("tau_load", "N.m", "Load torque on the gear shaft (positive opposing rotation)")

    def _inputs(self):
        return (self.tau_drive, self.tau_load)

    def _input_names(self):
        return self._TORQUE_INPUTS

    def _new_simulator(self, params):
        from gearmesh_fmu.simulation import Simulator
        sim = Simulator(params)
        sim.use_input_torques()  # torques are FMU inputs, not the library's laws
        return sim

    def _advance(self, t_stop, end_row):
        """Advance the model; with ``end_row`` returns the output row at t_stop (Simulator.advance)
        or None."""
        return self._sim.advance(t_stop, float(self.tau_drive), float(self.tau_load), end_row=end_row)

    def _step_outputs(self):
        """The outputs after a step: the step's row at the communication point if it was asked for,
        else the same row made from the state (Simulator.outputs: the row a library run writes at
        that time, either way)."""
        self._want_row = True  # read after this step: ask the next step for its row
        row = self._row
        return self._sim.outputs() if row is None else self._sim.row_outputs(row)

    # ---------------- getters (never raise into the wrapper) ----------------
    # functions of the slave, not closures over it (add_output holds the slave weakly)
    @staticmethod
    def _getter(lib, kind):
        def get(self):
            try:
                if self._dirty:  # after a step: speeds straight from the state, the rest on demand
                    fast = self._fast.get(lib)
                    if fast is not None:
                        return float(self._sim.y[fast])
                    self._out = self._step_outputs()
                    self._dirty = False
                else:
                    self._refresh_initial()
                v = self._out.get(lib, 0)
                return int(v) if kind == "int" else float(v)
            except Exception as e:  # noqa: BLE001
                self.log_error(f"reading {lib!r} failed: {type(e).__name__}: {e}")
                return 0 if kind == "int" else math.nan
        return get

    def _read(self, libs, kind, nan):
        """Outputs (library names) in one pass, with the getters' logic for the whole list: after
        a step the speeds straight from the state, the rest from the step's row (no dict built),
        else from the outputs evaluated at most once per step."""
        try:
            if self._dirty:
                fast = self._fast
                if all(lib in fast for lib in libs):
                    y = self._sim.y
                    return [kind(y[fast[lib]]) for lib in libs]
                row, at = self._row, self._row_at
                if row is not None and all(lib in at for lib in libs):
                    self._want_row = True  # (see _step_outputs)
                    return [kind(row[at[lib]]) for lib in libs]
                self._out = self._step_outputs()
                self._dirty = False
            else:
                self._refresh_initial()
            out = self._out
            return [kind(out.get(lib, 0)) for lib in libs]
        except Exception as e:  # noqa: BLE001
            self.log_error(f"reading {', '.join(libs)!r} failed: {type(e).__name__}: {e}")
            return [nan] * len(libs)

    def get_real(self, vrs):
        """Real outputs in one pass: after a step the speeds straight from the state, the rest
        from the step's row, else _read; any other variable in the list: pythonfmu's per-variable
        getters.  What a list of value references reads from is worked out once per list
        (``_plans``: the recorder asks for the same lists at every step)."""
        key = tuple(vrs)
        plan = self._plans.get(key)
        if plan is None:
            try:
                libs = [self._real_out[vr] for vr in vrs]
            except KeyError:
                return super().get_real(vrs)
            fast, at = self._fast, self._row_at
            plan = self._plans[key] = (
                libs, [fast[lib] for lib in libs] if all(lib in fast for lib in libs) else None,
                [at[lib] for lib in libs] if all(lib in at for lib in libs) else None)
        libs, in_y, in_row = plan
        if self._dirty:
            if in_y is not None:  # the drivetrain's exchange: the speeds
                y = self._sim.y
                return [float(y[i]) for i in in_y]
            row = self._row
            if in_row is not None and row is not None:  # (as _read does)
                self._want_row = True
                return [row[i] for i in in_row]
        return self._read(libs, float, math.nan)

    def get_integer(self, vrs):
        """Integer outputs in one pass (_read); any other variable: pythonfmu's getters."""
        try:
            libs = [self._int_out[vr] for vr in vrs]
        except KeyError:
            return super().get_integer(vrs)
        return self._read(libs, int, 0)

    @staticmethod
    def _calc_getter(name):
        def get(self):
            try:
                self._refresh_initial()
                return float(self._calc.get(name, math.nan))
            except Exception as e:  # noqa: BLE001
                self.log_error(f"reading {name!r} failed: {type(e).__name__}: {e}")
                return math.nan
        return get

    # ---------------- model set-up ----------------
    def _resolve(self):
        from gearmesh_fmu.parameters import ParameterError, resolve
        fmu = self.coerced_parameters()  # every FMU value checked against the registry
        overrides = {n: fmu[n] for n in self._explicit if n in self._registry_names}
        try:
            return resolve(case=fmu["case"] or None, config_file=fmu["config_file"] or None,
                           overrides=overrides), fmu
        except ParameterError as e:
            raise _common.FmuConfigError(str(e)) from None

    def _build(self, params):
        from gearmesh_fmu.parameters import ParameterError
        try:
            sim = self._new_simulator(params)
            # outputs that are plain state components (read without evaluating the model)
            self._fast = {"w_pinion": sim.model.iy_w_pinion, "w_gear": sim.model.iy_w_gear}
            self._row_at = {name: i for i, name in enumerate(sim.model.out_names)}
            if sim._drive_dof is not None:  # a single drive DOF: its speed is a state component
                self._fast["w_input"] = sim.model.iy_v(sim._drive_dof)
                # and its angle and speed are the row's columns of that DOF (model.out_names:
                # q_<dof>, v_<dof>), so that every output can be read from the row
                dof = sim.model.dof_names[sim._drive_dof]
                self._row_at["phi_input"] = self._row_at[f"q_{dof}"]
                self._row_at["w_input"] = self._row_at[f"v_{dof}"]
            self._plans = {}
            return sim
        except ParameterError as e:
            raise _common.FmuConfigError(str(e)) from None
        except Exception as e:  # noqa: BLE001
            raise _common.FmuConfigError(f"cannot build the gear-mesh model: {type(e).__name__}: {e}") from None

    def _initialize(self):
        bad = self.check_finite_inputs(("tau_drive", "tau_load"))
        if bad:
            raise _common.FmuConfigError(f"initialisation: {bad}")
        td, tl = float(self.tau_drive), float(self.tau_load)
        from gearmesh_fmu.parameters import ParameterError
        from gearmesh_fmu.simulation import SimulationError
        try:  # e.g. initial torques whose static deflection or contact pressure is beyond any gear
            self._sim.initialize(td, tl, self._t_start)
        except (ParameterError, SimulationError) as e:
            raise _common.FmuConfigError(f"initialisation: {e}") from None
        self._after_initialize((td, tl))

    def _after_initialize(self, inputs):
        self._init_inputs = tuple(inputs)
        self._steps = 0
        self._out = dict(self._sim.outputs())
        self._dirty = False
        for name, i in list(self._fast.items()):  # the fast path must agree with outputs()
            if float(self._sim.y[i]) != float(self._out[name]):
                self._fast = {}
        row = self._sim._row[0]  # (the row outputs() just made)
        for name in ("phi_input", "w_input"):  # so must the row's columns of the drive DOF
            i = self._row_at.get(name)
            if i is not None and float(row[i]) != float(self._out[name]):
                del self._row_at[name]
        self._plans = {}
        self._calc = dict(self._sim.calculated())

    def _write_back(self, params):
        """Show the effective (case/config-resolved) values through the parameter variables."""
        for name in self._registry_names:
            p = self._params[name]
            v = params[name]
            if p.kind == "choice":
                v = p.choices.index(v)
            setattr(self, name, v)

    def _setup(self):
        import warnings
        from gearmesh_fmu.log import capture
        with warnings.catch_warnings(record=True) as caught, capture() as messages:
            warnings.simplefilter("always")
            try:
                fmu = self._setup_inner()
            finally:
                messages.extend(f"{w.category.__name__}: {w.message}" for w in caught)
                # library warnings (e.g. the ISO 6336 fit range) go to the FMU logger, each once
                # per instance
                logged = self.__dict__.setdefault("_logged_warnings", set())
                for m in messages:
                    if m not in logged:
                        logged.add(m)
                        self.log_warning(m)
        return fmu

    def _setup_inner(self):
        params, fmu = self._resolve()
        if self._sim is None or params != self._resolved:
            self._close_detail()
            self._sim = self._build(params)
            self._resolved = params
        self._initialize()
        self._write_back(params)
        return fmu

    def _refresh_initial(self):
        """Before the first step, keep the initial state consistent with the current inputs."""
        if self._steps:
            return
        if not self._initialized:
            if self._sim is None and not self._failed:  # initialisation mode: lazy set-up
                try:
                    self._setup()
                except _common.FmuConfigError as e:
                    self._failed = str(e)
                    self.log_error(str(e))
            return
        if self._init_inputs != tuple(float(v) for v in self._inputs()) and not self._failed:
            self._initialize()

    def _close_detail(self):
        if self._detail_open and self._sim is not None:
            self._detail_open = False
            self._sim.close_detail()

    # ---------------- FMI callbacks ----------------
    @guarded(signal_config_errors=True)
    def exit_initialization_mode(self):
        _common.check_bundled_package(self)
        self._failed = None
        fmu = self._setup()
        if fmu["detail_file"]:
            try:
                self._sim.open_detail(fmu["detail_file"], fmu["detail_dt"],
                                      contacts=bool(fmu["detail_contacts"]))
            except OSError as e:
                raise _common.FmuConfigError(f"parameter 'detail_file' = {fmu['detail_file']!r} is invalid: "
                                     f"{e}") from None
            self._detail_open = True
        self._initialized = True

    @guarded(default=False)
    def do_step(self, current_time, step_size):
        if self._failed:
            self.log_error(f"cannot step: {self._failed}")
            return False
        bad = self.check_finite_inputs(self._input_names())
        if bad:
            self.log_error(bad)
            return False
        sim = self._sim
        t = float(current_time)
        if abs(t - sim.t) > 1e-9 * max(1.0, abs(t)):
            self.log_error(f"doStep at t = {t:.12g} s but the model is at t = {sim.t:.12g} s "
                           "(use setFMUstate to roll back)")
            return False
        if not self._steps:
            self._refresh_initial()
        try:
            # the row at the step's end costs nothing measurable inside the step, ~25 us afterwards
            # (Simulator.outputs): asked for when outputs were read after the last step (the
            # speeds alone are read from y)
            row = self._advance(t + float(step_size), self._want_row)
            self._want_row = False
            self._row = None if row is None else row.tolist()
        except Exception as e:  # noqa: BLE001 - e.g. NaN in the state
            self.log_error(f"doStep from t = {t:.12g} s, h = {step_size:.6g} s failed: "
                           f"{type(e).__name__}: {e}")
            return False
        # outputs are built lazily: at most once per step (from the step's row), and only if a
        # variable other than the speeds (read straight from the state vector) is read
        self._dirty = True
        self._t = sim.t
        self._steps += 1
        return True

    def on_terminate(self):
        self._close_detail()

    # ---------------- FMU state ----------------
    def _detail_position(self):
        """(byte offset, next output time) of the open detail CSV, or None."""
        d = getattr(self._sim, "_detail", None) if self._detail_open else None
        if not (isinstance(d, tuple) and len(d) == 3):
            return None
        fh, _, t_next = d
        fh.flush()
        return [int(fh.tell()), float(t_next)]

    def _rewind_detail(self, pos):
        """Truncate the detail CSV back to what it held when the FMU state was taken."""
        d = getattr(self._sim, "_detail", None) if self._detail_open else None
        if pos is None or not (isinstance(d, tuple) and len(d) == 3):
            return
        fh, dt, _ = d
        fh.flush()
        off, t_next = int(pos[0]), float(pos[1])
        fh.seek(0, 2)
        if off > fh.tell():
            self.log_warning(f"setFMUstate: the detail file holds {fh.tell()} bytes, fewer than the "
                             f"{off} of the restored state (a state of another run?); not rewound")
            return
        fh.seek(off)
        fh.truncate()
        self._sim._detail = (fh, dt, t_next)

    def extra_state(self):
        if self._dirty and self._sim is not None:  # the restored state shows the step's outputs
            self._out = self._step_outputs()
            self._dirty = False
        sim_state = None
        if self._sim is not None:
            import numpy as np
            arr = np.ascontiguousarray(self._sim.get_state(), dtype=np.float64)
            sim_state = base64.b64encode(arr.tobytes()).decode("ascii")
        return {"params": self._resolved, "sim": sim_state,
                # outputs not evaluated yet are recomputed from the restored state on demand
                "out": None if self._dirty else {k: _jsonable(v) for k, v in self._out.items()},
                "calc": {k: float(v) for k, v in self._calc.items()},
                "init_inputs": self._init_inputs, "steps": self._steps,
                "detail": self._detail_position()}

    def set_extra_state(self, s):
        params = s["params"]
        if params is not None:
            if self._sim is None or params != self._resolved:
                self._close_detail()
                self._sim = self._build(params)
                self._resolved = params
            if s["sim"] is not None:
                import numpy as np
                arr = np.frombuffer(base64.b64decode(s["sim"]), dtype=np.float64).copy()
                self._sim.set_state(arr)
        self._dirty = s["out"] is None
        self._out = {} if self._dirty else dict(s["out"])
        self._row = None
        self._calc = dict(s["calc"])
        self._init_inputs = None if s["init_inputs"] is None else tuple(s["init_inputs"])
        self._steps = int(s["steps"])
        self._rewind_detail(s.get("detail"))
