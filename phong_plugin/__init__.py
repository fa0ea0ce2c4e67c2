"""phong_plugin: the lecture's Phong model as Mitsuba 3 plugins, written on Dr.Jit.

Plugins (registered by :func:`register` for the active variant):

- BSDF ``phong`` (:mod:`phong_plugin.bsdf`): energy-normalised modified Phong
  (docs/model.md §3) with importance sampling; it also carries the classic
  coefficients (ka, kd, ks, n, e, lobe) that ``phong_local`` reads through
  ``eval_attribute_1`` / ``eval_attribute_3``. Its plugin page (parameters, model, sampling)
  is :mod:`phong_plugin.bsdf_doc`.
- Emitters ``phong_point``, ``phong_spot``, ``phong_directional``
  (:mod:`phong_plugin.emitters`): physical emitters for Mitsuba's own
  integrators that also carry the classic light parameters (docs/model.md §2).
- Emitter ``phong_distant`` (:mod:`phong_plugin.distant`): a distant light of finite angular
  size (UsdLux DistantLight with angle > 0), a cone of directions of constant radiance.
- Emitter ``phong_area`` (:mod:`phong_plugin.area`): Mitsuba's ``area`` emitter times the UsdLux
  ShapingAPI factor (cone, softness, focus about the light's -Z), for shaped area lights.
- Integrator ``phong_local`` (:mod:`phong_plugin.integrator`): the classic
  local-illumination model of docs/model.md §2, deterministic over all lights.
- Integrator ``phong_direct`` (:mod:`phong_plugin.direct`): physical direct
  lighting (docs/model.md §3) from every delta light in one deterministic render.

Importing this package does not touch Mitsuba's variant; call
``mi.set_variant(...)`` then ``phong_plugin.register()`` (again after every
``set_variant``).  For light tracing (``ptracer``) also call
``phong_plugin.attach_scene(scene)`` after loading a scene: Mitsuba hands the
scene's bounds only to its own emitters, and the directional and distant ones
need them to start light paths.

    >>> import mitsuba as mi, phong_plugin
    >>> mi.set_variant("scalar_rgb"); phong_plugin.register()
    >>> bsdf = mi.load_dict({"type": "phong", "diffuse_reflectance": 0.5})
"""
from __future__ import annotations

__all__ = ["register", "attach_scene", "PLUGINS"]

PLUGINS = {
    "bsdf": ("phong",),
    "emitter": ("phong_point", "phong_spot", "phong_directional", "phong_distant",
                "phong_area"),
    "integrator": ("phong_local", "phong_direct"),
}

_registered_for: set[str] = set()


def register() -> None:
    """Register every plugin for the active Mitsuba variant (idempotent).

    Safe to call again after ``mi.set_variant``: the plugin classes are
    defined per variant (they subclass that variant's ``mi.BSDF`` etc.).
    """
    import mitsuba as mi

    variant = mi.variant()
    if variant is None:
        raise RuntimeError("phong_plugin.register(): set a Mitsuba variant first (mi.set_variant)")
    if variant in _registered_for:
        return
    from . import area, bsdf, direct, distant, emitters, integrator

    for mod in (bsdf, emitters, distant, area, integrator, direct):
        mod.register()
    _registered_for.add(variant)


def attach_scene(scene) -> None:
    """Hand ``scene``'s bounding sphere to its ``phong_directional`` and ``phong_distant`` emitters.

    Mitsuba calls ``Emitter::set_scene`` only on its C++ emitters (the Python trampoline does not
    forward it); these two need the bounds to start light paths (``sample_ray``: light tracing,
    ``ptracer``).  Call it after loading, and again after moving geometry; ``direct``, ``path``,
    ``prb``, ``phong_local`` and ``phong_direct`` do not need it.
    """
    from . import distant, emitters  # here, not at the top: importing the package imports no Dr.Jit

    emitters.attach_scene(scene)
    distant.attach_scene(scene)
