"""GearMeshCompliant FMU: the GearMesh adapter over ``gearmesh_fmu.compliant.CompliantSimulator``.

Compliant element in the Modelica Standard Library's FMU convention: inputs the angle and speed of
its two outer flanges (``phi_in``, ``w_in`` on the pinion side, ``phi_out``, ``w_out`` on the gear
side), outputs the flange torques ``tau_in`` (on the body driving the input flange) and
``tau_out`` (on the body at the output flange), both in the forward sense of that body.  Internal
torsional shafts (``k_shaft_in``, ``c_shaft_in``, ``k_shaft_out``, ``c_shaft_out``) join the flanges
to the pinion and gear bodies; the mesh is the library model of GearMesh, with the same
parameters, outputs (plus ``E_shafts``, ``W_shaft_damping``) and FMU-state handling.  The flange
torques depend directly on the flange inputs (the shafts' spring and damper at the communication
point); every other output depends on no input.
"""
import importlib

try:  # unique per FMU inside the FMU (pythonfmu shares sys.modules between FMUs)
    _common = importlib.import_module("_gmfmu_common_compliant")
except ImportError:  # running from the source tree
    _common = importlib.import_module("_gmfmu_common")
try:
    _mesh = importlib.import_module("_gmfmu_mesh_compliant")
except ImportError:
    _mesh = importlib.import_module("gearmesh_mesh_fmu")


FLANGE_INPUTS = ("phi_in", "w_in", "phi_out", "w_out")
SHAFT_PARAMETERS = ("k_shaft_in", "c_shaft_in", "k_shaft_out", "c_shaft_out")


# the slave is the only class bound at the top level of this script (see _gmfmu_common._SlaveOnce)
class GearMeshCompliant(_mesh.GearMesh):
    author = "gearmesh_fmu"
    description = ("Tribo-dynamic helical/herringbone gear mesh with torsional shafts to two outer "
                   "flanges (inputs flange angle and speed, outputs flange torques)")
    compliant = True

    def _register_ports(self):
        from gearmesh_fmu.parameters import PARAMETERS
        for name in SHAFT_PARAMETERS:
            self.add_parameter(PARAMETERS[name])
            self._registry_names = self._registry_names + (name,)
        self.add_input("phi_in", "rad", "Angle of the input flange (pinion side)")
        self.add_input("w_in", "rad/s", "Speed of the input flange (pinion side)")
        self.add_input("phi_out", "rad", "Angle of the output flange (gear side)")
        self.add_input("w_out", "rad/s", "Speed of the output flange (gear side)")
        self.add_output("tau_in", "N.m", "Torque on the body driving the input flange (forward "
                        "positive; negative while power flows in)", getter=self._getter("tau_in", "real"),
                        depends_on=("phi_in", "w_in"))
        self.add_output("tau_out", "N.m", "Torque on the body at the output flange (forward positive)",
                        getter=self._getter("tau_out", "real"), depends_on=("phi_out", "w_out"))
        for lib, unit, desc in (("E_shafts", "J", "Elastic energy of the two flange shafts (in E_elastic)"),
                                ("W_shaft_damping", "J", "Cumulative damping loss of the flange shafts "
                                 "(in W_damping)")):
            self.add_output(lib, unit, desc, getter=self._getter(lib, "real"))

    def _inputs(self):
        return tuple(float(getattr(self, n)) for n in FLANGE_INPUTS)

    def _input_names(self):
        return FLANGE_INPUTS

    def _new_simulator(self, params):
        from gearmesh_fmu.compliant import CompliantSimulator
        return CompliantSimulator(params)

    def _initialize(self):
        bad = self.check_finite_inputs(FLANGE_INPUTS)
        if bad:
            raise _common.FmuConfigError(f"initialisation: {bad}")
        self._sim.initialize_flanges(*self._inputs(), self._t_start)
        self._after_initialize(self._inputs())

    def _advance(self, t_stop, end_row):
        self._sim.advance_flanges(t_stop, *self._inputs())  # (outputs made from the state when read)
