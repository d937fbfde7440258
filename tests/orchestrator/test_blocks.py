"""Blocks by path and mapping files: a controller with foreign names, wired by a mapping with
gains, flies the same trajectory bit for bit as the same law with the loop's names (also
through an exported SSP); every misfit is refused before anything runs, by name, with the
entry that would fix it."""

import json
import shutil
from pathlib import Path

import pytest

from quadcosim.fmu_wrappers.build import build_file
from quadcosim.fmu_wrappers.scaffold import new_controller
from quadcosim.orchestrator.engine.ssp import read_ssp_contents
from quadcosim.orchestrator.studies.run import run_system
from quadcosim.orchestrator.studies.scenarios import ScenarioError, closed_loop, load_scenario
from quadcosim.orchestrator.studies.scenarios.blocks import load_mapping
from tests.cli_runner import quadcosim as quadcosim_process

STATE = ("x", "y", "z", "phi", "theta", "psi",
         "x_dot", "y_dot", "z_dot", "phi_dot", "theta_dot", "psi_dot")
REFERENCE = tuple(f"{a}_ref{d}" for d in ("", "_dot", "_ddot") for a in ("x", "y", "z", "psi"))
# The foreign controller's names: s_* for the state, r_* for the reference, z / 2 as z_half,
# and the rotor commands in units of 1024 rad2/s2 (powers of two: the products are exact).
FOREIGN = {**{n: f"s_{n}" for n in STATE}, "z": "z_half", **{n: f"r_{n}" for n in REFERENCE},
           **{f"Omega2_{i}": f"w{i}" for i in range(1, 5)}}
MAPPING = {**{f: n for n, f in FOREIGN.items()},
           "z_half": {"to": "z", "gain": 0.5},
           **{f"w{i}": {"to": f"Omega2_{i}", "gain": 1024} for i in range(1, 5)}}


def quadcosim(*args: str) -> tuple[int, str, str]:
    """The CLI in a child process: exit code, stdout, stderr."""
    done = quadcosim_process(*args)
    return done.returncode, done.stdout, done.stderr


def foreign_script(script: Path) -> None:
    """The scaffold's law with the FOREIGN names, reading z / 2 and giving Omega2 / 1024."""
    text = script.read_text()
    edits = [
        ("from dataclasses import dataclass\n",
         f"from dataclasses import dataclass, replace\n\nFOREIGN = {FOREIGN!r}\n"),
        ("        x, y, z, phi, theta, psi, xd, yd, zd, phid, thd, psid = state\n",
         "        x, y, z, phi, theta, psi, xd, yd, zd, phid, thd, psid = state\n"
         "        z = 2.0 * z\n"),
        ("        return (c - pitch + yaw, c + roll - yaw, c + pitch + yaw, c - roll - yaw)\n",
         "        return tuple(w / 1024.0 for w in (c - pitch + yaw, c + roll - yaw,\n"
         "                                          c + pitch + yaw, c - roll - yaw))\n"),
        ("    VARIABLES = (INPUTS + command_outputs(\", PD plus gravity\")\n"
         "                 + parameters_of(ForeignPdParameters))\n",
         "    VARIABLES = tuple(replace(v, name=FOREIGN.get(v.name, v.name)) for v in (\n"
         "        INPUTS + command_outputs(\", PD plus gravity\")\n"
         "        + parameters_of(ForeignPdParameters)))\n"),
    ]
    for old, new in edits:
        assert old in text, old
        text = text.replace(old, new)
    script.write_text(text)


@pytest.fixture(scope="module")
def laws(tmp_path_factory) -> dict[str, Path]:
    """LoopPd.fmu (the scaffold's law, the loop's names), ForeignPd.fmu (the same law with
    FOREIGN names and scales) and its mapping file."""
    folder = tmp_path_factory.mktemp("laws")
    built = {}
    for name in ("loop_pd", "foreign_pd"):
        script, _ = new_controller(name, folder)
        if name == "foreign_pd":
            foreign_script(script)
        fmu, problems = build_file(script, folder)
        assert problems == [], problems
        built[name] = fmu
    mapping = folder / "foreign_pd.json"
    mapping.write_text(json.dumps(MAPPING, indent=1))
    return {**built, "mapping": mapping}


def plant_rows(folder: Path) -> list[list[str]]:
    """results.csv's time and plant columns, as text (bit for bit)."""
    lines = (folder / "results.csv").read_text().splitlines()
    header = lines[0].split(",")
    keep = [i for i, name in enumerate(header) if name == "time" or name.startswith("plant.")]
    return [[row.split(",")[i] for i in keep] for row in lines]


