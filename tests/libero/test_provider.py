import math

import mujoco
import numpy as np
import pytest

from occbench.bddl import parse_string
from occbench.libero import assets
from occbench.libero.objects import BY_CATEGORY, CLASSES, category_name
from occbench.objects import registry
from occbench.objects.base import ObjectLibraryError
from occbench.scene import placement
from occbench.scene.world import BUILTIN_ARENA, choose_world

needs_assets = pytest.mark.skipif(not assets.available(), reason="LIBERO's assets not installed")


def test_category_names_split_at_capitals_and_digits():
    assert category_name("Chefmate8Frypan") == "chefmate_8_frypan"
    assert category_name("GlazedRimPorcelainRamekin") == "glazed_rim_porcelain_ramekin"
    assert len(CLASSES) == 49 and len(BY_CATEGORY) == 49
    assert BY_CATEGORY["rack"].xml_path == "stable_scanned_objects/simple_rack/simple_rack.xml"
    assert BY_CATEGORY["microwave"].xml_path == "articulated_objects/microwave.xml"


def test_libero_thresholds_match_its_classes():
    drawers = BY_CATEGORY["wooden_cabinet"].articulation
    assert drawers.on_below and drawers.on_threshold == -0.14 and drawers.off_threshold == 0.0
    assert drawers.is_on(-0.15) and not drawers.is_on(-0.13)
    assert drawers.is_off(0.001) and not drawers.is_off(-0.001)
    microwave = BY_CATEGORY["microwave"].articulation
    assert microwave.on_threshold == -1.3 and microwave.off_threshold == -0.005
    fridge = BY_CATEGORY["short_fridge"].articulation
    assert not fridge.on_below and fridge.is_on(2.1) and not fridge.is_on(1.9)
    stove = BY_CATEGORY["flat_stove"].articulation
    assert stove.kind == "turn" and stove.is_on(0.5) and stove.is_off(-0.001)


def test_libero_quat_writes_robosuite_order_as_mujoco_reads_it():
    rng = np.random.default_rng(0)
    half = math.sqrt(0.5)
    # LIBERO's single-axis x rotation of pi/2: (sin, 0, 0, cos) written as (w, x, y, z)
    q = placement.libero_quat((("x", math.pi / 2, math.pi / 2),), rng)
    np.testing.assert_allclose(q, [half, 0, 0, half], atol=1e-12)
    # turbosquid's (0, 0) about x: (0, 0, 0, 1), a half turn about z for MuJoCo
    np.testing.assert_allclose(placement.libero_quat((("x", 0.0, 0.0),), rng), [0, 0, 0, 1])
    xz = (("x", math.pi / 2, math.pi / 2), ("z", math.pi / 2, math.pi / 2))
    both = placement.libero_quat(xz, rng)
    # q_z * q_x in (x, y, z, w): (0.5, 0.5, 0.5, 0.5)
    np.testing.assert_allclose(both, [0.5, 0.5, 0.5, 0.5], atol=1e-12)


@needs_assets
def test_provider_lists_the_46_classes_with_files_and_the_wheels_own():
    provider = registry.find("cookies")
    assert provider.name == "libero"
    cats = provider.categories()
    assert len([c for c in cats if c in BY_CATEGORY]) == 46
    assert len(cats) == 83  # and 37 object files the asset wheels carry beyond LIBERO's
    assert {"green_ketchup", "yellow_cabinet", "yellow_stove", "libero_mug"} <= set(cats)
    assert {"cherries", "corn", "mayo"}.isdisjoint(cats)
    assert provider.info("green_ketchup").rotation == BY_CATEGORY["ketchup"].placement_rotation
    assert [a.joint for a in provider.info("yellow_stove").articulations] == ["button"]
    with pytest.raises(ObjectLibraryError, match="'mayo'"):
        provider.info("mayo")


@needs_assets
def test_sites_joints_and_parts_come_from_libero_files():
    provider = registry.find("cookies")
    cabinet = provider.info("wooden_cabinet")
    assert set(cabinet.sites) == {"top_side", "top_region", "middle_region", "bottom_region"}
    by_joint = {a.joint: a.sites for a in cabinet.articulations}
    assert by_joint == {
        "top_level": ("top_region",),
        "middle_level": ("middle_region",),
        "bottom_level": ("bottom_region",),
    }
    assert "cabinet_bottom" in cabinet.parts
    stove = provider.info("flat_stove")
    assert "cook_region" in stove.sites and "burner" not in stove.sites
    assert [a.joint for a in stove.articulations] == ["button"]
    assert provider.info("microwave").sites == ("top_side", "heating_region")
    assert provider.info("milk").rotation == BY_CATEGORY["milk"].placement_rotation


@needs_assets
def test_collision_geoms_are_hidden_but_keep_their_mass():
    provider = registry.find("cookies")
    obj = provider.build("akita_black_bowl", "bowl_1", fixture=True)
    groups = {g.get("group") for g in obj.get_obj().iter("geom")}
    assert groups == {"1", "4"}  # visual meshes shown, collision boxes in a hidden group
    model = mujoco.MjModel.from_xml_string(obj.get_xml())
    bowl = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "bowl_1_main")
    assert model.body_mass[bowl] == pytest.approx(0.00559, rel=0.01)


@needs_assets
def test_world_choice_keeps_builtin_tasks_and_sends_libero_objects_to_libero():
    builtin = parse_string(
        "(define (problem LIBERO_Kitchen_Tabletop_Manipulation) (:domain robosuite)"
        " (:fixtures kitchen_table - kitchen_table) (:objects plate_1 - plate)"
        " (:init (On plate_1 kitchen_table_r)) (:goal (And (On plate_1 kitchen_table_r))))"
    )
    assert choose_world(builtin).arena is BUILTIN_ARENA
    assert choose_world(builtin, "libero").arena.name == "libero_kitchen_table"
    cookies = parse_string(
        "(define (problem LIBERO_Floor_Manipulation) (:domain robosuite)"
        " (:fixtures floor - floor) (:objects cookies_1 - cookies)"
        " (:init (On cookies_1 floor_r)) (:goal (And (On cookies_1 floor_r))))"
    )
    world = choose_world(cookies)
    assert world.provider == "libero" and world.arena.workspace == "floor"
