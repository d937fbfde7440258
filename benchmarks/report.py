"""results.md: the report of a run, rendered from its Results (also from results.json read
back, so the report can always be rebuilt from the record)."""

from quadcosim.benchmarks.blocks import PLANT_STEP, SPEED_PROBE
from quadcosim.benchmarks.common import CONTROLLERS, EQUAL
from quadcosim.benchmarks.results import Results
from quadcosim.benchmarks.sections.closed_loop import COLUMNS
from quadcosim.benchmarks.sections.per_block import BlockCosts
from quadcosim.benchmarks.stats import fmt
from quadcosim.benchmarks.targets import IDA_PBC_US, PLANT_STEP_US

COMMAND = "python -m quadcosim.benchmarks"


def markdown(r: Results) -> str:
    """results.md of a complete run.

    Parameters
    ----------
    r : Results
        A run with every section, its targets and its end.

    Returns
    -------
    str
    """
    sections = (_header_md, _closed_loop_md, _fmi3_md, _blocks_md, _growth_md, _memory_md,
                _sweep_md,                _profile_md)
    return "\n".join(line for section in sections for line in section(r)) + "\n"


def print_table(rows: list[list], header: list[str]) -> str:
    """A Markdown table, columns padded to their widest cell.

    Parameters
    ----------
    rows : list of list
        The cells (anything str() can show).
    header : list of str
        The column names.

    Returns
    -------
    str
    """
    widths = [max(len(str(x)) for x in col) for col in zip(header, *rows)]
    lines = ["| " + " | ".join(h.ljust(w) for h, w in zip(header, widths)) + " |",
             "|" + "|".join("-" * (w + 2) for w in widths) + "|"]
    lines += ["| " + " | ".join(str(x).ljust(w) for x, w in zip(row, widths)) + " |"
              for row in rows]
    return "\n".join(lines)


def absolute_targets_pace(b: BlockCosts) -> str:
    """Where the absolute in-process targets would be met: a block's cost in units of the
    speed probe timed beside it moves far less than microseconds with the VM's pace
    (docs/performance.md, "The machine and the speed probe")."""
    probe = b.in_process[SPEED_PROBE].median
    parts = [f"{name} <= {limit:g} us needs a probe <= "
             f"{limit / b.in_probes[key].median:.0f} us"
             for name, key, limit in (("IDA-PBC", "idapbc.command", IDA_PBC_US),
                                      ("plant doStep", PLANT_STEP, PLANT_STEP_US))]
    return ("Costs in speed probes hold across the machine's pace where microseconds do not: "
            f"at this run's ratios, {'; '.join(parts)} (this run's probe: {probe:.0f} us).")


def _loads(values: list[float]) -> str:
    return ", ".join(f"{x:.2f}" for x in values)


def _header_md(r: Results) -> list[str]:
    """Run, machine, versions, repetitions and the targets table."""
    m, s, end = r.machine, r.settings, r.end
    lines = ["# quadcosim benchmark (issue 7)", "",
             f"Run {r.date}, {end.elapsed_s:.0f} s in all ("
             + ("a --quick smoke run: NOT benchmark figures" if s.quick else
                f"`{COMMAND} --long {s.long}`; `make bench` runs --long auto")
             + ").  ",
             f"Machine: {m.cpu}, {m.cores} cores, {m.platform}; load average at start "
             f"{_loads(m.load_average_at_start)}, at end {_loads(end.load_average)} (a shared "
             "machine: absolute numbers are noisy, ratios less so).  ",
             "Versions: " + ", ".join(f"{k} {v}" for k, v in m.versions.items())
             + f"; quadcosim commit {m.commit}; FMUs built from the current sources: "
             + ("yes" if all(r.fmus_current.values()) else
                "NO: " + ", ".join(n for n, ok in r.fmus_current.items() if not ok)) + ".",
             "",
             *([f"Note: the repository moved to {end.commit} during the run. The FMU "
                "and SSP files in use were "
                + ("unchanged from start to end (the same bytes)" if
                   end.fmu_sha256 == r.fmu_sha256 else "REPLACED during the run")
                + "; the in-process blocks were imported at the start; child processes (profile,"
                " memory) import the orchestrator when they start.", ""]
               if end.commit != m.commit or end.fmu_sha256 != r.fmu_sha256 else []),
             "Figures: median [min, max] over the repetitions (n = count). "
             f"Repetitions: a, b, c {s.reps}; d, e {s.peer_reps}; blocks {s.block_reps};"
             f" growth: stop times {s.stop_growth_reps}, vehicles {s.growth_reps}.", "",
             "## Targets", ""]
    rows = [[t.target, "-" if t.value is None else f"{t.value:.3g} {t.unit}".strip(),
             t.limit, "not run" if t.value is None else
             ("PASS" if t.passed else "FAIL") + (" (info)" if t.informational else "")]
            for t in r.targets]
    lines += [print_table(rows, ["target", "value", "limit", "result"]), ""]
    return lines


