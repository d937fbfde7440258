"""The four control-side FMUs in fmpy: validation, interface, equality with the in-process laws,
timing semantics and clear errors for bad parameters and inputs."""

import math

import pytest
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu

from quadcosim.controllers.backstepping import Backstepping, BacksteppingParameters
from quadcosim.controllers.idapbc import IdaPbc, IdaPbcParameters
from quadcosim.controllers.pulses import PulseParameters, Pulses
from quadcosim.controllers.reference import Reference, ReferenceParameters
from quadcosim.controllers.signals import REFERENCE_SIGNALS
from quadcosim.plant.parameters import PlantParameters
from quadcosim.plant.signals import DISPLAY_UNIT_OF, ROTOR_COMMANDS, STATE, UNIT_OF
from quadcosim.plant.vehicle import Quadrotor
from tests.controllers.conftest import CONTROL_FMUS
from tests.fmi_slave import Slave

H = 1e-3
IDA_DIAGNOSTICS = ("H_d", *(f"u_me_{i}" for i in range(1, 5)),
                   *(f"u_aa_{i}" for i in range(1, 5)))
BACKSTEPPING_DIAGNOSTICS = ("U1", "phi_d", "theta_d")
CONTROLLERS = {
    "IdaPbcController": (IdaPbc, IdaPbcParameters, IDA_DIAGNOSTICS,
                         lambda law: (law.H_d, *law.u_me, *law.u_aa)),
    "BacksteppingController": (Backstepping, BacksteppingParameters, BACKSTEPPING_DIAGNOSTICS,
                               lambda law: (law.U1, law.phi_d, law.theta_d)),
}


def same(a, b) -> bool:
    return all(abs(x - y) <= 1e-12 * max(1.0, abs(y)) for x, y in zip(a, b, strict=True))


@pytest.mark.parametrize("name", CONTROL_FMUS)
def test_fmpy_validate_finds_no_problems(fmu_paths, name):
    assert validate_fmu(str(fmu_paths[name])) == []


@pytest.mark.parametrize("name", CONTROLLERS)
def test_controller_interface_is_the_plant_state_plus_reference(fmu_paths, name):
    slave = Slave(fmu_paths[name])
    variables = {v.name: v for v in slave.md.modelVariables}
    inputs = [v.name for v in slave.md.modelVariables if v.causality == "input"]
    assert inputs == [*STATE, *REFERENCE_SIGNALS]
    for n in STATE:
        assert variables[n].unit == UNIT_OF[n]
        assert (variables[n].displayUnit or "") == DISPLAY_UNIT_OF.get(n, "")
    assert variables["psi_ref_ddot"].unit == "rad/s2" and variables["z_ref_dot"].unit == "m/s"
    for n in ROTOR_COMMANDS:
        assert variables[n].causality == "output" and variables[n].unit == "rad2/s2"
    for output in slave.md.outputs:  # direct feedthrough from every input, declared
        assert sorted(v.name for v in output.dependencies) == sorted(inputs)
    assert "zero-order hold" in slave.md.description
    slave.fmu.freeInstance()


@pytest.mark.parametrize(("name", "outputs"), [
    ("ReferenceTrajectory", REFERENCE_SIGNALS), ("ForcePulses", ("F_x", "F_y", "F_z")),
])
def test_sources_have_no_inputs_and_no_feedthrough(fmu_paths, name, outputs):
    slave = Slave(fmu_paths[name])
    assert [v.name for v in slave.md.modelVariables if v.causality == "input"] == []
    assert [o.variable.name for o in slave.md.outputs] == list(outputs)
    assert all(o.dependencies == [] for o in slave.md.outputs)
    slave.fmu.freeInstance()


def closed_loop_inputs(law, steps: int) -> list[list[float]]:
    """State + reference rows of an in-process closed loop, so the inputs are realistic."""
    vehicle, reference = Quadrotor(PlantParameters()), Reference(ReferenceParameters())
    rows = []
    for k in range(steps):
        r = reference.at(k * H)
        rows.append([*vehicle.state, *r])
        vehicle.step(law.command(vehicle.state, r), (0.0, 0.0, 0.0), H)
    return rows


