"""FMU instances kept loaded from one run to the next of the same process (a sweep's worker).

Unpacking four FMUs, loading their libraries and instantiating them costs more than a short
run; pythonfmu also imports the slave module again at every fmi2Instantiate and keeps the old
copy alive, so a process that instantiates afresh for every run grows. A kept instance is
taken back through fmi2Terminate and fmi2Reset (FMI 2.0: back to the state right after
fmi2Instantiate, every variable at its start value), the way fmpy's parameter-variation
example reuses one instance; the next run then sets its own parameters as on a fresh one.
tests/orchestrator/test_instance_reuse.py shows that a reused instance gives bit-identical
results to a fresh one, after completed, failed and diverged runs.

An instance that reported Error or Fatal, or that refuses the reset, is freed instead, and
the next run instantiates afresh. An FMU file that changed on disk (rebuilt) is unpacked and
instantiated again.
"""

import contextlib
from pathlib import Path

from quadcosim.orchestrator.engine.fmu import DISCARD, FmuInstance, FmuPool, open_instance
from quadcosim.orchestrator.engine.interface import FmuInterface


class InstanceKeeper:
    """Instances of FMUs kept between runs, one idle instance per (instance name, FMU file).

    Give it to `Master(..., keeper=...)`; each run of such a Master takes its instances from
    here and gives them back at its end. Close it when done: it frees every instance and
    removes the unpacked copies.
    """

    def __init__(self) -> None:
        self.pool = FmuPool()
        self._idle: dict[tuple[str, Path], FmuInstance] = {}
        self.reused = 0  # instances handed out again (for tests and the benchmark)

    def take(self, name: str, interface: FmuInterface, fmu: Path) -> FmuInstance:
        """An instance of `fmu` named `name` in its initial state: a kept one, else a new one.

        Parameters
        ----------
        name : str
            The component's instance name.
        interface : FmuInterface
            The FMU's interface, as read by the Master.
        fmu : Path
            The FMU file (resolved).

        Returns
        -------
        FmuInstance
            Ready for fmi2SetupExperiment, as after fmi2Instantiate.

        Raises
        ------
        FmuCallError, UnpackError
            As FmuInstance and FmuPool raise them for a new instance.
        """
        if self.pool.changed_since_unzipped(fmu):  # rebuilt: its copy and instances are stale
            self._drop(fmu)
        kept = self._idle.pop((name, fmu), None)
        if kept is not None:
            self.reused += 1
            return kept
        return open_instance(name, interface, self.pool.unzip(fmu))

    def give_back(self, inst: FmuInstance, fmu: Path) -> None:
        """Keep `inst` for the next run, reset, or free it.

        It is freed when it reported Error or Fatal, or refuses the reset.

        Parameters
        ----------
        inst : FmuInstance
            An instance this keeper handed out, its run over.
        fmu : Path
            Its FMU file.
        """
        if (inst.failed_status or 0) > DISCARD or not inst.reset():
            inst.free()
        else:
            self._idle[(inst.name, fmu)] = inst

    def _drop(self, fmu: Path) -> None:
        for key in [k for k in self._idle if k[1] == fmu]:
            self._idle.pop(key).free()
        self.pool.forget(fmu)

    def close(self) -> None:
        """Free every kept instance and remove the unpacked copies."""
        for inst in self._idle.values():
            with contextlib.suppress(Exception):
                inst.free()
        self._idle.clear()
        self.pool.close()
