"""Static checks: every mistake is reported, named, with what would be valid."""

import dataclasses
import pickle
import re
import tempfile
import zipfile
from pathlib import Path, PureWindowsPath

import numpy as np
import pytest

from quadcosim.orchestrator.engine import checks
from quadcosim.orchestrator.engine.checks import SystemCheckError, check_system
from quadcosim.orchestrator.engine.fmu import FmuPool, UnpackError, unpack_problem
from quadcosim.orchestrator.engine.interface import read_interface
from quadcosim.orchestrator.engine.master import Master
from quadcosim.orchestrator.engine.system import Component, Connection, Endpoint, Experiment, System
from quadcosim.orchestrator.studies.scenarios import closed_loop, load_scenario


@pytest.fixture()
def loop(fmu_dir) -> System:
    return closed_loop(load_scenario(), fmu_dir, "idapbc")


def rewired(system: System, drop: str | None = None, add: tuple[str, str] | None = None):
    connections = [c for c in system.connections if str(c.target) != drop]
    if add:
        connections.append(Connection(Endpoint.parse(add[0]), Endpoint.parse(add[1])))
    return dataclasses.replace(system, connections=connections)


def test_the_paper_loops_pass(fmu_dir):
    for controller in ("idapbc", "backstepping"):
        assert check_system(closed_loop(load_scenario(), fmu_dir, controller)) == []


def test_missing_fmu_file_hints_at_make_fmus(loop):
    loop.components[0] = dataclasses.replace(loop.components[0], fmu=Path("nowhere/X.fmu"))
    problems = check_system(loop)
    assert any("nowhere/X.fmu does not exist (for the project's FMUs: run `make fmus`)" in p
               for p in problems)


def without(fmu: Path, out: Path, drop) -> Path:
    """A copy of the archive `fmu` without the members for which drop(name) is true."""
    with zipfile.ZipFile(fmu) as src, zipfile.ZipFile(out, "w") as dst:
        for info in src.infolist():
            if not drop(info.filename):
                dst.writestr(info, src.read(info))
    return out


@pytest.mark.parametrize("drop, why", [
    (lambda n: n.startswith("binaries/linux64/"),
     "has no binary for this platform (binaries/linux64/ForcePulses.so; it has binaries for: "
     "win64)"),
    (lambda n: n == "resources/slavemodule.txt",
     "is a PythonFMU archive without resources/slavemodule.txt"),
    (lambda n: n.startswith("resources/qcs_") and n.endswith("_fmu_wrappers_pulses.py"),
     "is a PythonFMU archive whose slave script resources/qcs_"),
])
def test_an_archive_that_cannot_be_instantiated_here_is_refused(loop, tmp_path, drop, why):
    # Each of these crashes the process in fmi2Instantiate or raises inside fmpy: reported
    # before anything is loaded, by `quadcosim validate` too.
    broken = without(loop.component("disturbance").fmu, tmp_path / "ForcePulses.fmu", drop)
    loop.components[-1] = dataclasses.replace(loop.component("disturbance"), fmu=broken)
    problems = check_system(loop)
    assert len(problems) == 1 and problems[0].startswith(f"disturbance: {broken} {why}")


# pythonfmu 0.7 decodes only %20 of its resource URI, and the process crashes when the FMU then
# cannot import its slave (tests/interop/test_fmu_quality.py shows it): these names need escapes.
@pytest.mark.parametrize("name, odd", [("caf\u00e9", "\u00e9"), ("a+b", "+"), ("a#b", "#"),
                                       ("[x]", "[]"), ("100%", "%")])
def test_a_temp_folder_a_pythonfmu_cannot_find_itself_in_is_named_once(loop, tmp_path,
                                                                      monkeypatch, name, odd):
    folder = tmp_path / name
    folder.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(folder))
    problems = check_system(loop)
    assert len(problems) == 1, problems
    assert problems[0].startswith(
        "ReferenceTrajectory.fmu, IdaPbcController.fmu, QuadrotorPlant.fmu, ForcePulses.fmu: "
        f"FMUs are unpacked under {folder}, whose path has {odd!r}: ")
    assert problems[0].endswith("set TMPDIR (TEMP on Windows) to a folder whose path has only "
                                "ASCII letters, digits, spaces and / _ . - ~")


