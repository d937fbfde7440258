"""`python -m quadcosim.fmu_wrappers build [--out DIR] [NAME ...]`: build and validate the FMUs."""

import argparse
import sys
from pathlib import Path

from quadcosim.fmu_wrappers.build import build_all
from quadcosim.fmu_wrappers.catalog import CATALOG


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m quadcosim.fmu_wrappers", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    cmd = sub.add_parser("build", help="build and validate FMUs")
    cmd.add_argument("names", nargs="*", metavar="NAME",
                     help=f"FMUs to build (default all: {', '.join(s.name for s in CATALOG)})")
    cmd.add_argument("--out", type=Path, default=Path("fmus"), help="output folder")
    args = parser.parse_args(argv)
    unknown = set(args.names) - {s.name for s in CATALOG}
    if unknown:
        parser.error(f"unknown FMU {sorted(unknown)}; known: {[s.name for s in CATALOG]}")
    failed = False
    for path, problems in build_all(args.out, args.names).items():
        if problems:
            failed = True
            print(f"{path}: {len(problems)} problem(s)")
            for problem in problems:
                print(f"  - {problem}")
        else:
            print(f"{path}: built, fmpy validate: no problems")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
