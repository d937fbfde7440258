"""A parameter change and a shorter run, through the public API only.

The paper loop with IDA-PBC for 5 s, once with the paper's mass and once with a heavier
vehicle: the controller is designed for 2.24 kg and has no integral action, so the heavier
plant settles lower (a larger height error). Run from any folder:

    python examples/api/parameter_change.py [OUTPUT_FOLDER]
"""

import sys
from pathlib import Path

import numpy as np

from quadcosim import closed_loop, load_scenario, run_system


def final_height_error(outcome) -> float:
    """z - z_ref over the last second of the run, in m (mean)."""
    data = outcome.data
    last = data["time"] >= data["time"][-1] - 1.0
    return float(np.mean(data["plant.z"][last] - data["reference.z_ref"][last]))


def main(output: Path) -> None:
    paper = closed_loop(load_scenario(), controller="idapbc")  # the project's FMUs
    short = paper.with_experiment(stop=5.0).with_parameters({"plant.noise_std_lin": 0.0,
                                                            "plant.noise_std_ang": 0.0})
    for mass in (2.24, 2.6):
        system = short.with_parameters({"plant.m": mass})
        outcome = run_system(system, output / f"m_{mass:g}", keep_in_memory=True)
        print(f"m = {mass:g} kg: {outcome.result.status}, height error over the last second "
              f"{100 * final_height_error(outcome):+.2f} cm, position error RMS "
              f"{100 * outcome.metrics['position_error_rms_m']:.1f} cm")


if __name__ == "__main__":
    main(Path(sys.argv[1] if len(sys.argv) > 1 else "results/api_examples"))