@pytest.mark.parametrize("name", ["a b", "a~b.c-d_e"])
def test_a_temp_folder_with_spaces_or_unreserved_marks_is_fine(loop, tmp_path, monkeypatch,
                                                                name):
    folder = tmp_path / name
    folder.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(folder))
    assert check_system(loop) == []
    result = Master(loop.with_experiment(stop=0.01)).run()
    assert result.ok, result.message


@pytest.mark.parametrize("folder, why", [
    (PureWindowsPath("C:/Users/Jos\u00e9/AppData/Local/Temp"), "whose path has '\u00e9'"),
    (PureWindowsPath(r"\\server\share\tmp"), "a network path"),
    (PureWindowsPath(r"C:\Users\Jose Smith\AppData\Local\Temp"), None),
])
def test_a_windows_temp_folder_is_judged_as_pythonfmu_reads_it_there(folder, why):
    # pythonfmu's Windows build strips "file:///" and decodes %20 alone too (not run here).
    problem = unpack_problem(folder)
    assert problem is None if why is None else f"unpacked under {folder}, {why}: " in problem


def test_the_master_does_not_unpack_where_a_pythonfmu_would_crash_it(loop, tmp_path,
                                                                      monkeypatch):
    # The master checks the system when it is made; its pool refuses on its own too (for the
    # benchmark's loops, which unpack without a master).
    folder = tmp_path / "a+b"
    folder.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(folder))
    with pytest.raises(SystemCheckError, match="FMUs are unpacked under .*, whose path has '\\+'"):
        Master(loop.with_experiment(stop=0.01))
    with pytest.raises(UnpackError, match="^cannot unpack ReferenceTrajectory.fmu: FMUs are "):
        FmuPool().unzip(loop.component("reference").fmu)
    assert list(folder.iterdir()) == []


def test_unknown_variable_lists_valid_names(loop):
    problems = check_system(rewired(loop, add=("plant.zz", "controller.z")))
    assert any(p.startswith("plant.zz: no such variable (did you mean z") and "valid: " in p
               for p in problems)


def test_an_integer_wired_to_a_real_is_a_type_mismatch(loop):
    system = rewired(loop, drop="controller.x", add=("plant.saturated", "controller.x"))
    assert check_system(system) == ["plant.saturated -> controller.x: type mismatch "
                                    "(Integer -> Real)"]


def test_two_components_of_one_name_are_named(loop):
    # Components are looked up by name: a second "plant" would silently shadow the first.
    twin = dataclasses.replace(loop, components=[*loop.components, loop.component("plant")])
    assert "component name 'plant' is used more than once" in check_system(twin)


def test_input_connected_twice(loop):
    problems = check_system(rewired(loop, add=("reference.z_ref", "controller.z")))
    assert "controller.z is connected twice: from plant.z and from reference.z_ref" in problems


def test_unconnected_input_without_start_value(loop, monkeypatch):
    # The controller's inputs carry start values, so leaving one open is allowed ...
    assert check_system(rewired(loop, drop="controller.x")) == []
    # ... and an input with no start value is reported (an FMU that declares none).
    controller_fmu = Path(loop.component("controller").fmu)
    real = checks.read_interface(controller_fmu)
    variables = {**real.variables, "x": dataclasses.replace(real.variables["x"], start=None)}
    patched = dataclasses.replace(real, variables=variables)
    original = checks.read_interface
    monkeypatch.setattr(checks, "read_interface",
                        lambda path, shown=None: patched if Path(path) == controller_fmu
                        else original(path, shown))
    assert "controller.x is an unconnected input without a start value: connect it or give " \
           "it a value" in check_system(rewired(loop, drop="controller.x"))


def test_causality_mismatch_output_to_output(loop):
    problems = check_system(rewired(loop, add=("plant.x", "reference.x_ref")))
    assert any("reference.x_ref is an output; a connection needs an input there (causality "
               "mismatch)" in p for p in problems)


def test_unit_mismatch(loop):
    problems = check_system(rewired(loop, drop="controller.x_dot",
                                    add=("plant.phi_dot", "controller.x_dot")))
    assert ("plant.phi_dot -> controller.x_dot: unit mismatch (rad/s -> m/s): convert with a "
            "linear transformation on the connection (ssc:LinearTransformation factor and "
            "offset in the SSP)") in problems


