"""Tests for occbench.bddl: reader, writer, errors, and LIBERO's 130 task files."""

from __future__ import annotations

import hashlib
import pickle
import re
from pathlib import Path

import pytest

from occbench.bddl import (
    KNOWN_PREDICATES,
    BDDLError,
    BDDLErrors,
    BDDLReferenceError,
    BDDLSyntaxError,
    ObjectDecl,
    Predicate,
    Problem,
    Region,
    check_references,
    parse_file,
    parse_string,
    to_bddl,
)
from occbench.bddl.sexpr import Atom, SList, read

DATA = Path(__file__).parents[1] / "data" / "bddl"
EXAMPLE = DATA / "kitchen_example.bddl"
def _libero_dir() -> Path:
    """LIBERO's bddl_files folder, from the data `make setup` installs (occbench.libero.data)."""
    from occbench.libero import data

    try:
        return data.data_root() / "bddl_files"
    except data.LiberoDataError:
        return Path("/nonexistent")


LIBERO_DIR = _libero_dir()
LIBERO_FILES = sorted(LIBERO_DIR.rglob("*.bddl")) if LIBERO_DIR.is_dir() else []
LIBERO_SKIP = "LIBERO's task files are not installed: run `make setup` (hf-libero, as data)"

MINIMAL = """\
(define (problem LIBERO_Tabletop_Manipulation)
  (:domain robosuite)
  (:fixtures main_table - table)
  (:objects plate_1 - plate)
  (:goal (And (On plate_1 main_table)))
)
"""


@pytest.fixture(scope="module")
def example() -> Problem:
    return parse_file(EXAMPLE)


# ---------------------------------------------------------------- good fixture


def test_example_header_and_language(example: Problem) -> None:
    assert example.name == "LIBERO_Kitchen_Tabletop_Manipulation"
    assert example.problem_class == "LIBERO_Kitchen_Tabletop_Manipulation"
    assert example.name_key == "libero_kitchen_tabletop_manipulation"
    assert example.domain == "robosuite"
    assert example.language == "put the black bowl in the top drawer and turn off the stove"
    assert example.path == str(EXAMPLE)
    assert example.sha256 == hashlib.sha256(EXAMPLE.read_bytes()).hexdigest()
    assert example.sheet == (
        "occbench example task: bowl hidden behind the cabinet\n"
        "Occluder: wooden_cabinet_1 (front of the bowl)\n"
        "\n"
        "  camera: agentview"
    )


def test_example_regions(example: Problem) -> None:
    assert example.region_keys == (
        "kitchen_table_bowl_init_region",
        "kitchen_table_plate_init_region",
        "kitchen_table_cabinet_init_region",
        "kitchen_table_stove_init_region",
        "wooden_cabinet_1_top_region",
        "wooden_cabinet_1_top_side",
        "flat_stove_1_cook_region",
    )
    bowl = example.region("kitchen_table_bowl_init_region")
    assert bowl == Region(
        name="bowl_init_region",
        target="kitchen_table",
        ranges=((-0.1, 0.060000000000000005, -0.05, 0.1), (0.05, -0.01, 0.1, 0.001)),
        yaw_rotation=((0.0, 3.141592653589793),),
        rgba=(0.0, 0.0, 1.0, 0.5),
    )
    assert bowl.span is not None and (bowl.span.line, bowl.span.col) == (11, 7)
    assert not bowl.is_site
    plate = example.region("kitchen_table_plate_init_region")
    assert plate.ranges == ((-0.025, -0.025, 0.025, 0.025), (1.0, 2.0, 3.0, 4.0))
    assert plate.yaw_rotation == () and plate.rgba is None
    cabinet = example.region("kitchen_table_cabinet_init_region")
    assert cabinet.yaw_rotation == ((3.141592653589793, 3.141592653589793),)
    top = example.region("wooden_cabinet_1_top_region")
    assert top.is_site and top.target == "wooden_cabinet_1" and top.name == "top_region"
    assert [r.key for r in example.regions if r.is_site] == [
        "wooden_cabinet_1_top_region",
        "wooden_cabinet_1_top_side",
        "flat_stove_1_cook_region",
    ]
    with pytest.raises(BDDLReferenceError, match="no region 'nowhere'"):
        example.region("nowhere")


