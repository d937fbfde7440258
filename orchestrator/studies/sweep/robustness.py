"""`make robustness`: the paper's two claims put to many runs, into results/robustness/.

- seeds/: paired Monte Carlo of both laws over noise seeds on the paper scenario ("of similar
  performance");
- mass/, inertia/, com/: the plant's mass, inertia and centre-of-mass height moved away from
  the design values the controllers keep (model mismatch);
- basin/: a grid of start positions (x0, y0), both laws;
- tilt/: IDA-PBC's design tilt alpha_d from 0 to 10 deg over a coarser start grid (the claim
  that the tilted design model "increases the controllability and stability").

Each study is a sweep (its own runs.csv, sweep.json, figures and report.md); all run on one
embedded Dask cluster. report.md beside them gathers the verdicts, computed from the tables.
The default sizes aim at 10 minutes on 2 idle cores (docs/sweeps.md: sizes, a measured
time); the options make them larger.

    python -m quadcosim.orchestrator.studies.sweep.robustness --output results/robustness
"""

import argparse
import json
import math
import os
import sys
from pathlib import Path

from quadcosim.errors import QuadcosimError
from quadcosim.orchestrator.studies.sweep.analysis import (
    BOOTSTRAP_PAIRS,
    RECOVERED_M,
    write_report,
)
from quadcosim.orchestrator.studies.sweep.cluster import Cluster, local_cluster
from quadcosim.orchestrator.studies.sweep.runner import run_sweep
from quadcosim.orchestrator.studies.sweep.spec import build_spec, evenly_spaced

DESIGN = {"m": 2.24, "Ixx": 0.0363, "Iyy": 0.0363, "Izz": 0.0615, "rz": -0.0311}  # Table 1


def studies(seeds: int, grid: int, tilt_grid: int, tilts: int, stop: float) -> dict[str, dict]:
    """The specs of the robustness studies, by folder name."""
    scales = [0.6, 0.8, 1.0, 1.2, 1.4]
    starts = {"plant.x0": f"-3:3:{grid}", "plant.y0": f"-3:3:{grid}"}
    return {
        "seeds": {"controller": "both", "stop_time": 20.0, "seeds": seeds, "seed": 2026},
        "mass": {"controller": "both", "stop_time": stop,
                 "grid": {"plant.m": [s * DESIGN["m"] for s in scales]}},
        "inertia": {"controller": "both", "stop_time": stop,  # the three scaled together
                    "zip": [{f"plant.{n}": [s * DESIGN[n] for s in scales]
                             for n in ("Ixx", "Iyy", "Izz")}]},
        "com": {"controller": "both", "stop_time": stop,
                # |rz| below about 0.127 m: beyond, I_B + m S(r)^2 is not positive definite
                # and the plant refuses to start
                "grid": {"plant.rz": [-0.1, 2 * DESIGN["rz"], DESIGN["rz"], 0.0, 0.05, 0.1]}},
        "basin": {"controller": "both", "stop_time": stop, "grid": starts},
        "tilt": {"controller": "idapbc", "stop_time": stop,
                 "grid": {"plant.x0": f"-3:3:{tilt_grid}", "plant.y0": f"-3:3:{tilt_grid}",
                          "controller.alpha_d": [math.radians(d) for d in
                                                 evenly_spaced(0.0, 10.0, tilts)]}},
    }


def main(argv: list[str] | None = None) -> int:
    """Run the studies and write the reports; the exit code (2 for a folder of other sizes:
    a study whose folder holds another sweep is not mixed with it)."""
    try:
        return _main(argv)
    except QuadcosimError as error:
        print(f"error: {error} (delete that folder to run the study again at these sizes)",
              file=sys.stderr)
        return error.exit_code


