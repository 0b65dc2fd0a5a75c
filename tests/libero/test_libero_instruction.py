"""A LIBERO task's instruction is LIBERO's (made from its file name), on all 130 files."""

import json
import re

import pytest

from occbench import catalog
from occbench.bddl import parse_file
from occbench.libero import assets, data
from occbench.libero.instruction import libero_instruction
from occbench.libero.suite import LiberoSuite

needs_data = pytest.mark.skipif(not data.available(), reason="hf-libero wheel not cached")

DIFFERS = "libero_spatial/pick_up_the_black_bowl_next_to_the_plate_and_place_it_on_the_plate"
"""A task whose ``:language`` ("pick the akita black bowl ...") is not LIBERO's."""
DIFFERS_TEXT = "pick up the black bowl next to the plate and place it on the plate"


def _by_name(stem: str) -> str:
    """The rule, written apart from occbench's: ``<WORDS>_SCENE<n>_`` off, ``_`` to spaces."""
    m = re.fullmatch(r"(?:[A-Z]+_)+SCENE[0-9]+_(.+)", stem)
    return " ".join((m.group(1) if m else stem).split("_"))


def _all_files():
    return [(s, p) for s in data.SUITES for p in data.bddl_files(s)] if data.available() else []


@pytest.mark.parametrize(
    ("name", "text"),
    [
        ("KITCHEN_SCENE3_turn_on_the_stove.bddl", "turn on the stove"),
        ("KITCHEN_SCENE10_close_the_top_drawer", "close the top drawer"),
        ("LIVING_ROOM_SCENE2_put_the_butter_in_the_basket", "put the butter in the basket"),
        ("libero_90/STUDY_SCENE1_pick_up_the_book", "pick up the book"),
        ("put_the_bowl_on_the_plate", "put the bowl on the plate"),
    ],
)
def test_the_instruction_is_the_file_name_without_its_scene_prefix(name, text):
    assert libero_instruction(name) == text


@needs_data
def test_every_one_of_liberos_130_tasks_has_liberos_instruction():
    files = _all_files()
    assert len(files) == 130
    for suite, path in files:
        problem = catalog.load(f"{suite}/{path.stem}")
        assert problem.language == _by_name(path.stem), path.name
        assert problem.sha256 == parse_file(path).sha256  # still the file's hash


@needs_data
def test_exactly_the_29_files_whose_language_is_not_liberos_change():
    changed: dict[str, list[str]] = {s: [] for s in data.SUITES}
    for suite, path in _all_files():
        own = parse_file(path).language
        given = LiberoSuite(suite).problem(f"{suite}/{path.stem}").language
        if given != own:
            changed[suite].append(path.stem)
        assert (given != own) == (own != _by_name(path.stem)), path.name
    counts = {s: len(v) for s, v in changed.items()}
    assert counts == {
        "libero_spatial": 10,
        "libero_object": 10,
        "libero_goal": 5,
        "libero_10": 0,
        "libero_90": 4,
    }
    assert sum(counts.values()) == 29
    assert DIFFERS.split("/")[1] in changed["libero_spatial"]


@needs_data
def test_a_libero_file_given_by_path_and_the_listing_have_liberos_instruction():
    path = LiberoSuite("libero_spatial").task_files()[DIFFERS]
    assert parse_file(path).language.startswith("pick the akita black bowl")
    assert catalog.load(path).language == DIFFERS_TEXT
    assert catalog.task_info(DIFFERS).as_json()["instruction"] == DIFFERS_TEXT


def test_occbenchs_own_tasks_keep_their_files_language():
    own = parse_file(catalog.resolve("scene2_bowl")).language
    assert own and catalog.load("scene2_bowl").language == own


@needs_data
def test_the_manifest_says_where_each_suites_instruction_comes_from():
    from occbench.eval.score import suite_provenance

    found = suite_provenance((DIFFERS, "scene2_bowl"))
    assert found["libero_spatial"]["instruction"] == "file name"
    assert found["occlusion-lite"]["instruction"] == ":language"


needs_assets = pytest.mark.skipif(
    not (assets.available() and data.available()), reason="LIBERO's assets or data missing"
)


@needs_assets
def test_the_runner_gives_a_policy_liberos_instruction():
    from occbench.eval.episode import EpisodeSpec
    from occbench.eval.runner import EpisodeWorker, RunSettings

    settings = RunSettings(policy="fake_policies:TellsItsPrompt", tasks=(DIFFERS,), episodes=1)
    worker = EpisodeWorker(settings)
    try:
        record = worker.run(EpisodeSpec(DIFFERS, 0, 0, 0, max_steps=1))
    finally:
        worker.stop()
    assert record.error is None and record.extra["prompt"] == DIFFERS_TEXT


@pytest.mark.slow
@needs_assets
def test_occbench_score_on_libero_spatial_gives_the_policy_liberos_instruction(tmp_path):
    from occbench.cli import main

    out = tmp_path / "run"
    argv = [
        "score",
        "--policy",
        "fake_policies:TellsItsPrompt",
        "--tasks",
        DIFFERS,
        "--episodes",
        "1",
        "--max-steps",
        "1",
        "--step-timeout",
        "600",
        "--out",
        str(out),
    ]
    assert main(argv) == 0
    (line,) = (out / "episodes.jsonl").read_text().splitlines()
    assert json.loads(line)["error"] is None and json.loads(line)["prompt"] == DIFFERS_TEXT
