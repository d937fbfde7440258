"""What a sweep's worker process keeps from one run to the next: its FMU instances.

Every run in a process takes its instances from one InstanceKeeper (engine.reuse: reset
between runs, bit-identical to fresh ones) instead of unpacking, loading and instantiating
the FMUs again. The client has every worker free them when the sweep ends (Client.run);
any other process that ran sweep tasks frees them when it exits. No distributed import here:
distributed changes how every exception pickles in the process that imports it (tblib).
"""

import atexit

from quadcosim.orchestrator.engine.reuse import InstanceKeeper

_keeper: InstanceKeeper | None = None


def kept_instances() -> InstanceKeeper:
    """This process's InstanceKeeper (made at the first call)."""
    global _keeper
    if _keeper is None:
        _keeper = InstanceKeeper()
        atexit.register(release_instances)
    return _keeper


def release_instances() -> int:
    """Free this process's kept instances and remove their unpacked copies.

    Returns
    -------
    int
        How many runs took a kept instance (for the client's log).
    """
    global _keeper
    reused = 0
    if _keeper is not None:
        reused = _keeper.reused
        _keeper.close()
        _keeper = None
    return reused