def test_example_declarations(example: Problem) -> None:
    assert example.fixtures == (
        ObjectDecl("kitchen_table", "kitchen_table", True),
        ObjectDecl("wooden_cabinet_1", "wooden_cabinet", True),
        ObjectDecl("flat_stove_1", "flat_stove", True),
    )
    assert example.objects == (
        ObjectDecl("akita_black_bowl_1", "akita_black_bowl", False),
        ObjectDecl("akita_black_bowl_2", "akita_black_bowl", False),
        ObjectDecl("plate_1", "plate", False),
    )
    assert len(example.declarations) == 6
    assert example.category_of("akita_black_bowl_2") == "akita_black_bowl"
    assert example.category_of("flat_stove_1") == "flat_stove"
    assert example.instances_of("akita_black_bowl") == ("akita_black_bowl_1", "akita_black_bowl_2")
    assert example.declaration("plate_1").fixture is False
    with pytest.raises(BDDLError, match="'ketchup_1'"):
        example.category_of("ketchup_1")
    assert example.obj_of_interest == ("akita_black_bowl_1", "wooden_cabinet_1_top_region")


def test_example_init_and_goal(example: Problem) -> None:
    assert example.init == (
        Predicate("On", ("akita_black_bowl_1", "kitchen_table_bowl_init_region")),
        Predicate("On", ("akita_black_bowl_2", "kitchen_table_bowl_init_region")),
        Predicate("On", ("plate_1", "kitchen_table_plate_init_region")),
        Predicate("On", ("wooden_cabinet_1", "kitchen_table_cabinet_init_region")),
        Predicate("On", ("flat_stove_1", "kitchen_table_stove_init_region")),
        Predicate("Open", ("wooden_cabinet_1_top_region",)),
        Predicate("TurnOn", ("flat_stove_1",)),
    )
    assert example.goal == (
        Predicate("In", ("akita_black_bowl_1", "wooden_cabinet_1_top_region")),
        Predicate("TurnOff", ("flat_stove_1",)),
    )
    assert str(example.goal[0]) == "(In akita_black_bowl_1 wooden_cabinet_1_top_region)"
    assert str(example.goal[1]) == "(TurnOff flat_stove_1)"
    assert example.scene_properties == () and example.requirements == ()
    assert check_references(example) == []


def test_problem_is_frozen_and_hashable(example: Problem) -> None:
    with pytest.raises(AttributeError):
        example.name = "x"  # type: ignore[misc]
    assert hash(example) == hash(parse_file(EXAMPLE))
    assert isinstance(example.regions, tuple) and isinstance(example.init, tuple)


def test_example_round_trip(example: Problem) -> None:
    text = to_bddl(example)
    again = parse_string(text)
    assert again == example
    assert again.sheet == example.sheet
    assert to_bddl(again) == text
    assert text.startswith("; occbench example task")
    assert "(TurnOff flat_stove_1)" in text and "(TurnOn flat_stove_1)" in text
    assert "    akita_black_bowl_1 akita_black_bowl_2 - akita_black_bowl" in text
    assert "(:rgba (0.0 0.0 1.0 0.5))" in text


# ---------------------------------------------------------------- dialect details


@pytest.mark.parametrize("spelling", ["TURNON", "TurnOn", "turnon", "Turnon"])
def test_predicates_are_case_insensitive(spelling: str) -> None:
    text = MINIMAL.replace("(On plate_1 main_table)", f"({spelling} Main_Table)")
    assert parse_string(text).goal == (Predicate("TurnOn", ("main_table",)),)


@pytest.mark.parametrize("spelling", ["On", "on", "ON"])
def test_on_spellings(spelling: str) -> None:
    text = MINIMAL.replace("(On plate_1", f"({spelling} PLATE_1")
    assert parse_string(text).goal == (Predicate("On", ("plate_1", "main_table")),)