def test_a_mapped_foreign_controller_flies_the_same_trajectory_bit_for_bit(laws, tmp_path):
    scenario = load_scenario()
    loop = closed_loop(scenario, controller=laws["loop_pd"]).with_experiment(stop=3.0)
    mapped = closed_loop(scenario, controller=laws["foreign_pd"],
                         mappings={"controller": laws["mapping"]}).with_experiment(stop=3.0)
    scaled = {str(c): c.transformation for c in mapped.connections if c.transformation}
    assert scaled == {"plant.z -> controller.z_half": load_mapping(laws["mapping"])[
        "z_half"].transformation, **{f"controller.w{i} -> plant.Omega2_{i}": load_mapping(
            laws["mapping"])[f"w{i}"].transformation for i in range(1, 5)}}
    for system, folder in ((loop, tmp_path / "loop"), (mapped, tmp_path / "mapped")):
        assert run_system(system, folder).result.status == "completed"
    rows = plant_rows(tmp_path / "loop")
    assert len(rows) == 302 and rows == plant_rows(tmp_path / "mapped")
    assert rows[-1] != rows[1]  # it flew


def test_the_mapping_goes_into_the_ssp_as_linear_transformations(laws, tmp_path):
    code, out, err = quadcosim("export-ssp", "--controller", str(laws["foreign_pd"]), "--map",
                               f"controller={laws['mapping']}", "-o", str(tmp_path / "m.ssp"))
    assert code == 0, err
    system = read_ssp_contents(tmp_path / "m.ssp").system
    factors = {str(c): c.transformation.factor for c in system.connections if c.transformation}
    assert factors == {"plant.z -> controller.z_half": 0.5,
                       **{f"controller.w{i} -> plant.Omega2_{i}": 1024.0 for i in range(1, 5)}}
    code, _, err = quadcosim("run", str(tmp_path / "m.ssp"), "--stop-time", "1", "--quiet",
                             "--output", str(tmp_path / "from_ssp"))
    assert code == 0, err
    direct = closed_loop(load_scenario(), controller=laws["loop_pd"]).with_experiment(stop=1.0)
    run_system(direct, tmp_path / "direct")
    assert plant_rows(tmp_path / "from_ssp") == plant_rows(tmp_path / "direct")


def refusal(tmp_path, laws, mapping: dict, *options: str) -> str:
    """The stderr of `quadcosim run` refusing the foreign controller with this mapping."""
    file = tmp_path / "mapping.json"
    file.write_text(json.dumps(mapping))
    code, out, err = quadcosim("run", "--controller", str(laws["foreign_pd"]), "--map",
                               f"controller={file}", *options, "--stop-time", "1",
                               "--output", str(tmp_path / "out"))
    assert code == 2 and "Traceback" not in err
    assert not (tmp_path / "out").exists()
    return err


def test_without_a_mapping_each_foreign_signal_is_listed_with_its_fix(laws, tmp_path):
    code, _, err = quadcosim("run", "--controller", str(laws["foreign_pd"]), "--stop-time", "1",
                             "--output", str(tmp_path / "out"))
    assert code == 2 and "Traceback" not in err
    assert ("controller input 's_phi' is fed by no signal of the loop, which offers x_ref, "
            in err)
    assert '--map controller=FILE.json), "s_phi": "<the loop\'s name>" (candidates: phi' in err
    assert ("plant input 'Omega2_1' is fed by no signal of the loop: no controller output is "
            'Omega2_1; map one in a mapping file (--map controller=FILE.json), '
            '"<its output>": "Omega2_1"' in err)
    assert err.count(" is fed by no signal") == 24 + 4


def test_a_missing_entry_a_name_the_fmu_lacks_and_one_the_loop_lacks(laws, tmp_path):
    mapping = {k: v for k, v in MAPPING.items() if k != "s_psi"}
    mapping["s_rho"] = "phi"  # no such variable in the FMU
    mapping["w4"] = "Omega2_5"  # no such signal in the loop
    err = refusal(tmp_path, laws, mapping)
    assert "controller input 's_psi' is fed by no signal of the loop" in err
    assert ("'s_rho' is no input or output of " in err and "(did you mean: s_phi" in err)
    assert ("'w4' -> 'Omega2_5': the loop has no signal 'Omega2_5' for a controller output "
            "(did you mean: Omega2_4, Omega2_3, Omega2_2); valid: Omega2_1, Omega2_2, "
            "Omega2_3, Omega2_4" in err)
    assert ("plant input 'Omega2_4' is fed by no signal of the loop: no controller output is "
            'Omega2_4; map one in its mapping ' in err and '"<its output>": "Omega2_4" '
            "(its outputs: w4)" in err)


