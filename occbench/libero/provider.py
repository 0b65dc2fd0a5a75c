"""The ``libero`` object provider: LIBERO's own meshes and MJCF, as robosuite 1.5 objects.

Each category is built from LIBERO's XML in the assets folder with robosuite's
``MujocoXMLObject``, as LIBERO builds it (a damped free joint for a movable instance,
none for a fixture). Two changes, both to the look only: LIBERO's collision boxes
(group 0, drawn at alpha 0.3 when group 0 is shown) move to a hidden group, since
occbench's images show group 0 for the robot; and the stove's burner, a site in
LIBERO's file (occbench draws no sites), gets a visual disc that glows when the knob is
on, as LIBERO toggles the site.

Coexistence with the built-in library: both list ``akita_black_bowl``, ``plate``,
``wooden_cabinet`` ... The scene takes one provider for a whole problem (see
``occbench.scene.world``): a LIBERO suite asks for ``libero``; otherwise the first
provider that knows every category of the problem, in entry-point order (``builtin``
first, so occbench's own tasks keep their models).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import replace
from functools import lru_cache
from pathlib import Path

import mujoco
import numpy as np
from robosuite.models.objects import MujocoObject, MujocoXMLObject

from occbench.libero import assets
from occbench.libero.objects import (
    BY_CATEGORY,
    FAMILY_DIRS,
    VISUAL_CHANGE,
    LiberoClass,
    discovered_classes,
    like,
)
from occbench.objects.base import Articulation, ObjectInfo, ObjectLibraryError

HIDDEN_GROUP = "4"
"""Geom group LIBERO's collision geoms move to: shown by no occbench camera."""
HELPER_SITES = frozenset({"bottom_site", "top_site", "horizontal_radius_site"})
FREE_JOINT = {"type": "free", "damping": "0.0005"}
"""LIBERO's free joint for movable objects."""
BURNER_SITE = "burner"
BURNER_GLOW = "burner_glow"
BURNER_RGBA = (0.9, 0.05, 0.05)


def _drawers(category: str) -> dict[str, tuple[str, ...]]:
    return {
        **{f"{lv}_drawer": (f"cabinet_{lv}",) for lv in ("top", "middle", "bottom")},
        **{
            f"{lv}_drawer_front": (f"{category}_{lv}_handle_vis",)
            for lv in ("top", "middle", "bottom")
        },
    }


ROLE_PARTS = {
    "flat_stove": {"knob": ("button",)},
    "microwave": {"door": ("microdoorroot",)},
    "wooden_cabinet": _drawers("wooden_cabinet"),
    "white_cabinet": _drawers("white_cabinet"),
}
"""Parts under the built-in library's role names (a task's ``Critical cue: part knob of ...``
names one part in both worlds), beside LIBERO's own body names; a name is a body or a
visual mesh. LIBERO's drawer is one mesh, front and tray, most of it inside its cabinet
whatever the camera: what shows of a closed drawer, its ``bottom_drawer_front``, is the
handle mesh mounted on the front."""


def _site_pos(root: ET.Element, name: str) -> np.ndarray:
    for site in root.iter("site"):
        if site.get("name") == name:
            return np.array([float(v) for v in site.get("pos", "0 0 0").split()])
    return np.zeros(3)


def _articulations(root: ET.Element, rule: Articulation | None) -> tuple[Articulation, ...]:
    """One articulation per named hinge/slide joint, with the sites of the body it moves.

    LIBERO reads ``Open <instance>_<site>`` from the joints of the body that holds the
    site (``bottom_region`` -> ``bottom_level``); every joint of the object shares the
    class's ranges and thresholds.
    """
    if rule is None:
        return ()
    world = root.find("worldbody")
    found = []
    for body in world.iter("body"):
        for joint in body.findall("joint"):
            name = joint.get("name")
            if not name or joint.get("type", "hinge") not in ("hinge", "slide"):
                continue
            sites = tuple(
                s.get("name") for s in body.findall("site") if s.get("name") not in HELPER_SITES
            )
            found.append(replace(rule, joint=name, sites=sites))
    return tuple(found)


