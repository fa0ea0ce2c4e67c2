"""The hard-case suite: small USD scenes at the numerical edges of the model (docs/model.md §7).

- :mod:`.spec` -- what a case states (:class:`~.spec.Case`) and its per-pixel tolerance (:class:`~.spec.Tol`).
- :mod:`.usda_text` -- the USD text of a case (light, shape, look and camera snippets).
- :mod:`.cases` -- the cases themselves (:data:`~.cases.CASES`: property, tolerance, guard).
- :mod:`.bad_values` -- NaN / Inf edits of a valid scene that the reader must refuse.
- :mod:`.generate` -- writes ``scenes_usd/hard/*.usda`` from the cases.
- :mod:`.harness` -- render one case and compare it with the float64 reference at phong_local's own
  hit points, with the case's per-pixel tolerance.
"""
