"""SSP export and import: exact round trip, schema validity, and the file runs in libcosim and
fmpy.ssp with the parameter values reaching the FMU."""

import os
import re
import shutil
import tempfile
import xml.etree.ElementTree as ET
import zipfile
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.ssp.simulation import simulate_ssp
from fmpy.ssp.ssd import Parameter, ParameterSet, read_ssd

from quadcosim.orchestrator.engine.checks import check_system
from quadcosim.orchestrator.engine.interface import read_interface
from quadcosim.orchestrator.engine.ssp import (
    SSC_NS,
    SSD_NAME,
    SSD_NS,
    SspError,
    read_algorithm,
    read_ssp,
    write_ssp,
)
from quadcosim.orchestrator.engine.system import (
    Component,
    Connection,
    Endpoint,
    Experiment,
    LinearTransformation,
    System,
)
from quadcosim.plant.parameters import PlantParameters
from quadcosim.plant.vehicle import Quadrotor

PLANT = "QuadrotorPlant.fmu"
H = 1e-3


@pytest.fixture(scope="module")
def plant_fmu(fmu_dir: Path) -> Path:
    return fmu_dir / PLANT


@pytest.fixture(scope="module")
def two_plants(plant_fmu: Path) -> System:
    """plant_a (m = 2.5, noise_seed = 3) pushes plant_b along x with a force equal to its x."""
    return System(
        components=[Component("plant_a", plant_fmu, {"m": 2.5, "noise_seed": 3}),
                    Component("plant_b", plant_fmu)],
        connections=[Connection(Endpoint("plant_a", "x"), Endpoint("plant_b", "F_dist_x"))],
        experiment=Experiment(start=0.0, stop=0.01, step=H),
        name="two_plants",
    )


@pytest.fixture(scope="module")
def archive(two_plants: System, tmp_path_factory) -> Path:
    return write_ssp(two_plants, tmp_path_factory.mktemp("ssp") / "two_plants.ssp")


def free_fall(steps: int, **parameters) -> Quadrotor:
    """The plant block with no thrust and no disturbance, stepped like the FMU."""
    vehicle = Quadrotor(PlantParameters(**parameters))
    for _ in range(steps):
        vehicle.step([0.0] * 4, [0.0] * 3, H)
    return vehicle


# --- round trip and file layout -------------------------------------------------------------


def assert_round_trip(system: System, path: Path) -> None:
    back = read_ssp(write_ssp(system, path))
    assert back.name == system.name
    assert back.connections == system.connections
    assert back.experiment == system.experiment
    assert [c.name for c in back.components] == [c.name for c in system.components]
    for mine, theirs in zip(system.components, back.components, strict=True):
        assert theirs.parameters == mine.parameters
        assert [type(v) for v in theirs.parameters.values()] == \
            [type(v) for v in mine.parameters.values()]
        assert theirs.fmu.read_bytes() == Path(mine.fmu).read_bytes()
        assert theirs.fmu != mine.fmu  # the extracted copy, not the original


def test_round_trip_is_exact(two_plants: System, tmp_path: Path):
    assert_round_trip(two_plants, tmp_path / "two_plants.ssp")


def test_round_trip_keeps_every_bit_and_the_order(plant_fmu: Path, tmp_path: Path):
    system = System(
        [Component("plant_b", plant_fmu, {"Ixy": -0.88307e-3, "n_substeps": 2}),
         Component("plant_a", plant_fmu, {"x0": 0.1 + 0.2, "m": 2.5})],
        [Connection(Endpoint("plant_a", "x"), Endpoint("plant_b", "F_dist_x")),
         Connection(Endpoint("plant_b", "y"), Endpoint("plant_a", "F_dist_y")),
         Connection(Endpoint("plant_a", "z"), Endpoint("plant_b", "F_dist_z"))],
        Experiment(start=0.25, stop=7 / 3, step=1 / 3000),
        name="round_trip",
    )
    assert_round_trip(system, tmp_path / "rt.ssp")


