"""The built-in provider: procedural, primitive-only MJCF for LIBERO's common categories."""

from __future__ import annotations

from robosuite.models.objects import MujocoObject

from occbench.objects.base import ObjectInfo, ObjectLibraryError
from occbench.objects.builtin import appliances, bottles, containers, furniture
from occbench.objects.builtin.mjcf import Category, to_object

CATEGORIES: dict[str, Category] = {
    **containers.CATEGORIES,
    **bottles.CATEGORIES,
    **furniture.CATEGORIES,
    **appliances.CATEGORIES,
}
"""Every built-in category by its BDDL name."""


class BuiltinProvider:
    """Objects generated from boxes, cylinders, capsules, spheres and ellipsoids."""

    name = "builtin"

    def categories(self) -> tuple[str, ...]:
        """The built-in categories, sorted."""
        return tuple(sorted(CATEGORIES))

    def _category(self, category: str) -> Category:
        try:
            return CATEGORIES[category]
        except KeyError:
            raise ObjectLibraryError(
                f"unknown object category {category!r} for provider {self.name!r}; "
                f"known: {', '.join(self.categories())}"
            ) from None

    def info(self, category: str) -> ObjectInfo:
        """Metadata of a built-in category."""
        return self._category(category).info

    def build(self, category: str, instance: str, *, fixture: bool) -> MujocoObject:
        """A fresh robosuite object named ``instance`` (free joint unless ``fixture``)."""
        return to_object(self._category(category).make(), instance, fixture=fixture)

    def refresh_visuals(self, category: str, instance: str, model: object, data: object) -> None:
        """Update visual-only state (the stove's burner); a no-op for other categories."""
        refresh = self._category(category).refresh
        if refresh is not None:
            refresh(instance, model, data)
