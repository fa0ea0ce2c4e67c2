"""Runs of many validations or renders: ``batch`` (a generic job runner), ``sweep``
(parameter sweeps), ``frames`` (frame specs and output paths) and ``animation`` (every command
over frames).
"""
