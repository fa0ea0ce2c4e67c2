"""Validation reports: self-contained HTML (images inlined) and JSON with the same numbers.

- :func:`html.write_report` -- ``report.html`` and ``report.json`` for one or several scenes.
- :func:`plots.error_map_png` -- a signed error heat map with a colour bar (matplotlib).
- :func:`interactive.viewer_html` -- a section's interactive viewer (zoom, pan, flip, exposure, probe).
"""
