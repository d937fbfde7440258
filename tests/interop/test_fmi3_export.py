"""The FMI 3.0 export (fmus/fmi3/): the same blocks as the FMI 2.0 set, described as fully, each
running alone in fmpy.simulate_fmu with inputs, with the FMI 2.0 set's results."""

import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu
from fmpy.validation import validate_fmu

from quadcosim.fmu_wrappers import build_fmi3
from quadcosim.fmu_wrappers.catalog import CATALOG
from quadcosim.plant.signals import DISTURBANCE_FORCES, ROTOR_COMMANDS

NAMES = [spec.name for spec in CATALOG]


def _variables(path: Path) -> dict:
    return {v.name: v for v in read_model_description(str(path)).modelVariables}


@pytest.mark.parametrize("name", NAMES)
def test_the_fmi3_block_is_valid_and_described_as_its_fmi2_twin(name, fmu_dir, fmi3_dir):
    fmi2, fmi3 = fmu_dir / f"{name}.fmu", fmi3_dir / f"{name}.fmu"
    assert validate_fmu(str(fmi3)) == []
    md = read_model_description(str(fmi3))
    assert md.fmiVersion == "3.0"
    assert md.instantiationToken == build_fmi3.expected_token(
        next(s for s in CATALOG if s.name == name))
    with zipfile.ZipFile(fmi3) as archive:
        flags = ET.fromstring(archive.read("modelDescription.xml")).find("CoSimulation").attrib
    for flag in ("canHandleVariableCommunicationStepSize", "canGetAndSetFMUState",
                 "canSerializeFMUState"):
        assert flags[flag] == "true", flag
    old, new = _variables(fmi2), _variables(fmi3)
    time = new.pop("time")
    assert (time.causality, time.unit, time.valueReference) == ("independent", "s", len(old))
    assert list(new) == list(old)  # same names, in the same order
    for n, v in old.items():
        w = new[n]
        assert (w.valueReference, w.causality, w.unit, w.displayUnit, w.min, w.max, w.start,
                w.description) == (v.valueReference, v.causality, v.unit, v.displayUnit,
                                   v.min, v.max, v.start, v.description), n
        assert w.type == {"Real": "Float64", "Integer": "Int32"}[v.type]
    old_md = read_model_description(str(fmi2))
    assert [(u.variable.name, [d.name for d in u.dependencies]) for u in md.outputs] == \
        [(u.variable.name, [d.name for d in u.dependencies]) for u in old_md.outputs]
    assert [u.variable.name for u in md.initialUnknowns] == \
        [u.variable.name for u in old_md.initialUnknowns]


def test_the_two_sets_share_no_module_name(fmu_dir, fmi3_dir):
    """Both sets load into one process (a mixed system): a module both shipped would be
    imported once, and one set would run the other's code."""
    def modules(path: Path) -> set[str]:
        with zipfile.ZipFile(path) as archive:
            return {n for n in archive.namelist()
                    if n.startswith("resources/qcs_") and n.endswith(".py")}

    fmi2 = [modules(fmu_dir / f"{n}.fmu") for n in NAMES]
    fmi3 = [modules(fmi3_dir / f"{n}.fmu") for n in NAMES]
    every = [m for s in fmi2 + fmi3 for m in s]
    assert len(every) == len(set(every))


def _plant_input() -> np.ndarray:
    """Hover thrust for 0.2 s, then rotor 1 up (a roll) and a push along +X."""
    names = ["time", *ROTOR_COMMANDS, *DISTURBANCE_FORCES]
    rows = [(0.0, *[600.0] * 4, 0.0, 0.0, 0.0), (0.2, *[600.0] * 4, 0.0, 0.0, 0.0),
            (0.2, 650.0, 600.0, 600.0, 600.0, 1.0, 0.0, 0.0),
            (1.0, 650.0, 600.0, 600.0, 600.0, 1.0, 0.0, 0.0)]
    return np.array(rows, dtype=[(n, float) for n in names])


def _controller_input() -> np.ndarray:
    """A measured state drifting from the reference: below it, pitching up."""
    return np.array([(0.0, 0.0, 0.0), (1.0, -0.2, 0.1)],
                    dtype=[("time", float), ("z", float), ("theta", float)])


CASES = {
    "QuadrotorPlant": (_plant_input, ["z", "phi", "x_dot", "E", "saturated_steps"]),
    "IdaPbcController": (_controller_input, ["Omega2_1", "Omega2_3", "H_d"]),
    "BacksteppingController": (_controller_input, ["Omega2_1", "Omega2_2", "U1"]),
    "ReferenceTrajectory": (lambda: None, ["x_ref", "z_ref_dot", "psi_ref_ddot"]),
    "ForcePulses": (lambda: None, ["F_x"]),
}


