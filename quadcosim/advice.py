"""Advice that fits where the user is: `make fmus` only works in the source tree, so a user of
an installed package, or one working in another folder, is told the option that helps there.
"""

from pathlib import Path

FMU_FOLDER_ADVICE = ("give --fmu-dir DIR (or set QUADCOSIM_FMU_DIR=DIR) for a folder of built "
                     "FMUs; `python -m quadcosim.fmu_wrappers build --out DIR` builds them")
SSP_ADVICE = "`quadcosim export-ssp -o FILE.ssp` writes the paper loop's"


def source_tree() -> Path | None:
    """The source tree this package runs from (an editable install, as `make venv` makes).

    Returns
    -------
    Path or None
        The folder of pyproject.toml and the Makefile; None for an installed package.
    """
    tree = Path(__file__).resolve().parents[1]
    return tree if (tree / "pyproject.toml").is_file() and (tree / "Makefile").is_file() else None


def make_advice(target: str, elsewhere: str) -> str:
    """`run make TARGET` inside the source tree; `elsewhere` (and the make command with the
    tree's folder, when there is one) outside it.

    Parameters
    ----------
    target : str
        The Makefile target that does the job ("fmus", "ssp").
    elsewhere : str
        What helps a user outside the source tree, as a clause ("give --fmu-dir DIR ...").

    Returns
    -------
    str
        A clause to put in a message, starting lowercase.
    """
    tree = source_tree()
    if tree is None:
        return elsewhere
    here = Path.cwd().resolve()
    if here == tree:
        return f"run `make {target}`"
    return f"{elsewhere}; or run `make -C {tree} {target}`"


def fmu_build_advice() -> str:
    """How to get the project's built FMUs, from where the user is (see make_advice).

    Returns
    -------
    str
        A clause to put in a message.
    """
    return make_advice("fmus", FMU_FOLDER_ADVICE)