def test_archive_holds_one_copy_per_fmu_and_libcosim_prefixes(archive: Path):
    with zipfile.ZipFile(archive) as z:
        assert z.namelist() == [SSD_NAME, f"resources/{PLANT}"]
        text = z.read(SSD_NAME).decode()
    assert "<ssd:SystemStructureDescription" in text
    for prefix in ("ssd", "ssc", "ssv", "osp"):
        assert f"xmlns:{prefix}=" in text
    assert 'baseStepSize="0.001"' in text


def test_connectors_carry_the_fmus_units_and_the_ssd_defines_them(archive, plant_fmu):
    # What an SSP tool checks a connection's units with: ssc:Real unit= on each connector,
    # and ssd:Units giving each unit's SI exponents as the FMU's UnitDefinitions do.
    with zipfile.ZipFile(archive) as z:
        root = ET.fromstring(z.read(SSD_NAME))
    ns = {"ssd": SSD_NS, "ssc": SSC_NS}
    variables = read_interface(plant_fmu).variables
    connectors = [(c.get("name"), k) for c in root.iterfind(".//ssd:Component", ns)
                  for k in c.iterfind("ssd:Connectors/ssd:Connector", ns)]
    assert ("plant_b", "F_dist_x") in [(c, k.get("name")) for c, k in connectors]
    for component, connector in connectors:
        variable = variables[connector.get("name")]
        (typed,) = list(connector)
        assert typed.tag == f"{{{SSC_NS}}}{variable.type}", (component, variable.name)
        assert typed.get("unit") == (variable.unit or None), (component, variable.name)
    declared = {u.get("name"): {k: int(v) for k, v in u.find("ssc:BaseUnit", ns).attrib.items()}
                for u in root.iterfind("ssd:Units/ssc:Unit", ns)}
    exponents = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")
    fmu_units = {u.name: {k: getattr(u.baseUnit, k) for k in exponents
                          if getattr(u.baseUnit, k)}
                 for u in read_model_description(plant_fmu).unitDefinitions}
    assert declared == fmu_units  # every unit, every nonzero exponent, nothing else
    assert declared["N"] == {"kg": 1, "m": 1, "s": -2}


def test_same_file_name_different_fmus_get_distinct_resources(plant_fmu, tmp_path):
    other = tmp_path / "other" / PLANT
    other.parent.mkdir()
    shutil.copy(plant_fmu, other)
    system = System([Component("a", plant_fmu), Component("b", other)], [])
    back = read_ssp(write_ssp(system, tmp_path / "two.ssp"))
    assert [c.fmu.name for c in back.components] == [PLANT, "QuadrotorPlant_2.fmu"]


def test_unconnected_inputs_are_not_declared(archive: Path):
    """fmpy.ssp crashes (or miswires) on a declared input without a connection."""
    connectors = {c.name: {k.name for k in c.connectors}
                  for c in read_ssd(str(archive), validate=False).system.elements}
    assert "F_dist_x" in connectors["plant_b"]
    assert "F_dist_x" not in connectors["plant_a"]
    assert {"x", "E", "saturated", "m", "noise_seed"} <= connectors["plant_a"]


def test_read_algorithm(two_plants, tmp_path):
    assert read_algorithm(write_ssp(two_plants, tmp_path / "gs.ssp")) == "gauss-seidel"
    assert read_algorithm(write_ssp(two_plants, tmp_path / "j.ssp", algorithm="jacobi")) == \
        "jacobi"


def test_same_system_same_bytes_one_cache_folder(two_plants, archive, tmp_path):
    again = write_ssp(two_plants, tmp_path / "again.ssp")
    assert again.read_bytes() == archive.read_bytes()
    fmu = read_ssp(archive).components[0].fmu
    assert fmu == read_ssp(again).components[0].fmu
    assert fmu.is_relative_to(Path(tempfile.gettempdir()))


def test_cache_missing_a_file_is_extracted_again(two_plants, tmp_path):
    unique = replace(two_plants, name=f"{tmp_path.name}-{os.getpid()}")  # its own cache folder
    archive = write_ssp(unique, tmp_path / "unique.ssp")
    fmu = read_ssp(archive).components[0].fmu
    fmu.unlink()
    try:
        assert read_ssp(archive).components[0].fmu.read_bytes() == \
            zipfile.ZipFile(archive).read(f"resources/{PLANT}")
    finally:
        shutil.rmtree(fmu.parents[1])


