"""The project's one error family: every error the library raises on purpose derives from
`QuadcosimError` and carries the exit code the CLI ends with, so a caller catches it once.

- `SetupError` (exit 2): what was asked cannot run as given (a system, SSP, scenario, parameter
  value or interface that is wrong); nothing was simulated.
- `RunFailure` (exit 1): a run, an FMU call, an observer or an unpacking failed while working.
"""


class QuadcosimError(Exception):
    """Base of every error the project raises on purpose.

    Attributes
    ----------
    exit_code : int
        The exit status of the `quadcosim` command for this error.
    """

    exit_code = 1


class SetupError(QuadcosimError, ValueError):
    """The input is wrong: a system, SSP, scenario, parameter or interface (exit 2)."""

    exit_code = 2


class RunFailure(QuadcosimError, RuntimeError):
    """A simulation, FMU call, observer or unpacking failed while running (exit 1)."""

    exit_code = 1