@pytest.mark.parametrize(("name", "parameters"), [
    ("IdaPbcController", {}), ("IdaPbcController", {"damping": 1}),
    ("IdaPbcController", {"damping": 2, "kv_passive": 3e11, "alpha_d": 0.05}),
    ("BacksteppingController", {}), ("BacksteppingController", {"gain_order": 1}),
    ("BacksteppingController", {"max_tilt": 0.3, "c_9": 4.0}),
])
def test_controller_fmu_gives_the_in_process_commands(fmu_paths, name, parameters):
    law_class, parameter_class, diagnostics, read = CONTROLLERS[name]
    law = law_class(parameter_class(**parameters))
    rows = closed_loop_inputs(law_class(parameter_class(**parameters)), 300)
    slave = Slave(fmu_paths[name]).start(**parameters)
    inputs = [*STATE, *REFERENCE_SIGNALS]
    for k, row in enumerate(rows):
        slave.set(**dict(zip(inputs, row, strict=True)))
        expected = law.command(row[:12], row[12:])
        assert same(slave.get(*ROTOR_COMMANDS), expected)  # before doStep: no delay
        assert same(slave.get(*diagnostics), read(law))
        slave.fmu.doStep(k * H, H)
        assert same(slave.get(*ROTOR_COMMANDS), expected)  # doStep only advances time
    slave.close()


@pytest.mark.parametrize("name", CONTROLLERS)
def test_inputs_set_in_one_call_in_any_order_give_the_same_commands(fmu_paths, name):
    # A master sets all 24 inputs in one call (in order: one slice assignment inside the FMU);
    # another order or a different run of inputs must land every value all the same.
    law_class, parameter_class, *_ = CONTROLLERS[name]
    law = law_class(parameter_class())
    slave = Slave(fmu_paths[name]).start()
    vr = [slave.vr[n] for n in (*STATE, *REFERENCE_SIGNALS)]
    commands = [slave.vr[n] for n in ROTOR_COMMANDS]
    orders = (list(range(24)), list(range(23, -1, -1)), [*range(0, 24, 2), *range(1, 24, 2)])
    for row in closed_loop_inputs(law_class(parameter_class()), 30):
        expected = law.command(row[:12], row[12:])
        for order in orders:
            slave.fmu.setReal(vr, [0.0] * 24)
            slave.fmu.setReal([vr[i] for i in order], [row[i] for i in order])
            assert same(slave.fmu.getReal(commands), expected)
        slave.fmu.setReal(vr[12:], row[12:])  # a shorter run after the full one
        assert same(slave.fmu.getReal(commands), expected)
    slave.close()


def test_reference_fmu_gives_the_in_process_path_at_its_current_time(fmu_paths):
    for parameters in ({}, {"path": 2, "lemniscate_size": 1.5, "ramp_time": 3.0}):
        reference = Reference(ReferenceParameters(**parameters))
        slave = Slave(fmu_paths["ReferenceTrajectory"]).start(**parameters)
        assert same(slave.get(*REFERENCE_SIGNALS), reference.at(0.0))  # start time
        t = 0.0
        for _ in range(6000):
            slave.fmu.doStep(t, H)
            t = t + H
            assert same(slave.get(*REFERENCE_SIGNALS), reference.at(t))
        slave.close()


def test_pulse_fmu_switches_with_the_in_process_pulses(fmu_paths):
    pulses = Pulses(PulseParameters(t_x=0.5, t_z=0.52, width=0.05))
    slave = Slave(fmu_paths["ForcePulses"]).start(t_x=0.5, t_z=0.52, width=0.05)
    seen = set()
    for k in range(1000):
        slave.fmu.doStep(k * H, H)
        force = slave.get("F_x", "F_y", "F_z")
        assert force == list(pulses.force((k + 1) * H))
        seen.add(tuple(force))
    assert seen == {(0.0, 0.0, 0.0), (10.0, 0.0, 0.0), (10.0, 0.0, 10.0), (0.0, 0.0, 10.0)}
    slave.close()


