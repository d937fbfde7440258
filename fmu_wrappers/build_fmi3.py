"""The FMI 3.0 export of the project's blocks: the same wrapper classes and the same bundle as
the FMI 2.0 build (build.py), built with pythonfmu3 into `fmus/fmi3/`.

The bundle swaps one module, the binding (binding.py -> binding_fmi3.py), so that TableSlave
derives from pythonfmu3's slave; pythonfmu3 finds its class by the text `(Fmi3Slave)`, which a
two-line slave script gives it. There is no front library (fmi2_guard.c is FMI 2.0's):
docs/internals.md, "FMI 3.0".
"""

import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

import pythonfmu3
from fmpy.validation import validate_fmu

from quadcosim.fmu_wrappers import model_description_fmi3
from quadcosim.fmu_wrappers.build import (
    FMU_VERSION,
    OPTIONS,
    BuildError,
    _build_code,
    _slave_class,
    write_archive,
)
from quadcosim.fmu_wrappers.bundle import Bundle, bundle
from quadcosim.fmu_wrappers.catalog import CATALOG, FmuSpec, spec_for_file
from quadcosim.fmu_wrappers.model_description import stable_guid

SUBSTITUTES = {"quadcosim.fmu_wrappers.binding": "quadcosim.fmu_wrappers.binding_fmi3"}
# pythonfmu3's switches for the options of build.OPTIONS that are off by default there.
FLAGS = {"canGetAndSetFMUstate": "--handle-state", "canSerializeFMUstate": "--serialize-state"}
SCRIPT = '''"""FMI 3.0 export of {name}: the block of {module}, unchanged."""

from {block} import {name} as Fmi3Slave


class {name}(Fmi3Slave):
    """{name} as an FMI 3.0 co-simulation slave (pythonfmu3)."""

    ARRAYS = {arrays!r}
'''
Q = "q = (x, y, z, phi, theta, psi): position of B (m) and ZYX Euler angles (rad)"
Q_DOT = "q_dot, the time derivative of q: velocity of B (m/s) and Euler angle rates (rad/s)"
OMEGA2 = "Commanded Omega^2 of rotors 1 to 4 (raw: the plant clamps them)"
STATE_ARRAYS = (("q", "x", 6, f"Plant state {Q}"), ("q_dot", "x_dot", 6, f"Plant state {Q_DOT}"))
# The array variant (fmus/fmi3/arrays/): one wire per signal bus in an FMI 3.0 diagram.
ARRAY_VARIANTS = {
    "QuadrotorPlant": (*STATE_ARRAYS, ("Omega2", "Omega2_1", 4, OMEGA2)),
    "IdaPbcController": (*STATE_ARRAYS, ("Omega2", "Omega2_1", 4, OMEGA2)),
    "BacksteppingController": (*STATE_ARRAYS, ("Omega2", "Omega2_1", 4, OMEGA2)),
}


def _bundle(spec: FmuSpec, arrays: tuple = ()) -> Bundle:
    """The FMI 2.0 build's bundle with the FMI 3.0 binding: its own digest, hence module
    names that collide neither with the FMI 2.0 set, nor with the other variant, nor with
    another FMU."""
    extra = (f"fmi3|{arrays!r}|{pythonfmu3.__version__}|{FMU_VERSION}|{sorted(OPTIONS.items())}|"
             f"{_build_code()}{Path(model_description_fmi3.__file__).read_text('utf-8')}"
             f"{Path(__file__).read_text('utf-8')}")
    source = None if spec.path is None else spec.path.read_text(encoding="utf-8")
    return bundle(spec.module, extra, source, SUBSTITUTES)


def expected_token(spec: FmuSpec, arrays: bool = False) -> str:
    """The instantiationToken an up-to-date FMI 3.0 build of `spec` (its array variant if
    `arrays`) carries."""
    return stable_guid(_bundle(spec, ARRAY_VARIANTS[spec.name] if arrays else ()).digest)


