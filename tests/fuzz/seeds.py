"""The real inputs the fuzz suite damages: SSP archives written by the project's own writer
(the paper loop as `quadcosim export-ssp` writes it, and a loop of the third-party C FMUs with
one component's values moved into a .ssv file) and the paper's scenario JSON."""

import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

from quadcosim.orchestrator.engine.ssp import NAMESPACES, SSD_NAME, write_ssp
from quadcosim.orchestrator.engine.system import (
    Component,
    Connection,
    Endpoint,
    Experiment,
    LinearTransformation,
    System,
)
from quadcosim.orchestrator.studies.scenarios import PAPER, closed_loop, load_scenario
from tests.fuzz.mutations import entries, pack

SSV_ENTRY = "resources/gear.ssv"


def paper_ssp(fmu_dir: Path, out: Path) -> bytes:
    """The paper loop with IDA-PBC, as `quadcosim export-ssp --controller idapbc` writes it."""
    system = closed_loop(load_scenario(PAPER), fmu_dir, "idapbc").with_experiment(stop=0.05)
    return write_ssp(system, out / "paper.ssp").read_bytes()


def c_loop_ssp(c_fmus: dict[str, Path], out: Path) -> bytes:
    """Counter -> Integrator -> Integrator (scaled) and a Gear, with values of every type; the
    Gear's values in a .ssv file, as other tools write them."""
    system = System(
        [Component("count", c_fmus["Counter"], {"increment": 2}),
         Component("a", c_fmus["Integrator"], {"k": 0.5, "x0": 1.0}),
         Component("b", c_fmus["Integrator"], {}),
         Component("gear", c_fmus["Gear"], {"initial": 2, "cycle_every": 3})],
        [Connection(Endpoint("a", "x"), Endpoint("b", "u"), LinearTransformation(2.0, 0.5))],
        Experiment(0.0, 0.1, 0.01), "c_loop")
    archive = write_ssp(system, out / "c_loop.ssp").read_bytes()
    return _values_into_ssv(archive, "gear")


def _values_into_ssv(archive: bytes, component: str) -> bytes:
    """The archive with `component`'s inline parameter set moved into SSV_ENTRY."""
    items = entries(archive)
    ssd = next(k for k, (info, _) in enumerate(items) if info.filename == SSD_NAME)
    root = ET.fromstring(items[ssd][1])
    element = root.find(f"ssd:System/ssd:Elements/ssd:Component[@name='{component}']",
                        NAMESPACES)
    binding = element.find("ssd:ParameterBindings/ssd:ParameterBinding", NAMESPACES)
    values = binding.find("ssd:ParameterValues", NAMESPACES)
    parameter_set = values.find("ssv:ParameterSet", NAMESPACES)
    binding.remove(values)
    binding.set("source", SSV_ENTRY)
    items[ssd] = (items[ssd][0], ET.tostring(root, encoding="UTF-8", xml_declaration=True))
    ssv = zipfile.ZipInfo(SSV_ENTRY, date_time=(1980, 1, 1, 0, 0, 0))
    ssv.compress_type = zipfile.ZIP_DEFLATED
    items.append((ssv, ET.tostring(parameter_set, encoding="UTF-8", xml_declaration=True)))
    return pack(items)


def paper_scenario() -> bytes:
    return PAPER.read_bytes()