# --- other tools ----------------------------------------------------------------------------


def test_validates_against_fmpy_ssp_schema(archive: Path):
    ssd = read_ssd(str(archive))  # raises on any schema violation
    plant_a = ssd.system.elements[0]
    values = {p.name: p.value for p in plant_a.parameterBindings[0].parameterValues[0].parameters}
    assert values == {"m": "2.5", "noise_seed": "3"}


def test_libcosim_runs_it_with_the_parameters(archive: Path):
    from libcosimpy import _internal
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    log_output_level(CosimLogLevel.WARNING)
    try:
        execution = CosimExecution.from_ssp_file(str(archive), step_size=1_000_000)
    except AssertionError:
        pytest.fail(f"libcosim refused the SSP: {_internal.get_last_error_message()}")
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer)
    for _ in range(10):
        execution.step()
    assert execution.status().current_time == 10_000_000  # integer nanoseconds
    a = execution.slave_index_from_instance_name("plant_a")
    b = execution.slave_index_from_instance_name("plant_b")
    refs = {v.name.decode(): v.reference for v in execution.slave_variables(a)}
    m, energy, z = observer.last_real_values(a, [refs["m"], refs["E"], refs["z"]])
    expected = free_fall(10, m=2.5, noise_seed=3)
    assert m == 2.5
    assert observer.last_integer_values(a, [refs["noise_seed"]]) == [3]
    assert energy == pytest.approx(expected.energy(), rel=1e-12)
    assert z == pytest.approx(expected.state[2], rel=1e-12)
    assert observer.last_real_values(b, [refs["m"]]) == [2.24]
    assert observer.last_real_values(b, [refs["F_dist_x"]]) == [1.0]  # plant_a.x


def test_libcosim_takes_the_step_from_the_osp_annotation(archive: Path):
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level

    log_output_level(CosimLogLevel.WARNING)
    execution = CosimExecution.from_ssp_file(str(archive))
    execution.step()
    assert execution.status().current_time == 1_000_000


def test_fmpy_ssp_runs_it_but_ignores_the_bindings(archive: Path):
    """simulate_ssp applies only its own parameter_set; each row holds the values after the
    step that starts at `time`."""
    result = simulate_ssp(str(archive), stop_time=0.01, step_size=H)
    assert len(result) == 10
    assert list(result["plant_b.F_dist_x"]) == [1.0] * 10
    assert result["plant_a.E"][-1] == pytest.approx(free_fall(10).energy(), rel=1e-12)
    own = ParameterSet(parameters=[Parameter(name="plant_a.m", type="Real", value="2.5")])
    result = simulate_ssp(str(archive), stop_time=0.01, step_size=H, parameter_set=own)
    assert result["plant_a.E"][-1] == pytest.approx(free_fall(10, m=2.5).energy(), rel=1e-12)


# --- a bare .ssd written by another tool ----------------------------------------------------

SSV = """<?xml version="1.0" encoding="UTF-8"?>
<ssv:ParameterSet xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues"
    version="1.0" name="from_file">
  <ssv:Parameters>
    <ssv:Parameter name="m"><ssv:Real value="3.0"/></ssv:Parameter>
    <ssv:Parameter name="noise_seed"><ssv:Integer value="7"/></ssv:Parameter>
  </ssv:Parameters>
</ssv:ParameterSet>
"""

