"""The orchestrator: `engine` runs any FMI system, `studies` are the paper's loops and their
analysis on top of it, `cli` is the `quadcosim` command. The engine imports neither of the
other two."""