def _fmi3_md(r: Results) -> list[str]:
    """The FMI 3.0 column beside FMI 2.0 (nothing for a results.json from before it)."""
    if r.fmi3 is None:
        return []
    lines = [f"## The paper closed loop as FMI 3.0 FMUs: {r.settings.stop:g} s at 1 ms", "",
             "The same master (Gauss-Seidel, every output recorded in memory every 10 ms) on "
             "fmus/ (FMI 2.0) and fmus/fmi3/ (FMI 3.0, pythonfmu3), repetitions taking turns; "
             "'loop' from the first to the last recorded row.", ""]
    if r.fmi3.controllers is None:
        return [*lines, f"Not run: {r.fmi3.note}.", ""]
    for c, loop in r.fmi3.controllers.items():
        rows = [[f"FMI {v}", fmt(f.us_per_step), fmt(f.loop_us_per_step), f.steps]
                for v, f in loop.versions.items()]
        lines += [f"### {c}", "", print_table(rows, ["FMUs", "us/step, whole run",
                                                     "us/step, loop", "steps"]), "",
                  f"Loop time FMI 3.0 / FMI 2.0, paired by repetition: "
                  f"{fmt(loop.loop_ratio, 3)}. Rows recorded: "
                  + ("identical, bit for bit." if loop.identical else "DIFFERENT."), ""]
    return lines


def _closed_loop_md(r: Results) -> list[str]:
    """One table per controller, the ratios and checks, where (a) - (b) goes."""
    s = r.settings
    lines: list[str] = []
    lines += [f"## 1. The paper closed loop: 4 FMUs, {s.stop:g} s at 1 ms "
              f"({int(s.stop * 1000)} macro steps)", ""]
    lines += [f"- ({k}) {v}" for k, v in r.columns.items()]
    lines += ["", "us per macro step: 'whole run' = wall time of the whole call (load, "
              "instantiate, initialize, simulate, free) / steps; 'loop' = the stepping loop "
              "alone (for (a) from the first to the last recorded row, recording included).", ""]
    for c in CONTROLLERS:
        cl = r.closed_loop.controllers[c]
        rows = []
        for k in COLUMNS:
            col = cl.columns[k]
            rows.append([f"({k})", fmt(col.us_per_step), fmt(col.loop_us_per_step),
                         fmt(col.setup_s, 3), col.steps, col.rows_recorded or "-"])
        lines += [f"### {c}", "", print_table(rows, ["column", "us/step, whole run",
                                                     "us/step, loop", "setup + teardown [s]",
                                                     "steps", "rows recorded"]), ""]
        ra, rm, ch = cl.ratios, cl.ratios_of_medians, cl.checks
        lines += ["Ratios, each repetition's runs paired ((a) and (b) take turns in one run, "
                  "(c), (d), (e) run seconds apart), median [min, max]: a/b = "
                  f"{fmt(ra['a/b'], 3)}, a/c = {fmt(ra['a/c'], 2)}, d/a = "
                  f"{fmt(ra['d/a'], 2)}, e/a = {fmt(ra['e/a'], 2)}; loop only: a/b = "
                  f"{fmt(ra['a/b loop'], 3)}, a/c = {fmt(ra['a/c loop'], 2)}; a/b of the "
                  "10 ms turns (each repetition's median): "
                  f"{fmt(ra.get('a/b per turn'), 3)}. Ratios of the "
                  f"medians: a/b = {rm['a/b']:.3f}, a/c = {rm['a/c']:.2f}, d/a = "
                  f"{rm['d/a']:.2f}, e/a = {rm['e/a']:.2f}. Real-time factor of (a): "
                  f"{cl.real_time_factor:.1f}x at {s.stop:g} s, "
                  f"{cl.real_time_factor_100s_projected:.1f}x projected for 100 s.  ",
                  f"Checks (plant state at {s.stop:g} s, max abs difference): a vs b "
                  f"{ch.a_vs_b:.3g}, a vs c {ch.a_vs_c:.3g} (must be <= {EQUAL:g}); "
                  f"d vs quadcosim Jacobi {ch.d_vs_jacobi:.3g}, e vs quadcosim Jacobi "
                  f"{ch.e_vs_jacobi:.3g}; repeatability a {ch.a_repeatable:.3g}, d "
                  f"{ch.d_repeatable:.3g}, e {ch.e_repeatable:.3g}.", ""]
    d_steps = r.closed_loop.controllers["idapbc"].columns["d"].steps
    lines += ["(d) starts every connector at 0.0, so its first step sees zero inputs where "
              "quadcosim's Jacobi and libcosim see the initialized outputs: that step is the "
              "difference d vs Jacobi. (d) accumulates time by addition, so it may take one "
              f"step more than stop/step (here {d_steps} steps); its per-step figure divides "
              "by its own step count. (a) records every output (47 values) every 10 ms, 31 of "
              "them taken from the exchange's buffers, and hands the rows to a writer process "
              "that formats results.csv on the other core (about 0.8 us per value); the "
              "issue defines (b) without recording; (d) records every connector at every step "
              "(it cannot be turned off); (e) keeps a last-value observer (libcosim copies "
              "every variable after every step into it).", ""]
    bd = r.breakdown
    lines += [f"### Where (a) - (b) goes (IDA-PBC, {bd.stop_s:g} s, loop only)", "",
              "Each variant runs with the floor (b) taking turns beside it, as in the table "
              "above, and is compared with the floor of its own run; (b') takes its turns "
              "beside a0, with (b) (the two swap places every turn). The (b) row is the floor "
              "of the a0 runs; each row's runs met their own pace, so compare rows by the two "
              "columns against (b), not by their loop us/step.", ""]
    rows = [[k, fmt(v.loop_us_per_step), fmt(v.minus_floor_us_per_step),
             fmt(v.over_floor, 3), fmt(v.setup_s, 3)]
            for k, v in bd.rows.items()]
    lines += [print_table(rows, ["variant", "loop us/step", "minus (b), same run",
                                 "over (b), same run", "setup + teardown [s]"]), ""]
    return lines