@pytest.mark.parametrize(("name", "parameters", "named"), [
    ("IdaPbcController", {"kp_1": -10.0}, "kp_1 = -10.0"),
    ("IdaPbcController", {"kv_2": -6e11}, "kv_2 = -600000000000.0"),
    ("IdaPbcController", {"damping": 7}, "damping = 7"),
    ("BacksteppingController", {"c_3": -10.0}, "c_3 = -10.0"),
    ("BacksteppingController", {"max_tilt": 0.0}, "max_tilt = 0.0 rad must lie in (0, 90) deg"),
    ("BacksteppingController", {"max_tilt": math.radians(95)}, "max_tilt"),
    ("ReferenceTrajectory", {"path": 4},
     "path = 4 is not one of the valid values: 0 (paper helix)"),
    ("ForcePulses", {"width": 0.0}, "width = 0.0 must be a finite number > 0"),
    ("ForcePulses", {"width": -0.1}, "width = -0.1"),
])
def test_bad_parameters_fail_initialization_with_a_message_naming_them(fmu_paths, name,
                                                                     parameters, named):
    slave = Slave(fmu_paths[name], instance="bad")
    slave.fmu.setupExperiment(startTime=0.0)
    slave.fmu.enterInitializationMode()
    slave.set(**parameters)
    with pytest.raises(FMICallException, match="fmi2ExitInitializationMode"):
        slave.fmu.exitInitializationMode()
    assert f"bad: invalid parameters: {named}" in slave.text()
    slave.fmu.freeInstance()


@pytest.mark.parametrize("name", CONTROLLERS)
def test_a_command_is_never_given_for_a_non_finite_input(fmu_paths, name):
    # Gauss-Seidel reads the command before doStep: backstepping used to answer a NaN height
    # with a plausible 0.0.
    slave = Slave(fmu_paths[name], instance="nan").start()
    slave.set(z=math.nan)
    with pytest.raises(FMICallException, match="fmi2GetReal"):
        slave.get("Omega2_1")
    assert "input z = nan at t = 0 s is not finite" in slave.text()
    slave.fmu.freeInstance()


@pytest.mark.parametrize("name", CONTROLLERS)
def test_a_state_restored_into_another_instance_brings_its_parameters(fmu_paths, name):
    law_class, parameter_class, *_ = CONTROLLERS[name]
    law = law_class(parameter_class(m=3.36))
    row = closed_loop_inputs(law_class(parameter_class(m=3.36)), 5)[-1]
    source = Slave(fmu_paths[name], "source").start(m=3.36)
    target = Slave(fmu_paths[name], "target").start()  # initialized with the default mass
    target.fmu.setFMUstate(target.fmu.deSerializeFMUstate(
        source.fmu.serializeFMUstate(source.fmu.getFMUstate())))
    target.set(**dict(zip([*STATE, *REFERENCE_SIGNALS], row, strict=True)))
    assert same(target.get(*ROTOR_COMMANDS), law.command(row[:12], row[12:]))
    with pytest.raises(FMICallException):  # and the restored instance is past initialization
        target.set(m=2.0)
    assert "parameter m is fixed after initialization" in target.text()
    source.close()
    target.fmu.freeInstance()


@pytest.mark.parametrize("name", CONTROLLERS)
def test_non_finite_input_fails_the_step_naming_it(fmu_paths, name):
    slave = Slave(fmu_paths[name], instance="nan").start()
    slave.set(theta_dot=math.nan)
    with pytest.raises(FMICallException, match="fmi2DoStep"):
        slave.fmu.doStep(0.0, H)
    assert "input theta_dot = nan at t = 0 s is not finite" in slave.text()
    slave.fmu.freeInstance()
