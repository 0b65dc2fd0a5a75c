"""LIBERO's 49 object classes as data: where each one's XML lives, how LIBERO turns it, its joints.

The facts are LIBERO's (``libero/libero/envs/objects/*.py``), restated as a table so
nothing of LIBERO's code runs here. A category is the class name split at capitals and
digits, lower-cased and joined by ``_`` (``Chefmate8Frypan`` -> ``chefmate_8_frypan``),
which is how LIBERO's ``register_object`` names them.

Rotations are LIBERO's placement rotations: ``(axis, lo, hi)`` steps applied in order
(one step for a class with a single ``rotation_axis``, two for its ``{"x": .., "z": ..}``
classes). :func:`occbench.scene.placement.libero_quat` turns them into the quaternion
LIBERO's samplers write.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

from occbench.objects.base import Articulation

HALF_PI = math.pi / 2
QUARTER_PI = math.pi / 4

Rotation = tuple[tuple[str, float, float], ...]
"""LIBERO's placement rotation: ``(axis, lo, hi)`` steps, applied in order."""

FAMILY_DIRS = {
    "hope": "stable_hope_objects/{0}/{0}.xml",
    "scanned": "stable_scanned_objects/{0}/{0}.xml",
    "turbosquid": "turbosquid_objects/{0}/{0}.xml",
    "articulated": "articulated_objects/{0}.xml",
    "custom": "custom_objects/{0}/{0}.xml",
}
"""Where each family's XML lives under the assets folder."""

FAMILY_ROTATION: dict[str, Rotation] = {
    "hope": (("x", HALF_PI, HALF_PI),),
    "scanned": (("x", HALF_PI, HALF_PI),),
    "turbosquid": (("x", 0.0, 0.0),),
    "articulated": (("x", QUARTER_PI, HALF_PI),),
    "custom": (("x", 0.0, 0.0),),
}
"""Each family's base-class rotation, before a class overrides it."""

UPRIGHT_XZ: Rotation = (("x", HALF_PI, HALF_PI), ("z", HALF_PI, HALF_PI))
MUG: Rotation = (("x", -HALF_PI, -HALF_PI),)
BOOK: Rotation = (("x", -HALF_PI, -QUARTER_PI),)


@dataclass(frozen=True)
class LiberoClass:
    """One of LIBERO's object classes.

    Attributes:
        class_name: LIBERO's Python class name (the category derives from it).
        family: ``hope``, ``scanned``, ``turbosquid`` or ``articulated``.
        asset: the asset folder / file stem (``simple_rack`` for ``Rack``).
        rotation: LIBERO's placement rotation of a movable instance.
        articulation: open/turn ranges and thresholds for every joint, or None.
        free_joint: False where LIBERO gives even a movable instance no free joint.
        base: for a class only the asset wheels have, the LIBERO category it varies
            (its parts and look follow that class's); empty for LIBERO's own.
    """

    class_name: str
    family: str
    asset: str = ""
    rotation: Rotation | None = None
    articulation: Articulation | None = None
    free_joint: bool = True
    base: str = ""

    @property
    def category(self) -> str:
        """LIBERO's category name of this class."""
        return category_name(self.class_name)

    @property
    def xml_path(self) -> str:
        """The XML's path relative to the assets folder."""
        return FAMILY_DIRS[self.family].format(self.asset or self.category)

    @property
    def placement_rotation(self) -> Rotation:
        """The rotation LIBERO applies when it places a movable instance."""
        return self.rotation if self.rotation is not None else FAMILY_ROTATION[self.family]


def category_name(class_name: str) -> str:
    """LIBERO's category for a class: split at capitals and digits, lower-case, ``_``-joined."""
    return "_".join(re.sub(r"([A-Z0-9])", r" \1", class_name).split()).lower()


def _open(on: tuple[float, float], off: tuple[float, float], below: bool) -> Articulation:
    """LIBERO's open/close rule: open past the open range's inner end, closed inside the other."""
    on_threshold = max(on) if below else min(on)
    off_threshold = min(off) if below else max(off)
    return Articulation("", "open", on, off, below, on_threshold, off_threshold)


DRAWERS = _open((-0.16, -0.14), (0.0, 0.005), below=True)
STOVE = Articulation("", "turn", (0.5, 2.1), (-0.005, 0.0), False, 0.5, 0.0)