def _blocks_md(r: Results) -> list[str]:
    """In-process and through FMI."""
    lines: list[str] = []
    b = r.blocks
    lines += [f"## 2. Per block (inputs replayed from {b.steps_replayed} steps of the "
              "closed loop)", "", "In-process, us per call:", ""]
    lines += [print_table([[k, fmt(v, 2), fmt(b.in_probes[k], 3)]
                           for k, v in b.in_process.items()],
                          ["block method", "us per call", "in speed probes (same repetition)"]), ""]
    lines += [absolute_targets_pace(b), ""]
    lines += ["Through FMI (raw ctypes calls on one instance), us per call and per step:", ""]
    rows = [[blk, k, fmt(v, 2)] for blk, calls in b.fmi.items() for k, v in calls.items()]
    lines += [print_table(rows, ["FMU", "call", "us"]), ""]
    return lines


def _growth_md(r: Results) -> list[str]:
    """With the stop time and with the number of vehicles."""
    lines: list[str] = []
    st, vh = r.growth.stop_time, r.growth.vehicles
    lines += ["## 3. Growth (quadcosim, IDA-PBC)", "",
              f"With the stop time: each run takes turns every 10 ms with the floor (b), which "
              f"is renewed every {st.segment_s:g} s of simulated time (new instances given "
              "the old ones' FMU state), so it is never older than that, does the same work on "
              "the same trajectory, sees the machine at the same pace and cannot grow with the "
              "run. "
              "A run's cost is (a)'s stepping time (setup left out) over the floor's: whole "
              "(all of it, rare costs such as a collection or a results.csv send included) and "
              "steady (the median over the turns). A cost that rose along a run (in the "
              "master, its recording or the FMU instances) would raise it in the later "
              "segments and the longer runs. The verdict uses the whole cost. Not seen in a/b: "
              "a cost that rose with the FMUs' state, which the renewed floor carries (its "
              "serialized size at each renewal is given below instead), and a slowdown shared "
              "by (a) and the floor (the whole process, the machine), which would show in us "
              "per step only, where the machine's pace moves as much.", ""]
    rows = [[f"{stop:g} s", fmt(row.wall_s, 2), fmt(row.steady_us_per_step),
             fmt(row.floor_us_per_step), fmt(row.a_over_b_whole, 3),
             fmt(row.a_over_b_steady, 3),
             " / ".join(f"{x.median:.3f}" for x in row.a_over_b_whole_per_segment),
             fmt(row.setup_s, 3)]
            for stop, row in st.rows.items()]
    fit, sp = st.fit_wall_s_vs_stop_s, st.spreads
    longest = f"{max(st.rows):g} s"
    lines += [print_table(rows, ["stop time", "wall time [s]", "steady us/step (a)",
                                 "floor us/step (b)", "a/b whole", "a/b steady",
                                 f"a/b whole per {st.segment_s:g} s segment (medians)",
                                 "setup [s]"]), "",
              f"Spread (max/min - 1) of the median a/b across stop times: "
              f"{sp['whole'].stop_times * 100:.1f} % whole, "
              f"{sp['steady'].stop_times * 100:.1f} % steady; across the {longest} run's "
              f"segments: {sp['whole'].segments * 100:.1f} % whole, "
              f"{sp['steady'].segments * 100:.1f} % steady. In us per step, across stop "
              f"times: {st.us_spread * 100:.1f} % (the machine's pace included). Fit per "
              f"repetition, wall = a + b T: a = {fmt(fit.intercept, 3)} s, b = "
              f"{fmt(fit.slope.scaled(1e3))} ms per simulated s, largest residual "
              f"{fmt(fit.max_relative_residual.scaled(), 1)} % (the floor's turns left out; "
              "its free intercept can absorb a per-step cost that grows, so it is no "
              "verdict). The FMUs' serialized state grew by at most "
              f"{st.fmu_state_growth * 100:.2f} % from a run's first renewal to its later "
              "ones (it is JSON text, whose numbers take more or fewer digits).", "",
              f"With the number of vehicles in one system ({vh.stop_s:g} s each, read back "
              "from the SSP file it was written to; every vehicle its own reference, "
              "controller, plant, disturbance): beside each run of n vehicles, n floors of one "
              "vehicle (the paper loop, each its own instances) take turns every 10 ms, the "
              "same work by n independent loops, at the same pace and with as much else in the "
              "caches. A run's cost is (a)'s time over one floor's (their mean), in one-vehicle "
              "floors per step, whole and steady as above. The verdict uses the whole cost.",
              ""]
    rows = [[n, row.fmus, fmt(row.steady_us_per_step), fmt(row.floor_us_per_step),
             fmt(row.a_over_b_whole, 3), fmt(row.a_over_b_steady, 3),
             f"{row.a_over_b_whole.median / row.fmus:.3f}",
             fmt(row.setup_s, 3)] for n, row in vh.rows.items()]
    fa, fu, fm = vh.fit_a_over_b_vs_fmus, vh.fit_us_vs_fmus, vh.fit_medians
    lines += [print_table(rows, ["vehicles", "FMUs", "steady us/step (a)",
                                 "one floor us/step (b)", "a/b whole", "a/b steady",
                                 "a/b whole per FMU", "setup [s]"]), "",
              f"Fit to the median whole costs, a/b = a + b FMUs: a = {fm.intercept:.3f}, "
              f"b = {fm.slope:.4f} per FMU ({fm.slope * 4:.3f} floors per vehicle); "
              f"largest residual {fm.max_relative_residual * 100:.1f} %; to the steady "
              f"costs: {vh.fit_steady_medians.max_relative_residual * 100:.1f} %. The "
              f"fit per repetition: a = {fmt(fa.intercept, 3)}, b = {fmt(fa.slope, 4)} "
              f"per FMU; largest residual {fmt(fa.max_relative_residual.scaled(), 1)} %. In "
              f"us, per repetition: largest residual "
              f"{fmt(fu.max_relative_residual.scaled(), 1)} % (the machine's pace included). "
              f"Spread of the median per-FMU cost: {vh.per_fmu_spread * 100:.1f} % (max/min "
              "- 1).", ""]
    return lines


