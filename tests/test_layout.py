"""The import rules of docs/internals.md hold: the blocks never import the orchestrator, the
engine imports nothing from the studies or the CLI, the field-neutral helpers import no block,
and no module edits sys.path."""

import ast
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
# import name -> folder, as pyproject.toml's package-dir maps them
FOLDERS = {
    "quadcosim.plant": REPO / "plant",
    "quadcosim.controllers": REPO / "controllers",
    "quadcosim.fmu_wrappers": REPO / "fmu_wrappers",
    "quadcosim.orchestrator": REPO / "orchestrator",
    "quadcosim.benchmarks": REPO / "benchmarks",
}


def modules() -> dict[str, Path]:
    """Every project module by import name."""
    found = {}
    for package, folder in {"quadcosim": REPO / "quadcosim", **FOLDERS}.items():
        for path in folder.rglob("*.py"):
            parts = path.relative_to(folder).with_suffix("").parts
            name = ".".join((package, *parts)).removesuffix(".__init__")
            found[name] = path
    return found


def imports(path: Path) -> set[str]:
    """Every module `path` imports, at any depth of its code."""
    names = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            names.add(node.module)
    return names


# (importer prefix, forbidden prefix, why)
RULES = [
    ("quadcosim.plant", "quadcosim.orchestrator", "a block knows nothing of the orchestrator"),
    ("quadcosim.controllers", "quadcosim.orchestrator",
     "a block knows nothing of the orchestrator"),
    ("quadcosim.plant", "quadcosim.fmu_wrappers", "the physics does not know its FMU wrapper"),
    ("quadcosim.controllers", "quadcosim.fmu_wrappers", "a law does not know its FMU wrapper"),
    ("quadcosim.orchestrator.engine", "quadcosim.orchestrator.studies",
     "the engine runs any system without the studies"),
    ("quadcosim.orchestrator.engine", "quadcosim.orchestrator.cli",
     "the engine runs without the command line"),
    ("quadcosim.orchestrator.studies", "quadcosim.orchestrator.cli",
     "the studies are a library the command line uses"),
    ("quadcosim.orchestrator", "quadcosim.plant", "the orchestrator knows blocks only as FMUs"),
    ("quadcosim.orchestrator", "quadcosim.controllers",
     "the orchestrator knows blocks only as FMUs"),
]
HELPERS = ("quadcosim.errors", "quadcosim.quantity", "quadcosim.hotpaths")


def test_every_mapped_folder_holds_modules():
    found = modules()
    for package in FOLDERS:
        assert package in found, f"{package} has no __init__.py"


@pytest.mark.parametrize("importer, forbidden, why", RULES)
def test_imports_go_one_way(importer, forbidden, why):
    offenders = [f"{name} imports {target}"
                 for name, path in modules().items()
                 if name == importer or name.startswith(importer + ".")
                 for target in imports(path)
                 if target == forbidden or target.startswith(forbidden + ".")]
    assert not offenders, f"{why}: {offenders}"


def test_field_neutral_helpers_import_no_block():
    found = modules()
    for helper in HELPERS:
        project = {t for t in imports(found[helper]) if t.startswith("quadcosim.")}
        assert project <= set(HELPERS), f"{helper} imports {project - set(HELPERS)}"


def test_no_module_edits_sys_path():
    offenders = [str(path.relative_to(REPO)) for path in modules().values()
                 if "sys.path" in path.read_text(encoding="utf-8")]
    assert not offenders, f"edit no sys.path (install the package instead): {offenders}"
