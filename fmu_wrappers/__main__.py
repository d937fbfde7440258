"""`python -m quadcosim.fmu_wrappers build [--fmi {2,3}] [--out DIR] [--force] [NAME | SCRIPT.py
...]`: build and validate the project's FMUs (by name; default all) and users' slave scripts
(by path), as FMI 2.0 (default) or FMI 3.0 FMUs; an FMU already built from the same sources is
left as it is (and validated again) unless --force."""

import argparse
import sys
from pathlib import Path

from fmpy.validation import validate_fmu

from quadcosim.errors import SetupError
from quadcosim.fmu_wrappers import build, build_fmi3
from quadcosim.fmu_wrappers.catalog import CATALOG, spec_for_file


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
    cmd.add_argument("--force", action="store_true",
                     help="build even the FMUs that are up to date (whose GUID is already the "
                     "digest of the sources they would bundle)")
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
    try:
        report, current = _build_stale(args, names, scripts)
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
            done = "up to date" if path in current else "built"
            print(f"{path}: {done}, fmpy validate: no problems")
    return 1 if failed else 0


def _build_stale(args: argparse.Namespace, names: list[str], scripts: list[Path]
                 ) -> tuple[dict[Path, list[str]], set[Path]]:
    """Build the chosen FMUs that are missing or were built from other sources (all with
    --force), and validate every one: (path -> fmpy's problems, the paths left as they were).
    An FMU's GUID is the digest of everything it bundles (build.expected_guid), so a GUID that
    matches is an archive these sources would give again."""
    builder = build_fmi3 if args.fmi == "3" else build
    chosen = [spec for spec in CATALOG if not names or spec.name in names] if (
        names or not scripts) else []
    if args.arrays:
        chosen = [spec for spec in chosen if spec.name in build_fmi3.ARRAY_VARIANTS]
    variant = {"arrays": True} if args.arrays else {}
    report, current = {}, set()
    for spec in chosen + [spec_for_file(script) for script in scripts]:
        path = args.out / f"{spec.name}.fmu"
        if not args.force and builder.is_current(spec, path, **variant):
            current.add(path)
        else:
            path = builder.build(spec, args.out, **variant)
        report[path] = validate_fmu(str(path))
    return report, current


if __name__ == "__main__":
    sys.exit(main())