def test_a_unit_mismatch_needs_the_conversion(laws, tmp_path):
    mapping = {**MAPPING, "s_x": "x_dot", "s_x_dot": "x"}  # m into m/s, m/s into m
    err = refusal(tmp_path, laws, mapping)
    assert ("controller input 's_x' is in m, the loop's x_dot in m/s: give the conversion in "
            'its mapping' in err and '"s_x": {"to": "x_dot", "gain": G, "offset": O} with the '
            "G and O that turn m/s into m" in err)
    assert "controller input 's_x_dot' is in m/s, the loop's x in m" in err


def test_malformed_mappings_and_options_are_refused(laws, tmp_path):
    err = refusal(tmp_path, laws, {"s_x": {"to": "x", "gain": 0}, "s_y": 3,
                                   "s_z": {"to": "y", "scale": 2}})
    for expected in ("'s_x': gain 0 would pass no signal", "'s_y': 3 is neither a name",
                     "'s_z': unknown keys ['scale']"):
        assert expected in err
    code, _, err = quadcosim("run", "--map", "pi-lot=m.json", "--map", "plant=a.json", "--map",
                             "plant=b.json", "--stop-time", "1")
    assert code == 2 and "--map 'pi-lot=m.json': write BLOCK=FILE.json" in err
    assert "--map plant is given twice" in err


def test_a_scenario_file_names_blocks_and_mappings_beside_it(laws, tmp_path, fmu_dir):
    shutil.copy(laws["foreign_pd"], tmp_path / "ForeignPd.fmu")
    shutil.copy(laws["mapping"], tmp_path / "foreign.json")
    shutil.copy(fmu_dir / "QuadrotorPlant.fmu", tmp_path / "MyPlant.fmu")
    scenario_file = tmp_path / "mine.json"
    scenario_file.write_text(json.dumps({
        "controller": "ForeignPd.fmu", "plant": "MyPlant.fmu",
        "mapping": {"controller": "foreign.json"}, "experiment": {"stop": 1.0}}))
    system = closed_loop(load_scenario(scenario_file))
    assert system.component("plant").fmu == tmp_path / "MyPlant.fmu"
    assert system.component("controller").fmu == tmp_path / "ForeignPd.fmu"
    assert sum(c.transformation is not None for c in system.connections) == 5
    assert run_system(system, tmp_path / "run").result.status == "completed"
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"plant": "heavy", "mapping": {"pilot": 3}}))
    with pytest.raises(ScenarioError) as caught:
        load_scenario(bad)
    assert "plant 'heavy' is not one of quadrotor, nor the path of a plant .fmu" in str(
        caught.value)
    assert "'mapping' maps blocks (reference, controller, plant, disturbance, or a" in str(
        caught.value)


def test_plant_reference_and_disturbance_by_path_run_as_the_built_in_ones(fmu_dir, tmp_path):
    copies = {}
    for role, name in (("plant", "QuadrotorPlant"), ("reference", "ReferenceTrajectory"),
                       ("disturbance", "ForcePulses")):
        copies[role] = tmp_path / f"My{name}.fmu"
        shutil.copy(fmu_dir / f"{name}.fmu", copies[role])
    common = ("--stop-time", "1", "--quiet", "--fmu-dir", str(fmu_dir))
    code, _, err = quadcosim("run", *common, "--output", str(tmp_path / "built_in"))
    assert code == 0, err
    by_path = [x for role, path in copies.items() for x in (f"--{role}", str(path))]
    code, _, err = quadcosim("run", *common, *by_path, "--output", str(tmp_path / "by_path"))
    assert code == 2  # the pulses' own names, F_x..F_z, are not the loop's
    assert ("plant input 'F_dist_x' is fed by no signal of the loop: no disturbance output is "
            'F_dist_x; map one in a mapping file (--map disturbance=FILE.json), "<its '
            'output>": "F_dist_x" (candidates: F_x)' in err)
    pulses = tmp_path / "pulses.json"
    pulses.write_text(json.dumps({f"F_{a}": f"F_dist_{a}" for a in "xyz"}))
    code, _, err = quadcosim("run", *common, *by_path, "--map", f"disturbance={pulses}",
                             "--output", str(tmp_path / "by_path"))
    assert code == 0, err
    assert ((tmp_path / "by_path" / "results.csv").read_bytes()
            == (tmp_path / "built_in" / "results.csv").read_bytes())