def _main(argv: list[str] | None) -> int:
    parser = argparse.ArgumentParser(prog="make robustness", description=__doc__.split("\n")[0])
    parser.add_argument("--output", type=Path, default=Path("results/robustness"))
    parser.add_argument("--fmu-dir", type=Path, default=Path("fmus"))
    parser.add_argument("--seeds", type=int, default=32, help="Monte Carlo seeds (32)")
    parser.add_argument("--grid", type=int, default=11, help="basin grid side (11: 11 x 11)")
    parser.add_argument("--tilt-grid", type=int, default=5, help="tilt study grid side (5)")
    parser.add_argument("--tilts", type=int, default=6, help="alpha_d values, 0-10 deg (6)")
    parser.add_argument("--stop-time", type=float, default=12.0,
                        help="stop time of the mismatch, basin and tilt runs (12 s)")
    parser.add_argument("--workers", type=int, default=None)
    args = parser.parse_args(argv)
    specs = {name: build_spec(data, args.fmu_dir) for name, data in studies(
        args.seeds, args.grid, args.tilt_grid, args.tilts, args.stop_time).items()}
    workers = args.workers or os.cpu_count() or 1
    with local_cluster(workers) as cluster:
        shared = Cluster(scheduler=cluster.scheduler_address)
        for name, spec in specs.items():
            out = args.output / name
            print(f"{name}: {spec.run_count()} runs into {out}/", file=sys.stderr)
            outcome = run_sweep(spec, out, shared, resume=(out / "runs.csv").exists(),
                                echo=lambda text: print(text, file=sys.stderr))
            if outcome.interrupted:
                return 130
            write_report(out)
    verdict = write_verdict(args.output, list(specs), workers)
    print(verdict.read_text(), end="")
    return 0


def _table(folder: Path) -> dict:
    return json.loads((folder / "table.json").read_text(encoding="utf-8"))


def write_verdict(out: Path, names: list[str], workers: int) -> Path:
    """report.md of the robustness studies, each sentence formatted from a study's table (the
    time: the studies' own wall times, over every session a resume added), and summary.md,
    the same verdicts without the time and the figure list (what the README quotes)."""
    wall = sum(json.loads((out / n / "sweep.json").read_text(encoding="utf-8"))["wall_time_s"]
               for n in names)
    verdicts = _verdicts(out)
    text = ["# Robustness of IDA-PBC and backstepping", "",
            f"{len(names)} sweeps, {wall / 60:.1f} min of sweep wall time on {workers} worker "
            "processes. A run "
            f"succeeds when it completed with a settled position error below "
            f"{100 * RECOVERED_M:g} cm. Each study's own report.md, table and figures are in "
            "its folder.", "", *verdicts]
    text += ["Figures: " + ", ".join(f"[{n}/{p.name}]({n}/{p.name})" for n in names
                                     for p in sorted((out / n).glob("*.png"))), ""]
    (out / "summary.md").write_text("\n".join(
        [f"A run succeeds when it completed with a settled position error below "
         f"{100 * RECOVERED_M:g} cm.", "", *verdicts]).replace("\n## ", "\n#### "),
        encoding="utf-8")
    path = out / "report.md"
    path.write_text("\n".join(text), encoding="utf-8")
    return path


def _verdicts(out: Path) -> list[str]:
    """The verdict of each study, a heading and a computed sentence each."""
    seeds = _table(out / "seeds")
    text = ["## Noise seeds (paper scenario, 20 s)", "", _seeds_sentence(seeds), ""]
    for name, what in (("mass", "the plant's mass"), ("inertia", "the plant's inertia"),
                       ("com", "the height of the plant's centre of mass, rz")):
        table = _table(out / name)
        text += [f"## Mismatch: {what}", "", _mismatch_sentence(table), ""]
    basin = _table(out / "basin")
    text += ["## Basin of attraction over the start (x0, y0)", "",
             "Recovered share of the start grid: " + ", ".join(
                 f"{_label(c)} {100 * b['recovered_fraction']:.1f} % of {b['points']} starts"
                 for c, b in basin.get("basin", {}).items()) + ".", ""]
    tilt = _table(out / "tilt")
    return text + ["## IDA-PBC's design tilt alpha_d", "", _tilt_sentence(tilt), ""]


def _label(controller: str) -> str:
    from quadcosim.orchestrator.studies.scenarios import LABELS

    return LABELS.get(controller, controller)


