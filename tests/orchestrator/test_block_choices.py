"""Block choices a loop would silently ignore or misreport: a mapping no block takes, a
block FMU given by a path that does not exist."""

import pytest

from quadcosim.orchestrator.cli.commands import run_command
from quadcosim.orchestrator.studies.scenarios import mapping_problems


def test_a_mapping_no_block_takes_is_named_with_the_keys_that_would_be_taken():
    assert mapping_problems({"plant": "p.json", "MyLaw": "m.json"}, ["idapbc", "x/MyLaw.fmu"]) \
        == []
    assert mapping_problems({"controller": "m.json"}, ["x/MyLaw.fmu"]) == []
    (law,) = mapping_problems({"Law": "m.json"}, ["idapbc", "x/MyLaw.fmu"])
    assert law == ("mapping Law=m.json: no block of the loop is named so; valid: reference, "
                   "plant, disturbance, controller, MyLaw")
    (built_in,) = mapping_problems({"controller": "m.json"}, ["idapbc"])
    assert "a built-in controller has the loop's names and takes no mapping" in built_in
    (two,) = mapping_problems({"controller": "m.json"}, ["a/One.fmu", "b/Two.fmu"])
    assert "name the one by its FMU's stem; valid: reference, plant, disturbance, One, Two" \
        in two


@pytest.mark.parametrize("command", ["run", "study", "sweep"])
def test_each_command_refuses_a_mapping_it_would_not_use(command, tmp_path, capsys):
    mapping = tmp_path / "m.json"
    mapping.write_text("{}")
    option = "--controllers" if command == "study" else "--controller"
    code = run_command([command, option, "idapbc", "--map", f"controller={mapping}",
                        "--stop-time", "0.1", "--output", str(tmp_path / "out")])
    assert code == 2
    assert "takes no mapping" in capsys.readouterr().err
    assert not (tmp_path / "out" / "results.csv").exists()


def test_a_block_fmu_given_by_a_path_that_is_not_there_is_a_path_to_check(tmp_path, capsys):
    code = run_command(["run", "--controller", str(tmp_path / "Nope.fmu"), "--plant",
                        str(tmp_path / "Gone.fmu"), "--stop-time", "0.1", "--output",
                        str(tmp_path / "out")])
    error = capsys.readouterr().err
    assert code == 2 and "make fmus" not in error
    assert f"the controller FMU {tmp_path / 'Nope.fmu'} given by path does not exist" in error
    assert f"the plant FMU {tmp_path / 'Gone.fmu'} given by path does not exist" in error
