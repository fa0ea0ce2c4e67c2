"""The hard-case suite: small USD scenes at the numerical edges of the model (docs/model.md §7).

- :mod:`.cases` -- the cases (property, tolerance, guard) and the generator of ``scenes_usd/hard/*.usda``.
- :mod:`.harness` -- render one case and compare it with the float64 reference at phong_local's own
  hit points, with the case's per-pixel tolerance.
"""