MEMORY_RUNS = ("stream_100", "stream_1000", "memory_100", "memory_1000")


def _memory_md(r: Results) -> list[str]:
    """The streaming and in-memory runs."""
    m = r.memory
    lines = ["## 4. Peak memory (IDA-PBC, recording every 10 ms, each run its own process)", "",
             f"1000 s runs: {'included' if m.long_runs.included else 'not run'} "
             f"({m.long_runs.why}).", ""]
    rows = []
    for label in MEMORY_RUNS:
        d = m.runs.get(label)
        if not d:
            continue
        picks = d.rss_samples_kb
        picks = [picks[0], picks[len(picks) // 2], picks[-1]] if len(picks) > 2 else picks
        samples = ", ".join(f"{t:g} s: {kb / 1024:.1f}" for t, kb in picks)
        rows.append([label.replace("_", " ") + " s", f"{d.rss_before_run_kb / 1024:.1f}",
                     f"{d.peak_rss_run_kb / 1024:.1f}",
                     f"{d.writer_peak_rss_kb / 1024:.1f}",
                     (f"{d.peak_rss_with_array_kb / 1024:.1f}"
                      if d.peak_rss_with_array_kb else "-"),
                     d.rows, f"{d.csv_bytes / 1e6:.1f}", samples, d.exit_code])
    lines += [print_table(rows, ["run", "RSS before the run [MB]", "peak RSS (VmHWM) [MB]",
                                 "CSV writer's peak RSS [MB]",
                                 "peak after reading .data [MB]", "rows", "CSV [MB]",
                                 "RSS along the run [MB]", "exit code"]), "",
              "Peak RSS is the child's own VmHWM (/proc/self/status) after the run; its CSV "
              "writer's is the writer's VmHWM, read while it runs (every 10 s simulated and at "
              "the last row). The target adds the two. "
              "getrusage/wait4 ru_maxrss is in results.json but not used: it also counts the "
              "benchmark's own pages the child held between fork and exec. The runs execute "
              "concurrently (the 1000 s ones take about one core each), so their wall times "
              "are not benchmark figures. Each child ends without the interpreter's teardown "
              "(orchestrator.engine.fmu.end_process), so a nonzero exit code means it failed after "
              "reporting.", ""]
    return lines


def _sweep_md(r: Results) -> list[str]:
    """The sweep's throughputs and a worker's memory."""
    w = r.sweep
    m = w.memory
    rounds = [(f"{x.how}, round {i + 1}", x) for i, turn in enumerate(w.pool_rounds)
              for x in (turn.sweep, turn.pool)]
    per_round = ", ".join(f"{turn.sweep_over_pool:.3f}" for turn in w.pool_rounds)
    rows = [[how, x.workers, x.runs, f"{x.runs_per_s:.3f}", f"{x.wall_s:.1f}",
             "-" if x.running_s is None else f"{x.running_s:.1f}"]
            for how, x in [(w.sweep_1_worker.how, w.sweep_1_worker),
                           (w.sweep_2_workers.how, w.sweep_2_workers), *rounds,
                           (w.quadcosim_run_loop.how, w.quadcosim_run_loop),
                           (w.plain_process.how, w.plain_process)]]
    return [f"## 5. Sweeps on Dask (IDA-PBC over noise seeds, {w.stop_s:g} s per run)", "",
            print_table(rows, ["how", "workers", "runs", "runs/s", "wall [s]",
                               "cluster up [s]"]), "",
            f"Speed-up of 2 workers over 1: {2 * w.efficiency_2_workers:.2f} (efficiency "
            f"{w.efficiency_2_workers:.2f}); sweep over the bare pool {w.sweep_over_pool:.3f} "
            f"with the cluster up, {w.sweep_over_pool_with_start_up:.3f} with its start-up "
            f"(medians of {len(w.pool_rounds)} rounds: {per_round}); "
            f"over the `quadcosim run` loop {w.sweep_over_run_loop:.1f}. One worker with the "
            f"cluster up took {w.overhead_per_run:.1%} longer than the same runs one after "
            "the other in one plain process. A "
            f"worker's RSS over {m.runs} runs of {m.stop_s:g} s: {m.rss_mb_after_first:.1f} MB "
            f"after the first, {m.rss_mb_after_10:.1f} after 10, {m.rss_mb_at_half:.1f} after "
            f"{m.runs // 2}, {m.rss_mb_at_end:.1f} at the end; sys.path "
            f"{m.sys_path_entries} entries. Wall times include the start-up of "
            "the cluster or pool.", ""]


def _profile_md(r: Results) -> list[str]:
    """CProfile's top functions."""
    p = r.profile
    lines = [f"## Profile of (a): cProfile, {p.controller}, {p.stop_s:g} s simulated "
             f"({p.steps} steps), top {len(p.top)} by tottime", "",
             f"Total under the profiler {p.total_s_under_profiler:.2f} s.", ""]
    rows = [[x.function, x.ncalls, f"{x.tottime_s:.3f}", f"{x.tottime_share:.1%}",
             f"{x.tottime_us_per_step:.2f}", f"{x.cumtime_s:.3f}"] for x in p.top]
    lines += [print_table(rows, ["function", "calls", "tottime [s]", "share", "us/step",
                                 "cumtime [s]"]), ""]
    return lines
