"""A third opinion on a physical validation's disputed pixels (docs/arbiter.md).

An independent, unbiased float64 Monte Carlo estimate, written from docs/model.md and sharing no code
with the render (``phong_plugin``, ``scenecompiler.mitsuba``) or the reference
(``scenecompiler.reference``): its own camera rays (:mod:`.camera`), ray caster (:mod:`.geometry`),
ShapingAPI rule (:mod:`.shaping`), Phong BSDF (:mod:`.bsdf`), light sampling (:mod:`.sources`) and
direct-light estimate at each pixel's centre (:mod:`.estimate`); :mod:`.verdict` sides with the
render or the reference; :mod:`.validation` applies it to a validation.
"""
from __future__ import annotations

from .verdict import ArbiterResult, arbitrate, choose_pixels

__all__ = ["ArbiterResult", "arbitrate", "choose_pixels"]
