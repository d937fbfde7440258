"""`python -m quadcosim.fmu_wrappers build [--fmi {2,3}] [--out DIR] [NAME | SCRIPT.py ...]`: build
and validate the project's FMUs (by name; default all) and users' slave scripts (by path), as
FMI 2.0 (default) or FMI 3.0 FMUs."""

import argparse
import sys
from pathlib import Path

from quadcosim.errors import SetupError
from quadcosim.fmu_wrappers import build, build_fmi3
from quadcosim.fmu_wrappers.catalog import CATALOG


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m quadcosim.fmu_wrappers", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    cmd = sub.add_parser("build", help="build and validate FMUs")
    cmd.add_argument("names", nargs="*", metavar="NAME",
                     help="FMUs to build (default all: "
                          f"{', '.join(s.name for s in CATALOG)}), or slave scripts (.py)")
    cmd.add_argument("--out", type=Path, default=Path("fmus"), help="output folder")
    cmd.add_argument("--fmi", choices=("2", "3"), default="2",
                     help="FMI version of the FMUs (default 2; make fmus puts 3 in fmus/fmi3)")
    cmd.add_argument("--arrays", action="store_true",
                     help="with --fmi 3: the array variant (q[6], q_dot[6], Omega2[4]) of the "
                     "plant and the controllers (make fmus: fmus/fmi3/arrays)")
    args = parser.parse_args(argv)
    scripts = [Path(n) for n in args.names if n.endswith(".py")]
    names = [n for n in args.names if not n.endswith(".py")]
    unknown = set(names) - {s.name for s in CATALOG}
    if unknown:
        parser.error(f"unknown FMU {sorted(unknown)}; known: {[s.name for s in CATALOG]}, "
                     "or a slave script ending in .py")
    if args.arrays and (args.fmi != "3" or scripts):
        parser.error("--arrays goes with --fmi 3 and the project's blocks (FMI 2.0 has no "
                     "arrays)")
    builder = build_fmi3 if args.fmi == "3" else build
    try:
        if args.arrays:
            report = build_fmi3.build_all(args.out, names, arrays=True)
        else:
            report = builder.build_all(args.out, names) if names or not scripts else {}
        report.update(builder.build_file(script, args.out) for script in scripts)
    except SetupError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    failed = False
    for path, problems in report.items():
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
