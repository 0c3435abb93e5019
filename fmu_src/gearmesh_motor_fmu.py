"""Motor FMU: digital speed controller (sampled, filtered speed PI; torque limit, constant power), the
continuous speed PI, or an open-loop torque ramp.

Input ``w`` [rad/s] (the speed the controller measures: the motor rotor, GearMesh's ``w_input``),
output ``tau`` [N.m] (the electromagnetic torque on the rotor).  The laws are
``gearmesh_fmu.drives`` (the library's own), evaluated in plain Python (see ``_laws``).

speed_pi with ``drive_sample_time`` Ts > 0 (the default): ``drives.pi_sample`` at the instants
t_start + k Ts, the torque held in between -- the same equations and instants as the library's
kernel, so that a master whose communication points include the sample instants reproduces the
library's run of the same physics.  At a sample instant the output is computed from the input
``w`` at that time (direct feedthrough); the sample the controller keeps (filter, integral, held
torque) is the one whose torque was last read at that instant -- the value the master passed on
-- or, if ``tau`` was not read there, the one from the input at the next doStep.  Sample instants
strictly inside a doStep use the input held over the step.

speed_pi with Ts = 0: the continuous PI ``drives.pi_drive``; its output at a communication point t
is computed from the input at t, the integrator integrates the speed error over each doStep with
w held constant.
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
                    "w_base", "drive_sample_time", "speed_filter_time", "T_drive_start", "T_drive")
#: a sample instant within this fraction of Ts of a communication point is taken there
_T_TOL = 1e-9


def _laws():
    from gearmesh_fmu import drives
    return _common.pure(drives.pi_drive), _common.pure(drives.ramp), _common.pure(drives.pi_sample)


# the slave is the only class bound at the top level of this script (see _gmfmu_common._SlaveOnce)
class Motor(_common.GuardedSlave):
    author = "gearmesh_fmu"
    description = ("Drive motor: digital speed controller (sampled speed, first-order filter, PI "
                   "with anti-windup, torque limit and constant power above w_base, torque held "
                   "between samples) following a set-point ramp, or an open-loop torque ramp")

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        from gearmesh_fmu.parameters import PARAMETERS, Parameter
        mode = Parameter("mode", "choice", "speed_pi", choices=MODE_CODES,
                         description="Drive law", group="drive")
        self.add_parameter(mode)
        for name in MOTOR_PARAMETERS:
            self.add_parameter(PARAMETERS[name])
        self.add_input("w", "rad/s", "Speed the controller measures (the motor rotor: GearMesh.w_input)")
        self.add_output("tau", "N.m", "Drive torque on the rotor; at a sample instant computed from w "
                        "at the same time, held until the next sample", getter=lambda s: s._tau(),
                        depends_on=("w",))
        self.add_output("w_set", "rad/s", "Speed set-point of the ramp at the current time",
                        getter=lambda s: s._w_set())
        self.add_output("integ", "rad", "PI integrator state (integral of the speed error), after "
                        "the sample at the current time", getter=lambda s: s._state()[2],
                        depends_on=("w",))
        self.add_output("w_filtered", "rad/s", "Filtered measured speed of the sampled controller, "
                        "after the sample at the current time", getter=lambda s: s._state()[1],
                        depends_on=("w",))
        self._integ = 0.0
        self._wf = 0.0
        self._held = 0.0  # torque of the last committed sample
        self._k = 0  # index of the next sample (instant t_start + k Ts)
        self._preview = None  # (w, tau, w_f, integ) of the due sample, as last read
        self._warned = False  # the warning about samples inside a step (once)
        self._p = None
        self._is_sampled = False  # speed_pi with drive_sample_time > 0 (see _configure)
        self._ts = 0.0
        self._args = ()  # pi_sample's parameters after its state arguments
        self._pi = self._ramp = self._sample = None

    def _configure(self, p):
        """The parameters (coerced) and what the hot paths take from them, once."""
        self._p = p
        self._is_sampled = p is not None and p["mode"] == "speed_pi" and p["drive_sample_time"] > 0.0
        if p is not None:
            self._ts = p["drive_sample_time"]
            self._args = (p["drive_sample_time"], p["speed_filter_time"], p["w_start"], p["w_end"],
                          p["t_ramp_start"], p["t_ramp_end"], p["kp"], p["ki"], p["tau_max"], p["w_base"])

    # ------------------------------------------------------------------ the sampled controller
    def _t_sample(self, k):
        return self._t_start + k * self._ts

    def _due_now(self):
        """Is the sample k due at the current time (not yet committed)?"""
        ts = self._ts
        return abs(self._t_start + self._k * ts - self._t) <= _T_TOL * ts

    def _compute(self, t, w):
        return self._sample(t, w, self._wf, self._integ, self._k == 0, *self._args)

    def _state(self):
        """(tau, w_f, integ) after the sample at the current time (previewed from the input w if
        the sample is due and not yet committed)."""
        if not self._is_sampled:
            return self._tau(), self._wf, self._integ
        if self._due_now():
            w = float(self.w)
            pv = self._preview
            if pv is None or pv[0] != w:
                tau, wf, integ = self._compute(self._t, w)
                self._preview = pv = (w, tau, wf, integ)
            return pv[1:]
        return self._held, self._wf, self._integ

    def _commit(self, tau, wf, integ):
        self._held, self._wf, self._integ = tau, wf, integ
        self._k += 1
        self._preview = None

    # ------------------------------------------------------------------
    def _tau(self):
        if self._is_sampled:
            return self._state()[0]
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
        self._pi, self._ramp, self._sample = _laws()
        self._configure(p)
        self._integ = 0.0
        self._wf = 0.0
        self._held = 0.0
        self._k = 0
        self._preview = None
        self._warned = False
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
        if self._is_sampled:
            ts = self._ts
            if self._due_now():  # the sample at t0: as last read by the master, else from w now
                if self._preview is None:
                    self._state()
                self._commit(*self._preview[1:])
            w = float(self.w)
            # samples strictly inside the step see the input held over it
            if self._t_sample(self._k) < t1 - _T_TOL * ts and not self._warned:
                self._warned = True
                self.log_warning(
                    f"communication step {t1 - t0:.6g} s at t = {t0:.9g} s contains a sample instant "
                    f"of the speed controller (drive_sample_time = {ts:.6g} s) inside it: that sample "
                    f"sees the speed of the step start, a delay the drive does not have; use a step "
                    f"that divides drive_sample_time")
            while self._t_sample(self._k) < t1 - _T_TOL * ts:
                tk = self._t_sample(self._k)
                if tk < t0 - _T_TOL * ts:
                    self.log_error(f"sample {self._k} at t = {tk:.9g} s lies before the step "
                                   f"from t = {t0:.9g} s (use setFMUstate to roll back)")
                    return False
                self._commit(*self._compute(tk, w))
            if not math.isfinite(self._integ):
                self.log_error(f"PI integrator became {self._integ!r} at t = {t1:.9g} s")
                return False
        elif p["mode"] == "speed_pi":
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
        self._preview = None
        return True

    # ------------------------------------------------------------------
    def extra_state(self):
        return {"integ": self._integ, "wf": self._wf, "held": self._held, "k": self._k,
                "preview": self._preview, "p": self._p}

    def set_extra_state(self, s):
        self._integ = float(s["integ"])
        self._wf = float(s["wf"])
        self._held = float(s["held"])
        self._k = int(s["k"])
        self._preview = None if s["preview"] is None else tuple(float(x) for x in s["preview"])
        self._configure(s["p"])
        if self._p is not None and self._pi is None:
            self._pi, self._ramp, self._sample = _laws()
