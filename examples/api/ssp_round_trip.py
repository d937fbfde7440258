"""An SSP round trip: write the paper loop as an SSP archive, read it back, run both.

The archive carries the FMUs, the wiring, the parameters and the experiment, so the system
read back runs to the same numbers as the one written. Run from any folder:

    python examples/api/ssp_round_trip.py [OUTPUT_FOLDER]
"""

import sys
from pathlib import Path

import numpy as np

from quadcosim import closed_loop, load_scenario, read_ssp, run_system, write_ssp


def main(output: Path) -> None:
    output.mkdir(parents=True, exist_ok=True)
    written = (closed_loop(load_scenario(), controller="backstepping")
               .with_experiment(stop=2.0).with_parameters({"plant.x0": 0.5}))
    archive = write_ssp(written, output / "loop.ssp")
    read_back = read_ssp(archive)
    print(f"{archive}: {len(read_back.components)} components, "
          f"{len(read_back.connections)} connections, stop {read_back.experiment.stop:g} s, "
          f"plant.x0 = {read_back.component('plant').parameters['x0']}")
    direct = run_system(written, output / "direct", keep_in_memory=True).data
    again = run_system(read_back, output / "from_ssp", keep_in_memory=True).data
    same = all(np.array_equal(direct[name], again[name]) for name in direct.dtype.names)
    print(f"{len(direct)} rows each; the two runs are {'identical' if same else 'DIFFERENT'}")
    if not same:
        sys.exit(1)


if __name__ == "__main__":
    main(Path(sys.argv[1] if len(sys.argv) > 1 else "results/api_examples"))
