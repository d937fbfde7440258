"""`python -m orchestrator` is the `quadcosim` command."""

import signal
import sys


def main() -> int:
    """The `quadcosim` command. A Ctrl-C while it is still loading is noted, not raised (an
    interrupt inside numpy's import surfaces as an ImportError), and ends it quietly (130);
    started with Ctrl-C ignored (a background job), it keeps ignoring it."""
    pressed = []
    ignored = signal.getsignal(signal.SIGINT) is signal.SIG_IGN
    previous = None if ignored else signal.signal(signal.SIGINT,
                                                  lambda _signum, _frame: pressed.append(True))
    try:
        from orchestrator.cli import main as command
    finally:
        if previous is not None:
            signal.signal(signal.SIGINT, previous)
    if pressed:
        sys.stderr.write("interrupted\n")
        return 130
    return command()


if __name__ == "__main__":
    sys.exit(main())
