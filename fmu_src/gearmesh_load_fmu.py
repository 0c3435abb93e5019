"""Load FMU: tau = load_torque(t, w, load_tau0, load_c1, load_c2, load_ramp_time) (gearmesh_fmu.drives).

Input ``w`` [rad/s] (the load shaft speed), output ``tau`` [N.m], positive opposing forward rotation:
tau0 + c1 w + c2 w|w| (propeller / fan / pump laws), ramped in linearly over ``load_ramp_time``.
Direct feedthrough: tau at time t is computed from w at t.  No internal state.
"""
import importlib

try:  # unique per FMU inside the FMU (pythonfmu shares sys.modules between FMUs)
    _common = importlib.import_module("_gmfmu_common_load")
except ImportError:  # running from the source tree
    _common = importlib.import_module("_gmfmu_common")

guarded = _common.guarded

LOAD_PARAMETERS = ("load_tau0", "load_c1", "load_c2", "load_ramp_time")


# the slave is the only class bound at the top level of this script (see _gmfmu_common._SlaveOnce)
class Load(_common.GuardedSlave):
    author = "gearmesh_fmu"
    description = "Speed-dependent load torque tau0 + c1 w + c2 w|w| with a start ramp"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        from gearmesh_fmu.parameters import PARAMETERS
        for name in LOAD_PARAMETERS:
            self.add_parameter(PARAMETERS[name])
        self.add_input("w", "rad/s", "Speed of the load shaft (gear speed)")
        self.add_output("tau", "N.m", "Load torque opposing forward rotation, from w at the same time",
                        getter=lambda s: s._tau(), depends_on=("w",))
        self.add_output("P", "W", "Power absorbed by the load, tau w", getter=lambda s: s._tau() * s.w,
                        depends_on=("w",))
        self._p = None
        self._law = None

    def _tau(self):
        p = self._p
        if p is None:
            return 0.0
        return self._law(self._t, self.w, p["load_tau0"], p["load_c1"], p["load_c2"],
                         p["load_ramp_time"])

    @guarded(signal_config_errors=True)
    def exit_initialization_mode(self):
        _common.check_bundled_package(self)
        from gearmesh_fmu import drives
        p = self.coerced_parameters()
        self._law = _common.pure(drives.load_torque)
        self._p = p
        self._initialized = True
        self._failed = None

    @guarded(default=False)
    def do_step(self, current_time, step_size):
        if self._failed:
            self.log_error(f"cannot step: {self._failed}")
            return False
        bad = self.check_finite_inputs(("w",))
        if bad:
            self.log_error(bad)
            return False
        self._t = float(current_time) + float(step_size)
        return True

    def extra_state(self):
        return {"p": self._p}

    def set_extra_state(self, s):
        from gearmesh_fmu import drives
        self._p = s["p"]
        if self._p is not None and self._law is None:
            self._law = _common.pure(drives.load_torque)