# Another tool's spelling: a default namespace and other prefixes, two bindings (the second
# overrides m), a system-level binding, no quadcosim annotation.
SSD = """<?xml version="1.0" encoding="UTF-8"?>
<SystemStructureDescription xmlns="http://ssp-standard.org/SSP1/SystemStructureDescription"
    xmlns:c="http://ssp-standard.org/SSP1/SystemStructureCommon"
    xmlns:v="http://ssp-standard.org/SSP1/SystemStructureParameterValues"
    xmlns:o="http://opensimulationplatform.com/SSP/OSPAnnotations" version="1.0" name="bare">
  <System name="sys">
    <Elements>
      <Component name="plant" source="resources/QuadrotorPlant.fmu">
        <Connectors>
          <Connector name="x" kind="output"><c:Real/></Connector>
        </Connectors>
        <ParameterBindings>
          <ParameterBinding source="resources/plant.ssv"/>
          <ParameterBinding><ParameterValues>
            <v:ParameterSet version="1.0" name="override"><v:Parameters>
              <v:Parameter name="m"><v:Real value="2.75"/></v:Parameter>
              <v:Parameter name="x0"><v:Real value="-INF"/></v:Parameter>
            </v:Parameters></v:ParameterSet>
          </ParameterValues></ParameterBinding>
        </ParameterBindings>
      </Component>
      <Component name="other" source="resources/QuadrotorPlant.fmu"/>
    </Elements>
    <Connections>
      <Connection startElement="plant" startConnector="x" endElement="other"
          endConnector="F_dist_x"/>
    </Connections>
    <ParameterBindings><ParameterBinding><ParameterValues>
      <v:ParameterSet version="1.0" name="top"><v:Parameters>
        <v:Parameter name="other.n_substeps"><v:Integer value="4"/></v:Parameter>
      </v:Parameters></v:ParameterSet>
    </ParameterValues></ParameterBinding></ParameterBindings>
  </System>
  <DefaultExperiment startTime="0" stopTime="2.5"><Annotations>
    <c:Annotation type="com.opensimulationplatform"><o:Algorithm>
      <o:FixedStepAlgorithm baseStepSize="0.002"/>
    </o:Algorithm></c:Annotation>
  </Annotations></DefaultExperiment>
</SystemStructureDescription>
"""


def bare(tmp_path: Path, plant_fmu: Path, ssd: str = SSD) -> Path:
    """An unpacked SSP folder: the .ssd, the .ssv and the FMU under resources/."""
    (tmp_path / "resources").mkdir(exist_ok=True)
    shutil.copy(plant_fmu, tmp_path / "resources" / PLANT)
    (tmp_path / "resources" / "plant.ssv").write_text(SSV)
    path = tmp_path / "system.ssd"
    path.write_text(ssd)
    return path


def test_reads_a_bare_ssd_with_any_prefixes(tmp_path, plant_fmu):
    system = read_ssp(bare(tmp_path, plant_fmu))
    plant, other = system.components
    assert plant.fmu == (tmp_path / "resources" / PLANT).resolve()
    assert plant.parameters == {"m": 2.75, "noise_seed": 7, "x0": float("-inf")}
    assert type(plant.parameters["noise_seed"]) is int
    assert other.parameters == {"n_substeps": 4}
    assert system.connections == [Connection(Endpoint("plant", "x"),
                                             Endpoint("other", "F_dist_x"))]
    assert system.experiment == Experiment(start=0.0, stop=2.5, step=0.002)
    assert system.name == "bare"
    assert read_algorithm(tmp_path / "system.ssd") is None


def test_a_bindings_prefix_is_put_before_its_names(tmp_path, plant_fmu):
    top = ('<ParameterBinding><ParameterValues>\n      <v:ParameterSet version="1.0" '
           'name="top">')
    assert top in SSD and 'name="other.n_substeps"' in SSD
    prefixed = SSD.replace(top, top.replace("<ParameterBinding>",
                                            '<ParameterBinding prefix="other.">'))
    prefixed = prefixed.replace('name="other.n_substeps"', 'name="n_substeps"')
    system = read_ssp(bare(tmp_path, plant_fmu, prefixed))
    assert system.component("other").parameters == {"n_substeps": 4}


def test_no_step_annotation_takes_the_fmus_default_step(tmp_path, plant_fmu):
    start, end = SSD.index("<Annotations>"), SSD.index("</DefaultExperiment>")
    system = read_ssp(bare(tmp_path, plant_fmu, SSD[:start] + SSD[end:]))
    assert system.experiment == Experiment(start=0.0, stop=2.5, step=1e-3)
    assert system.experiment.step_note == (
        "step 0.001 s: the SSP gives none, and it is the DefaultExperiment stepSize of every "
        "FMU that gives one (plant, other)")


