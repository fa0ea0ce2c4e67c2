"""Utilities every stage may use: ``errors`` (the one-line SceneError), ``fsutil``
(atomic output files), ``jsonio`` (the one JSON cleaner), ``allocator`` (memory), ``doctor``
(the environment check).
"""
