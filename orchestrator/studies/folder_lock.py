"""One live run or study per output folder: a lock file held while it writes there.

Two runs into one folder (two terminals, both on the default results/<controller>) would mix
one's results.csv with the other's summary.json. The lock is an flock(2) on `.quadcosim.lock`
in the folder, which names the holder (pid, what it runs, since when): the kernel releases it
on any exit, kill -9 included, so a lock file left by a dead process is taken over, with a
note, and never blocks a folder for good.
"""

import contextlib
import fcntl
import logging
import os
import socket
import time as clock
from collections.abc import Iterator
from pathlib import Path

from quadcosim.errors import SetupError

LOCK_NAME = ".quadcosim.lock"
_log = logging.getLogger(__name__)


class FolderInUseError(SetupError):
    """An output folder that a live run or study is writing in (exit 2)."""


@contextlib.contextmanager
def folder_lock(folder: Path, what: str) -> Iterator[None]:
    """Hold the lock of output folder `folder` for the duration of the `with`.

    Parameters
    ----------
    folder : Path
        The output folder (it must exist).
    what : str
        What holds it, as a refused run is told ("quadcosim run", "quadcosim study").

    Yields
    ------
    None

    Raises
    ------
    FolderInUseError
        When a live process holds the folder's lock; the message names the folder and the
        process.
    """
    fd = _acquire(Path(folder), what)
    try:
        yield
    finally:
        with contextlib.suppress(OSError):
            os.unlink(Path(folder) / LOCK_NAME)  # while held: no one else has it meanwhile
        os.close(fd)


def _acquire(folder: Path, what: str) -> int:
    path = folder / LOCK_NAME
    while True:
        fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW | os.O_CLOEXEC, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = _holder(fd)
            os.close(fd)
            raise FolderInUseError(
                f"the output folder {folder} is in use by {holder or 'another process'}; "
                "wait until it ends or choose another folder (--output)") from None
        if _same_file(fd, path):
            break
        os.close(fd)  # the holder removed the file as we opened it: lock the new one
    if previous := _holder(fd):
        _log.warning("note: %s was locked by %s, which ended without releasing it (killed?); "
                     "taken over", folder, previous)
    os.ftruncate(fd, 0)
    started = clock.strftime("%Y-%m-%d %H:%M:%S", clock.localtime())
    os.write(fd, f"{os.getpid()} {socket.gethostname()} {started} {what}\n".encode())
    return fd


def _same_file(fd: int, path: Path) -> bool:
    try:
        return os.fstat(fd).st_ino == os.stat(path, follow_symlinks=False).st_ino
    except FileNotFoundError:
        return False


def _holder(fd: int) -> str:
    """'process 1234 (quadcosim run on host, since ...)' from the lock file, '' if empty."""
    os.lseek(fd, 0, os.SEEK_SET)
    text = os.read(fd, 4096).decode("utf-8", "replace").strip()
    pid, _, rest = text.partition(" ")
    if not pid.isdigit():
        return ""
    host, _, rest = rest.partition(" ")
    day, _, rest = rest.partition(" ")
    hour, _, command = rest.partition(" ")
    return f"process {pid} ({command or 'quadcosim'} on {host}, since {day} {hour})"
