"""UsdLux light and shadow linking: which shapes each light lights and which shapes shadow it.

docs/model.md §4.2 "Light linking": a light's ``collection:lightLink`` (UsdCollectionAPI: includes,
excludes, includeRoot, expansionRule) names the prims it lights, ``collection:shadowLink`` the prims
that cast its shadows; UsdLux's LightAPI gives both includeRoot = true, so a light that authors
neither lights, and is shadowed by, every shape.  Membership is USD's own
(``Usd.CollectionAPI.ComputeMembershipQuery().IsPathIncluded`` of each shape's prim path: a shape
split by GeomSubsets has the subset's path, a child of its mesh's), so expandPrims includes
descendants and explicitOnly only the listed paths.

- :func:`link_sets` -- per light prim, (light_link, shadow_link): frozensets of indices into the
  scene's shapes, or None where the collection holds every shape (:class:`scenecompiler.model.Light`).
"""
from __future__ import annotations

from typing import Optional, Sequence

from pxr import Sdf, Usd

__all__ = ["link_sets", "COLLECTIONS"]

#: The UsdLux link collections, in the order of :func:`link_sets`'s pair.
COLLECTIONS = ("lightLink", "shadowLink")


def _members(prim: Usd.Prim, name: str, paths: Sequence[str]) -> Optional[frozenset[int]]:
    query = Usd.CollectionAPI(prim, name).ComputeMembershipQuery()
    inside = [i for i, p in enumerate(paths) if _included(query, p)]
    return None if len(inside) == len(paths) else frozenset(inside)


def _included(query, path: str) -> bool:
    try:
        return bool(query.IsPathIncluded(Sdf.Path(path)))
    except Exception:  # a shape path USD cannot parse (none expected): linked, as UsdLux's default
        return True


def link_sets(prim: Usd.Prim, shape_paths: Sequence[str], authored: Sequence[str]
              ) -> tuple[Optional[frozenset[int]], Optional[frozenset[int]]]:
    """(light_link, shadow_link) of the light ``prim`` over the shapes whose prim paths are
    ``shape_paths`` (in ``Scene.shapes`` order); ``authored``: the collections the prim has opinions
    for (the others hold every shape, UsdLux's includeRoot = true)."""
    out = []
    for name in COLLECTIONS:
        out.append(_members(prim, name, shape_paths) if name in authored else None)
    return out[0], out[1]
