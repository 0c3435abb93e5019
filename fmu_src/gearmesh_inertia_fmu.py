"""Inertia FMU: a rigid body J driven by torques, ``gearmesh_fmu.drives.inertia_step``.

Inputs ``tau_a``, ``tau_b`` (acting on the body in its forward sense: e.g. a Motor's torque and a
GearMeshCompliant's ``tau_in``/``tau_out``) and ``tau_load`` (opposing forward rotation, e.g. a Load's
torque); outputs ``phi``, ``w`` (functions of the state: no direct feedthrough) and the acceleration
``a`` = (tau_a + tau_b - tau_load) / J at the communication point (direct feedthrough).  Over a step
the torques are held and the motion is exact for that constant torque.
"""
import importlib
import math

try:  # unique per FMU inside the FMU (pythonfmu shares sys.modules between FMUs)
    _common = importlib.import_module("_gmfmu_common_inertia")
except ImportError:  # running from the source tree
    _common = importlib.import_module("_gmfmu_common")

guarded = _common.guarded

INERTIA_PARAMETERS = ("J", "phi_start", "w_body_start")
TORQUES = ("tau_a", "tau_b", "tau_load")


# the slave is the only class bound at the top level of this script (see _gmfmu_common._SlaveOnce)
class Inertia(_common.GuardedSlave):
    author = "gearmesh_fmu"
    description = "Rigid rotating body J: input torques, outputs angle, speed and acceleration"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        from gearmesh_fmu.parameters import PARAMETERS
        for name in INERTIA_PARAMETERS:
            self.add_parameter(PARAMETERS[name])
        self.add_input("tau_a", "N.m", "Torque on the body, forward positive")
        self.add_input("tau_b", "N.m", "Second torque on the body, forward positive")
        self.add_input("tau_load", "N.m", "Load torque on the body, positive opposing forward rotation")
        self.add_output("phi", "rad", "Angle of the body", getter=lambda s: s._phi,
                        initial_depends_on=())
        self.add_output("w", "rad/s", "Speed of the body", getter=lambda s: s._w, initial_depends_on=())
        self.add_output("a", "rad/s2", "Acceleration (tau_a + tau_b - tau_load) / J at the current time",
                        getter=lambda s: s._acc(), depends_on=TORQUES)
        self._phi = 0.0
        self._w = 0.0
        self._J = None
        self._step = None

    def _torque(self):
        return float(self.tau_a) + float(self.tau_b) - float(self.tau_load)

    def _acc(self):
        if self._J is None:
            return 0.0
        return self._torque() / self._J

    def _reset_motion(self):
        self._phi = float(self.phi_start)
        self._w = float(self.w_body_start)

    @guarded()
    def enter_initialization_mode(self):
        self._reset_motion()

    @guarded(signal_config_errors=True)
    def exit_initialization_mode(self):
        _common.check_bundled_package(self)
        from gearmesh_fmu import drives
        p = self.coerced_parameters()
        self._J = p["J"]
        self._step = _common.pure(drives.inertia_step)
        self._reset_motion()
        self._initialized = True
        self._failed = None

    @guarded(default=False)
    def do_step(self, current_time, step_size):
        if self._failed:
            self.log_error(f"cannot step: {self._failed}")
            return False
        bad = self.check_finite_inputs(TORQUES)
        if bad:
            self.log_error(bad)
            return False
        phi, w, _ = self._step(self._phi, self._w, self._torque(), self._J, float(step_size))
        if not (math.isfinite(phi) and math.isfinite(w)):
            self.log_error(f"the motion became non-finite at t = {current_time + step_size:.9g} s")
            return False
        self._phi, self._w = phi, w
        self._t = float(current_time) + float(step_size)
        return True

    def extra_state(self):
        return {"phi": self._phi, "w": self._w, "J": self._J}

    def set_extra_state(self, s):
        from gearmesh_fmu import drives
        self._phi, self._w, self._J = float(s["phi"]), float(s["w"]), s["J"]
        if self._J is not None and self._step is None:
            self._step = _common.pure(drives.inertia_step)
