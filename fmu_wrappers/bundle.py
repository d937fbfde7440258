"""Collect the project modules an FMU needs and rename them so they are unique to that FMU.

pythonfmu FMUs share the host interpreter's `sys.modules`: two FMUs that both ship `plant`, or
an FMU shipping `plant` into a host that has imported the project's `plant`, would silently run
whichever was imported first. So every bundled module is renamed `qcs_<digest>_<pkg>_<module>`,
the digest being a hash of all bundled sources, and its project imports are rewritten to match.
Project modules may only import each other as `from <package>.<module> import names`.
"""

import hashlib
import importlib.util
import re
from dataclasses import dataclass
from pathlib import Path

PROJECT_PACKAGES = ("plant", "controllers", "fmu_wrappers", "orchestrator")
_IMPORT = re.compile(
    r"^(?P<indent>[ \t]*)(?:from|import)\s+(?P<module>(?:"
    + "|".join(PROJECT_PACKAGES)
    + r")(?:\.\w+)*)\b(?P<rest>.*)$",
    re.M,
)
_FROM_MODULE = re.compile(r"^\s*import\s")


class BundleError(Exception):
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


def _project_imports(module: str, text: str) -> list[str]:
    found = []
    for match in _IMPORT.finditer(text):
        target, rest = match["module"], match["rest"]
        if "." not in target or not _FROM_MODULE.match(rest):
            raise BundleError(
                f"{module}: write project imports as 'from package.module import names' "
                f"(found: {match.group(0).strip()!r})"
            )
        found.append(target)
    return found


def collect(root_module: str) -> dict[str, str]:
    """Every project module reachable from `root_module` by import, with its source."""
    sources: dict[str, str] = {}
    pending = [root_module]
    while pending:
        module = pending.pop()
        if module in sources:
            continue
        sources[module] = _source(module)
        pending += _project_imports(module, sources[module])
    return sources


def bundle(root_module: str, extra: str = "") -> Bundle:
    """Rename and rewrite the modules of one FMU; `extra` (e.g. build options) enters the
    digest."""
    sources = collect(root_module)
    h = hashlib.sha256(extra.encode())
    for module in sorted(sources):
        h.update(module.encode() + b"\0" + sources[module].encode() + b"\0")
    digest = h.hexdigest()
    prefix = f"qcs_{digest[:10]}"

    def unique(module: str) -> str:
        return f"{prefix}_{module.replace('.', '_')}"

    def rewrite(text: str) -> str:
        return _IMPORT.sub(
            lambda m: f"{m['indent']}from {unique(m['module'])}{m['rest']}", text
        )

    files = {f"{unique(m)}.py": rewrite(text) for m, text in sources.items()}
    return Bundle(digest, unique(root_module), files)