@pytest.mark.parametrize("name", NAMES)
def test_each_fmi3_block_runs_alone_in_fmpy_as_its_fmi2_twin(name, fmu_dir, fmi3_dir,
                                                             tmp_path, monkeypatch):
    """fmpy.simulate_fmu (its own FMI 3.0 master) with inputs: the outputs move, and they are
    those of the FMI 2.0 FMU bit for bit (one block, one step size, the same Python code)."""
    monkeypatch.setenv("TMPDIR", str(tmp_path))  # simulate_fmu leaves its unzip folders
    make_input, outputs = CASES[name]
    stop = 5.0 if name == "ForcePulses" else 1.0  # the first pulse starts at 4 s
    runs = [simulate_fmu(str(folder / f"{name}.fmu"), stop_time=stop, output_interval=1e-2,
                         input=make_input(), output=outputs)
            for folder in (fmu_dir, fmi3_dir)]
    fmi2, fmi3 = runs
    assert fmi3["time"][-1] == pytest.approx(stop)
    for column in outputs:
        assert np.array_equal(fmi3[column], fmi2[column]), column
    moving = outputs[:-1] if name == "QuadrotorPlant" else outputs
    assert all(np.ptp(fmi3[c]) > 0 for c in moving), "a signal the input should move is flat"


def test_the_fmi3_plant_saves_and_restores_its_state(fmi3_dir, tmp_path):
    """canGetAndSetFMUState and canSerializeFMUState, as the FMI 3.0 FMU declares them: step on
    from a saved state, restore it (also from its bytes), step again: the same outputs."""
    from fmpy import extract
    from fmpy.fmi3 import FMU3Slave

    path = fmi3_dir / "QuadrotorPlant.fmu"
    md = read_model_description(str(path))
    refs = {v.name: v.valueReference for v in md.modelVariables}
    plant = FMU3Slave(guid=md.guid, unzipDirectory=extract(str(path), unzipdir=tmp_path / "u"),
                      modelIdentifier="QuadrotorPlant", instanceName="plant")
    plant.instantiate()
    try:
        plant.enterInitializationMode(startTime=0.0)
        plant.exitInitializationMode()
        plant.setFloat64([refs[n] for n in ROTOR_COMMANDS], [620.0, 600.0, 600.0, 600.0])
        t = 0.0
        for _ in range(100):
            plant.doStep(t, 1e-3)
            t += 1e-3
        outputs = [refs[n] for n in ("z", "phi", "phi_dot", "time")]

        def step_on(start: float) -> list[float]:
            now = start
            for _ in range(50):
                plant.doStep(now, 1e-3)
                now += 1e-3
            return plant.getFloat64(outputs)

        saved = plant.getFMUState()
        first = step_on(t)
        plant.setFMUState(saved)
        assert step_on(t) == first
        plant.setFMUState(plant.deserializeFMUState(plant.serializeFMUState(saved)))
        assert step_on(t) == first
        assert first[3] == pytest.approx(0.15) and first[1] != 0.0  # time, and it rolls
        plant.freeFMUState(saved)
        plant.terminate()
    finally:
        plant.freeInstance()


HOSTILE = """
import sys
from fmpy import extract, read_model_description
from fmpy.fmi3 import FMU3Slave
path = sys.argv[1]
md = read_model_description(path)
refs = {v.name: v.valueReference for v in md.modelVariables}
said = []
slave = FMU3Slave(guid=md.guid, unzipDirectory=extract(path), modelIdentifier="ForcePulses",
                  instanceName="pulses")
slave.instantiate(loggingOn=True, logMessage=lambda env, status, cat, msg: said.append(msg))
def attempt(call):
    try:
        call()
        print("accepted")
    except Exception as error:
        print("refused", type(error).__name__)
attempt(lambda: slave.setFloat64([refs["time"]], [1.0]))
attempt(lambda: slave.doStep(0.0, 1e-3))
slave.enterInitializationMode()
slave.exitInitializationMode()
attempt(lambda: slave.getInt32([refs["F_x"]]))
slave.doStep(0.0, 1e-3)  # still usable after the refusals
print("time", slave.getFloat64([refs["time"]])[0])
slave.terminate()
slave.freeInstance()
print("\\n".join(m.decode() for m in said if b"pulses:" in m))
"""


def test_the_fmi3_block_refuses_bad_calls_by_name_and_survives_them(fmi3_dir, tmp_path):
    """Wrong calls get fmi3Fatal (no front library), a message in FMI 3.0's words, and leave
    the instance usable; the process then exits cleanly (pythonfmu3's references kept)."""
    import subprocess
    import sys

    done = subprocess.run([sys.executable, "-c", HOSTILE, str(fmi3_dir / "ForcePulses.fmu")],
                          capture_output=True, text=True, timeout=120,
                          env={"TMPDIR": str(tmp_path), "PATH": "/usr/bin:/bin"})
    assert done.returncode == 0, done.stderr[-2000:]
    lines = done.stdout.splitlines()
    assert lines[:3] == ["refused FMICallException"] * 3
    assert lines[3] == "time 0.001"
    said = "\n".join(lines[4:])
    time = _variables(fmi3_dir / "ForcePulses.fmu")["time"].valueReference
    assert (f"valueReference {time} is time, the independent variable: read it with "
            "fmi3GetFloat64; it cannot be set") in said
    assert "F_x is a Float64; read it with fmi3GetFloat64" in said
    assert ("fmi3DoStep in state instantiated (after fmi3InstantiateCoSimulation or "
            "fmi3Reset): FMI 3.0 allows it only in state stepComplete") in said