CLASSES: tuple[LiberoClass, ...] = (
    # HOPE groceries (libero/envs/objects/hope_objects.py)
    LiberoClass("AlphabetSoup", "hope", rotation=(("z", HALF_PI, HALF_PI),)),
    LiberoClass("BbqSauce", "hope"),
    LiberoClass("Butter", "hope", rotation=(("x", 0.0, 0.0),)),
    LiberoClass("Cherries", "hope"),
    LiberoClass("ChocolatePudding", "hope", rotation=(("x", 0.0, 0.0),)),
    LiberoClass("Cookies", "hope"),
    LiberoClass("Corn", "hope"),
    LiberoClass("CreamCheese", "hope", rotation=(("x", 0.0, 0.0),)),
    LiberoClass("Ketchup", "hope", rotation=UPRIGHT_XZ),
    LiberoClass("MacaroniAndCheese", "hope", rotation=UPRIGHT_XZ),
    LiberoClass("Mayo", "hope", rotation=UPRIGHT_XZ),
    LiberoClass("Milk", "hope", rotation=UPRIGHT_XZ),
    LiberoClass("OrangeJuice", "hope", rotation=UPRIGHT_XZ),
    LiberoClass("Popcorn", "hope", rotation=(("x", 0.0, 0.0),)),
    LiberoClass("SaladDressing", "hope", rotation=UPRIGHT_XZ),
    LiberoClass("NewSaladDressing", "hope", rotation=UPRIGHT_XZ),
    LiberoClass("TomatoSauce", "hope", rotation=(("z", HALF_PI, HALF_PI),)),
    # Google Scanned Objects (google_scanned_objects.py)
    LiberoClass("Rack", "scanned", asset="simple_rack", rotation=(("x", 0.0, 0.0),)),
    LiberoClass("WhiteBowl", "scanned"),
    LiberoClass("AkitaBlackBowl", "scanned"),
    LiberoClass("Plate", "scanned"),
    LiberoClass("Basket", "scanned"),
    LiberoClass("Chefmate8Frypan", "scanned"),
    LiberoClass("GlazedRimPorcelainRamekin", "scanned"),
    # TurboSquid models (turbosquid_objects.py)
    LiberoClass("WoodenTray", "turbosquid"),
    LiberoClass("WhiteStorageBox", "turbosquid", rotation=(("y", 0.0, 0.0),)),
    LiberoClass("WoodenShelf", "turbosquid"),
    LiberoClass("WoodenTwoLayerShelf", "turbosquid"),
    LiberoClass("WineRack", "turbosquid"),
    LiberoClass("WineBottle", "turbosquid"),
    LiberoClass("DiningSetGroup", "turbosquid"),
    LiberoClass("BowlDrainer", "turbosquid"),
    LiberoClass("MokaPot", "turbosquid"),
    LiberoClass("BlackBook", "turbosquid", rotation=BOOK),
    LiberoClass("YellowBook", "turbosquid", rotation=BOOK),
    LiberoClass("RedCoffeeMug", "turbosquid", rotation=MUG),
    LiberoClass("DeskCaddy", "turbosquid"),
    LiberoClass("PorcelainMug", "turbosquid", rotation=MUG),
    LiberoClass("WhiteYellowMug", "turbosquid", rotation=MUG),
    # articulated objects (articulated_objects.py)
    LiberoClass(
        "Microwave", "articulated", articulation=_open((-2.094, -1.3), (-0.005, 0.0), True)
    ),
    LiberoClass("SlideCabinet", "articulated"),
    LiberoClass("Window", "articulated"),
    LiberoClass("Faucet", "articulated"),
    LiberoClass("BasinFaucet", "articulated", free_joint=False),
    LiberoClass(
        "ShortCabinet", "articulated", articulation=_open((0.10, 0.16), (-0.005, 0.0), False)
    ),
    LiberoClass("ShortFridge", "articulated", articulation=_open((2.0, 2.7), (-0.005, 0.0), False)),
    LiberoClass("WoodenCabinet", "articulated", articulation=DRAWERS),
    LiberoClass("WhiteCabinet", "articulated", articulation=DRAWERS),
    LiberoClass("FlatStove", "articulated", rotation=(("y", 0.0, 0.0),), articulation=STOVE),
)
"""Every object class LIBERO registers, in its source order."""

BY_CATEGORY: dict[str, LiberoClass] = {c.category: c for c in CLASSES}
"""LIBERO's classes by category name."""

VISUAL_CHANGE = frozenset({"flat_stove"})
"""Categories whose look follows their state (the stove's burner glows when on)."""


def class_name_of(category: str) -> str:
    """The class name whose category is ``category`` (``green_ketchup`` -> ``GreenKetchup``)."""
    return "".join(part.capitalize() for part in category.split("_"))


def variant_of(category: str) -> LiberoClass | None:
    """The LIBERO class a wheel-only category varies (the longest known category it ends
    with: ``red_akita_black_bowl`` -> ``akita_black_bowl``), or None."""
    known = [c for c in BY_CATEGORY if category.endswith("_" + c)]
    return BY_CATEGORY[max(known, key=len)] if known else None


def discovered_classes(files: list[tuple[str, str]]) -> dict[str, LiberoClass]:
    """Classes for the object files the asset wheels carry beyond LIBERO's 49.

    ``files``: (family, asset name) of each object XML found (a folder ``<name>/`` holding
    ``<name>.xml``, or ``articulated_objects/<name>.xml``). A variant of a LIBERO class
    (``green_ketchup``, ``yellow_moka_pot``, LIBERO-PRO's recoloured and resized objects)
    keeps that class's placement rotation, joints rule and free joint; any other file
    gets its family's rotation and no articulation rule.
    """
    taken = {cls.xml_path for cls in CLASSES}
    found: dict[str, LiberoClass] = {}
    for family, asset in sorted(files):
        cls = LiberoClass(class_name_of(asset), family, asset=asset)
        if cls.xml_path in taken or cls.category in {*BY_CATEGORY, *found} or cls.category != asset:
            continue
        base = variant_of(cls.category)
        found[cls.category] = cls if base is None else like(cls, base)
    return found


def like(cls: LiberoClass, base: LiberoClass) -> LiberoClass:
    """``cls`` placed, jointed and looked after as LIBERO's ``base`` class is."""
    return LiberoClass(
        cls.class_name,
        cls.family,
        asset=cls.asset,
        rotation=base.rotation if base.family == cls.family else base.placement_rotation,
        articulation=base.articulation,
        free_joint=base.free_joint,
        base=base.category,
    )
