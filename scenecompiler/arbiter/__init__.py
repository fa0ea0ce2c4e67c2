"""A third opinion on a physical validation's disputed pixels (docs/arbiter.md).

An independent, unbiased float64 Monte Carlo estimate, written from docs/model.md and sharing no code
with the render (``phong_plugin``, ``scenecompiler.mitsuba``) or the reference
(``scenecompiler.reference``): its own camera rays (:mod:`.camera`), ray caster (:mod:`.geometry`),
ShapingAPI rule (:mod:`.shaping`), IES lookup (:mod:`.ies_lookup`), RectLight texels
(:mod:`.light_texture`), Phong BSDF (:mod:`.bsdf`), light sampling (:mod:`.sources`), emissive
surfaces as lights (:mod:`.emitters`) and direct-light estimate at each pixel's centre
(:mod:`.estimate`); :mod:`.verdict` sides with the render or the reference, undecided where
:mod:`.coverage` names a feature it does not model; :mod:`.validation` applies it to a validation.
"""
from __future__ import annotations

from .verdict import ArbiterResult, arbitrate, choose_pixels

__all__ = ["ArbiterResult", "arbitrate", "choose_pixels"]