def _seeds_sentence(table: dict) -> str:
    parts = [f"{_label(c)}: median settled error {100 * e['median']:.2f} cm over "
             f"{e['completed']} completed runs of {e['runs']}"
             for c, e in table["controllers"].items() if "median" in e]
    pair = next(iter(table.get("paired") or []), None)  # the one pair of the two laws
    if not pair:
        return "; ".join(parts) + "."
    p, interval = pair["wilcoxon_p"], pair["ci95"]
    tested = f"Wilcoxon p = {'n/a' if p is None else f'{p:.3g}'}"
    if interval is None:
        return ("; ".join(parts) + f". Paired over {pair['pairs']} seeds, "
                f"{_label(pair['first'])} - {_label(pair['second'])} = "
                f"{100 * pair['mean_difference']:.3f} cm on average ({tested}): too few seeds "
                f"for a confidence interval or a verdict (fewer than {BOOTSTRAP_PAIRS} pairs: "
                "a bootstrap of so few is far too narrow).")
    low, high = interval
    similar = p is not None and p >= 0.05 and low <= 0 <= high
    verdict = ("the runs support the paper's 'similar performance'" if similar else
               f"the runs do not support 'similar performance': "
               f"{_label(pair['first'] if pair['mean_difference'] < 0 else pair['second'])} "
               "tracks better")
    return ("; ".join(parts) + f". Paired over {pair['pairs']} seeds, {_label(pair['first'])} "
            f"- {_label(pair['second'])} = {100 * pair['mean_difference']:.3f} cm on average "
            f"(95 % CI [{100 * low:.3f}, {100 * high:.3f}] cm, {tested}): {verdict}.")


def _mismatch_sentence(table: dict) -> str:
    parts = []
    for name, per in table["by_dimension"].items():
        for controller, points in per.items():
            rates = ", ".join(f"{level:.4g}: {100 * rate:.0f} %" for level, rate, _ in points)
            design = DESIGN.get(name.split(".", 1)[1])
            shown = f"`{name}` (design value {design:g})" if design is not None else f"`{name}`"
            parts.append(f"{_label(controller)}'s success rate by {shown}: {rates}")
    return ". ".join(parts) + "." if parts else "No dimension with more than one value."


def _tilt_sentence(table: dict) -> str:
    points = table["by_dimension"].get("controller.alpha_d", {}).get("idapbc")
    if not points:
        return "No alpha_d dimension in the tilt study."
    shares = ", ".join(f"{math.degrees(level):.0f} deg: {100 * rate:.0f} %"
                       for level, rate, _ in points)
    errors = ", ".join(f"{math.degrees(level):.0f} deg: "
                       + ("n/a" if error is None or not math.isfinite(error)
                          else f"{100 * error:.2f} cm") for level, _, error in points)
    return (f"Recovered share of the start grid by alpha_d: {shares}; {_shape(points)}. "
            f"Median settled error of the completed runs: {errors}.")


def _shape(points: list[tuple[float, float, float]]) -> str:
    """How the recovered share moves over alpha_d: a trend when it moves one way only, else
    where it peaks and where it is lowest."""
    rates = [rate for _, rate, _ in points]
    span = (f"from {math.degrees(points[0][0]):.0f} to {math.degrees(points[-1][0]):.0f} "
            "deg")
    steps = [b - a for a, b in zip(rates, rates[1:])]
    if all(step == 0 for step in steps):
        return f"it does not change {span}"
    if all(step >= 0 for step in steps):
        return f"it grows {span}"
    if all(step <= 0 for step in steps):
        return f"it shrinks {span}"
    return (f"it is not monotonic: highest at {_degrees_at(points, max(rates))}, lowest at "
            f"{_degrees_at(points, min(rates))}")


def _degrees_at(points: list[tuple[float, float, float]], rate: float) -> str:
    """The alpha_d values (deg) where the recovered share is `rate`: '6 and 10 deg'."""
    found = [f"{math.degrees(level):.0f}" for level, share, _ in points if share == rate]
    return (", ".join(found[:-1]) + " and " if len(found) > 1 else "") + found[-1] + " deg"


if __name__ == "__main__":
    sys.exit(main())
