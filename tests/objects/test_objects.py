"""The built-in object library: names, sizes, masses, physics, articulations, pictures."""

from __future__ import annotations

import os
from functools import cache
from pathlib import Path

# isort: off
import occbench  # noqa: F401  (sets MUJOCO_GL before mujoco is imported)
import mujoco

# isort: on
import numpy as np
import pytest
from robosuite.models.world import MujocoWorldBase
from robosuite.utils.mjcf_utils import new_element

from occbench.objects import registry
from occbench.objects.base import ObjectLibraryError, joint_value
from occbench.objects.builtin import BuiltinProvider
from occbench.objects.builtin.appliances import BURNER_OFF, BURNER_ON
from occbench.scene.predicates import inside_site, offset_in_site, rests_on_site

TABLE_TOP = 0.9
MOVABLE = ("akita_black_bowl", "plate", "wine_bottle", "white_yellow_mug", "moka_pot")
FIXTURE = ("wooden_cabinet", "wine_rack", "white_storage_box", "microwave", "flat_stove")
PROVIDER = BuiltinProvider()
CATEGORIES = MOVABLE + FIXTURE


def inst(category: str) -> str:
    return f"{category}_1"


def make_world(*placed: tuple[str, bool, tuple[float, float, float], tuple[float, ...]]):
    """A robosuite world with a table (top at z=0.9) and objects (category, fixture, pos, euler)."""
    world = MujocoWorldBase()
    world.worldbody.append(
        new_element(
            "light", name="sun", pos="0 0 3", dir="0 0 -1", directional="true", castshadow="false"
        )
    )
    world.worldbody.append(
        new_element(
            "geom",
            name="table",
            type="box",
            size="0.8 0.8 0.05",
            pos=f"0 0 {TABLE_TOP - 0.05}",
            rgba="0.55 0.55 0.5 1",
            friction="1 0.005 0.0001",
            group="1",
        )
    )
    names = {}
    for category, fixture, pos, euler in placed:
        name = names.setdefault(category, inst(category))
        obj = PROVIDER.build(category, name, fixture=fixture)
        obj.set_pos(pos)
        obj.set_euler(euler)
        world.worldbody.append(obj.get_obj())
        world.merge_assets(obj)
    return mujoco.MjModel.from_xml_string(world.get_xml())


@cache
def alone(category: str) -> mujoco.MjModel:
    gap = 0.0 if category in FIXTURE else 0.001
    return make_world((category, category in FIXTURE, (0, 0, TABLE_TOP + gap), (0, 0, 0)))


def bid(model, name: str) -> int:
    i = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)
    assert i >= 0, name
    return i


def object_geoms(model, category: str) -> list[int]:
    main = bid(model, f"{inst(category)}_main")
    return [g for g in range(model.ngeom) if model.body_rootid[model.geom_bodyid[g]] == main]


def geom_corners(model, data, g: int) -> np.ndarray:
    """World coordinates of the 8 corners of a geom's bounding box."""
    c, h = model.geom_aabb[g, :3], model.geom_aabb[g, 3:]
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
    local = c + signs * h
    return data.geom_xpos[g] + local @ data.geom_xmat[g].reshape(3, 3).T


def extent(model, data, geoms) -> tuple[np.ndarray, np.ndarray]:
    pts = np.vstack([geom_corners(model, data, g) for g in geoms])
    return pts.min(axis=0), pts.max(axis=0)


def named_geoms(model, category: str, *names: str) -> list[int]:
    prefix = inst(category) + "_"
    ids = [
        g
        for g in object_geoms(model, category)
        if any(model.geom(g).name.startswith(prefix + n) for n in names)
    ]
    assert ids, names
    return ids


def in_site(model, data, site: str, point) -> bool:
    """LIBERO's In rule (occbench.scene.predicates), geometry only."""
    s = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, site)
    return inside_site(offset_in_site(data, s, point), model.site_size[s])


def on_site(model, data, site: str, point) -> bool:
    """LIBERO's On rule for sites (occbench.scene.predicates), geometry only (no contact)."""
    s = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, site)
    return rests_on_site(offset_in_site(data, s, point), model.site_size[s])


def set_joint(model, data, joint: str, q: float) -> int:
    j = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, joint)
    data.qpos[model.jnt_qposadr[j]] = q
    return model.jnt_qposadr[j]


