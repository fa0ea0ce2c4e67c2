"""The float64 reference implementation of docs/model.md (independent of phong_plugin).

Pure numpy, written from docs/model.md: it never imports phong_plugin or Mitsuba.

- :mod:`.camera`  -- per-pixel primary rays, exactly as Mitsuba's sensors make them.
- :mod:`.caster`  -- an analytic, BVH-free float64 ray caster for the model's shapes.
- :mod:`.shading` -- the classic (docs/model.md §2) and physical direct-light (docs/model.md §3)
  models at given points; documents the d = 0 rule and the spot softness rule.
  :mod:`.classic` and :mod:`.physical` evaluate them; :mod:`.light_geometry`, :mod:`.shadow_rays`,
  :mod:`.materials`, :mod:`.constants` and :mod:`.float32` hold the pieces they share.
- :mod:`.image`   -- :func:`reference_image` and :func:`shade_points`.
- :mod:`.area`, :mod:`.irradiance`, :mod:`.quadrature` -- extended sources in physical mode (area
  lights, DistantLights with angle, the DomeLight): closed forms, quadrature with shadow rays and a
  per-pixel error estimate.
- :mod:`.coverage` -- what the reference models and what it leaves out (docs/model.md §5).
"""
from __future__ import annotations

from .camera import Rays, camera_rays, stratum_offsets
from .caster import DEFAULT_MAX_TESTS, Hits, cast, intersect, occluded
from .image import reference_image, shade_points
from .factors import spot_factor
from .light_geometry import attenuation
from .shading import shade

__all__ = ["reference_image", "shade_points", "shade", "attenuation", "spot_factor", "camera_rays",
           "stratum_offsets", "Rays", "cast", "intersect", "occluded", "Hits", "DEFAULT_MAX_TESTS"]
