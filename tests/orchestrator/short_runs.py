"""Two short runs of the paper loop for the figure and animation tests, in folders that are not
named after their controllers: IDA-PBC for 12 s (pulses at 2 s along X and 11 s along Y) and
backstepping thrown out of the model's domain by a 1e9 N pulse at 2 s (a failed run)."""

from pathlib import Path

from quadcosim.orchestrator.studies.run import run_system
from quadcosim.orchestrator.studies.scenarios import closed_loop, load_scenario

STOP = 12.0
COMPLETED, FAILED = "flight_a", "flight_b"


def make_runs(fmu_dir: Path, out: Path) -> dict[str, Path]:
    """{folder name: folder} of the two runs, written under `out`."""
    scenario = load_scenario()
    settings = {
        COMPLETED: ("idapbc", {"disturbance.t_x": 2.0, "disturbance.t_y": 11.0}),
        FAILED: ("backstepping", {"disturbance.t_x": 2.0, "disturbance.amplitude": 1e9}),
    }
    folders = {}
    for name, (controller, overrides) in settings.items():
        system = (closed_loop(scenario, fmu_dir, controller).with_parameters(overrides)
                  .with_experiment(stop=STOP))
        run_system(system, out / name)
        folders[name] = out / name
    return folders