def test_registry_lists_and_finds_categories():
    assert set(PROVIDER.categories()) == set(CATEGORIES)
    assert set(CATEGORIES) <= set(registry.known_categories())
    assert registry.find("plate").name == "builtin"
    assert registry.find("microwave", provider="builtin").name == "builtin"
    with pytest.raises(ObjectLibraryError) as err:
        registry.find("flux_capacitor")
    msg = str(err.value)
    assert "flux_capacitor" in msg and "\n" not in msg
    assert ", ".join(sorted(registry.known_categories())) in msg
    with pytest.raises(ObjectLibraryError, match="nope"):
        registry.find("plate", provider="nope")
    with pytest.raises(ObjectLibraryError, match="akita_black_bowl, flat_stove"):
        PROVIDER.build("flux_capacitor", "x_1", fixture=False)


class _FakeProvider:
    name = "fake"

    def categories(self):
        return ("plate", "rubber_duck")


class _FakeEntryPoint:
    name, value = "fake", "tests:_FakeProvider"

    def load(self):
        return _FakeProvider


def test_registry_loads_entry_points_and_keeps_the_builtin(monkeypatch):
    monkeypatch.setattr(registry, "entry_points", lambda group: [_FakeEntryPoint()])
    registry.providers.cache_clear()
    try:
        assert [p.name for p in registry.providers()] == ["fake", "builtin"]
        assert "rubber_duck" in registry.known_categories()
        assert registry.find("plate").name == "fake"
        assert registry.find("plate", provider="builtin").name == "builtin"
        with pytest.raises(ObjectLibraryError, match="known categories: plate, rubber_duck$"):
            registry.find("moka_pot", provider="fake")
    finally:
        registry.providers.cache_clear()


@pytest.mark.parametrize("category", CATEGORIES)
def test_compiles_with_prefixed_unique_visible_colliding_geoms(category):
    model = alone(category)
    geoms = object_geoms(model, category)
    names = [model.geom(g).name for g in geoms]
    assert len(geoms) >= 3 and len(set(names)) == len(names)
    assert all(n.startswith(inst(category) + "_") for n in names)
    assert all(model.geom_group[g] == 1 for g in geoms)
    assert all(model.geom_contype[g] and model.geom_conaffinity[g] for g in geoms)
    assert all(model.geom_type[g] != mujoco.mjtGeom.mjGEOM_MESH for g in geoms)
    obj = PROVIDER.build(category, "probe_1", fixture=category in FIXTURE)
    # every geom is both visual and collision; robosuite lists it once (as visual) so its
    # geom-id mappings stay unique
    assert obj.contact_geoms == [] and obj.visual_geoms and obj.root_body == "probe_1_main"
    free = [j for j in range(model.njnt) if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE]
    assert len(free) == (0 if category in FIXTURE else 1)


@pytest.mark.parametrize("category", CATEGORIES)
def test_sites_parts_joints_exist(category):
    model, info = alone(category), PROVIDER.info(category)
    for site in info.sites:
        s = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, f"{inst(category)}_{site}")
        assert s >= 0 and model.site_type[s] == mujoco.mjtGeom.mjGEOM_BOX, site
        assert np.all(model.site_size[s] > 0) and model.site_rgba[s, 3] == 0
    for names in info.parts.values():
        for name in names:  # a body, or a single geom
            full = f"{inst(category)}_{name}"
            found = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, full) > 0
            found = found or mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, full) >= 0
            assert found, full
    for art in info.articulations:
        assert (
            mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, f"{inst(category)}_{art.joint}")
            >= 0
        )
        assert set(art.sites) <= set(info.sites)


@pytest.mark.parametrize("category", CATEGORIES)
def test_footprint_and_height_match_geometry(category):
    model, info = alone(category), PROVIDER.info(category)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    lo, hi = extent(model, data, object_geoms(model, category))
    bottom = TABLE_TOP + (0.0 if category in FIXTURE else 0.001)
    assert lo[2] == pytest.approx(bottom, abs=1.5e-3)
    assert hi[2] - bottom == pytest.approx(info.height, abs=3e-3)
    half = np.maximum(-lo[:2], hi[:2])
    assert np.all(half <= np.asarray(info.footprint) + 2e-3), half
    assert np.all(half >= np.asarray(info.footprint) - 0.01), half