def test_names_sections_and_keywords_case_insensitive() -> None:
    text = (
        "(DEFINE (Problem My_Task) (:DOMAIN RoboSuite) (:Fixtures Main_Table - TABLE)"
        " (:OBJECTS Plate_1 - Plate) (:GOAL (AND (ON plate_1 MAIN_TABLE))))"
    )
    p = parse_string(text)
    assert p.name == "My_Task" and p.name_key == "my_task"
    assert p.fixtures == (ObjectDecl("main_table", "table", True),)
    assert p.objects == (ObjectDecl("plate_1", "plate", False),)
    assert p.goal == (Predicate("On", ("plate_1", "main_table")),)


def test_comments_in_odd_places() -> None:
    text = """\
; sheet line
(define ; after define
  (problem ; inside the header
     T) ;; after it
  (:domain ;; before the value
     robosuite);no space
  (:fixtures main_table ; between name and dash
     - ; between dash and category
     table)
  (:objects a_1 b_1 - bowl c_1 - plate)
  (:goal (And ; comment
     (On a_1 main_table) ; trailing ( with an unbalanced paren in a comment
     (On b_1 c_1)))) ; end
; trailing comment
"""
    p = parse_string(text)
    assert p.name == "T"
    assert p.sheet == "sheet line"
    assert p.fixtures == (ObjectDecl("main_table", "table", True),)
    assert [(d.name, d.category) for d in p.objects] == [
        ("a_1", "bowl"),
        ("b_1", "bowl"),
        ("c_1", "plate"),
    ]
    assert [str(g) for g in p.goal] == ["(On a_1 main_table)", "(On b_1 c_1)"]


def test_goal_forms() -> None:
    bare = MINIMAL.replace("(And (On plate_1 main_table))", "(On plate_1 main_table)")
    nested = MINIMAL.replace(
        "(And (On plate_1 main_table))", "(And (And (On plate_1 main_table)) (Up plate_1))"
    )
    assert parse_string(bare).goal == parse_string(MINIMAL).goal
    assert [g.name for g in parse_string(nested).goal] == ["On", "Up"]
    with pytest.raises(BDDLSyntaxError, match="only conjunctions"):
        parse_string(MINIMAL.replace("(And (On", "(Or (On"))
    with pytest.raises(BDDLSyntaxError, match="On takes 2 argument"):
        parse_string(MINIMAL.replace("(On plate_1 main_table)", "(On plate_1)"))


def test_numbers_and_raw_sections() -> None:
    text = MINIMAL.replace(
        "(:fixtures",
        "(:requirements :Strips) (:scene_properties (:floor Wood_Floor) (:wall x))\n"
        "  (:regions (r (:target main_table) (:ranges ((1 -2 +3.5 1E-3)))"
        " (:yaw_rotation ((-0.0 .5)))))\n  (:fixtures",
    )
    p = parse_string(text)
    assert p.region("main_table_r").ranges == ((1.0, -2.0, 3.5, 0.001),)
    assert p.region("main_table_r").yaw_rotation == ((-0.0, 0.5),)
    assert p.requirements == (":strips",)
    assert p.scene_properties == ((":floor", "wood_floor"), (":wall", "x"))
    assert parse_string(to_bddl(p)) == p


def test_sha256_of_string_and_equality_ignores_it() -> None:
    p = parse_string(MINIMAL)
    assert p.sha256 == hashlib.sha256(MINIMAL.encode("utf-8")).hexdigest()
    assert p.path == "<string>"
    q = parse_string("; a comment changes the hash but not the problem\n" + MINIMAL)
    assert q.sha256 != p.sha256 and q.sheet != p.sheet
    assert q.sheet == "a comment changes the hash but not the problem"


def test_sexpr_positions() -> None:
    nodes = read("(a\n  (b c))")
    assert len(nodes) == 1 and isinstance(nodes[0], SList)
    a, inner = nodes[0].items
    assert a == Atom("a", 1, 2)
    assert isinstance(inner, SList) and (inner.line, inner.col) == (2, 3)
    assert inner.items[1] == Atom("c", 2, 6)


