"""quadcosim: the quadrotor IDA-PBC vs. backstepping study as FMI co-simulation.

The public names below are imported on first use, so that `import quadcosim.plant` (inside a
build, a test or an FMU's bundle) does not load the orchestrator, fmpy or numpy.

    import quadcosim as qc
    system = qc.closed_loop(qc.load_scenario(), "fmus", "idapbc")
    outcome = qc.run_system(system, "results/x", keep_in_memory=True)
"""

from importlib import import_module
from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("quadcosim")
except PackageNotFoundError:  # a source tree that was never installed
    __version__ = "0+unknown"

# public name -> module that defines it
_EXPORTS = {
    "System": "quadcosim.orchestrator.engine.system",
    "Component": "quadcosim.orchestrator.engine.system",
    "Connection": "quadcosim.orchestrator.engine.system",
    "Endpoint": "quadcosim.orchestrator.engine.system",
    "Experiment": "quadcosim.orchestrator.engine.system",
    "Master": "quadcosim.orchestrator.engine.master",
    "Observer": "quadcosim.orchestrator.engine.master",
    "RunResult": "quadcosim.orchestrator.engine.master",
    "InstanceKeeper": "quadcosim.orchestrator.engine.reuse",
    "check_system": "quadcosim.orchestrator.engine.checks",
    "read_ssp": "quadcosim.orchestrator.engine.ssp",
    "write_ssp": "quadcosim.orchestrator.engine.ssp",
    "CsvRecorder": "quadcosim.orchestrator.engine.recorder",
    "MemoryRecorder": "quadcosim.orchestrator.engine.recorder",
    "read_results": "quadcosim.orchestrator.engine.recorder",
    "run_system": "quadcosim.orchestrator.studies.run",
    "Outcome": "quadcosim.orchestrator.studies.run",
    "load_scenario": "quadcosim.orchestrator.studies.scenarios",
    "closed_loop": "quadcosim.orchestrator.studies.scenarios",
    "TrackingMetrics": "quadcosim.orchestrator.studies.metrics",
    # the errors a caller of the names above catches (quadcosim.errors: the whole family)
    "QuadcosimError": "quadcosim.errors",
    "SetupError": "quadcosim.errors",
    "RunFailure": "quadcosim.errors",
    "SystemDefinitionError": "quadcosim.orchestrator.engine.system",
    "SystemCheckError": "quadcosim.orchestrator.engine.checks",
    "RunError": "quadcosim.errors",
    "OutputIntervalError": "quadcosim.orchestrator.engine.master",
    "SspError": "quadcosim.orchestrator.engine.ssp",
    "ResultsError": "quadcosim.orchestrator.engine.recorder",
    "ScenarioError": "quadcosim.orchestrator.studies.scenarios",
}

__all__ = sorted(_EXPORTS) + ["__version__"]


def __getattr__(name: str) -> object:
    try:
        module = _EXPORTS[name]
    except KeyError:
        raise AttributeError(f"module 'quadcosim' has no attribute {name!r}") from None
    value = getattr(import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return __all__
