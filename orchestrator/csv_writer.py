"""The process behind CsvRecorder: rows arrive on stdin as float64 values, leave as CSV lines.

Formatting 17 significant digits costs about 0.8 us per value, more than a third of a macro
step for the paper's 47 columns every 10 steps; in this process it runs beside the master on
another core. Standard library only (it starts with -I -S); the file already holds the header.

    python csv_writer.py RESULTS_CSV N_COLUMNS   < rows
"""

import sys
from array import array


def main(argv: list[str]) -> int:
    path, columns = argv[1], int(argv[2])
    row_bytes = 8 * columns
    line = ",".join(["%.17g"] * columns) + "\n"
    source = sys.stdin.buffer
    pending = b""
    with open(path, "a", encoding="utf-8", newline="\n") as out:
        while chunk := source.read1(1 << 16):
            data = pending + chunk
            whole = len(data) - len(data) % row_bytes
            values = array("d")
            values.frombytes(data[:whole])
            pending = data[whole:]
            out.write((line * (whole // row_bytes)) % tuple(values))
            out.flush()  # the parent sends at least once a second: that is the flush cadence
    if pending:
        print(f"csv_writer: {len(pending)} bytes of an incomplete row at the end", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
