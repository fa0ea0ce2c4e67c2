"""``scenecompiler bench``: error against time for integrators, samplers, spp and variants, in one run (the method: :mod:`.method`).

Modules, one job each:

- :mod:`.configs` -- :class:`BenchOptions`, the configurations, the classic
  equivalent and the built-in baselines of a scene, scene dicts.
- :mod:`.measure` -- timed renders, exact references, time to RMSE, reference cost.
- :mod:`.run` -- :func:`run_bench` over scenes, variants and configurations.
- :mod:`.summary` -- ratios, headlines and the text table.
- :mod:`.report` -- plots, ``report.html`` and ``bench.json``.
- :mod:`.method` -- what is measured and how (the report's "Method" section).
- :mod:`.area` -- for scenes with extended sources (area lights, DistantLight cones, a dome): the
  physical reference's cost against the render's at equal error (``area_reference``).

Public API: :class:`BenchOptions`, :func:`run_bench` (a :class:`BenchRun`), :func:`write_report`,
:func:`format_table`, :func:`classic_equivalent`, :func:`builtin_scene_dict`,
:func:`time_to_rmse`.
"""
from .configs import (BASELINE, CONFIGS, SAMPLERS, BenchOptions, builtin_scene_dict, classic_equivalent,
                      config_dict, physical_scene)
from .measure import measure, time_to_rmse
from .report import write_report
from .run import BenchRun, run_bench
from .summary import format_table

__all__ = ["BASELINE", "CONFIGS", "SAMPLERS", "BenchOptions", "builtin_scene_dict", "classic_equivalent",
           "config_dict", "physical_scene", "measure", "time_to_rmse", "write_report", "BenchRun", "run_bench", "format_table"]