@pytest.mark.parametrize("category", CATEGORIES)
def test_masses(category):
    model = alone(category)
    main = bid(model, f"{inst(category)}_main")
    if category in MOVABLE:
        assert 0.1 <= model.body_subtreemass[main] <= 0.5
    for names in PROVIDER.info(category).parts.values():
        for name in names:
            body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, f"{inst(category)}_{name}")
            if body > 0:  # parts may also name single geoms, which have no mass of their own
                assert 0.01 <= model.body_mass[body] <= 0.6


@pytest.mark.parametrize("category", MOVABLE)
def test_movables_settle_upright_on_the_table(category):
    model = alone(category)
    data = mujoco.MjData(model)
    main = bid(model, f"{inst(category)}_main")
    mujoco.mj_forward(model, data)
    start = data.xpos[main].copy()
    for _ in range(int(2.0 / model.opt.timestep)):
        mujoco.mj_step(model, data)
    z_axis = data.xmat[main].reshape(3, 3)[:, 2]
    assert np.degrees(np.arccos(np.clip(z_axis[2], -1, 1))) < 10
    assert abs(data.xpos[main][2] - TABLE_TOP) < 5e-3
    assert np.linalg.norm(data.xpos[main][:2] - start[:2]) < 0.01
    assert np.linalg.norm(data.qvel[:6]) < 0.02
    assert data.ncon <= 8  # only the foot touches the table: cheap contacts


GRASP = {  # category: (geoms the fingers close on, horizontal axes measured)
    "wine_bottle": (("body_low", "label", "body_high"), (0, 1)),
    "white_yellow_mug": (("wall", "band"), (0, 1)),
    "moka_pot": (("boiler", "jug"), (0, 1)),
}


@pytest.mark.parametrize("category", sorted(GRASP))
def test_grasped_bodies_fit_the_panda_fingers(category):
    model = alone(category)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    names, axes = GRASP[category]
    lo, hi = extent(model, data, named_geoms(model, category, *names))
    assert np.all((hi - lo)[list(axes)] < 0.075), hi - lo
    assert np.all((hi - lo)[list(axes)] > 0.05)


def test_bowl_rim_and_handles_fit_the_panda_fingers():
    model = alone("akita_black_bowl")
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    for g in named_geoms(model, "akita_black_bowl", "wall"):
        corners = geom_corners(model, data, g)[:, :2]
        radial = corners @ (data.geom_xpos[g][:2] / np.linalg.norm(data.geom_xpos[g][:2]))
        assert 2 * model.geom_size[g][0] <= 0.006 and np.ptp(radial) < 0.03
    lo, hi = extent(model, data, object_geoms(model, "akita_black_bowl"))
    assert 0.11 <= hi[0] - lo[0] <= 0.13 and 0.045 <= hi[2] - lo[2] <= 0.055
    for category, handle in (
        ("wooden_cabinet", "top_drawer_handle"),
        ("microwave", "door_handle"),
        ("flat_stove", "knob_lever"),
    ):
        m = alone(category)
        g = named_geoms(m, category, handle)[0]
        assert 2 * min(m.geom_size[g][:2] if m.geom_type[g] == 6 else m.geom_size[g][:1]) < 0.02


ARTICULATED = [(c, a) for c in FIXTURE for a in PROVIDER.info(c).articulations]


@pytest.mark.parametrize(("category", "art"), ARTICULATED, ids=lambda v: getattr(v, "joint", v))
def test_articulation_thresholds_and_joints_hold(category, art):
    model = alone(category)
    joint = f"{inst(category)}_{art.joint}"
    j = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, joint)
    low, high = model.jnt_range[j]
    assert low <= min(art.on_range + art.off_range) and max(art.on_range + art.off_range) <= high
    fresh = mujoco.MjData(model)
    assert art.is_off(joint_value(fresh, model, joint))  # a reset model reads closed / off
    for q_range, on in ((art.on_range, True), (art.off_range, False)):
        q = float(np.mean(q_range))
        assert art.is_on(q) is on and art.is_off(q) is not on
        data = mujoco.MjData(model)
        adr = set_joint(model, data, joint, q)
        for _ in range(int(1.0 / model.opt.timestep)):
            mujoco.mj_step(model, data)
        tol = 1e-3 if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_SLIDE else 0.01
        assert abs(data.qpos[adr] - q) < tol