def test_parameter_that_is_not_a_parameter(loop):
    problems = check_system(loop.with_parameters({"plant.E": 3.0}))
    assert any(p.startswith("plant.E is an output, not a parameter; parameters of plant:")
               for p in problems)


def test_a_value_for_a_connected_input_is_refused_it_would_be_overwritten(loop):
    problems = check_system(loop.with_parameters({"plant.F_dist_x": 100.0}))
    assert len(problems) == 1 and problems[0].startswith(
        "plant.F_dist_x is an input connected to disturbance.F_x, which sets it every step; "
        "parameters of plant: m, l, b,")
    assert "Omega2_1" not in problems[0]  # connected inputs are not offered either


def test_unknown_parameter_suggests_the_close_one(loop):
    problems = check_system(loop.with_parameters({"plant.noise_std": 0.1}))
    assert any(p.startswith("plant.noise_std: no such variable (did you mean ")
               and "noise_std_lin" in p.split(";")[0] for p in problems)


def test_numpy_numbers_are_values_like_any_other(loop):
    swept = loop.with_parameters({"plant.noise_seed": np.arange(3)[2], "plant.m": np.float64(2)})
    assert check_system(swept) == []


def test_an_unpacked_fmu_folder_is_named(loop, tmp_path):
    folder = tmp_path / "ForcePulses.fmu"
    with zipfile.ZipFile(loop.component("disturbance").fmu) as archive:
        archive.extractall(folder)
    loop.components[-1] = dataclasses.replace(loop.component("disturbance"), fmu=folder)
    assert check_system(loop) == [
        f"disturbance: {folder} is a folder; the master runs .fmu archives"]


@pytest.mark.parametrize("key, value, why", [
    ("plant.m", "heavy", "plant.m = 'heavy' does not parse as Real"),
    ("plant.noise_seed", 1.5, "plant.noise_seed = 1.5 is not an integer"),
    ("plant.m", float("nan"), "plant.m = nan is not a finite number"),
    ("plant.noise_seed", float("inf"), "plant.noise_seed = inf does not parse as Integer"),
    ("plant.noise_seed", "3.0", "plant.noise_seed = '3.0' does not parse as Integer"),
    ("plant.noise_seed", 2**31, "plant.noise_seed = 2147483648 is outside the 32-bit range"),
    ("plant.noise_seed", np.float64(2.5), "plant.noise_seed = np.float64(2.5) is not an integer"),
])
def test_value_that_does_not_parse(loop, key, value, why):
    problems = check_system(loop.with_parameters({key: value}))
    assert any(p.startswith(why) for p in problems)


@pytest.mark.parametrize("key, value, why", [
    ("plant.m", -1, "plant.m = -1 is below the minimum 0.0 kg the FMU declares"),
    ("plant.theta0", 1.5534, "plant.theta0 = 1.5534 is above the maximum 1.5533430342749532 rad "
                             "the FMU declares"),
    ("plant.n_substeps", "0", "plant.n_substeps = '0' is below the minimum 1 the FMU declares"),
    ("controller.damping", 3, "controller.damping = 3 is above the maximum 2 the FMU declares"),
])
def test_value_outside_the_declared_range(loop, key, value, why):
    assert check_system(loop.with_parameters({key: value})) == [why]


def test_the_inclusive_ends_of_a_declared_range_pass_the_static_checks(loop):
    assert check_system(loop.with_parameters({"plant.k_tau": 0.0, "plant.n_substeps": 1,
                                              "controller.damping": 2})) == []


@pytest.mark.parametrize("key, value, why", [
    ("plant.m", 0, "plant.m = 0 is the minimum 0.0 kg, which the FMU excludes (valid: > 0 kg)"),
    ("plant.theta0", 1.5533430342749532, "plant.theta0 = 1.5533430342749532 is the maximum "
     "1.5533430342749532 rad, which the FMU excludes (valid: (-1.55334, 1.55334) rad)"),
    ("controller.m_d", 0.0, "controller.m_d = 0.0 is the minimum 0.0 kg, which the FMU "
     "excludes (valid: > 0 kg)"),
])
def test_the_excluded_end_of_an_open_range_is_refused_statically(loop, key, value, why):
    """FMI's min and max are inclusive; the project's FMUs name the ends they exclude in their
    vendor annotation, which the checks read (issue 28: m = 0 failed only at initialization)."""
    assert check_system(loop.with_parameters({key: value})) == [why]