def test_a_linear_transformation_is_read_with_ssps_defaults(tmp_path, plant_fmu):
    """m into N, refused as it is (two declared units), runs once the SSP converts it."""
    plain = read_ssp(bare(tmp_path, plant_fmu))
    assert "plant.x -> other.F_dist_x: unit mismatch (m -> N)" in " ".join(check_system(plain))
    scaled = SSD.replace('endConnector="F_dist_x"/>',
                         'endConnector="F_dist_x"><c:LinearTransformation factor="1e3"/>'
                         '</Connection>')
    system = read_ssp(bare(tmp_path, plant_fmu, scaled))
    assert system.connections == [Connection(Endpoint("plant", "x"), Endpoint("other",
                                             "F_dist_x"), LinearTransformation(1000.0, 0.0))]
    assert not any("F_dist_x" in p for p in check_system(system))


# --- errors ---------------------------------------------------------------------------------

BROKEN = {
    "missing component source": (
        'name="other" source="resources/QuadrotorPlant.fmu"',
        'name="other" source="resources/Missing.fmu"', "'other': source 'resources/Missing.fmu' "
                                                       "not found"),
    "unknown connector type": ("<c:Real/>", "<c:Float/>", "unknown connector type ssc:Float"),
    "unknown connector kind": ('kind="output"', 'kind="sideways"', "unknown kind 'sideways'"),
    "unparsable Real": ('value="2.75"', 'value="2,75"', "parameter 'm': ssv:Real value '2,75' "
                                                        "does not parse"),
    "unparsable Integer": ('<v:Integer value="4"/>', '<v:Integer value="4.0"/>',
                           "parameter 'other.n_substeps': ssv:Integer value '4.0'"),
    "unsupported parameter type": ('<v:Integer value="4"/>', '<v:Enumeration value="a"/>',
                                   "unsupported type ssv:Enumeration"),
    "value attribute missing": ('<v:Real value="2.75"/>', "<v:Real/>", "has no value"),
    "missing .ssv": ("resources/plant.ssv", "resources/gone.ssv", "'resources/gone.ssv' not found"),
    "nested system": ("<Elements>", '<Elements><System name="inner"/>', "nested systems"),
    "non-linear transformation": (
        'endConnector="F_dist_x"/>',
        'endConnector="F_dist_x"><c:BooleanMappingTransformation/></Connection>',
        "BooleanMappingTransformation is not supported (of the transformations, "
        "ssc:LinearTransformation is)"),
    "transformation factor": (
        'endConnector="F_dist_x"/>',
        'endConnector="F_dist_x"><c:LinearTransformation factor="x2"/></Connection>',
        "connection plant.x -> other.F_dist_x: LinearTransformation factor 'x2' is not a "
        "number"),
    "system connector": ('startElement="plant" ', "", "system's own connectors"),
    "unknown system-level component": ("other.n_substeps", "ghost.n_substeps",
                                       "'ghost.n_substeps' names no component"),
    "bad stop time": ('stopTime="2.5"', 'stopTime="soon"', "stop 'soon' is not a number"),
    "not an SSD": ("<SystemStructureDescription xmlns=", "<Something xmlns=", "not an SSP file"),
    "not XML": ('<?xml version="1.0" encoding="UTF-8"?>', "garbage", "XML error"),
}


@pytest.mark.parametrize("old, new, message", BROKEN.values(), ids=BROKEN.keys())
def test_broken_ssd_raises_a_clear_error(tmp_path, plant_fmu, old, new, message):
    assert old in SSD
    path = bare(tmp_path, plant_fmu, SSD.replace(old, new, 1))
    with pytest.raises(SspError, match=re.escape(message)) as error:
        read_ssp(path)
    assert str(path) in str(error.value)


def archive_of(path: Path, entries: dict[str, bytes | str]) -> Path:
    """A hand-made archive, with fixed dates so reruns reuse one extraction cache folder."""
    with zipfile.ZipFile(path, "w") as z:
        for name, data in entries.items():
            z.writestr(zipfile.ZipInfo(name, date_time=(1980, 1, 1, 0, 0, 0)), data)
    return path


