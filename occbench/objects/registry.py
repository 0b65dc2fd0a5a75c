"""Find object providers through the ``occbench.object_providers`` entry-point group.

Each entry point names a provider class; it is instantiated once. Running from a
source tree (no distribution metadata installed yet) falls back to the built-in
provider, which is also added when no installed entry point supplies it.
"""

from __future__ import annotations

from functools import lru_cache
from importlib.metadata import entry_points

from occbench.objects.base import ObjectLibraryError, ObjectProvider

GROUP = "occbench.object_providers"
"""The entry-point group providers register under."""


@lru_cache(maxsize=1)
def providers() -> tuple[ObjectProvider, ...]:
    """Every provider, entry points sorted by name, the built-in one last when not installed."""
    from occbench.objects.builtin import BuiltinProvider

    found: list[ObjectProvider] = []
    for ep in sorted(entry_points(group=GROUP), key=lambda e: e.name):
        try:
            provider = ep.load()()
        except Exception as exc:  # a broken plugin names itself
            raise ObjectLibraryError(f"object provider entry point {ep.value!r}: {exc}") from exc
        if all(p.name != provider.name for p in found):
            found.append(provider)
    if not any(isinstance(p, BuiltinProvider) for p in found):
        found.append(BuiltinProvider())
    return tuple(found)


def known_categories() -> tuple[str, ...]:
    """Every category some provider can build, sorted."""
    return tuple(sorted({c for p in providers() for c in p.categories()}))


def find(category: str, provider: str | None = None) -> ObjectProvider:
    """The first provider that lists ``category`` (only the one named ``provider`` if given)."""
    candidates = providers()
    if provider is not None:
        candidates = tuple(p for p in candidates if p.name == provider)
        if not candidates:
            names = ", ".join(sorted(p.name for p in providers()))
            raise ObjectLibraryError(f"unknown object provider {provider!r}; known: {names}")
    for p in candidates:
        if category in p.categories():
            return p
    known = sorted({c for p in candidates for c in p.categories()})
    raise ObjectLibraryError(
        f"unknown object category {category!r}; known categories: {', '.join(known)}"
    )
