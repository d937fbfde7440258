"""What an output folder holds before a run writes into it: an earlier run's results (which the
run replaces, and `quadcosim run` says so), or files no run wrote (which it refuses to mix
with, so that a mistyped --output never lands in a folder of unrelated files)."""

import json
import shutil
import sys
from collections.abc import Callable
from pathlib import Path

from quadcosim.orchestrator.studies.folder_lock import LOCK_NAME

RUN_FILES = ("results.csv", "summary.json")  # what a run writes, and replaces
# Beside them in a run's folder: the lock, a summary on its way to disk, and what `quadcosim
# plot` and `quadcosim animate` draw from the run into its folder.
RUN_SIDE_FILES = (LOCK_NAME, ".summary.json.part")
DRAWN_SUFFIXES = (".png", ".gif", ".mp4")
SHOWN_AT_MOST = 5
STUDY_TABLE = "table.json"  # the study's record: its runs, in its order
STUDY_RECORD = (STUDY_TABLE, "table.md", "report.md")  # what a study writes after its runs


def earlier_results(folder: Path) -> list[str]:
    """The files of an earlier run in `folder` (results.csv, summary.json), which a run there
    replaces.

    Parameters
    ----------
    folder : Path
        An output folder, which may not exist.

    Returns
    -------
    list of str
        Their names; empty for a new or empty folder.
    """
    return [name for name in RUN_FILES
            if (Path(folder) / name).is_file() or (Path(folder) / name).is_symlink()]


def foreign_entries(folder: Path) -> list[str]:
    """The entries of `folder` that no run wrote (a subfolder, a document, another tool's
    output); sorted, folders with a trailing '/'.

    Parameters
    ----------
    folder : Path
        An output folder, which may not exist.

    Returns
    -------
    list of str
        Their names; empty when the folder is missing, empty or holds only a run's files.
    """
    folder = Path(folder)
    if not folder.is_dir():
        return []
    return sorted(f"{entry.name}/" if entry.is_dir() else entry.name
                  for entry in folder.iterdir()
                  if entry.name not in RUN_FILES + RUN_SIDE_FILES
                  and not (entry.is_file() and entry.suffix.lower() in DRAWN_SUFFIXES))


def study_runs(folder: Path) -> list[Path]:
    """The run folders of a study folder (`quadcosim study --output FOLDER`): the runs its
    table.json names, in the table's order; without a readable table (a study stopped before
    writing it), its subfolders holding a results.csv, in name order; [folder] itself when it
    holds a results.csv.

    Parameters
    ----------
    folder : Path
        A run's folder or a study's.

    Returns
    -------
    list of Path
        The runs; [folder] when it is a run's, or holds no run at all.
    """
    folder = Path(folder)
    if (folder / "results.csv").is_file() or not folder.is_dir():
        return [folder]
    runs = [folder / name for name in _tabled_runs(folder)
            if (folder / name / "results.csv").is_file()]
    if not runs:
        runs = sorted(p for p in folder.iterdir() if (p / "results.csv").is_file())
    return runs or [folder]


def _tabled_runs(folder: Path) -> list[str]:
    """The run folder names a study's table.json lists, in its order; [] without one."""
    try:
        table = json.loads((folder / STUDY_TABLE).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return []
    if not isinstance(table, dict):
        return []
    # A name is a run folder's, directly in the study folder: never a path out of it.
    return [name for name in table if isinstance(name, str) and name == Path(name).name
            and name not in ("", ".", "..")]


def study_leftovers(folder: Path, runs: list[str], figures: tuple[str, ...]) -> list[str]:
    """What an earlier study left in `folder` that the study about to write there does not
    make, and that would mix with it: run folders not among `runs` (holding nothing but a
    run's files and drawings) and drawings not among `figures` (an animation of the earlier
    runs). Sorted, folders with a trailing '/'.

    Parameters
    ----------
    folder : Path
        The study's output folder, which may not exist.
    runs : list of str
        The run folder names of this study.
    figures : tuple of str
        The file names of the figures this study draws (they are overwritten, not left over).

    Returns
    -------
    list of str
        Their names; a subfolder holding other files is not among them (it is left alone).
    """
    folder = Path(folder)
    if not folder.is_dir():
        return []
    leftovers = []
    for entry in folder.iterdir():
        if entry.is_symlink():
            continue
        if entry.is_dir() and entry.name not in runs and _only_run_files(entry):
            leftovers.append(f"{entry.name}/")
        elif entry.is_file() and _drawn(entry) and entry.name not in figures:
            leftovers.append(entry.name)
    return sorted(leftovers)


def _drawn(path: Path) -> bool:
    return path.suffix.lower() in DRAWN_SUFFIXES


def _only_run_files(folder: Path) -> bool:
    """Whether `folder` is a finished run's: a results.csv or summary.json, and besides them
    only drawings (a lock is a run still going, or one to look at: left alone)."""
    entries = list(folder.iterdir())
    return (any(entry.name in RUN_FILES for entry in entries)
            and all(entry.is_file() and not entry.is_symlink()
                    and (entry.name in RUN_FILES or _drawn(entry)) for entry in entries))


def remove_leftovers(folder: Path, names: list[str]) -> None:
    """Remove the entries `names` (from study_leftovers, or STUDY_RECORD) of `folder`.

    Parameters
    ----------
    folder : Path
        The study's output folder.
    names : list of str
        Entry names; a trailing '/' marks a run folder.
    """
    for name in names:
        path = Path(folder) / name.rstrip("/")
        if name.endswith("/"):
            shutil.rmtree(path)
        else:
            path.unlink(missing_ok=True)


def note_on_stderr(text: str) -> None:
    """Print a note for the user on stderr, where `quadcosim run` says it replaces results.

    Parameters
    ----------
    text : str
        The note, 'note: ...'.
    """
    print(text, file=sys.stderr)


def clear_earlier_study(folder: Path, runs: list[str], figures: tuple[str, ...],
                        note: Callable[[str], object] = note_on_stderr) -> None:
    """Before a study writes into `folder`: remove, saying so, what an earlier study left there
    that this one does not make (study_leftovers), which would otherwise be drawn or flown as
    part of it; and the earlier table and report, so that a study stopped before writing its
    own leaves no record naming other runs.

    Parameters
    ----------
    folder : Path
        The study's output folder.
    runs : list of str
        The run folder names of this study.
    figures : tuple of str
        The figures this study draws.
    note : callable
        Told the note naming what is removed, when anything is.
    """
    if leftovers := study_leftovers(folder, runs, figures):
        note(f"note: {folder} holds an earlier study's {shown(leftovers)}, not part of this "
             "study: removed")
        remove_leftovers(folder, leftovers)
    remove_leftovers(folder, list(STUDY_RECORD))


def shown(names: list[str]) -> str:
    """Names for a message: at most SHOWN_AT_MOST, and how many more there are.

    Parameters
    ----------
    names : list of str
        The names, in the order to show them.

    Returns
    -------
    str
        'a, b, c' or 'a, b, c, d, e and 3 more'.
    """
    more = len(names) - SHOWN_AT_MOST
    return ", ".join(names[:SHOWN_AT_MOST]) + (f" and {more} more" if more > 0 else "")
