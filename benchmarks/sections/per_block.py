"""Section 2: each block alone, in-process and through FMI, on inputs replayed from the paper
closed loop (benchmarks/blocks.py measures)."""

from dataclasses import dataclass

from quadcosim.benchmarks import blocks
from quadcosim.benchmarks.common import CONTROLLERS, log
from quadcosim.benchmarks.section import Context, Section
from quadcosim.benchmarks.stats import Summary, summary
from quadcosim.orchestrator.studies.scenarios import closed_loop


@dataclass
class BlockCosts:
    """Section 2.

    Parameters
    ----------
    steps_replayed : int
        Steps of the closed loop whose inputs each block is fed.
    speed_probe : str
        The name of the speed probe among `in_process`.
    in_process : dict
        Block method -> us per call.
    in_probes : dict
        Block method -> its cost over the speed probe's of the same repetition.
    fmi : dict
        FMU -> FMI call (and 'per step') -> us.
    """

    steps_replayed: int
    speed_probe: str
    in_process: dict[str, Summary]
    in_probes: dict[str, Summary]
    fmi: dict[str, dict[str, Summary]]


def run(context: Context) -> BlockCosts:
    """Every block's costs, repetitions of in-process then FMI.

    Parameters
    ----------
    context : Context
        The run's settings (block_steps, block_reps), scenario and FMUs.

    Returns
    -------
    BlockCosts

    Raises
    ------
    RuntimeError
        A replayed plant left the traced trajectory.
    """
    scenario, steps = context.scenario, context.settings.block_steps
    systems = {c: closed_loop(scenario, context.fmu_dir, c) for c in CONTROLLERS}
    traces = {c: blocks.record_trace(scenario, c, steps) for c in CONTROLLERS}
    inproc, fmi = [], []
    for rep in range(context.settings.block_reps):
        inproc.append(blocks.in_process_costs(scenario, traces["idapbc"], traces))
        fmi.append(blocks.fmi_costs(systems["idapbc"], traces["idapbc"], traces, systems))
        log(f"  rep {rep + 1}: plant.step {inproc[-1][blocks.PLANT_STEP]:.1f} us in-process, "
            f"{fmi[-1]['plant']['per step']:.1f} us via FMI")
    probe = blocks.SPEED_PROBE
    return BlockCosts(
        steps_replayed=steps, speed_probe=probe,
        in_process={k: summary([r[k] for r in inproc]) for k in inproc[0]},
        in_probes={k: summary([r[k] / r[probe] for r in inproc]) for k in inproc[0]},
        fmi={b: {k: summary([r[b][k] for r in fmi]) for k in fmi[0][b]} for b in fmi[0]})


SECTION = Section("blocks", lambda s: "2. per block", run)
