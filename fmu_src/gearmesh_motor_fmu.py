"""Motor FMU: speed-PI drive (set-point ramp, torque limit, constant power) or open-loop torque ramp.

Input ``w`` [rad/s] (the shaft speed it drives), output ``tau`` [N.m].  The law is
``gearmesh_fmu.drives`` (the library's own), evaluated in plain Python (see ``_laws``).  The output
at a communication point t is computed from the input at t (direct feedthrough); the PI integrator
integrates the speed error over each doStep with w held constant.
"""
import importlib
import math

try:  # unique per FMU inside the FMU (pythonfmu shares sys.modules between FMUs)
    _common = importlib.import_module("_gmfmu_common_motor")
except ImportError:  # running from the source tree
    _common = importlib.import_module("_gmfmu_common")

guarded = _common.guarded

MODE_CODES = ("speed_pi", "torque_ramp")
MOTOR_PARAMETERS = ("w_start", "w_end", "t_ramp_start", "t_ramp_end", "kp", "ki", "tau_max",
                    "w_base", "T_drive_start", "T_drive")


def _laws():
    from gearmesh_fmu import drives
    return _common.pure(drives.pi_drive), _common.pure(drives.ramp)


# the slave is the only class bound at the top level of this script (see _gmfmu_common._SlaveOnce)
class Motor(_common.GuardedSlave):
    author = "gearmesh_fmu"
    description = ("Drive motor: speed-PI control following a set-point ramp (torque limit, "
                   "constant power above w_base) or an open-loop torque ramp")

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        from gearmesh_fmu.parameters import PARAMETERS, Parameter
        mode = Parameter("mode", "choice", "speed_pi", choices=MODE_CODES,
                         description="Drive law", group="drive")
        self.add_parameter(mode)
        for name in MOTOR_PARAMETERS:
            self.add_parameter(PARAMETERS[name])
        self.add_input("w", "rad/s", "Shaft speed driven by the motor (pinion speed)")
        self.add_output("tau", "N.m", "Drive torque on the shaft, computed from w at the same time",
                        getter=lambda s: s._tau(), depends_on=("w",))
        self.add_output("w_set", "rad/s", "Speed set-point of the ramp at the current time",
                        getter=lambda s: s._w_set())
        self.add_output("integ", "rad", "PI integrator state (integral of the speed error)",
                        getter=lambda s: s._integ)
        self._integ = 0.0
        self._p = None
        self._pi = self._ramp = None

    # ------------------------------------------------------------------
    def _tau(self):
        p = self._p
        if p is None:
            return 0.0
        if p["mode"] == "torque_ramp":
            return self._ramp(self._t, p["t_ramp_start"], p["t_ramp_end"], p["T_drive_start"],
                              p["T_drive"])
        return self._pi(self._t, self.w, self._integ, p["w_start"], p["w_end"], p["t_ramp_start"],
                        p["t_ramp_end"], p["kp"], p["ki"], p["tau_max"], p["w_base"])[0]

    def _w_set(self):
        p = self._p
        if p is None:
            return float(self.w_start)
        return self._ramp(self._t, p["t_ramp_start"], p["t_ramp_end"], p["w_start"], p["w_end"])

    @guarded(signal_config_errors=True)
    def exit_initialization_mode(self):
        _common.check_bundled_package(self)
        p = self.coerced_parameters()
        if p["t_ramp_end"] < p["t_ramp_start"]:
            raise _common.FmuConfigError(
                f"parameter 't_ramp_end' = {p['t_ramp_end']!r} is invalid: expected a number "
                f">= t_ramp_start = {p['t_ramp_start']!r} s")
        self._pi, self._ramp = _laws()
        self._p = p
        self._integ = 0.0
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
        p = self._p
        t0, t1 = float(current_time), float(current_time) + float(step_size)
        if p["mode"] == "speed_pi":
            # integrate d(integ)/dt = e(t) (conditional anti-windup) with w held constant; the
            # set-point ramp is piecewise linear, so split at its corners and use the midpoint rule
            # (exact on each linear piece while the anti-windup switch does not change inside it)
            cuts = [t0] + [c for c in (p["t_ramp_start"], p["t_ramp_end"]) if t0 < c < t1] + [t1]
            integ = self._integ
            w = float(self.w)
            for a, b in zip(cuts[:-1], cuts[1:]):
                tm = 0.5 * (a + b)
                _, dint = self._pi(tm, w, integ, p["w_start"], p["w_end"], p["t_ramp_start"],
                                   p["t_ramp_end"], p["kp"], p["ki"], p["tau_max"], p["w_base"])
                integ += dint * (b - a)
            if not math.isfinite(integ):
                self.log_error(f"PI integrator became {integ!r} at t = {t1:.9g} s")
                return False
            self._integ = integ
        self._t = t1
        return True

    # ------------------------------------------------------------------
    def extra_state(self):
        return {"integ": self._integ, "p": self._p}

    def set_extra_state(self, s):
        self._integ = float(s["integ"])
        self._p = s["p"]
        if self._p is not None and self._pi is None:
            self._pi, self._ramp = _laws()
