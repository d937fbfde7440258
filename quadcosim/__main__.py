"""`python -m quadcosim` is the `quadcosim` command."""

import sys

from quadcosim.orchestrator.engine.interrupts import NotedInterrupt


def main() -> int:
    """The `quadcosim` command. A Ctrl-C while it is still loading is noted, not raised (an
    interrupt inside numpy's import surfaces as an ImportError), and ends it quietly (130);
    started with Ctrl-C ignored (a background job), it keeps ignoring it."""
    with NotedInterrupt() as loading:
        from quadcosim.orchestrator.cli.commands import main as command
    if loading.pressed:
        sys.stderr.write("interrupted\n")
        return 130
    return command()


if __name__ == "__main__":
    sys.exit(main())