class LiberoProvider:
    """Every object class whose XML the assets folder holds: 46 of LIBERO's 49 in the
    wheels, and the files they carry beyond them (:func:`objects.discovered_classes`)."""

    name = "libero"

    def __init__(self) -> None:
        # per stove instance: (the model the ids belong to, glow geom id, knob addresses)
        self._glow: dict[str, tuple] = {}

    def categories(self) -> tuple[str, ...]:
        """The categories whose files are on this machine, sorted (none without the assets)."""
        if not assets.available():
            return ()
        return _present(str(assets.assets_root()))

    def _class(self, category: str) -> LiberoClass:
        cls = _classes(str(assets.assets_root())).get(category) if assets.available() else None
        if cls is None or category not in self.categories():
            why = "" if assets.available() else " (LIBERO's assets are not installed)"
            raise ObjectLibraryError(
                f"unknown object category {category!r} for provider {self.name!r}{why}"
            )
        return cls

    def xml_path(self, category: str) -> Path:
        """The category's XML file."""
        return assets.assets_root() / self._class(category).xml_path

    def info(self, category: str) -> ObjectInfo:
        """LIBERO's sites, articulations, parts and placement rotation for a category."""
        cls = self._class(category)
        return _info(cls, str(self.xml_path(category)))

    def build(self, category: str, instance: str, *, fixture: bool) -> MujocoObject:
        """A robosuite object from LIBERO's XML named ``instance`` (free joint unless a fixture)."""
        cls = self._class(category)
        joints = [dict(FREE_JOINT)] if cls.free_joint and not fixture else None
        obj = MujocoXMLObject(
            str(self.xml_path(category)),
            name=instance,
            joints=joints,
            obj_type="all",
            duplicate_collision_geoms=False,
        )
        _write_inertials(obj, str(self.xml_path(category)))
        for geom in obj.get_obj().iter("geom"):
            if geom.get("group", "0") == "0":
                geom.set("group", HIDDEN_GROUP)
        if _looks_change(cls):
            _add_burner_glow(obj, instance)
        return obj

    def refresh_visuals(self, category: str, instance: str, model: object, data: object) -> None:
        """The stove's burner glows while its knob reads on; a no-op for other categories."""
        if not _looks_change(self._class(category)):
            return
        cached = self._glow.get(instance)
        if cached is None or cached[0] is not model:
            cached = (model, *self._glow_refs(category, instance, model))
            self._glow[instance] = cached
        _, gid, knobs = cached
        if gid < 0:
            return
        on = any(art.is_on(float(data.qpos[adr])) for adr, art in knobs)
        model.geom_rgba[gid, 3] = 1.0 if on else 0.0

    def _glow_refs(
        self, category: str, instance: str, model: object
    ) -> tuple[int, tuple[tuple[int, Articulation], ...]]:
        """The burner glow's geom id and each knob's qpos address in ``model`` (once per model)."""
        gid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, f"{instance}_{BURNER_GLOW}")
        knobs = []
        for art in self.info(category).articulations:
            jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, f"{instance}_{art.joint}")
            if jid >= 0:
                knobs.append((int(model.jnt_qposadr[jid]), art))
        return gid, tuple(knobs)


@lru_cache(maxsize=64)
def _inertials(path: str) -> tuple[tuple[str, ...] | None, ...]:
    """Each body's inertial as robosuite's world computes it (collision geoms only).

    robosuite compiles the world with ``inertiagrouprange="0 0"``: only group-0 geoms
    give mass. Moving the collision geoms out of group 0 (so images do not show them)
    would leave bodies massless, so their inertials are written out first. One entry per
    body of the object's subtree, in document order; None for a massless body.
    """
    model = mujoco.MjModel.from_xml_string(_mass_only_xml(path))
    found = []
    for b in range(2, model.nbody):  # 0: world, 1: the object's outer body
        if model.body_mass[b] <= 0:
            found.append(None)
            continue
        found.append(
            (
                " ".join(f"{v:.9g}" for v in model.body_ipos[b]),
                " ".join(f"{v:.9g}" for v in model.body_iquat[b]),
                f"{model.body_mass[b]:.9g}",
                " ".join(f"{v:.9g}" for v in model.body_inertia[b]),
            )
        )
    return tuple(found)


def _mass_only_xml(path: str) -> str:
    """The object's XML reduced to what its masses need: no textures, absolute mesh paths.

    (Some of LIBERO's files name one texture twice, which robosuite's merge forgives and
    MuJoCo alone does not.)
    """
    root = ET.parse(path).getroot()
    compiler = root.find("compiler")
    if compiler is None:
        compiler = ET.SubElement(root, "compiler")
    mesh_dir = Path(path).parent / compiler.attrib.pop("meshdir", "")
    compiler.attrib.pop("texturedir", None)
    compiler.set("inertiagrouprange", "0 0")
    _drop_foreign(root)
    seen: set[str] = set()
    for asset in root.findall("asset"):
        for el in list(asset):
            name = el.get("name")
            if el.tag in ("texture", "material") or name in seen:
                asset.remove(el)
                continue
            seen.add(name or "")
            if el.get("file"):
                el.set("file", str((mesh_dir / el.get("file")).resolve()))
    for geom in root.iter("geom"):
        geom.attrib.pop("material", None)
    return ET.tostring(root, encoding="unicode")


FOREIGN_TAGS = frozenset({"region"})
"""Elements of LIBERO's files that are not MJCF (``short_fridge`` has a ``<region>``): LIBERO
compiles only the object's subtree, so MuJoCo never sees them; occbench drops them."""


def _drop_foreign(root: ET.Element) -> None:
    for parent in list(root.iter()):
        for child in [c for c in parent if c.tag in FOREIGN_TAGS]:
            parent.remove(child)


def _write_inertials(obj: MujocoXMLObject, path: str) -> None:
    bodies = list(obj.get_obj().iter("body"))
    for body, inertial in zip(bodies, _inertials(path), strict=False):
        if inertial is None or body.find("inertial") is not None:
            continue
        pos, quat, mass, diag = inertial
        body.insert(0, ET.Element("inertial", pos=pos, quat=quat, mass=mass, diaginertia=diag))


