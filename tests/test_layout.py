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


# The one edit allowed: undoing pythonfmu's, documented in docs/internals.md.
SYS_PATH_WORKAROUNDS = {("quadcosim.orchestrator.engine.fmu", "forget_removed_resource_folders")}


def _edits(node: ast.AST) -> bool:
    """Whether `node` changes sys.path: an assignment to it, or a call that changes a list."""
    if isinstance(node, (ast.Assign, ast.AugAssign)):
        targets = node.targets if isinstance(node, ast.Assign) else [node.target]
        return any("sys.path" in ast.unparse(t) for t in targets)
    return (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute)
            and ast.unparse(node.func.value) == "sys.path"
            and node.func.attr in {"insert", "append", "extend", "remove", "pop", "clear"})


def sys_path_edits(path: Path) -> list[str]:
    """The functions of `path` that change sys.path ("<module>" for its top level)."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    functions = [n for n in ast.walk(tree) if isinstance(n, ast.FunctionDef | ast.AsyncFunctionDef)]
    inside = {id(node): f.name for f in functions for node in ast.walk(f)}
    return sorted({inside.get(id(node), "<module>") for node in ast.walk(tree) if _edits(node)})


def test_no_module_edits_sys_path():
    offenders = [f"{name}: {function}" for name, path in modules().items()
                 for function in sys_path_edits(path)
                 if (name, function) not in SYS_PATH_WORKAROUNDS]
    assert not offenders, f"edit no sys.path (install the package instead): {offenders}"


def test_the_check_finds_an_edit(tmp_path):
    script = tmp_path / "m.py"
    script.write_text("import sys\nsys.path += ['y']\ndef f():\n    sys.path.insert(0, 'x')\n")
    assert sys_path_edits(script) == ["<module>", "f"]
