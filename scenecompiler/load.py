"""Loading a scene for every command: USD file -> scene model, with the command's choices applied.

- :func:`load_scene` -- read ``path`` (time, camera, film size, mode, session-layer overrides) and
  apply the headlight rule. ``render``, ``validate``, ``compile``, ``bench`` and ``sweep`` all call it.
- :func:`open_scene`, :func:`load_frame` -- the same for animation: the stage opened once, then read
  (with the same rule) at each frame's time code.
- :func:`is_unlit` -- no light, no DomeLight environment and no emission.
- :func:`with_headlight` -- the scene plus a directional light along the camera's view.

The headlight rule (one place): a stage that is unlit (:func:`is_unlit`) renders the background
only (the model lights only what the file lights, docs/model.md §6), with a warning; with
``headlight=True`` it gets a directional light along the view (C = 1, as USD viewers add one),
listed among the approximations. A stage that has its own light (a light, a DomeLight, an
emissive surface) never gets a headlight: ``headlight=True`` is then noted and ignored.
"""
from __future__ import annotations

import os
import warnings
from dataclasses import replace
from typing import Any, Optional, Sequence

from .util.errors import SceneError
from .model import Ignored, Light, Scene
from .usd import OpenedStage, open_scene_stage, read_opened, read_stage

__all__ = ["load_scene", "open_scene", "load_frame", "is_unlit", "with_headlight", "HEADLIGHT"]

HEADLIGHT = "(headlight)"


def is_unlit(scene: Scene) -> bool:
    """True when nothing lights the scene: no light, no DomeLight environment, no emission."""
    return (not scene.lights and not any(scene.light_model.ambient)
            and not any(m.has_emission for m in scene.materials))


def with_headlight(scene: Scene) -> Scene:
    """``scene`` plus a directional light shining along the camera's viewing direction."""
    light = Light(prim_path=HEADLIGHT, kind="directional", color=(1.0, 1.0, 1.0),
                  direction=tuple(float(x) for x in scene.camera.forward))
    note = Ignored(HEADLIGHT, "headlight", "the stage has no lights: a directional light along the view was added")
    return replace(scene, lights=scene.lights + (light,), approximations=scene.approximations + (note,))


def load_scene(path: str | os.PathLike, *, mode: Optional[str] = None, width: Optional[int] = None,
               height: Optional[int] = None, camera: Optional[str] = None, time: Optional[float] = None,
               overrides: Sequence[tuple[str, str, Any]] = (), headlight: bool = False) -> Scene:
    """Read ``path`` into the scene model and apply the headlight rule (module docstring).

    Every argument but ``headlight`` is :func:`scenecompiler.usd.read_stage`'s. Bad input raises
    :class:`scenecompiler.util.errors.SceneError`.
    """
    if not isinstance(path, (str, os.PathLike)):
        raise SceneError(f"a scene must be a file path, got {type(path).__name__}")
    scene = read_stage(path, time=time, camera=camera, width=width, height=height, mode=mode,
                       overrides=tuple(overrides))
    return _headlight_rule(scene, os.fspath(path), headlight)


def open_scene(path: str | os.PathLike, overrides: Sequence[tuple[str, str, Any]] = ()) -> OpenedStage:
    """Open ``path`` once (session-layer ``overrides`` applied) for :func:`load_frame`."""
    return open_scene_stage(path, tuple(overrides))


def load_frame(opened: OpenedStage, time: Optional[float], *, mode: Optional[str] = None,
               width: Optional[int] = None, height: Optional[int] = None, camera: Optional[str] = None,
               headlight: bool = False) -> Scene:
    """The scene of an opened stage at ``time``, with the headlight rule: what :func:`load_scene` gives
    for that time, without opening the file again."""
    scene = read_opened(opened, time=time, camera=camera, width=width, height=height, mode=mode)
    return _headlight_rule(scene, opened.file, headlight)


def _headlight_rule(scene: Scene, path: str, headlight: bool) -> Scene:
    if not is_unlit(scene):
        if headlight:
            note = Ignored(HEADLIGHT, "headlight", "not added: the stage has its own lights")
            scene = replace(scene, ignored=scene.ignored + (note,))
        return scene
    if headlight:
        return with_headlight(scene)
    warnings.warn(f"{path}: the scene has no lights, no DomeLight and no emission: the image will be "
                  "the background only (--headlight adds a light along the view)", RuntimeWarning, stacklevel=3)
    return scene
