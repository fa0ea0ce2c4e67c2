"""The shadow ray of a point or spot light, traced from the light (docs/model.md §7 "Visibility ambiguity").

Mitsuba's float32 sphere test solves its quadratic relative to the ray's origin, so its error grows
with the distance from the origin: a shadow ray started at the shading point misses, or invents,
crossings of a sphere metres away by up to ~2e-5 m, and a light a few millimetres off a sphere
turns that into whole shadow wedges on the floor (where the directions from the light that graze the
sphere fan out).  Near its origin the test is exact to rounding.  The occluders that matter most are
the ones near the light (a small angular error there spreads over the whole receiver), so the ray
starts at the light and ends at the shading point's float32 origin::

    e   = p + delta(p) n,              delta(x) = (1 + max_i |x_i|) * RayEpsilon   (Mitsuba's offset_p)
    dir = (e - x_l) / |e - x_l|
    ray = x_l + t dir,   t in [delta(x_l), |e - x_l| - delta(p) / 2]

n the geometric normal on the light's side.  The start skips delta(x_l) so that a light lying on a
surface does not shadow itself; the end stops delta(p)/2 before e, so the receiver (delta(p) / cos
beyond e along the ray) is never hit, while occluders down to ~delta(p)/2 above it still are.
Directional lights keep Mitsuba's ``spawn_ray`` from the point (there is no finite light end), and
shadow-linked lights their walk from the point through the shapes that do not shadow them
(``light_loop.linked_occluded``).

The error stays, mirrored, for occluders near the receiver and metres from the light: of 191,683
rays from a point 2.3 mm off a sphere to lights 5 m away, passing 3-30 um from tangency, 98 crossings
are missed and 300 invented (from the point: none).  On the receiver that is a band ~2e-5 m wide
along the shadow edge, far under a pixel, where near the light the same error fans out into wedges.
"""
from __future__ import annotations

import drjit as dr
import mitsuba as mi

__all__ = ["ray_from_light"]


def _offset(x) -> "mi.Float":
    """delta(x) = (1 + max_i |x_i|) * RayEpsilon, Mitsuba's own offset magnitude at x."""
    a = dr.abs(x)
    return (1.0 + dr.maximum(dr.maximum(a.x, a.y), a.z)) * mi.math.RayEpsilon


def ray_from_light(si: "mi.SurfaceInteraction3f", pos: "mi.Point3f") -> "mi.Ray3f":
    """The shadow ray from the light at ``pos`` to the float32 origin of ``si`` (module docstring):
    o = x_l + delta(x_l) dir, maxt = |e - x_l| - delta(x_l) - delta(p)/2 (docs/model.md §7)."""
    mag = _offset(si.p)
    side = dr.mulsign(mag, dr.dot(si.n, pos - si.p))
    e = dr.fma(si.n, side, si.p)
    w = e - pos
    dist = dr.norm(w)
    d = w * dr.rcp(dr.maximum(dist, 1e-30))   # e = x_l: a zero direction and maxt 0, not NaN
    start = _offset(pos)
    ray = mi.Ray3f(dr.fma(d, start, pos), d)
    # set apart: Ray3f(o, d, x) would take x as the time
    ray.maxt = dr.maximum(dist - start - 0.5 * mag, 0.0)
    return ray
