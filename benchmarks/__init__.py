"""The performance benchmark (`make bench` = `python -m quadcosim.benchmarks`): quadcosim
against its floor and its peers, in one run; docs/performance.md says how and what it found.

    __main__.py     the command: options, their checks, --quick
    runner.py       one run: the sections in order, the Jacobi checks, the targets, the files
    results.py      SECTIONS (the run order) and Results, the record written to results.json
    sections/       one module per section: what it measures and its result dataclasses
    loops.py        the five ways to run the paper loop (columns a-e), the floor beside (a)
    blocks.py       each block alone, in-process and through FMI
    targets.py      every target: its name, its bound, its reason
    report.py       results.md, from a Results (also one read back from results.json)
    memory_child.py, profile_child.py   the runs made in fresh processes (python -m ...)
"""