# ---------------------------------------------------------------- bad files


def test_unbalanced_paren() -> None:
    path = DATA / "bad_unbalanced.bddl"
    with pytest.raises(BDDLSyntaxError) as info:
        parse_file(path)
    err = info.value
    assert (err.line, err.col) == (9, 1)
    assert err.message == "expected ')' to close '(' opened at 6:3, found end of file"
    assert str(err).startswith(f"{path}:9:1: ")
    assert "\n" not in str(err)


def test_extra_close_paren() -> None:
    with pytest.raises(BDDLSyntaxError) as info:
        parse_string("(define (problem x)))", path="x.bddl")
    assert (info.value.line, info.value.col) == (1, 21)
    assert str(info.value) == "x.bddl:1:21: unexpected ')' with no matching '('"


def test_non_number_in_ranges() -> None:
    path = DATA / "bad_range.bddl"
    with pytest.raises(BDDLSyntaxError) as info:
        parse_file(path)
    assert (info.value.line, info.value.col) == (6, 26)
    assert info.value.message == "expected a number in :ranges, found 'abc'"
    assert str(info.value).startswith(f"{path}:6:26: ")


@pytest.mark.parametrize("token", ["nan", "inf", "1_0", "0x10", "1e", "--1", "1.2.3"])
def test_strict_number_grammar(token: str) -> None:
    text = MINIMAL.replace(
        "(:fixtures", f"(:regions (r (:target t) (:ranges ((0 0 {token} 1)))))\n  (:fixtures"
    )
    with pytest.raises(BDDLSyntaxError, match=f"expected a number in :ranges, found '{token}'"):
        parse_string(text)


def test_wrong_range_arity() -> None:
    text = MINIMAL.replace("(:fixtures", "(:regions (r (:target t) (:ranges ((0 0 1)))))(:fixtures")
    with pytest.raises(BDDLSyntaxError, match="expected 4 numbers"):
        parse_string(text)


def test_unknown_predicate_lists_known_ones() -> None:
    with pytest.raises(BDDLSyntaxError) as info:
        parse_file(DATA / "bad_predicate.bddl")
    assert (info.value.line, info.value.col) == (6, 35)
    assert "unknown predicate 'Inside'" in info.value.message
    assert info.value.message.endswith("known predicates: " + " ".join(KNOWN_PREDICATES))
    assert KNOWN_PREDICATES == ("On", "In", "Open", "Close", "TurnOn", "TurnOff", "Up")


def test_undeclared_object_in_goal() -> None:
    path = DATA / "bad_reference.bddl"
    with pytest.raises(BDDLReferenceError) as info:
        parse_file(path)
    assert (info.value.line, info.value.col) == (6, 10)
    assert "'ketchup_1'" in info.value.message and ":goal" in info.value.message
    unchecked = parse_file(path, check=False)
    assert [e.message for e in check_references(unchecked)] == [
        "undeclared name 'ketchup_1' in (On ketchup_1 plate_1) in :goal"
    ]


def test_several_reference_errors_are_collected() -> None:
    text = MINIMAL.replace(
        "(:goal", "(:obj_of_interest ghost_1)\n  (:init (On a_1 b_1))\n  (:goal"
    ).replace("plate_1 - plate", "plate_1 plate_1 - plate")
    with pytest.raises(BDDLErrors) as info:
        parse_string(text, path="t.bddl")
    errs = info.value.errors
    assert [type(e) for e in errs] == [BDDLReferenceError] * 4
    assert [(e.line, e.col) for e in errs] == [(4, 21), (5, 21), (6, 10), (6, 10)]
    assert "'plate_1' is declared twice" in errs[0].message
    assert "'ghost_1'" in errs[1].message
    assert "'a_1'" in errs[2].message and "'b_1'" in errs[3].message
    lines = str(info.value).split("\n")
    assert len(lines) == 4 and all(line.startswith("t.bddl:") for line in lines)
    assert pickle.loads(pickle.dumps(info.value)).errors[1].message == errs[1].message