def _add_burner_glow(obj: MujocoXMLObject, instance: str) -> None:
    """A visual disc where LIBERO's burner site is (hidden until the stove is on)."""
    site_name = f"{instance}_{BURNER_SITE}"
    for body in obj.get_obj().iter("body"):
        for site in body.findall("site"):
            if site.get("name") == site_name:
                ET.SubElement(
                    body,
                    "geom",
                    name=f"{instance}_{BURNER_GLOW}",
                    type=site.get("type", "cylinder"),
                    pos=site.get("pos", "0 0 0"),
                    size=site.get("size", "0.06 0.0005"),
                    rgba=" ".join(str(c) for c in BURNER_RGBA) + " 0",
                    group="1",
                    contype="0",
                    conaffinity="0",
                    mass="0.0001",
                )
                return


def _looks_change(cls: LiberoClass) -> bool:
    return cls.category in VISUAL_CHANGE or cls.base in VISUAL_CHANGE


def _role_parts(cls: LiberoClass) -> dict[str, tuple[str, ...]]:
    """The class's role parts: its own, or its base class's with the names renamed."""
    if cls.category in ROLE_PARTS or not cls.base:
        return ROLE_PARTS.get(cls.category, {})
    return {
        role: tuple(n.replace(cls.base, cls.category) for n in names)
        for role, names in ROLE_PARTS.get(cls.base, {}).items()
    }


@lru_cache(maxsize=4)
def _classes(root: str) -> dict[str, LiberoClass]:
    """LIBERO's classes and those found in the assets folder ``root``, by category."""
    files = []
    for family, pattern in FAMILY_DIRS.items():
        folder = Path(root) / pattern.split("/")[0]
        nested = pattern.count("/") == 2  # <family dir>/<name>/<name>.xml
        for xml in sorted(folder.glob("*/*.xml" if nested else "*.xml")):
            if not nested or xml.stem == xml.parent.name:
                files.append((family, xml.stem))
    found = discovered_classes(files)
    for category, cls in found.items():  # a recoloured articulated file: same joints as LIBERO's
        if cls.family == "articulated" and not cls.base:
            twin = _same_joints(root, cls)
            if twin is not None:
                found[category] = like(cls, twin)
    return {**BY_CATEGORY, **found}


def _joint_names(path: Path) -> tuple[str, ...]:
    return tuple(
        j.get("name", "")
        for j in ET.parse(path).getroot().iter("joint")
        if j.get("type", "hinge") in ("hinge", "slide")
    )


def _same_joints(root: str, cls: LiberoClass) -> LiberoClass | None:
    """The LIBERO articulated class (with an articulation rule) whose file has the same
    hinge and slide joints as ``cls``'s (``yellow_cabinet``: ``white_cabinet``), or None.

    Several such classes must share one rule; the one whose part names the file has wins.
    """
    mine = _joint_names(Path(root) / cls.xml_path)
    twins = [
        c
        for c in BY_CATEGORY.values()
        if c.family == "articulated"
        and c.articulation is not None
        and (Path(root) / c.xml_path).is_file()
        and _joint_names(Path(root) / c.xml_path) == mine
    ]
    if not mine or not twins or len({t.articulation for t in twins}) > 1:
        return None
    names = {e.get("name") for e in ET.parse(Path(root) / cls.xml_path).getroot().iter()}

    def fits(twin: LiberoClass) -> bool:  # its role parts, renamed, are in the file
        parts = _role_parts(like(cls, twin)).values()
        return all(n in names for group in parts for n in group)

    return next((t for t in twins if fits(t)), twins[0])


@lru_cache(maxsize=4)
def _present(root: str) -> tuple[str, ...]:
    return tuple(
        sorted(c for c, cls in _classes(root).items() if (Path(root) / cls.xml_path).is_file())
    )


@lru_cache(maxsize=64)
def _info(cls: LiberoClass, path: str) -> ObjectInfo:
    root = ET.parse(path).getroot()
    world = root.find("worldbody")
    sites = tuple(
        s.get("name")
        for s in world.iter("site")
        if s.get("name") and s.get("name") not in HELPER_SITES | {BURNER_SITE}
    )
    obj_body = world.find("./body/body[@name='object']")
    parts = {
        b.get("name"): (b.get("name"),)
        for b in (obj_body.iter("body") if obj_body is not None else ())
        if b.get("name") and b is not obj_body
    }
    meshes = {m.get("name") for m in root.iter("mesh")}
    for role, names in _role_parts(cls).items():
        if all(n in parts or n in meshes for n in names):
            parts[role] = names
    radius = float(np.linalg.norm(_site_pos(root, "horizontal_radius_site")[:2]))
    bottom, top = _site_pos(root, "bottom_site")[2], _site_pos(root, "top_site")[2]
    return ObjectInfo(
        category=cls.category,
        sites=sites,
        articulations=_articulations(root, cls.articulation),
        parts=parts,
        footprint=(radius, radius),
        height=float(top - bottom),
        rotation=cls.placement_rotation,
    )