@pytest.mark.parametrize("yaw", [0.0, np.pi / 2, np.pi])
@pytest.mark.parametrize("level", ["top", "middle", "bottom"])
def test_drawer_slides_out_through_the_front(level, yaw):
    model = make_world(("wooden_cabinet", True, (0.1, 0.2, TABLE_TOP), (0, 0, yaw)))
    data = mujoco.MjData(model)
    site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, f"wooden_cabinet_1_{level}_region")
    joint = f"wooden_cabinet_1_{level}_drawer_joint"
    set_joint(model, data, joint, 0.0)
    mujoco.mj_forward(model, data)
    closed = data.site_xpos[site].copy()
    set_joint(model, data, joint, -0.15)
    mujoco.mj_forward(model, data)
    # the front faces local -y, as LIBERO's cabinets do: out is (sin yaw, -cos yaw)
    out = [0.15 * np.sin(yaw), -0.15 * np.cos(yaw), 0]
    np.testing.assert_allclose(data.site_xpos[site] - closed, out, atol=1e-6)


def test_bottom_drawer_holds_a_bowl_and_closes_over_it():
    model = make_world(
        ("wooden_cabinet", True, (0, 0, TABLE_TOP), (0, 0, 0)),
        ("akita_black_bowl", False, (0, -0.185, TABLE_TOP + 0.035), (0, 0, 0)),
    )
    data = mujoco.MjData(model)
    adr = set_joint(model, data, "wooden_cabinet_1_bottom_drawer_joint", -0.16)
    j = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, "wooden_cabinet_1_bottom_drawer_joint")
    bowl = bid(model, "akita_black_bowl_1_main")
    for _ in range(500):
        mujoco.mj_step(model, data)
    assert in_site(model, data, "wooden_cabinet_1_bottom_region", data.xpos[bowl])
    data.qfrc_applied[model.jnt_dofadr[j]] = 2.0  # push it shut (+q closes)
    for _ in range(1500):
        mujoco.mj_step(model, data)
    assert data.qpos[adr] > 0.0
    assert in_site(model, data, "wooden_cabinet_1_bottom_region", data.xpos[bowl])


@pytest.mark.parametrize(
    ("category", "guest", "site", "rule"),
    [
        ("microwave", "white_yellow_mug", "heating_region", "in"),
        ("flat_stove", "moka_pot", "cook_region", "on"),
    ],
)
def test_regions_hold_a_guest(category, guest, site, rule):
    model = make_world(
        (category, True, (0, 0, TABLE_TOP), (0, 0, 0)),
        (guest, False, (0.5, 0, TABLE_TOP), (0, 0, 0)),
    )
    data = mujoco.MjData(model)
    free = model.jnt_qposadr[
        mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, f"{inst(guest)}_joint0")
    ]
    s = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, f"{inst(category)}_{site}")
    mujoco.mj_forward(model, data)
    # an "in" site is the volume itself; an "on" site's top face is the supporting surface
    sign = -1.0 if rule == "in" else 1.0
    floor = data.site_xpos[s][2] + sign * model.site_size[s][2]
    data.qpos[free : free + 3] = [*data.site_xpos[s][:2], floor + 0.02]
    for _ in range(750):
        mujoco.mj_step(model, data)
    check = in_site if rule == "in" else on_site
    assert check(
        model, data, f"{inst(category)}_{site}", data.xpos[bid(model, f"{inst(guest)}_main")]
    )


@pytest.mark.parametrize(
    ("at", "in_well"),
    [
        ((0.01, -0.005), True),  # inside the collar, off its middle by 1.1 cm
        ((0.095, 0.0), False),  # on the board beside the collar
        ((0.05, 0.02), False),  # set down on the collar's front wall
    ],
)
def test_bottle_in_the_rack_well_is_in_its_top_region_and_elsewhere_is_not(at, in_well):
    model = make_world(
        ("wine_rack", True, (0, 0, TABLE_TOP), (0, 0, 0)),
        ("wine_bottle", False, (*at, TABLE_TOP + 0.185), (0, 0, 0)),
    )
    data = mujoco.MjData(model)
    for _ in range(1000):
        mujoco.mj_step(model, data)
    bottle = bid(model, "wine_bottle_1_main")
    assert on_site(model, data, "wine_rack_1_top_region", data.xpos[bottle]) is in_well
    if in_well:
        assert data.xpos[bottle][2] == pytest.approx(TABLE_TOP + 0.165, abs=3e-3)  # on the board
        assert data.xmat[bottle].reshape(3, 3)[2, 2] > 0.99  # still upright