def test_archive_errors_name_the_archive(tmp_path, plant_fmu):
    with pytest.raises(SspError, match="nothing.ssp: no such file"):
        read_ssp(tmp_path / "nothing.ssp")
    empty = archive_of(tmp_path / "empty.ssp", {"readme.txt": "no SSD here"})
    with pytest.raises(SspError, match=re.escape(f"{empty}: not an SSP archive (no {SSD_NAME}")):
        read_ssp(empty)
    no_fmu = archive_of(tmp_path / "no_fmu.ssp", {SSD_NAME: SSD})
    with pytest.raises(SspError, match=re.escape(
            f"{no_fmu}: component 'plant': source 'resources/QuadrotorPlant.fmu' not found in "
            "the archive")):
        read_ssp(no_fmu)
    outside = archive_of(tmp_path / "outside.ssp", {SSD_NAME: SSD.replace(
        'source="resources/', 'source="../elsewhere/')})  # not an entry: its path is shown
    with pytest.raises(SspError, match=r"source '../elsewhere/QuadrotorPlant.fmu' not found "
                                       r"\(/.*/elsewhere/QuadrotorPlant.fmu\)"):
        read_ssp(outside)
    cut = archive_of(tmp_path / "cut_fmu.ssp", {  # problems name the entry, not the cache copy
        SSD_NAME: SSD, f"resources/{PLANT}": plant_fmu.read_bytes()[:5000],
        "resources/plant.ssv": SSV})
    assert check_system(read_ssp(cut))[0] == (
        f"plant: {cut}: resources/{PLANT} is not a readable FMU (BadZipFile: File is not a zip "
        "file)")
    bad_ssv = archive_of(tmp_path / "bad_ssv.ssp", {
        SSD_NAME: SSD, f"resources/{PLANT}": plant_fmu.read_bytes(),
        "resources/plant.ssv": SSV.replace('"3.0"', '"three"')})
    with pytest.raises(SspError, match=re.escape(
            f"{bad_ssv}, resources/plant.ssv: component 'plant', parameter 'm': ssv:Real value "
            "'three' does not parse")):
        read_ssp(bad_ssv)


@pytest.mark.parametrize("fmu, parameters, message", [
    ("nowhere/Plant.fmu", {}, "'p': FMU file nowhere/Plant.fmu does not exist (run `make fmus`)"),
    (None, {"mass": 2.0}, "has no variable 'mass'; its parameters: m, l, "),
    (None, {"m": "heavy"}, "p.m: value 'heavy' does not parse as Real (the FMU's variable is "
                           "Real)"),
    (None, {"noise_seed": 2.5}, "p.noise_seed: value 2.5 is not an integer"),
    (None, {"noise_seed": 2**31}, "p.noise_seed: value 2147483648 is outside the 32-bit range"),
    (None, {"m": True}, "p.m: value True is a Boolean, not a number (the FMU's variable is "
                        "Real)"),
    (None, {"alpha": 2.0}, "p.alpha: value 2.0 is above the maximum 1.5707963267948966 rad"),
], ids=["missing FMU", "unknown parameter", "str for Real", "float for Integer",
        "beyond int32", "bool for Real", "beyond max"])
def test_unwritable_system_raises(tmp_path, plant_fmu, fmu, parameters, message):
    component = Component("p", Path(fmu) if fmu else plant_fmu, parameters)
    with pytest.raises(SspError, match=re.escape(message)):
        write_ssp(System([component], []), tmp_path / "bad.ssp")
    assert not list(tmp_path.iterdir())  # nothing left behind


def test_the_writer_takes_the_values_a_run_takes(tmp_path, plant_fmu):
    # `quadcosim run --set plant.noise_seed=1e3` runs with seed 1000: the export writes it so.
    values = {"noise_seed": 1e3, "m": "2.5", "n_substeps": np.int64(2)}
    path = write_ssp(System([Component("p", plant_fmu, values)], []), tmp_path / "x.ssp")
    assert read_ssp(path).component("p").parameters == {"noise_seed": 1000, "m": 2.5,
                                                        "n_substeps": 2}
