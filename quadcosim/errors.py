"""The project's one error family: every error the library raises on purpose derives from
`QuadcosimError` and carries the exit code the CLI ends with, so a caller catches it once.

- `SetupError` (exit 2): what was asked cannot run as given (a system, SSP, scenario, parameter
  value or interface that is wrong); nothing was simulated.
  - `RunError`: a run cannot start as set up (raised by the master, the study's runs and the
    CLI, hence here).
- `RunFailure` (exit 1): a run, an FMU call, an observer or an unpacking failed while working.

Every other class lives beside the code that raises it:

- setup errors: `SystemDefinitionError` (orchestrator.engine.system), `InterfaceError`
  (engine.interface), `AlgebraicLoopError` (engine.schedule), the `RunError`s
  `SystemCheckError` (engine.checks) and `OutputIntervalError` (engine.master), `SspError`
  (engine.ssp), `ResultsError` (engine.recorder), `ScenarioError`
  (orchestrator.studies.scenarios), `UsageError` (orchestrator.cli.commands), `BundleError`
  (fmu_wrappers.bundle);
- run failures: `FmuCallError` and `UnpackError` (engine.fmu), `ObserverError` (engine.master).

Two exceptions stay outside the family on purpose, because they never reach a caller: the FMUs'
own `FmuUsageError` (fmu_wrappers.base: a bad parameter or input) and `LeftDomain`
(plant.vehicle: the state left the model's domain) are raised inside an FMU, whose bundle
carries only the modules it imports, and become an FMI status there (Error/Fatal with the
message logged, or Discard); the host sees an `FmuCallError` or a failed run.

Every error of the family crosses a process boundary intact (a study's worker process sends
the one that stopped its run to the parent): it is pickled with its message and attributes,
whatever its constructor takes.
"""

import copyreg


class QuadcosimError(Exception):
    """Base of every error the project raises on purpose; catch it to catch them all.

    Attributes
    ----------
    exit_code : int
        The exit status of the `quadcosim` command for this error.
    """

    exit_code = 1

    def __reduce__(self) -> tuple:
        # Rebuilt from its args and attributes without calling __init__: a subclass whose
        # constructor takes other values than its message (FmuCallError, SystemCheckError)
        # would otherwise fail to unpickle in the parent process.
        return copyreg.__newobj__, (type(self), *self.args), self.__dict__ or None


class SetupError(QuadcosimError, ValueError):
    """Raised when the input is wrong: a system, SSP, scenario, parameter or interface (exit 2)."""

    exit_code = 2


class RunError(SetupError):
    """Raised when a run cannot start as set up: nothing was simulated (exit 2).

    A bad setting, or a system the static checks refuse.
    """


class RunFailure(QuadcosimError, RuntimeError):
    """Raised when a simulation, FMU call, observer or unpacking fails while running (exit 1)."""

    exit_code = 1