def test_microwave_door_swings_out_through_the_front():
    model = alone("microwave")
    data = mujoco.MjData(model)
    (g,) = named_geoms(model, "microwave", "door_handle")
    mujoco.mj_forward(model, data)
    closed = data.geom_xpos[g].copy()
    set_joint(model, data, "microwave_1_microwave_joint", -1.7)
    mujoco.mj_forward(model, data)
    assert data.geom_xpos[g][1] < closed[1] - 0.12  # the front faces local -y


def test_stove_burner_glows_only_when_on():
    model = alone("flat_stove")
    data = mujoco.MjData(model)
    (g,) = named_geoms(model, "flat_stove", "burner")
    colours = {}
    for q in (1.3, -0.005, 0.0):
        set_joint(model, data, "flat_stove_1_knob_joint", q)
        PROVIDER.refresh_visuals("flat_stove", "flat_stove_1", model, data)
        colours[q] = model.geom_rgba[g].copy()
    np.testing.assert_allclose(colours[1.3], BURNER_ON)
    np.testing.assert_allclose(colours[-0.005], BURNER_OFF)
    assert not np.allclose(colours[1.3], colours[-0.005])
    PROVIDER.refresh_visuals("plate", "plate_1", model, data)  # no visual state: no-op


VIEWS = [(c, c, {}) for c in CATEGORIES] + [
    ("wooden_cabinet", "drawers open", {"top_drawer_joint": -0.15, "bottom_drawer_joint": -0.16}),
    ("microwave", "door open", {"microwave_joint": -1.7}),
    ("flat_stove", "knob on", {"knob_joint": 1.3}),
]


def render(category: str, joints: dict[str, float], renderer_size: int = 128):
    """An RGB picture of one object from its front, above, and its pixel count."""
    model, info = (
        make_world((category, True, (0, 0, TABLE_TOP), (0, 0, 0))),
        PROVIDER.info(category),
    )
    data = mujoco.MjData(model)
    for joint, q in joints.items():
        set_joint(model, data, f"{inst(category)}_{joint}", q)
    mujoco.mj_forward(model, data)
    PROVIDER.refresh_visuals(category, inst(category), model, data)
    from occbench.objects.builtin.appliances import STOVE_FACING
    from occbench.objects.builtin.mjcf import FRONT_AS_LIBERO

    facing = {"wooden_cabinet": FRONT_AS_LIBERO, "microwave": FRONT_AS_LIBERO,
              "flat_stove": STOVE_FACING}.get(category, 0.0)  # fmt: skip
    cam = mujoco.MjvCamera()
    ahead = 0.07 if joints else 0.0
    cam.lookat[:] = [ahead * np.cos(facing), ahead * np.sin(facing), TABLE_TOP + info.height / 2]
    cam.distance = 3.3 * max(*info.footprint, info.height / 2) + 0.1
    cam.azimuth, cam.elevation = 205.0 + np.degrees(facing), -30.0
    with mujoco.Renderer(model, renderer_size, renderer_size) as renderer:
        renderer.update_scene(data, camera=cam)
        rgb = renderer.render().copy()
        renderer.enable_segmentation_rendering()
        renderer.update_scene(data, camera=cam)
        seg = renderer.render()
    geoms = object_geoms(model, category)
    mine = np.isin(seg[..., 0], geoms) & (seg[..., 1] == mujoco.mjtObj.mjOBJ_GEOM)
    return rgb, int(mine.sum())


def test_contact_sheet(tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(os.environ.get("OCCBENCH_OBJECTS_SHEET", tmp_path / "objects_sheet.png"))
    fig, axes = plt.subplots(3, 5, figsize=(12.5, 8.4))
    for ax in axes.flat:
        ax.axis("off")
    for ax, (category, label, joints) in zip(axes.flat, VIEWS, strict=False):
        rgb, pixels = render(category, joints)
        assert pixels > 0.05 * 128 * 128, label
        ax.imshow(rgb)
        ax.set_title(label if label == category else f"{category}: {label}", fontsize=9)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=100)
    plt.close(fig)
    assert out.stat().st_size > 10_000


def test_robosuite_placement_helpers_match_info():
    for category in CATEGORIES:
        info = PROVIDER.info(category)
        obj = PROVIDER.build(category, inst(category), fixture=category in FIXTURE)
        np.testing.assert_allclose(obj.bottom_offset, [0, 0, 0])
        assert obj.top_offset[2] == pytest.approx(info.height)
        assert max(info.footprint) <= obj.horizontal_radius <= np.hypot(*info.footprint) + 0.01