@pytest.mark.slow
def test_a_study_takes_a_plant_by_path(laws, fmu_dir, tmp_path):
    plant = tmp_path / "MyPlant.fmu"
    shutil.copy(fmu_dir / "QuadrotorPlant.fmu", plant)
    code, out, err = quadcosim("study", "--controllers", f"idapbc,{laws['loop_pd']}",
                               "--plant", str(plant), "--stop-time", "1",
                               "--quiet", "--fmu-dir", str(fmu_dir),
                               "--output", str(tmp_path / "study"))
    assert code == 0, err
    assert "| metric | IDA-PBC | LoopPd |" in out


@pytest.mark.slow
def test_a_study_of_a_mapped_controller_reads_its_commands_under_the_loops_names(
        laws, fmu_dir, tmp_path):
    out = tmp_path / "study"
    code, stdout, err = quadcosim("study", "--controller", str(laws["loop_pd"]), "--controller",
                                  str(laws["foreign_pd"]), "--map",
                                  f"ForeignPd={laws['mapping']}", "--stop-time", "1", "--quiet",
                                  "--fmu-dir", str(fmu_dir), "--output", str(out))
    assert code == 0, err
    table = json.loads((out / "table.json").read_text())
    same, mapped = table["LoopPd"], table["ForeignPd"]
    for metric in ("position_error_rms_m", "control_effort_rad2_per_s", "max_abs_phi_deg"):
        assert mapped[metric] == same[metric], metric  # the same flight, bit for bit
    header = (out / "ForeignPd" / "results.csv").read_text().splitlines()[0].split(",")
    assert {"controller.w1", "controller.Omega2_1"} <= set(header)


@pytest.mark.slow
def test_a_sweep_takes_blocks_by_path_and_mappings(laws, fmu_dir, tmp_path, capsys):
    from quadcosim.orchestrator.cli.commands import run_command
    from quadcosim.orchestrator.studies.sweep.results import read_rows

    plant = tmp_path / "MyPlant.fmu"
    shutil.copy(fmu_dir / "QuadrotorPlant.fmu", plant)
    laws_given = ["--controller", f"{laws['loop_pd']},{laws['foreign_pd']}"]
    common = [*laws_given, "--plant", str(plant), "--vary", "plant.tau_rotor=0,0.02",
              "--stop-time", "1", "--fmu-dir", str(fmu_dir), "--no-report"]
    assert run_command(["sweep", *common, "--output", str(tmp_path / "refused")]) == 2
    assert "ForeignPd loop: the loop cannot be wired" in capsys.readouterr().err
    code = run_command(["sweep", *common, "--map", f"ForeignPd={laws['mapping']}",
                        "--workers", "2", "--output", str(tmp_path / "out")])
    assert code == 0
    _, rows = read_rows(tmp_path / "out" / "runs.csv")
    metrics = ("position_error_rms_m", "max_abs_phi_deg", "control_effort_rad2_per_s")
    by_law = {}
    for row in rows:
        assert row["status"] == "completed"
        by_law.setdefault(Path(row["controller"]).stem, []).append([row[m] for m in metrics])
    assert by_law["LoopPd"] == by_law["ForeignPd"]  # mapped: the same flights, bit for bit
    assert by_law["LoopPd"][0] != by_law["LoopPd"][1]  # the rotor lag changed the flight
    record = json.loads((tmp_path / "out" / "sweep.json").read_text())
    assert str(plant.resolve()) in record["fmu_sha256"]


def test_an_offset_shifts_what_the_block_is_given(laws, tmp_path):
    """z_half given 0.5 z + 0.25: the law reads z 0.5 m high and flies 0.5 m below the path."""
    mapping = tmp_path / "offset.json"
    mapping.write_text(json.dumps({**MAPPING, "z_half": {"to": "z", "gain": 0.5,
                                                         "offset": 0.25}}))
    heights = {}
    for name, file in (("plain", laws["mapping"]), ("offset", mapping)):
        system = closed_loop(load_scenario(), controller=laws["foreign_pd"],
                             mappings={"controller": file}).with_experiment(stop=8.0)
        outcome = run_system(system, tmp_path / name, keep_in_memory=True)
        assert outcome.result.status == "completed"
        heights[name] = outcome.data["plant.z"][-100:]  # the last second
    shift = heights["offset"] - heights["plain"]
    assert abs(shift.mean() + 0.5) < 1e-3 and shift.std() < 1e-4  # transients decayed
