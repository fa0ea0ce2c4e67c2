"""One render of a loaded scene model to an image file, as ``render`` makes it.

The options, passes and seeds are :mod:`scenecompiler.mitsuba.sampling`'s (one home for what
``render`` writes, which ``validate --mode physical`` judges); this module adds the checks of the
user's options, the progress bar and the file.
"""
from __future__ import annotations

import sys
from typing import Optional

from tqdm import tqdm

from ..model import Scene
from ..options import check_spp, check_variant


def render_model(scene: Scene, output: str, *, spp: Optional[int] = None, variant: str = "auto",
                 integrator: Optional[str] = None, progress: bool = False):
    """Render a loaded scene model to ``output`` as :func:`scenecompiler.api.render_file` does (one frame of a Dask render):
    the options, passes and seeds of :mod:`scenecompiler.mitsuba.sampling`."""
    from ..mitsuba.render import render_scene, write_image
    from ..mitsuba.sampling import render_options, render_passes_count
    from ..mitsuba.variants import set_variant
    check_spp(spp)
    check_variant(variant)
    set_variant(variant)
    opts = render_options(scene.light_model.mode, spp, integrator)
    passes = render_passes_count(opts)
    bar = None
    if progress and passes == 1:
        print(f"rendering {scene.camera.width}x{scene.camera.height} at {opts.spp} spp ...", file=sys.stderr, flush=True)
    elif progress:
        bar = tqdm(total=passes, desc=f"rendering {opts.spp} spp", unit="pass")
    try:
        res = render_scene(scene, opts, progress=None if bar is None else (lambda k: bar.update(1)))
    finally:
        if bar is not None:
            bar.close()
    write_image(output, res.image)
    return res
