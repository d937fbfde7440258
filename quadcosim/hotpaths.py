"""Functions compiled from source text, for the hot paths that splice one formula into several
functions (plant/dynamics.py, controllers/design_model.py, controllers/idapbc.py): there a
Python call costs as much as ten float operations, so a formula that two functions need is
written once, as text, and spliced into both instead of being called."""

import linecache
from collections.abc import Callable


def compiled_function(name: str, source: str, module: str, namespace: dict[str, object],
                      variant: str = "") -> Callable:
    """The function `name` that `source` defines, with `namespace` as its globals (and
    `module` as its __name__); its lines are registered with linecache, so that tracebacks,
    debuggers and inspect.getsource show them. Variants of one function compiled from different
    texts need their own `variant` label: the text is filed under module, name and variant."""
    filename = f"<{module}.{name}{f'[{variant}]' if variant else ''}>"
    linecache.cache[filename] = (len(source), None, source.splitlines(True), filename)
    scope = {"__name__": module, **namespace}
    exec(compile(source, filename, "exec"), scope)
    return scope[name]