def test_a_foreign_fmu_without_the_annotation_keeps_its_ends_inclusive(fmu_dir, tmp_path):
    stripped = tmp_path / "QuadrotorPlant.fmu"
    with zipfile.ZipFile(fmu_dir / "QuadrotorPlant.fmu") as src, \
            zipfile.ZipFile(stripped, "w") as dst:
        for info in src.infolist():
            data = src.read(info)
            if info.filename == "modelDescription.xml":
                data = re.sub(rb"<VendorAnnotations>.*</VendorAnnotations>", b"", data,
                              flags=re.S)
            dst.writestr(info, data)
    interface = read_interface(stripped)
    assert interface.variables["m"].bound_problem(0.0) is None
    assert interface.variables["m"].range_text == ">= 0"
    assert read_interface(fmu_dir / "QuadrotorPlant.fmu").variables["m"].range_text == "> 0"


def test_the_problems_survive_the_trip_from_a_worker_process():
    error = pickle.loads(pickle.dumps(SystemCheckError(["a: bad", "b: worse"])))
    assert error.problems == ["a: bad", "b: worse"] and str(error).endswith("  - b: worse")


def test_algebraic_loop_is_reported(loop):
    other = Component("controller2", loop.component("controller").fmu, {})
    # controller -> controller2 -> controller through direct-feedthrough blocks only.
    connections = [c for c in loop.connections if str(c.target) != "controller.x"]
    connections += [Connection(Endpoint("controller", "Omega2_1"), Endpoint("controller2", "x")),
                    Connection(Endpoint("controller2", "Omega2_1"), Endpoint("controller", "x"))]
    system = dataclasses.replace(loop, components=[*loop.components, other],
                                 connections=connections)
    problems = check_system(system)
    assert any("algebraic loop" in p and "controller, controller2" in p for p in problems)
    assert any("unit mismatch (rad2/s2 -> m)" in p for p in problems)  # said as well
    # Jacobi delays every connection by a step: no loop to solve there.
    assert not any("algebraic loop" in p for p in check_system(system, "jacobi"))


def test_every_problem_is_reported_not_just_the_first(loop):
    bad = rewired(loop.with_parameters({"plant.E": 1.0, "plant.m": "x"}),
                  add=("plant.zz", "controller.z"))
    problems = check_system(bad)
    assert [p.split(";")[0].split(" (")[0] for p in problems] == [
        "plant.E is an output, not a parameter", "plant.m = 'x' does not parse as Real",
        "plant.zz: no such variable"]


@pytest.mark.parametrize("changes", [
    dict(start=1e6, stop=1e6 + 2, step=1e-3),  # late in a long day: 2000 steps
    dict(start=31_536_000.0, stop=31_536_100.0, step=1e-3),  # a year in, 100 s
    dict(start=-2.0, stop=0.5, step=1e-3),
    dict(stop=1e-6, step=1e-9),  # 1000 steps of a nanosecond
    dict(stop=1.0, step=1.0 / 3.0),
    dict(stop=1000.0, step=1e-6),  # 1e9 steps: the most a run may take
])
def test_an_experiment_anywhere_in_time_with_a_sane_number_of_steps_is_accepted(changes):
    assert Experiment(**changes).problem() is None


@pytest.mark.parametrize("changes, why", [
    (dict(stop=1.0005), "stop time 1.0005 s is not a whole number of 0.001 s steps from 0.0 s"),
    (dict(step=0.0), "experiment needs step > 0 and stop > start"),
    # A step the times cannot resolve, or a run that would not end: refused, with the bound.
    (dict(stop=1.0, step=1e-300), "step 1e-300 s is too fine for times near 1 s, where doubles "
                                  "are 2.22045e-16 s apart"),
    (dict(start=1e15, stop=1e15 + 2, step=1e-3), "step 0.001 s is too fine for times near "
                                                 "1e+15 s, where doubles are 0.125 s apart"),
    (dict(stop=100.0, step=1e-8), "1e+10 steps of 1e-08 s from 0.0 to 100.0 s is more than the "
                                  "1e+09 a run may take (a step of at least 1e-07 s)"),
    (dict(start=2.0, stop=1.0), "experiment needs step > 0 and stop > start"),
])
def test_an_experiment_the_master_refuses_is_a_problem_here_too(loop, changes, why):
    # `export-ssp` checks a system with check_system alone: it must not write one that
    # `quadcosim run` then refuses.
    problems = check_system(loop.with_experiment(**changes))
    assert len(problems) == 1 and problems[0].startswith(why)