def test_site_and_undeclared_target_references_are_allowed() -> None:
    text = MINIMAL.replace(
        "(:fixtures",
        "(:regions (left_region (:target bowl_drainer_1)))\n  (:fixtures",
    ).replace(
        "(And (On plate_1 main_table))",
        "(And (On plate_1 bowl_drainer_1_left_region) (In plate_1 main_table_any_site))",
    )
    p = parse_string(text)
    assert p.region("bowl_drainer_1_left_region").is_site
    assert check_references(p) == []


def test_missing_goal() -> None:
    path = DATA / "bad_missing_goal.bddl"
    with pytest.raises(BDDLSyntaxError) as info:
        parse_file(path)
    assert (info.value.line, info.value.col) == (2, 1)
    assert info.value.message == "missing required section :goal"


def test_missing_several_sections() -> None:
    with pytest.raises(BDDLSyntaxError, match="missing required sections :domain, :objects"):
        parse_string("(define (problem x) (:goal (Up a)))")


def test_wrong_domain() -> None:
    with pytest.raises(BDDLSyntaxError) as info:
        parse_file(DATA / "bad_domain.bddl")
    assert (info.value.line, info.value.col) == (2, 12)
    assert info.value.message == "unsupported domain 'blocksworld'; expected 'robosuite'"


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("", "found end of file"),
        ("(foo)", "expected '(define (problem NAME) ...)'"),
        ("(define (problem x)) (define (problem y))", "unexpected text after the end"),
        ("(define (x))", "expected '(problem NAME)'"),
        (MINIMAL.replace("(:goal", "(:bogus 1)\n  (:goal"), "unknown section ':bogus'"),
        (MINIMAL.replace("(:fixtures", "(:domain robosuite) (:fixtures"), "appears twice"),
        (MINIMAL.replace("plate_1 - plate", "plate_1 bowl_1"), "expected '- category'"),
        (MINIMAL.replace("plate_1 - plate", "- plate"), "expected instance names before"),
        (MINIMAL.replace("(And (On plate_1 main_table))", "(And)"), "empty :goal"),
        (MINIMAL.replace("(:goal", "(:language a (b))\n  (:goal"), "a word in :language"),
        (MINIMAL.replace("(:goal", "(:regions (r (:ranges ((0 0 1 1)))))(:goal"), "no :target"),
        (MINIMAL.replace("(:goal", "(:regions (r (:target t) (:size 1)))(:goal"), ":size"),
    ],
)
def test_malformed(text: str, message: str) -> None:
    with pytest.raises(BDDLSyntaxError, match=re.escape(message)):
        parse_string(text)


def test_error_str_is_path_line_col() -> None:
    err = BDDLSyntaxError("boom", "a/b.bddl", 3, 5)
    assert str(err) == "a/b.bddl:3:5: boom"
    assert (err.path, err.line, err.col, err.message) == ("a/b.bddl", 3, 5, "boom")
    assert isinstance(err, BDDLError)
    assert str(pickle.loads(pickle.dumps(err))) == str(err)


# ---------------------------------------------------------------- LIBERO's own files


def test_libero_file_count() -> None:
    if not LIBERO_FILES:
        pytest.skip(LIBERO_SKIP)
    assert len(LIBERO_FILES) == 130


@pytest.mark.parametrize(
    "path",
    LIBERO_FILES or [pytest.param(None, marks=pytest.mark.skip(reason=LIBERO_SKIP))],
    ids=lambda p: p.relative_to(LIBERO_DIR).as_posix() if p else "absent",
)
def test_libero_file_parses_and_round_trips(path: Path) -> None:
    problem = parse_file(path)
    assert problem.domain == "robosuite"
    assert problem.name.startswith("LIBERO_")
    assert problem.language and problem.language == problem.language.lower()
    assert problem.goal and problem.objects and problem.fixtures
    assert problem.sha256 == hashlib.sha256(path.read_bytes()).hexdigest()
    assert all(p.name in KNOWN_PREDICATES for p in problem.init + problem.goal)
    again = parse_string(to_bddl(problem))
    assert again == problem