def test_fixture_flag_decides_the_free_joint():
    model = make_world(
        ("wooden_cabinet", False, (0, 0, TABLE_TOP + 0.001), (0, 0, 0)),
        ("akita_black_bowl", True, (0.4, 0, TABLE_TOP), (0, 0, 0)),
    )
    free = [model.joint(j).name for j in range(model.njnt) if model.jnt_type[j] == 0]
    assert free == ["wooden_cabinet_1_joint0"]
    data = mujoco.MjData(model)
    for _ in range(500):
        mujoco.mj_step(model, data)
    assert data.xpos[bid(model, "wooden_cabinet_1_main")][2] == pytest.approx(TABLE_TOP, abs=3e-3)


def probe_world(category: str, geom: dict) -> mujoco.MjModel:
    """A fixture on the table and a kinematic (mocap) probe finger."""
    world = MujocoWorldBase()
    world.worldbody.append(
        new_element("geom", name="table", type="box", size="0.8 0.8 0.05",
                    pos=f"0 0 {TABLE_TOP - 0.05}", group="1")
    )  # fmt: skip
    obj = PROVIDER.build(category, inst(category), fixture=True)
    obj.set_pos((0, 0, TABLE_TOP))
    world.worldbody.append(obj.get_obj())
    probe = new_element("body", name="probe", mocap="true", pos="0.5 0.5 1.5")
    probe.append(new_element("geom", name="probe", group="1", friction="0.3 0.005 0.0001", **geom))
    world.worldbody.append(probe)
    return mujoco.MjModel.from_xml_string(world.get_xml())


def _rot(a: float) -> np.ndarray:
    return np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])


def _drawer_hook(s: float) -> tuple[float, float, float]:
    from occbench.objects.builtin.furniture import CAB_DEPTH, CAB_PLINTH, COMPARTMENT

    return (CAB_DEPTH / 2 + 0.014 + 0.175 * s, 0.0, TABLE_TOP + CAB_PLINTH + COMPARTMENT / 2)


def _knob_push(s: float) -> tuple[float, float, float]:
    from occbench.objects.builtin.appliances import KNOB_XY, STOVE_TOP

    a = -0.35 + 1.75 * s  # sweep the lever's +y end counter-clockwise, pushing its side
    xy = np.asarray(KNOB_XY) + _rot(a) @ np.array([0.0085, 0.017])
    return (*xy, TABLE_TOP + STOVE_TOP + 0.023)


def _door_pull(s: float) -> tuple[float, float, float]:
    xy = np.array([0.111, -0.15]) + _rot(-1.7 * s) @ np.array([0.031, 0.20])
    return (*xy, TABLE_TOP + 0.1)


@pytest.mark.parametrize(
    ("category", "joint", "geom", "path"),
    [
        ("wooden_cabinet", "bottom_drawer_joint", {"type": "capsule", "size": "0.006 0.02"},
         _drawer_hook),
        ("flat_stove", "knob_joint", {"type": "sphere", "size": "0.005"}, _knob_push),
        ("microwave", "microwave_joint", {"type": "capsule", "size": "0.006 0.02"}, _door_pull),
    ],
)  # fmt: skip
def test_a_finger_can_operate_the_articulation(category, joint, geom, path):
    """A 6 mm finger hooking the drawer handle / pushing the knob lever / pulling the door."""
    model = probe_world(category, geom)
    data = mujoco.MjData(model)
    (art,) = [a for a in PROVIDER.info(category).articulations if a.joint == joint]
    from occbench.objects.builtin.appliances import STOVE_FACING
    from occbench.objects.builtin.mjcf import FRONT_AS_LIBERO

    # the paths are drawn in the frame the object is modelled in (front at +x), then
    # turned as the object is turned inside itself to face as LIBERO's does
    turn = _rot(STOVE_FACING if category == "flat_stove" else FRONT_AS_LIBERO)
    for s in np.linspace(0.0, 1.0, 900):
        x, y, z = path(s)
        data.mocap_pos[0] = (*(turn @ np.array([x, y])), z)
        mujoco.mj_step(model, data)
    for _ in range(250):
        mujoco.mj_step(model, data)
    assert art.is_on(joint_value(data, model, f"{inst(category)}_{joint}"))
