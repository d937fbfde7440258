"""Collect the project modules an FMU needs and rename them so they are unique to that FMU.

pythonfmu FMUs share the host interpreter's `sys.modules`: two FMUs that both ship
`quadcosim.plant.dynamics`, or an FMU shipping it into a host that has imported the project,
would silently run whichever was imported first. So every bundled module is renamed
`qcs_<digest>_<package>_<module>`, the digest being a hash of all bundled sources. What an FMU
carries is read from the imports (each module's syntax tree), starting at its wrapper; project
modules import each other as `from quadcosim.<package>.<module> import names`.
"""

import ast
import hashlib
import importlib.util
from dataclasses import dataclass
from pathlib import Path

from quadcosim.errors import SetupError

PROJECT = "quadcosim"


class BundleError(SetupError):
    """A project import the bundler cannot rewrite."""


@dataclass(frozen=True)
class Bundle:
    digest: str  # sha256 over every bundled source, hex
    script: str  # module name of the slave script (the wrapper module renamed)
    files: dict[str, str]  # file name -> rewritten source


def _source(module: str) -> str:
    spec = importlib.util.find_spec(module)
    if spec is None or spec.origin is None:
        raise BundleError(f"cannot find project module {module!r}")
    return Path(spec.origin).read_text(encoding="utf-8")


def _project_imports(module: str, text: str) -> list[tuple[int, str]]:
    """(line number, module) of each project import in `text`, read from its syntax tree."""
    found = []
    for node in ast.walk(ast.parse(text, filename=module)):
        if isinstance(node, ast.Import) and any(
                alias.name.split(".")[0] == PROJECT for alias in node.names):
            raise BundleError(f"{module}:{node.lineno}: write project imports as "
                              f"'from {PROJECT}.package.module import names'")
        if not isinstance(node, ast.ImportFrom):
            continue
        target = node.module or ""
        if node.level or target == PROJECT:
            raise BundleError(f"{module}:{node.lineno}: write project imports as "
                              f"'from {PROJECT}.package.module import names' (absolute, from "
                              f"the module itself)")
        if target.startswith(PROJECT + "."):
            found.append((node.lineno, target))
    return found


def collect(root_module: str, root_source: str | None = None,
            substitutes: dict[str, str] | None = None) -> dict[str, str]:
    """Every project module reachable from `root_module` by import, with its source;
    `root_source` is the root's text when it is a file outside the package (a user's block);
    `substitutes` maps a module to the one whose source it gets (the FMI 3.0 binding)."""
    substitutes = substitutes or {}
    sources: dict[str, str] = {} if root_source is None else {root_module: root_source}
    pending = [root_module]
    if root_source is not None:
        pending = [target for _, target in _project_imports(root_module, root_source)]
    while pending:
        module = pending.pop()
        if module in sources:
            continue
        sources[module] = _source(substitutes.get(module, module))
        pending += [target for _, target in _project_imports(module, sources[module])]
    return sources


def bundle(root_module: str, extra: str = "", root_source: str | None = None,
           substitutes: dict[str, str] | None = None) -> Bundle:
    """Rename and rewrite the modules of one FMU; `extra` (e.g. build options) enters the
    digest, `root_source` is the root's text when it is a file outside the package,
    `substitutes` as for `collect`."""
    sources = collect(root_module, root_source, substitutes)
    h = hashlib.sha256(extra.encode())
    for module in sorted(sources):
        h.update(module.encode() + b"\0" + sources[module].encode() + b"\0")
    digest = h.hexdigest()
    prefix = f"qcs_{digest[:10]}"

    def unique(module: str) -> str:
        return f"{prefix}_{module.removeprefix(PROJECT + '.').replace('.', '_')}"

    def rewrite(module: str, text: str) -> str:
        lines = text.splitlines(keepends=True)
        for number, target in _project_imports(module, text):
            line = lines[number - 1]
            lines[number - 1] = line.replace(f"from {target} ", f"from {unique(target)} ", 1)
            if lines[number - 1] == line:
                raise BundleError(f"{module}:{number}: put 'from {target}' on one line")
        return "".join(lines)

    files = {f"{unique(m)}.py": rewrite(m, text) for m, text in sources.items()}
    return Bundle(digest, unique(root_module), files)
