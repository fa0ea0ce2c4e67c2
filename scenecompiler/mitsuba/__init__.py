"""Mitsuba backend: variant selection, scene-model -> Mitsuba scene dict / XML, rendering."""
