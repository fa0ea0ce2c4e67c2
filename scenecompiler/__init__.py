"""scenecompiler: USD scenes with lights and Phong materials -> Mitsuba 3 scenes -> validated renders.

Stages (one module each, data flows one way)::

    usd/        read a USD stage into the scene model   (read_stage)
    model.py    plain, typed, immutable scene model     (Scene, Light, Material, ...)
    mitsuba/    scene model -> Mitsuba scene dict / XML; variant selection; rendering
    reference/  independent float64 evaluation of docs/model.md; analytic ray caster
    compare.py  metrics between a render and the reference
    report/     HTML / JSON validation reports and plots
    cli.py      the ``scenecompiler`` command
"""
__version__ = "0.1.0"
