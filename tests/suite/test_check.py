"""``occbench check``: summaries for good files, one line per error and exit code 2 for bad ones."""

import json
from pathlib import Path

import pytest

from occbench import catalog
from occbench.cli import main

DATA = Path(__file__).parents[1] / "data" / "bddl"


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_check_shipped_task_prints_summary(capsys):
    task = sorted(catalog.task_files())[0]
    code, out, err = run(capsys, "check", task)
    assert code == 0 and err == ""
    assert "goal     :" in out and "cameras  : agentview, wrist" in out
    assert "model    :" in out


def test_check_json_has_objects_regions_goal_cameras(capsys):
    code, out, _ = run(capsys, "check", str(DATA / "predicates_scene.bddl"), "--json")
    (report,) = json.loads(out)
    assert code == 0 and report["ok"] is True
    assert report["objects"] == {
        "akita_black_bowl_1": "akita_black_bowl",
        "plate_1": "plate",
        "white_yellow_mug_1": "white_yellow_mug",
    }
    assert "wooden_cabinet_1_bottom_region" in report["regions"]
    assert report["goal"] == ["(On akita_black_bowl_1 plate_1)", "(TurnOff flat_stove_1)"]
    assert report["cameras"] == ["agentview", "wrist"]
    assert report["evaluate"]["(TurnOff flat_stove_1)"] is True


def test_parse_only_does_not_build(capsys):
    code, out, _ = run(capsys, "check", "--parse-only", "--json", str(DATA / "bad_category.bddl"))
    (report,) = json.loads(out)
    assert code == 0 and "model_hash" not in report


def test_syntax_error_is_one_line_with_line_and_column(capsys):
    path = DATA / "bad_unbalanced.bddl"
    code, out, err = run(capsys, "check", str(path))
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1
    assert lines[0].startswith(f"{path}:")
    _, line, col, message = lines[0].split(":", 3)
    assert int(line) > 0 and int(col) > 0 and "expected ')'" in message
    assert "Traceback" not in err


def test_unknown_category_names_it_and_lists_known(capsys):
    code, _, err = run(capsys, "check", str(DATA / "bad_category.bddl"))
    (line,) = err.strip().splitlines()
    assert code == 2
    assert "flying_teapot" in line and "akita_black_bowl" in line and "wooden_cabinet" in line


def test_undeclared_reference_names_it(capsys):
    code, _, err = run(capsys, "check", str(DATA / "bad_reference.bddl"))
    assert code == 2 and "ketchup_1" in err and len(err.strip().splitlines()) == 1


def test_unplaceable_object_names_object_and_region(capsys):
    path = DATA / "bad_placement.bddl"
    code, _, err = run(capsys, "check", str(path))
    (line,) = err.strip().splitlines()
    assert code == 2
    # points at the (On plate_2 ...) line of the file
    assert line.startswith(f"{path}:11:")
    assert "plate_2" in line and "kitchen_table_spot" in line and "1000 tries" in line


def test_unknown_task_id_lists_known_tasks(capsys):
    code, _, err = run(capsys, "check", "no_such_task")
    assert code == 2 and "no_such_task" in err and sorted(catalog.task_files())[0] in err


@pytest.mark.parametrize("bad", ["bad_range.bddl", "bad_domain.bddl", "bad_missing_goal.bddl"])
def test_every_bad_file_exits_2_without_traceback(capsys, bad):
    code, _, err = run(capsys, "check", str(DATA / bad))
    assert code == 2 and err.startswith(str(DATA / bad)) and "Traceback" not in err


def test_a_fixture_on_an_unknown_region_gives_its_line_and_column(tmp_path, capsys):
    text = catalog.resolve("scene2_bowl").read_text()
    old = "(On wooden_cabinet_1 kitchen_table_cabinet_region)"
    line = text[: text.index(old)].count("\n") + 1
    col = text.splitlines()[line - 1].index(old) + 1
    bad = tmp_path / "moon.bddl"
    bad.write_text(text.replace(old, "(On wooden_cabinet_1 kitchen_table_moon_region)"))
    code, _, err = run(capsys, "check", str(bad))
    (message,) = err.strip().splitlines()
    assert code == 2 and message.startswith(f"{bad}:{line}:{col}:")
    assert "'kitchen_table_moon_region', which is not a declared region" in message


@pytest.mark.parametrize(
    ("old", "new", "message"),
    [
        ("(On akita_black_bowl_1 kitchen_table_bowl_region)",
         "(On akita_black_bowl_1 kitchen_table_moon_region)",
         "'akita_black_bowl_1' is placed on 'kitchen_table_moon_region', which is no region, "
         "site or object"),
        ("(bowl_region (:target kitchen_table)", "(bowl_region (:target moon_table)",
         "(region 'bowl_region' is on 'moon_table', not in the scene)"),
    ],
)  # fmt: skip
def test_an_object_on_an_unknown_region_or_target_is_located_and_named(tmp_path, capsys, old,
                                                                        new, message):  # fmt: skip
    text = catalog.resolve("scene2_bowl").read_text()
    pred = "(On akita_black_bowl_1 kitchen_table_bowl_region)"
    line = text[: text.index(pred)].count("\n") + 1
    bad = tmp_path / "moon.bddl"
    bad.write_text(text.replace(old, new))
    code, _, err = run(capsys, "check", str(bad))
    (found,) = err.strip().splitlines()
    assert code == 2 and found.startswith(f"{bad}:{line}:") and message in found