@pytest.mark.parametrize("old, new, why", [
    ('fmiVersion="2.0"', 'fmiVersion="1.0"', "fmiVersion 1.0: quadcosim runs FMI 2.0 and "
                                             "FMI 3.0 co-simulation FMUs"),
    ("<CoSimulation", "<ModelExchange", "a model-exchange FMU (no CoSimulation element): "
                                        "quadcosim runs FMI 2.0 and FMI 3.0 co-simulation FMUs"),
])
def test_an_fmu_of_another_kind_is_named_for_what_it_is(loop, tmp_path, old, new, why):
    other = _edited_copy(loop.component("disturbance").fmu, tmp_path,
                         lambda xml: xml.replace(old, new, 1))
    loop.components[-1] = dataclasses.replace(loop.component("disturbance"), fmu=other)
    assert check_system(loop)[0] == f"disturbance: {other} is not an FMU quadcosim can run: {why}"


def _edited_copy(source: Path, folder: Path, edit) -> Path:
    """A copy of the FMU `source` in `folder`, its modelDescription passed through `edit`."""
    other = folder / source.name
    with zipfile.ZipFile(source) as src, zipfile.ZipFile(other, "w") as dst:
        for info in src.infolist():
            data = src.read(info)
            if info.filename == "modelDescription.xml":
                data = edit(data.decode()).encode()
            dst.writestr(info, data)
    return other


def test_feedthrough_is_read_as_fmi_2_defines_it(loop, tmp_path):
    # Only inputs count as direct feedthrough (an output may list states or other outputs),
    # and an Unknown without `dependencies` depends on every input (FMI 2.0, 2.2.8).
    def edit(xml: str) -> str:
        first, second = (xml.index('<Unknown index="25"'), xml.index('<Unknown index="26"'))
        end = xml.index("/>", second) + 2
        return (xml[:first] + '<Unknown index="25" dependencies="1 2 26" dependenciesKind='
                '"dependent dependent dependent" />\n      <Unknown index="26" />' + xml[end:])
    fmu = _edited_copy(loop.component("controller").fmu, tmp_path, edit)
    interface = read_interface(fmu)
    inputs = tuple(v.name for v in interface.of_causality("input"))
    first, second, third = list(interface.feedthrough)[:3]
    assert len(inputs) == 24
    assert interface.feedthrough[first] == ("x", "y")
    assert interface.feedthrough[second] == inputs
    assert interface.feedthrough[third] == inputs  # untouched: declared on all 24


def test_ranges_of_another_tools_fmu_a_declared_type_and_a_string_parameter(loop, tmp_path):
    """Bounds may come from a TypeDefinition; a String (no range in FMI) is never compared."""
    def edit(xml: str) -> str:
        xml = xml.replace("</UnitDefinitions>", '</UnitDefinitions><TypeDefinitions><SimpleType '
                          'name="Mass"><Real unit="kg" min="0.5" max="nan"/></SimpleType>'
                          "</TypeDefinitions>", 1)
        xml = xml.replace('<Real start="2.24" unit="kg" min="0.0" />',
                          '<Real start="2.24" declaredType="Mass" />', 1)
        return xml.replace("</ModelVariables>", '<ScalarVariable name="label" valueReference='
                           '"900" causality="parameter" variability="fixed"><String start="x"/>'
                           "</ScalarVariable></ModelVariables>", 1)

    plant = _edited_copy(loop.component("plant").fmu, tmp_path, edit)
    loop.components[:] = [dataclasses.replace(c, fmu=plant) if c.name == "plant" else c
                          for c in loop.components]
    changed = loop.with_parameters({"plant.m": 0.4, "plant.label": "hello"})
    assert check_system(changed) == ["plant.m = 0.4 is below the minimum 0.5 kg the FMU declares"]
    assert check_system(loop.with_parameters({"plant.m": 1e9, "plant.label": "hello"})) == []
