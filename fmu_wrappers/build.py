"""Build the project's FMUs: bundle, pythonfmu, modelDescription completion, validation.

`make fmus` and the tests call `build_all`; one FMU is `build(spec, out_dir)`.
"""

import importlib
import importlib.util
import io
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

import pythonfmu
from fmpy.validation import validate_fmu

from quadcosim.errors import RunFailure
from quadcosim.fmu_wrappers import bundle as bundler
from quadcosim.fmu_wrappers import model_description, pythonfmu_front
from quadcosim.fmu_wrappers.bundle import bundle
from quadcosim.fmu_wrappers.catalog import CATALOG, FmuSpec, spec_for_file
from quadcosim.fmu_wrappers.model_description import complete, stable_guid

FMU_VERSION = "0.1.0"
FIXED_DATE = (1980, 1, 1, 0, 0, 0)  # zip timestamps: the same source gives the same archive


# Every block can vary its step, save and restore its state (serialized too) and be
# instantiated many times in one process; FLAGS are pythonfmu's command-line switches for the
# options that are off by default.
OPTIONS = {
    "canHandleVariableCommunicationStepSize": True,
    "canGetAndSetFMUstate": True,
    "canSerializeFMUstate": True,
    "canBeInstantiatedOnlyOncePerProcess": False,
}
FLAGS = {"canGetAndSetFMUstate": "--handle-state", "canSerializeFMUstate": "--serialize-state"}


class BuildError(RunFailure):
    """pythonfmu failed to build an FMU."""


def expected_guid(spec: FmuSpec) -> str:
    """The GUID an up-to-date build of `spec` carries."""
    return stable_guid(_bundle(spec).digest)


def _build_code() -> str:
    """The sources that shape an archive without being bundled into it (this module, the
    modelDescription completion and the bundler that renames the modules): a change to them
    makes every FMU stale."""
    return "".join(Path(m.__file__).read_text(encoding="utf-8")
                   for m in (sys.modules[__name__], model_description, bundler, pythonfmu_front)
                   ) + pythonfmu_front.SOURCE.read_text(encoding="utf-8")


def _bundle(spec: FmuSpec):
    extra = (f"{pythonfmu.__version__}|{FMU_VERSION}|{sorted(OPTIONS.items())}|"
             f"{_build_code()}")
    source = None if spec.path is None else spec.path.read_text(encoding="utf-8")
    return bundle(spec.module, extra, source)


def build(spec: FmuSpec, out_dir: Path) -> Path:
    """Build one FMU into out_dir and return its path."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    b = _bundle(spec)
    with tempfile.TemporaryDirectory(prefix="quadcosim_build_") as tmp:
        tmp_path = Path(tmp)
        for name, text in b.files.items():
            (tmp_path / name).write_text(text, encoding="utf-8")
        built = _pythonfmu_build(tmp_path / f"{b.script}.py",
                                 [tmp_path / name for name in b.files if name != f"{b.script}.py"],
                                 tmp_path / "out")
        target = out_dir / f"{spec.name}.fmu"
        _finish(built, target, _slave_class(spec), b.digest)
    return target


def _pythonfmu_build(script: Path, others: list[Path], dest: Path) -> Path:
    """pythonfmu's build, in a child process: it imports the script to find the slave class
    and leaves the script's folder on the importing process's module path (pythonfmu 0.7,
    builder.py), which would let the bundled copies shadow nothing here but linger."""
    flags = [FLAGS[option] for option, on in OPTIONS.items() if on and option in FLAGS]
    run = subprocess.run([sys.executable, "-m", "pythonfmu", "build", "-f", str(script), "-d",
                          str(dest), *flags, *map(str, others)], capture_output=True, text=True)
    built = sorted(dest.glob("*.fmu"))
    if run.returncode != 0 or len(built) != 1:
        raise BuildError(f"pythonfmu could not build {script.name}: "
                         f"{(run.stderr or run.stdout).strip()[-2000:]}")
    return built[0]


def _slave_class(spec: FmuSpec) -> type:
    """The slave class from the unbundled source: the same table of variables."""
    if spec.path is None:
        return getattr(importlib.import_module(spec.module), spec.name)
    loader = importlib.util.spec_from_file_location(f"quadcosim_user_{spec.module}", spec.path)
    module = importlib.util.module_from_spec(loader)
    loader.loader.exec_module(module)
    return getattr(module, spec.name)


def _finish(built: Path, target: Path, slave_class: type, digest: str) -> None:
    """Rewrite the archive with the completed modelDescription, the Linux front library and
    fixed timestamps."""
    with zipfile.ZipFile(built) as src:
        entries = {info.filename: src.read(info) for info in src.infolist()}
    pythonfmu_front.put_in_front(entries, slave_class.__name__, stable_guid(digest))
    entries["modelDescription.xml"] = complete(
        entries["modelDescription.xml"], slave_class.VARIABLES, slave_class.DIRECT_FEEDTHROUGH,
        digest, FMU_VERSION, getattr(slave_class.PARAMETERS, "SUBSTEP_RULES", ()),
    )
    write_archive(entries, target)


def write_archive(entries: dict[str, bytes], target: Path) -> None:
    """The FMU `target` holding `entries` (name -> bytes), with fixed timestamps and order."""
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", zipfile.ZIP_DEFLATED) as dst:
        for name in sorted(entries):
            info = zipfile.ZipInfo(name, FIXED_DATE)
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = 0o644 << 16
            dst.writestr(info, entries[name])
    target.write_bytes(buffer.getvalue())


def build_file(path: Path, out_dir: Path) -> tuple[Path, list[str]]:
    """Build a user's slave script as the project's own FMUs are built.

    Parameters
    ----------
    path : Path
        The slave script (`quadcosim new-controller` writes one).
    out_dir : Path
        Where `<ClassName>.fmu` goes.

    Returns
    -------
    tuple of (Path, list of str)
        The FMU and fmpy's list of validation problems (empty when clean).

    Raises
    ------
    SlaveScriptError
        For a file without exactly one slave class.
    """
    target = build(spec_for_file(path), out_dir)
    return target, validate_fmu(str(target))


def build_all(out_dir: Path, names: list[str] | None = None) -> dict[Path, list[str]]:
    """Build (every or the named) FMUs and validate each: path -> fmpy's list of problems."""
    report = {}
    for spec in CATALOG:
        if names and spec.name not in names:
            continue
        path = build(spec, out_dir)
        report[path] = validate_fmu(str(path))
    return report


def is_current(spec: FmuSpec, path: Path) -> bool:
    """True when `path` exists and was built from the current sources."""
    from fmpy import read_model_description

    path = Path(path)
    if not path.exists():
        return False
    try:
        return read_model_description(str(path)).guid == expected_guid(spec)
    except Exception:  # a corrupt or foreign file is simply not current
        return False
