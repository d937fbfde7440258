"""The process behind CsvRecorder: rows arrive on stdin as float64 values, leave as CSV lines.

Formatting 17 significant digits costs about 0.8 us per value, more than a third of a macro
step for the paper's 47 columns every 10 steps; in this process it runs beside the master on
another core. Standard library only (it starts with -I -S); the file already holds the header.

    python csv_writer.py RESULTS_CSV N_COLUMNS   < rows
"""

import os
import sys

# Rows are read into one buffer and formatted 32 rows per string. Fresh objects per read, whose
# sizes varied with every read (64-200 KB), made glibc's malloc fragment its heap: the process
# reached 35 MB in a 1000 s run (10 MB at 20 s). With fixed sizes it reaches 14.3-14.6 MB (12 MB
# at 100 s), at the same speed (measured): much less growth, not none.
ROWS_PER_PIECE = 32
READ_BYTES = 1 << 16


def main(argv: list[str]) -> int:
    path, columns = argv[1], int(argv[2])
    row_bytes = 8 * columns
    line = ",".join(["%.17g"] * columns) + "\n"
    piece, step = line * ROWS_PER_PIECE, ROWS_PER_PIECE * columns
    source = sys.stdin.buffer
    buffer = bytearray(READ_BYTES + row_bytes)
    filled = 0  # bytes in the buffer; after a chunk, only the start of an incomplete row
    # Not through a symbolic link (one planted as results.csv would have its target written).
    out = os.open(path, os.O_WRONLY | os.O_APPEND | os.O_NOFOLLOW | os.O_CLOEXEC)
    whole_size = os.lseek(out, 0, os.SEEK_END)  # the file up to its last whole row
    try:
        while True:
            with memoryview(buffer) as view:
                got = source.readinto1(view[filled:filled + READ_BYTES])
                if not got:
                    break
                filled += got
                whole = filled - filled % row_bytes
                with view[:whole].cast("d") as values:
                    for start in range(0, len(values), step):
                        part = tuple(values[start:start + step])
                        rows = len(part) // columns
                        text = (piece if rows == ROWS_PER_PIECE else line * rows) % part
                        whole_size = _append(out, text.encode("ascii"), whole_size, path)
            buffer[:filled - whole] = buffer[whole:filled]
            filled -= whole
    except OSError as error:
        print(f"csv_writer: {error}", file=sys.stderr)
        return 1
    finally:
        os.close(out)
    if filled:
        print(f"csv_writer: {filled} bytes of an incomplete row at the end", file=sys.stderr)
        return 1
    return 0


def _append(out: int, data: bytes, whole_size: int, path: str) -> int:
    """Write `data` (whole rows) at the end, unbuffered: what the parent sent (at least once
    a second) is on disk when the next read waits. On a failure (a full disk, a size limit) cut the
    file back to its last whole row, so that any CSV reader takes it, and raise OSError."""
    written = 0
    try:
        while written < len(data):
            written += os.write(out, data[written:])
    except OSError as error:
        os.ftruncate(out, whole_size + data.rfind(b"\n", 0, written) + 1)
        raise OSError(error.errno, f"writing {path} failed: {error.strerror}; cut back to its "
                      f"last whole row") from None
    return whole_size + len(data)


if __name__ == "__main__":
    sys.exit(main(sys.argv))
