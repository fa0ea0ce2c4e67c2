"""Validation: compare a render with the float64 reference and judge it.

The stages after the render (docs/architecture.md): ``compare`` (metrics), ``passrule`` (the
deterministic rule), ``statistics`` and ``montecarlo`` (the Monte Carlo rule and its render),
``terms`` (per-term images), ``record`` (the one typed result), ``scene`` (one scene, end to
end) and ``pipeline`` (many scenes, in this process or on Dask).  docs/model.md §5.
"""