def build(spec: FmuSpec, out_dir: Path, arrays: bool = False) -> Path:
    """Build the FMI 3.0 FMU of one block into `out_dir` and return its path.

    Parameters
    ----------
    spec : FmuSpec
        The block, as for the FMI 2.0 build.
    out_dir : Path
        Where `<name>.fmu` goes (created if missing).
    arrays : bool
        The array variant (ARRAY_VARIANTS) rather than the scalar interface.

    Returns
    -------
    Path
        The FMU.

    Raises
    ------
    BuildError
        pythonfmu3 failed.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    layout = ARRAY_VARIANTS[spec.name] if arrays else ()
    b = _bundle(spec, layout)
    script = f"{b.script}_fmi3"
    files = {**b.files, f"{script}.py": SCRIPT.format(name=spec.name, module=spec.module,
                                                      block=b.script, arrays=layout)}
    with tempfile.TemporaryDirectory(prefix="quadcosim_build3_") as tmp:
        tmp_path = Path(tmp)
        for name, text in files.items():
            (tmp_path / name).write_text(text, encoding="utf-8")
        built = _pythonfmu3_build(tmp_path / f"{script}.py",
                                  [tmp_path / name for name in files if name != f"{script}.py"],
                                  tmp_path / "out")
        with zipfile.ZipFile(built) as src:
            entries = {info.filename: src.read(info) for info in src.infolist()}
    slave_class = _slave_class(spec)
    entries["modelDescription.xml"] = model_description_fmi3.complete(
        entries["modelDescription.xml"], slave_class.VARIABLES, slave_class.DIRECT_FEEDTHROUGH,
        stable_guid(b.digest), FMU_VERSION, OPTIONS, layout,
        getattr(slave_class.PARAMETERS, "SUBSTEP_RULES", ()))
    target = out_dir / f"{spec.name}.fmu"
    write_archive(entries, target)
    return target


def _pythonfmu3_build(script: Path, others: list[Path], dest: Path) -> Path:
    """pythonfmu3's build, in a child process (as build._pythonfmu_build, for the same
    reasons)."""
    flags = [FLAGS[option] for option, on in OPTIONS.items() if on and option in FLAGS]
    run = subprocess.run([sys.executable, "-m", "pythonfmu3", "build", "-f", str(script), "-d",
                          str(dest), *flags, *map(str, others)], capture_output=True, text=True)
    built = sorted(dest.glob("*.fmu"))
    if run.returncode != 0 or len(built) != 1:
        raise BuildError(f"pythonfmu3 could not build {script.name}: "
                         f"{(run.stderr or run.stdout).strip()[-2000:]}")
    return built[0]


def build_all(out_dir: Path, names: list[str] | None = None,
              arrays: bool = False) -> dict[Path, list[str]]:
    """Build (every or the named) FMI 3.0 FMUs, or the blocks of the array variant, and
    validate each: path -> fmpy's problems."""
    report = {}
    for spec in CATALOG:
        if (not names or spec.name in names) and (not arrays or spec.name in ARRAY_VARIANTS):
            path = build(spec, out_dir, arrays)
            report[path] = validate_fmu(str(path))
    return report


def build_file(path: Path, out_dir: Path) -> tuple[Path, list[str]]:
    """The FMI 3.0 FMU of a user's slave script and fmpy's problems with it (see
    build.build_file)."""
    target = build(spec_for_file(path), out_dir)
    return target, validate_fmu(str(target))


def is_current(spec: FmuSpec, path: Path, arrays: bool = False) -> bool:
    """True when the FMI 3.0 FMU at `path` (of the array variant if `arrays`) exists and was
    built from the current sources."""
    from fmpy import read_model_description

    path = Path(path)
    if not path.exists():
        return False
    try:
        return read_model_description(str(path)).guid == expected_token(spec, arrays)
    except Exception:  # a corrupt or foreign file is simply not current
        return False
