"""What an output folder holds before a run writes into it: an earlier run's results (which the
run replaces, and `quadcosim run` says so), or files no run wrote (which it refuses to mix
with, so that a mistyped --output never lands in a folder of unrelated files)."""

from pathlib import Path

from quadcosim.orchestrator.studies.folder_lock import LOCK_NAME

RUN_FILES = ("results.csv", "summary.json")  # what a run writes, and replaces
# Beside them in a run's folder: the lock, a summary on its way to disk, and what `quadcosim
# plot` and `quadcosim animate` draw from the run into its folder.
RUN_SIDE_FILES = (LOCK_NAME, ".summary.json.part")
DRAWN_SUFFIXES = (".png", ".gif", ".mp4")
SHOWN_AT_MOST = 5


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
    """The run folders of a study folder (`quadcosim study --output FOLDER`): its subfolders
    holding a results.csv, in name order; [folder] itself when it holds one.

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
    runs = sorted(p for p in folder.iterdir() if (p / "results.csv").is_file())
    return runs or [folder]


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
