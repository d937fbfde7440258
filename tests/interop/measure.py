"""Print the cross-tool agreement figures that docs/importing.md quotes.

    python -m tests.interop.measure [--fmus fmus]

Runs every engine of tests/interop/cosim.py on both paper closed loops (20 s at 1 ms, noise
off; about a minute of CPU, spread over two processes) and prints, per controller, the largest
difference from quadcosim's Jacobi master in each state group, over the whole run and over its
last 5 s.
"""

import argparse
import tempfile
from pathlib import Path

from tests.interop.cosim import CONTROLLERS, GROUPS, UNITS, H, group_max, run_all, window


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m tests.interop.measure", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--fmus", type=Path, default=Path("fmus"), help="folder with the FMUs")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="quadcosim_measure_") as folder:
        runs = run_all(args.fmus, Path(folder))
    header = " | ".join(f"{g} ({UNITS[g]})" for g in GROUPS)
    for controller in CONTROLLERS:
        reference = runs[controller, "jacobi"]
        print(f"\n{controller}: max |engine - quadcosim Jacobi| over 0-20 s [last 5 s]\n")
        print(f"| engine | {header} |")
        print("|---" * (len(GROUPS) + 1) + "|")
        for engine in ("gauss-seidel", "libcosim", "fmpy.ssp", "zero-start"):
            whole = group_max(runs[controller, engine], reference)
            late = group_max(runs[controller, engine], reference, window(15.0, 20.0))
            cells = " | ".join(f"{whole[g]:.2g} [{late[g]:.2g}]" for g in GROUPS)
            print(f"| {engine} | {cells} |")
        print()
        for a, b in (("libcosim", "libcosim-clock"), ("fmpy.ssp", "fmpy-conventions"),
                     ("fmpy.ssp", "zero-start")):
            worst = max(group_max(runs[controller, a], runs[controller, b]).values())
            print(f"{a} vs {b}: max |difference| {worst:.3g} over "
                  f"{len(runs[controller, b]) * H:g} s")


if __name__ == "__main__":
    main()
